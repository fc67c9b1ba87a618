"""What users run: single simulations, sweeps, the paper's reproduction, control design from
the paper. Built on the model and the numerics; imports no interface (CLI, plots)."""

import jaxtrack.model as _model  # noqa: F401  (float64 on before any module here runs)
