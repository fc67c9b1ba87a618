"""What the vehicle and the guideway are: parameters, track, force laws, equations of motion,
feedback laws. Pure functions of state and parameters; imports nothing of numerics, studies
or interfaces.

float64 is switched on here, the one place the library changes JAX's configuration: the
paper's control weights span twelve orders of magnitude and the guide forces are small
differences of large preloads. Every module of the library imports this package (directly, or
through ``jaxtrack/numerics/__init__.py``, ``jaxtrack/studies/__init__.py``) before its own
code runs, so no library array is ever created in float32.
"""

import jax as _jax

_jax.config.update("jax_enable_x64", True)
