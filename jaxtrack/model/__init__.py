"""What the vehicle and the guideway are: parameters, track, force laws, equations of motion,
feedback laws. Pure functions of state and parameters; imports nothing of numerics, studies
or interfaces."""
