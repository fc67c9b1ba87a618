"""How the model is computed: the one rollout, its integrators, the matrix functions."""

import jaxtrack.model as _model  # noqa: F401  (float64 on before any module here runs)
