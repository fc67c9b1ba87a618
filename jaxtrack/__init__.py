"""jaxtrack: differentiable lateral dynamics of guided vehicles, in JAX.

float64: jaxtrack enables JAX's 64-bit mode here, once, on import (the paper's control weights
span twelve orders of magnitude, and the guide forces are small differences of large preloads).
This is the only place the library changes JAX's configuration; import jaxtrack before creating
any JAX array.

The whole public API is re-exported below.
"""

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from ._control import Controller as Controller  # noqa: E402
from ._dynamics import (  # noqa: E402
    N_STATES as N_STATES,
    STATE_NAMES as STATE_NAMES,
    UNIT_NAMES as UNIT_NAMES,
    Loads as Loads,
    Model as Model,
    loads as loads,
    outputs as outputs,
    vector_field as vector_field,
)
from ._guidance import (  # noqa: E402
    PAPER_K_PRINTED as PAPER_K_PRINTED,
    InverseLQR as InverseLQR,
    inverse_lqr as inverse_lqr,
    lqr_controller as lqr_controller,
    lqr_gain as lqr_gain,
    paper_controller as paper_controller,
    paper_gain as paper_gain,
    side_by_side as side_by_side,
)
from ._io import read_csv as read_csv, write_csv as write_csv, write_json as write_json  # noqa: E402
from ._linear import (  # noqa: E402
    ConstantTrack as ConstantTrack,
    Modes as Modes,
    StateSpace as StateSpace,
    body_model as body_model,
    condense as condense,
    linearize as linearize,
    modes as modes,
    truncate as truncate,
)
from ._params import FIELDS as FIELDS, VehicleParams as VehicleParams  # noqa: E402
from ._params import assumptions as assumptions  # noqa: E402
from ._riccati import (  # noqa: E402
    RiccatiError as RiccatiError,
    care as care,
    care_diagnostics as care_diagnostics,
    lqr as lqr,
)
from ._simulate import (  # noqa: E402
    SimulationError as SimulationError,
    SolverSettings as SolverSettings,
    Trajectory as Trajectory,
    simulate as simulate,
    solve as solve,
)
from ._sweep import SweepResult as SweepResult, sweep as sweep  # noqa: E402
from ._track import (  # noqa: E402
    Arc as Arc,
    Straight as Straight,
    Track as Track,
    TrackInputs as TrackInputs,
    Transition as Transition,
)

__version__ = "0.1.0"
