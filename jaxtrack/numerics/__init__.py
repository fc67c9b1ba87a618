"""How the model is computed: the one rollout, its integrators, the matrix functions."""
