"""jaxtrack: differentiable lateral dynamics of guided vehicles, in JAX.

float64: jaxtrack enables JAX's 64-bit mode here, once, on import (the paper's control weights
span twelve orders of magnitude, and the guide forces are small differences of large preloads).
This is the only place the library changes JAX's configuration; import jaxtrack before creating
any JAX array.

The whole public API is re-exported below.
"""

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from ._control import Controller as Controller
from ._dynamics import N_STATES as N_STATES
from ._dynamics import STATE_NAMES as STATE_NAMES
from ._dynamics import UNIT_NAMES as UNIT_NAMES
from ._dynamics import Loads as Loads
from ._dynamics import Model as Model
from ._dynamics import TrackSample as TrackSample
from ._dynamics import loads as loads
from ._dynamics import outputs as outputs
from ._dynamics import track_sample as track_sample
from ._dynamics import vector_field as vector_field
from ._guidance import PAPER_K_PRINTED as PAPER_K_PRINTED
from ._guidance import InverseLQR as InverseLQR
from ._guidance import inverse_lqr as inverse_lqr
from ._guidance import lqr_controller as lqr_controller
from ._guidance import lqr_gain as lqr_gain
from ._guidance import paper_controller as paper_controller
from ._guidance import paper_gain as paper_gain
from ._guidance import side_by_side as side_by_side
from ._io import OutputDir as OutputDir
from ._io import read_csv as read_csv
from ._io import save_figure as save_figure
from ._io import write_csv as write_csv
from ._io import write_json as write_json
from ._io import write_text as write_text
from ._linear import ConstantTrack as ConstantTrack
from ._linear import Modes as Modes
from ._linear import StateSpace as StateSpace
from ._linear import body_model as body_model
from ._linear import condense as condense
from ._linear import linearize as linearize
from ._linear import modes as modes
from ._linear import truncate as truncate
from ._params import FIELDS as FIELDS
from ._params import VehicleParams as VehicleParams
from ._params import assumptions as assumptions
from ._riccati import RiccatiError as RiccatiError
from ._riccati import care as care
from ._riccati import care_diagnostics as care_diagnostics
from ._riccati import lqr as lqr
from ._simulate import SimulationError as SimulationError
from ._simulate import SolverSettings as SolverSettings
from ._simulate import Trajectory as Trajectory
from ._simulate import simulate as simulate
from ._simulate import solve as solve
from ._sweep import sweep as sweep
from ._sweep_result import SweepResult as SweepResult
from ._track import Arc as Arc
from ._track import Straight as Straight
from ._track import Track as Track
from ._track import TrackInputs as TrackInputs
from ._track import Transition as Transition
from .numerics.rollout import Rollout as Rollout
from .numerics.rollout import rollout as rollout
from .numerics.rollout import rollout_to_tolerance as rollout_to_tolerance

__version__ = "0.1.0"
