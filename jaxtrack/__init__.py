"""jaxtrack: differentiable lateral dynamics of guided vehicles, in JAX.

float64: jaxtrack enables JAX's 64-bit mode here, once, on import (the paper's control weights
span twelve orders of magnitude, and the guide forces are small differences of large preloads).
This is the only place the library changes JAX's configuration; import jaxtrack before creating
any JAX array.

The whole public API is re-exported below.
"""

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from jaxtrack.io import OutputDir as OutputDir
from jaxtrack.io import read_csv as read_csv
from jaxtrack.io import save_figure as save_figure
from jaxtrack.io import summarize as summarize
from jaxtrack.io import write_csv as write_csv
from jaxtrack.io import write_json as write_json
from jaxtrack.io import write_text as write_text
from jaxtrack.model.control import Controller as Controller
from jaxtrack.model.dynamics import N_STATES as N_STATES
from jaxtrack.model.dynamics import STATE_NAMES as STATE_NAMES
from jaxtrack.model.dynamics import UNIT_NAMES as UNIT_NAMES
from jaxtrack.model.dynamics import Loads as Loads
from jaxtrack.model.dynamics import Model as Model
from jaxtrack.model.dynamics import TrackSample as TrackSample
from jaxtrack.model.dynamics import loads as loads
from jaxtrack.model.dynamics import outputs as outputs
from jaxtrack.model.dynamics import track_sample as track_sample
from jaxtrack.model.dynamics import vector_field as vector_field
from jaxtrack.model.gain_io import gain_from_dict as gain_from_dict
from jaxtrack.model.gain_io import gain_to_dict as gain_to_dict
from jaxtrack.model.gain_io import gain_to_toml as gain_to_toml
from jaxtrack.model.gain_io import read_gain as read_gain
from jaxtrack.model.params import FIELDS as FIELDS
from jaxtrack.model.params import VehicleParams as VehicleParams
from jaxtrack.model.params import assumptions as assumptions
from jaxtrack.model.track import Arc as Arc
from jaxtrack.model.track import Straight as Straight
from jaxtrack.model.track import Track as Track
from jaxtrack.model.track import TrackInputs as TrackInputs
from jaxtrack.model.track import Transition as Transition
from jaxtrack.numerics.linear import ConstantTrack as ConstantTrack
from jaxtrack.numerics.linear import Modes as Modes
from jaxtrack.numerics.linear import StateSpace as StateSpace
from jaxtrack.numerics.linear import body_model as body_model
from jaxtrack.numerics.linear import condense as condense
from jaxtrack.numerics.linear import linearize as linearize
from jaxtrack.numerics.linear import modes as modes
from jaxtrack.numerics.linear import truncate as truncate
from jaxtrack.numerics.riccati import RiccatiError as RiccatiError
from jaxtrack.numerics.riccati import care as care
from jaxtrack.numerics.riccati import care_diagnostics as care_diagnostics
from jaxtrack.numerics.riccati import lqr as lqr
from jaxtrack.numerics.rollout import Rollout as Rollout
from jaxtrack.numerics.rollout import rollout as rollout
from jaxtrack.numerics.rollout import rollout_to_tolerance as rollout_to_tolerance
from jaxtrack.studies.grid import SweepResult as SweepResult
from jaxtrack.studies.guidance import PAPER_K_PRINTED as PAPER_K_PRINTED
from jaxtrack.studies.guidance import InverseLQR as InverseLQR
from jaxtrack.studies.guidance import inverse_lqr as inverse_lqr
from jaxtrack.studies.guidance import lqr_controller as lqr_controller
from jaxtrack.studies.guidance import lqr_gain as lqr_gain
from jaxtrack.studies.guidance import paper_controller as paper_controller
from jaxtrack.studies.guidance import paper_gain as paper_gain
from jaxtrack.studies.guidance import side_by_side as side_by_side
from jaxtrack.studies.simulate import SimulationError as SimulationError
from jaxtrack.studies.simulate import SolverSettings as SolverSettings
from jaxtrack.studies.simulate import Trajectory as Trajectory
from jaxtrack.studies.simulate import simulate as simulate
from jaxtrack.studies.simulate import solve as solve
from jaxtrack.studies.sweep import sweep as sweep

__version__ = "0.1.0"
