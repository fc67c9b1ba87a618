"""jaxtrack: differentiable lateral dynamics of guided vehicles, in JAX.

The whole public API is listed below (``_API``: each name and the module it lives in) and is
imported on first use: ``import jaxtrack`` itself imports neither JAX nor the model, so the
command line (``jaxtrack --help``) starts without them. ``jt.simulate`` imports
``jaxtrack.studies.simulate`` the first time it is read, then it is an ordinary attribute.

float64: the library runs in JAX's 64-bit mode (the paper's control weights span twelve orders
of magnitude, and the guide forces are small differences of large preloads). It is switched on
in ``jaxtrack/model/__init__.py``, the one place the library changes JAX's configuration, which
every part of the library imports before its own code runs: on the first ``jt.<name>`` or
``import jaxtrack.<module>``, or at ``import jaxtrack`` if JAX is already imported. It applies
to the whole process; arrays created before it are float32 (see the README, "float64").
"""

import importlib as _importlib
import sys as _sys

__version__ = "0.1.0"

# The public API: module -> names (each re-exported here under its own name).
_API = {
    "jaxtrack.io": (
        "OutputDir", "read_csv", "save_figure", "summarize", "write_csv", "write_json",
        "write_survey", "write_text"),
    "jaxtrack.model.control": ("Controller", "REFERENCES"),
    "jaxtrack.model.observer": ("ObserverController",),
    "jaxtrack.model.sensors": ("SensorSet",),
    "jaxtrack.model": ("paper",),
    "jaxtrack.model.dynamics": (
        "BODY_STATE_NAMES", "N_STATES", "STATE_NAMES", "UNIT_NAMES", "Loads", "Model",
        "TrackSample", "loads", "outputs", "quasi_static_lateral_acceleration", "track_sample",
        "vector_field"),
    "jaxtrack.model.gain_io": (
        "gain_from_dict", "gain_to_dict", "gain_to_toml", "read_gain"),
    "jaxtrack.model.params": ("FIELDS", "VehicleParams", "assumptions"),
    "jaxtrack.model.measured_track": ("MeasuredTrack",),
    "jaxtrack.model.rail_io": ("load_survey", "read_survey"),
    "jaxtrack.model.rails": (
        "Guideway", "RailIrregularity", "denoise_survey", "realise_rails", "survey_error_draws"),
    "jaxtrack.model.spectra": ("RailSpectrum", "rail_spectrum"),
    "jaxtrack.model.track": (
        "Arc", "Straight", "Track", "TrackInputs", "TrackLike", "Transition"),
    "jaxtrack.numerics.linear": (
        "ConstantTrack", "Modes", "StateSpace", "body_model", "condense", "linearize", "modes",
        "truncate"),
    "jaxtrack.numerics.kalman": (
        "kalman_gain", "observer_closed_loop", "output_feedback_matrix", "sensor_matrices"),
    "jaxtrack.numerics.margins": (
        "LoopMargins", "OutputFeedbackLoop", "disk_margin", "loop_at_a_time", "loop_transfer",
        "max_stable_lag", "observer_loop", "stability_margins"),
    "jaxtrack.numerics.riccati": ("RiccatiError", "care", "care_diagnostics", "lqr"),
    "jaxtrack.numerics.stochastic": ("RailSpectra", "response_rms", "response_variance"),
    "jaxtrack.numerics.transfer": (
        "LinearIO", "frequency_response", "frequency_responses", "from_control",
        "linearize_io", "modes_against_speed", "to_control"),
    "jaxtrack.numerics.rollout": ("Rollout", "rollout", "rollout_to_tolerance"),
    "jaxtrack.studies.comfort": (
        "comfort_series", "continuous_comfort", "inspection_error", "point_accelerations",
        "point_lateral_acceleration", "ride_metrics", "ride_summary", "sperling_wz", "wd_filter",
        "weighting_response"),
    "jaxtrack.studies.fieldtest": ("field_run",),
    "jaxtrack.studies.grid": ("SweepResult",),
    "jaxtrack.studies.montecarlo": ("RandomRails", "SeedStatistics", "seed_statistics"),
    "jaxtrack.studies.ride": ("RideResult", "ride"),
    "jaxtrack.studies.guidance": (
        "InverseLQR", "LQR_WEIGHTS", "inverse_lqr", "lqr_controller", "lqr_gain", "lqr_weights",
        "paper_controller", "paper_gain", "side_by_side"),
    "jaxtrack.studies.lqg": (
        "KalmanFilter", "kalman_filter", "lqg_controller", "paper_scheme_controller"),
    "jaxtrack.studies.measured": ("MeasuredRun", "load_run"),
    "jaxtrack.studies.simulate": (
        "SimulationError", "SolverSettings", "Trajectory", "simulate", "solve"),
    "jaxtrack.studies.sweep": ("sweep",),
    "jaxtrack.studies.wear": ("running_slip_power", "safety_metrics", "wear_metrics"),
}
_WHERE = {name: module for module, names in _API.items() for name in names}
__all__ = sorted(_WHERE)


def __getattr__(name: str):
    """Import a public name's module on first use (PEP 562) and keep the name here."""
    try:
        module = _WHERE[name]
    except KeyError:
        raise AttributeError(f"module 'jaxtrack' has no attribute {name!r}") from None
    parent = _importlib.import_module(module)
    # A public submodule (``jt.paper``) is imported as such; any other name is an attribute.
    value = (getattr(parent, name) if hasattr(parent, name)
             else _importlib.import_module(f"{module}.{name}"))
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if "jax" in _sys.modules:  # JAX is there already: float64 now, before the caller's arrays
    _importlib.import_module("jaxtrack.model")
