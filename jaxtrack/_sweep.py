"""Parameter sweeps: the model over a grid of speeds and parameters, in one compiled call.

``sweep(vehicle, track, speeds=..., K_g=..., l_x=...)`` runs the Cartesian product of the
speeds and of any numeric :class:`~jaxtrack.VehicleParams` fields (and the track's
``smoothing``), vectorised with ``jax.vmap``, split into equal chunks (one compilation per chunk
shape), with the batch axis sharded over every local device, and returns the peak and
steady-curve values of the Figure 3 quantities as arrays with named axes (:class:`SweepResult`).

Numerics (measured in docs/sweeps.md, "Integration strategy"):

* Each member runs over its own duration ``t1 = (L - s0) / v`` and is saved at the same fractions
  ``tau = t / t1`` of it, so every member has the same number of samples; its station is then
  ``s = s0 + tau (L - s0)`` whatever its speed.
* ``method="rk4"`` (default): classical RK4 in ``tau`` with steps shared by the whole chunk,
  aligned on every instant where a track input the model reads is not smooth, kept inside
  RK4's stability interval. Since the stations are shared too, the track (99 % of the cost of
  one vector-field evaluation: 17 track evaluations for the C.G. and the chord quadrature of the
  guide rail) is evaluated once per chunk instead of once per member: the vector field is
  :func:`jaxtrack.vector_field` itself, given a track whose values were computed in advance
  at exactly the stations it asks for (:class:`TabulatedTrack`).
* ``method="adaptive"``: :func:`jaxtrack.solve` (diffrax, ``settings``), exactly the integrator
  of :func:`jaxtrack.simulate`, vmapped: for checks and for controllers with fast states.

This file holds one concept (the sweep) but is longer than the ~300 lines of STYLE.md: the
integrator it needs and the result container live here too, since the issue names this module.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
import time
import warnings
from collections import Counter
from pathlib import Path
from typing import Any

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from ._dynamics import _GL_X, END, N_STATES, TIRE_END, Model, outputs, vector_field
from ._io import unit_labels, write_csv, write_json
from ._params import FIELDS, VehicleParams, toml_key
from ._simulate import IMPLICIT, SolverSettings, main_curve_direction, solve
from ._track import Track, TrackInputs

#: Trace counter of the compiled functions (a test checks that new values do not re-trace).
TRACES: Counter = Counter()

METHODS = ("rk4", "adaptive")
UNITS_ORDER = ("front_inner", "front_outer", "rear_inner", "rear_outer")
#: Time series reduced to summaries (names and units as in :func:`jaxtrack.Trajectory.columns`).
QUANTITIES = (
    "y_body_m", "yaw_body_rad", "yaw_rate_body_rad_s", "lat_accel_body_m_s2",
    *(f"guide_force_{u}_N" for u in UNITS_ORDER),
    "running_tire_force_front_N", "running_tire_force_rear_N",
    "guide_tire_deflection_min_m",
)
_PEAKED = QUANTITIES[:-1]  # the deflection's summary is its minimum, not a signed peak
#: Scalar track leaves that the model reads, with their units.
TRACK_FIELDS = {"smoothing": "m"}
_TOL = 1e-6  # [m] station match of the tabulated track
_RK4_STABILITY = 2.5  # |h lambda| inside RK4's stability region in every direction (2.78 real)
_STEP_BUCKETS = (1, 2, 3, 4, 5, 6, 8, 10, 12, 14, 16, 20, 24, 28, 32, 40, 48, 56, 64, 80, 96,
                 112, 128, 160, 192, 224, 256, 320, 384, 448, 512)


# ---------------------------------------------------------------------------- the grid

def _why_not_a_field(name: str) -> str:
    """Explain why ``name`` cannot be a sweep axis (static, per-segment or unknown)."""
    track_leaves = {f.name for f in dataclasses.fields(Track)}
    if name in ("kinds", "name", "direction", "lag"):
        return f"{name!r} is static configuration (selects code), not a numeric leaf"
    if name in ("solver", "rtol", "atol", "max_steps", "dtmax"):
        return f"{name!r} is a static solver setting: pass settings=SolverSettings(...)"
    if name == "cant_base":
        return ("'cant_base' is only read when a Track is built (the cant angles are derived "
                "then): build one Track per cant and sweep each")
    if name in track_leaves:
        return (f"Track.{name} is a per-segment array, not a scalar: build one Track per "
                "design (Track.from_segments) and sweep each")
    if name in ("speed", "speeds", "v"):
        return "give the speeds as speeds=[...] (m/s)"
    known = ", ".join([*FIELDS, *TRACK_FIELDS])
    return f"unknown field {name!r}; sweepable fields: {known}"


def _axis_values(name: str, values: Any, unit: str, positive: bool, what: str) -> np.ndarray:
    """Check one axis: a non-empty 1-D array of finite (positive) numbers."""
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"sweep: {name} = {values!r} must be numbers in {unit}") from None
    if arr.ndim == 0:
        arr = arr[None]
    if arr.ndim != 1:
        raise ValueError(f"sweep: {name} must be a 1-D array of values in {unit}, got shape "
                         f"{arr.shape}")
    if arr.size == 0:
        raise ValueError(f"sweep: {name} is empty; give at least one value in {unit}")
    bad = arr[~np.isfinite(arr)]
    if bad.size:
        raise ValueError(f"sweep: {name} = {bad[0]} {unit} is not finite")
    if positive and np.any(arr <= 0):
        raise ValueError(f"sweep: {name} = {arr[arr <= 0][0]} {unit} must be positive ({what})")
    return arr


def grid_axes(speeds: Any, grid: dict[str, Any]) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Validate the sweep axes; returns ``(axes, units)`` with ``speed`` first.

    Raises ``ValueError`` naming the field, the value and the unit for an unknown or static
    field, an empty, 2-D or non-finite array, or a non-positive physical value.
    """
    axes = {"speed": _axis_values("speed", speeds, "m/s", True, "forward speed")}
    units = {"speed": "m/s"}
    for name, values in grid.items():
        if name in FIELDS:
            meta = FIELDS[name]
            axes[name] = _axis_values(name, values, meta.unit, meta.positive, meta.description)
            units[name] = meta.unit
        elif name in TRACK_FIELDS:
            arr = _axis_values(name, values, "m", False, "smoothing window")
            if np.any(arr < 0):
                raise ValueError(f"sweep: smoothing = {arr[arr < 0][0]} m must be >= 0")
            axes[name], units[name] = arr, TRACK_FIELDS[name]
        else:
            raise ValueError(f"sweep: {_why_not_a_field(name)}")
    return axes, units


def column_name(axis: str) -> str:
    """CSV column of an axis, with its unit: ``speed_m_s``, ``K_g_N_per_m``, ``smoothing_m``."""
    if axis == "speed":
        return "speed_m_s"
    if axis in FIELDS:
        return toml_key(axis)
    return f"{axis}_m"


# ---------------------------------------------------------------- the tabulated track

class _Straight(eqx.Module):
    """Straight level track (for the stiffness estimate at rest)."""

    def inputs(self, s):
        z = jnp.zeros_like(jnp.asarray(s, dtype=float))
        return TrackInputs(z, z, z, z, z)


class TabulatedTrack(eqx.Module):
    """Track inputs computed in advance at a few stations, looked up exactly.

    ``inputs(s)`` returns the entry whose station is within 1 um of ``s``, and NaN if there is
    none, so a model that asks for a station that was not tabulated fails loudly (its members
    are reported failed) rather than reading a wrong value. Inside ``jax.vmap(...,
    axis_name=axis)`` over members that read the same stations, the lookup is done once, at the
    first member's station, and every member checks that its own station is the same: the
    lookup is then not batched (measured: 0.78 us per vector-field evaluation and member, against
    1.2 us for a batched lookup and 65 us for the track itself).

    Attributes:
        stations: (K,) stations [m], increasing.
        table: :class:`~jaxtrack.TrackInputs` with (K,) leaves.
        axis: name of the vmapped member axis, or None.
    """

    stations: Any
    table: TrackInputs
    axis: str | None = eqx.field(static=True, default=None)

    def inputs(self, s):
        s_ref = s
        if self.axis is not None:  # the first member's station, as an unbatched value
            first = jax.lax.axis_index(self.axis) == 0
            s_ref = jax.lax.psum(jnp.where(first, s, 0.0), self.axis)
        i = jnp.minimum(jnp.sum(self.stations < s_ref - _TOL), self.stations.shape[-1] - 1)
        miss = (jnp.abs(self.stations[i] - s_ref) > _TOL) | (jnp.abs(s - s_ref) > _TOL)
        return TrackInputs(*(jnp.where(miss, jnp.nan, q[i]) for q in self.table))


def station_offsets(vehicle) -> Any:
    """Stations, relative to the C.G., at which :func:`jaxtrack.loads` reads the track [m].

    The C.G. itself and the 4-point Gauss-Legendre nodes of the chord offsets of the front and
    rear guiding-tire stations (``rail_offset`` in _dynamics.py); tests/test_sweep.py checks
    that the tabulated vector field equals the real one.
    """
    x_i = END * vehicle.l_x
    x_t = x_i[:, None] + TIRE_END[None, :] * vehicle.l_g
    return jnp.concatenate([jnp.zeros(1), jnp.ravel(x_t[::2][..., None] * _GL_X)])


def tabulate(track, vehicle, s0, scale, taus) -> TabulatedTrack:
    """The track at the stations read at normalised times ``taus`` (any shape).

    The C.G. is at ``s0 + tau * scale``; leaves get shape ``taus.shape + (17,)``, stations
    increasing along the last axis.
    """
    taus = jnp.asarray(taus)
    stations = s0 + taus[..., None] * scale + jnp.sort(station_offsets(vehicle))
    flat = stations.reshape(-1, stations.shape[-1])
    table = jax.lax.map(jax.vmap(track.inputs), flat, batch_size=1024)
    return TabulatedTrack(stations, TrackInputs(*(q.reshape(stations.shape) for q in table)))


# ------------------------------------------------------------------- the RK4 step grid

def jump_fractions(track, vehicle_floats: dict[str, float], s0: float, scale: float):
    """Normalised times in (0, 1) at which a track input that the model reads is not smooth.

    The smoothed inputs are piecewise smooth with breaks where an end of the smoothing window
    meets a segment boundary; every station of :func:`station_offsets` meets each of them.
    """
    b = np.asarray(track.segment_boundaries(), float)
    h = float(track.smoothing) / 2
    veh = VehicleParams.paper().replace(l_x=vehicle_floats["l_x"], l_g=vehicle_floats["l_g"])
    off = np.asarray(station_offsets(veh), float)
    s = np.concatenate([(b[:, None] + sign * h - off[None, :]).ravel() for sign in (-1, 1)])
    tau = np.unique((s - s0) / scale)
    tau = tau[(tau > 1e-12) & (tau < 1 - 1e-12)]
    if tau.size:  # merge breaks closer than round-off
        tau = tau[np.concatenate([[True], np.diff(tau) > 1e-12])]
    return tau


def step_table(n_save: int, n_sub: int, jumps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """RK4 steps in normalised time: ``(h, tau0)``, each of shape ``(n_save - 1, n_sub)``.

    Each save interval gets ``n_sub`` steps; an interval holding breaks is cut at them and its
    steps shared out so that the longest is smallest. Raises ``ValueError`` if an interval
    holds more pieces than ``n_sub``.
    """
    edges = np.linspace(0.0, 1.0, n_save)
    h = np.full((n_save - 1, n_sub), 1.0 / ((n_save - 1) * n_sub))
    h *= np.diff(edges)[:, None] * (n_save - 1)
    where = np.searchsorted(edges, jumps, side="right") - 1
    for i in np.unique(where):
        a, b = edges[i], edges[i + 1]
        bps = np.concatenate([[a], jumps[where == i], [b]])
        lens = np.diff(bps)
        if lens.size > n_sub:
            raise ValueError(f"{lens.size} pieces in one save interval > {n_sub} steps")
        n = np.ones(lens.size, int)
        for _ in range(n_sub - lens.size):
            n[np.argmax(lens / n)] += 1
        h[i] = np.concatenate([np.full(k, ln / k) for k, ln in zip(n, lens, strict=True)])
    tau0 = edges[:-1, None] + np.concatenate([np.zeros((n_save - 1, 1)),
                                              np.cumsum(h, axis=1)[:, :-1]], axis=1)
    return h, tau0


def _bucket(n: int) -> int:
    for b in _STEP_BUCKETS:
        if b >= n:
            return b
    return int(64 * math.ceil(n / 64))


# ------------------------------------------------------------ per-member computations

def _with(pytree, names: tuple[str, ...], values) -> Any:
    if not names:
        return pytree
    return eqx.tree_at(lambda p: tuple(getattr(p, n) for n in names), pytree,
                       tuple(jnp.asarray(v, float) for v in values))


def _quantities(L, a, y, order):
    """The QUANTITIES at one instant, (n_q,), units in the order front/rear inner/outer."""
    F_s = L.spring_force[order]
    return jnp.concatenate([
        jnp.stack([y[0], y[2], y[3], a]), F_s, L.running_force,
        jnp.min(L.tire_deflection)[None]])


def _reduce(Q, k: int):
    """Summary row of one member from its (n_save, n_q) samples: peaks, steady means, min."""
    Qp = Q[:, :-1]
    i = jnp.argmax(jnp.abs(Qp), axis=0)
    peak = jnp.take_along_axis(Qp, i[None], axis=0)[0]
    steady = jnp.mean(Q[-k:], axis=0)
    return jnp.concatenate([peak, steady, jnp.min(Q[:, -1])[None]])


def summary_names() -> list[str]:
    """Names of the summary row's entries (the columns of :attr:`SweepResult.summary`)."""
    return ([f"peak_{q}" for q in _PEAKED] + [f"steady_{q}" for q in QUANTITIES]
            + ["min_guide_tire_deflection_m"])


@dataclasses.dataclass(frozen=True)
class _Config:
    """Everything static about a chunk computation (the compilation key)."""

    method: str
    shared_names: tuple[str, ...]  # vehicle fields set per group (RK4: station geometry)
    member_names: tuple[str, ...]  # vehicle fields set per member
    track_smoothing: str  # "fixed", "group" or "member"
    n_save: int
    n_sub: int
    steady_k: int
    order: tuple[int, ...]
    histories: bool
    settings: SolverSettings
    fixed_duration: bool
    mesh: Any


def _member_inputs(cfg: _Config, shared, members, base_vehicle, base_track, s0, duration):
    """Vehicle, track, speed and duration of one member (inside vmap)."""
    veh = _with(base_vehicle, cfg.shared_names, [shared[n] for n in cfg.shared_names])
    veh = _with(veh, cfg.member_names, [members[n] for n in cfg.member_names])
    track = base_track
    if cfg.track_smoothing == "group":
        track = _with(track, ("smoothing",), [shared["smoothing"]])
    elif cfg.track_smoothing == "member":
        track = _with(track, ("smoothing",), [members["smoothing"]])
    v = members["speed"]
    t1 = duration if cfg.fixed_duration else (track.length - s0) / v
    return veh, track, v, t1


def _adaptive_chunk(cfg: _Config, shared, members, base_vehicle, base_track, controller, s0,
                    duration):
    def one(mem):
        veh, track, v, t1 = _member_inputs(cfg, shared, mem, base_vehicle, base_track, s0,
                                           duration)
        m = Model(veh, track, v, s0, controller)
        sol = solve(m, t1, cfg.n_save, cfg.settings)
        L, a = jax.vmap(outputs, in_axes=(0, 0, None))(sol.ts, sol.ys, m)
        Q = jax.vmap(_quantities, in_axes=(0, 0, 0, None))(L, a, sol.ys, jnp.array(cfg.order))
        ok = (sol.result == diffrax.RESULTS.successful) & jnp.all(jnp.isfinite(sol.ys))
        return Q, ok, sol.stats["num_accepted_steps"], t1

    return jax.vmap(one)(members)


def _rk4_chunk(cfg: _Config, shared, members, base_vehicle, base_track, controller, s0,
               duration, steps, tables):
    """RK4 over the chunk in normalised time; ``tables`` is the shared TabulatedTrack set."""
    h_all, tau_all = steps
    tab_a, tab_m, tab_b, tab_s = tables
    order = jnp.array(cfg.order)
    vehs, _, vs, t1s = jax.vmap(
        lambda mem: _member_inputs(cfg, shared, mem, base_vehicle, base_track, s0, duration)
    )(members)
    n_states = N_STATES + (0 if controller is None else controller.n_states)

    def field(tau, Y, tab):
        def one(y, veh, v, t1):
            m = Model(veh, TabulatedTrack(*tab, axis="members"), v, s0, controller)
            return t1 * vector_field(tau * t1, y, m)
        return jax.vmap(one, axis_name="members")(Y, vehs, vs, t1s)

    def quantities(tau, Y, tab):
        def one(y, veh, v, t1):
            m = Model(veh, TabulatedTrack(*tab, axis="members"), v, s0, controller)
            L, a = outputs(tau * t1, y, m)
            return _quantities(L, a, y, order)
        return jax.vmap(one, axis_name="members")(Y, vehs, vs, t1s)

    def step(Y, xs):
        h, tau, ta, tm, tb = xs
        d = 1e-6 * h  # first and last stages just inside the step: the correct side of a break
        k1 = field(tau + d, Y, ta)
        k2 = field(tau + h / 2, Y + h / 2 * k1, tm)
        k3 = field(tau + h / 2, Y + h / 2 * k2, tm)
        k4 = field(tau + h - d, Y + h * k3, tb)
        return Y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), None

    def interval(Y, xs):
        h, tau, ta, tm, tb, ts, tau_s = xs
        Y, _ = jax.lax.scan(step, Y, (h, tau, ta, tm, tb))
        return Y, quantities(tau_s, Y, ts)

    Y0 = jnp.zeros((vs.shape[0], n_states))
    tau_s = jnp.linspace(0.0, 1.0, cfg.n_save)
    tab_0 = jax.tree.map(lambda q: q[0], tab_s)
    tab_rest = jax.tree.map(lambda q: q[1:], tab_s)
    Q0 = quantities(0.0, Y0, tab_0)
    _, Qs = jax.lax.scan(interval, Y0, (h_all, tau_all, tab_a, tab_m, tab_b, tab_rest,
                                        tau_s[1:]))
    Q = jnp.concatenate([Q0[:, None], jnp.moveaxis(Qs, 0, 1)], axis=1)
    ok = jnp.ones(vs.shape, bool)
    steps_taken = jnp.full(vs.shape, h_all.size)
    return Q, ok, steps_taken, t1s


def _chunk(cfg: _Config, *args):
    """One chunk, local to a device: members in, summary rows (and histories) out."""
    TRACES[cfg.method] += 1
    if cfg.method == "adaptive":
        Q, ok, steps, t1 = _adaptive_chunk(cfg, *args)
    else:
        Q, ok, steps, t1 = _rk4_chunk(cfg, *args)
    ok = ok & jnp.all(jnp.isfinite(Q), axis=(1, 2))
    rows = jax.vmap(_reduce, in_axes=(0, None))(Q, cfg.steady_k)
    out = {"rows": rows, "ok": ok, "steps": steps, "duration": t1}
    if cfg.histories:
        out["Q"] = Q
    return out


_EXECUTABLES: dict[Any, Any] = {}
_TABLES: dict[Any, Any] = {}  # tabulated tracks of recent step grids (reused across sweeps)


def _compiled(cfg: _Config, args) -> tuple[Any, float]:
    """The compiled chunk function for ``cfg`` and the shapes of ``args``, and its compile
    time [s] (0 when cached): one compilation per configuration and chunk shape."""
    leaves, tree = jax.tree.flatten(args)
    key = (cfg, tree, tuple((np.shape(x), str(getattr(x, 'dtype', type(x)))) for x in leaves))
    if key in _EXECUTABLES:
        return _EXECUTABLES[key], 0.0
    t0 = time.perf_counter()
    # arg 0: shared group values (replicated), arg 1: members (sharded), rest replicated.
    in_specs = (P(), P("batch")) + (P(),) * (len(args) - 2)
    if cfg.method == "adaptive" and cfg.settings.solver in IMPLICIT:
        # lineax's linear solves (the Newton steps of the implicit solvers) do not trace
        # under shard_map (measured: "pytree does not match out_structure"): let XLA
        # partition the vmapped solve instead (its loop then stops with the slowest device).
        f = jax.jit(functools.partial(_chunk, cfg),
                    in_shardings=tuple(NamedSharding(cfg.mesh, sp) for sp in in_specs),
                    out_shardings=NamedSharding(cfg.mesh, P("batch")))
    else:  # every device runs its own loop over its members, no communication per step
        f = jax.jit(jax.shard_map(functools.partial(_chunk, cfg), mesh=cfg.mesh,
                                  in_specs=in_specs, out_specs=P("batch"), check_vma=False))
    exe = f.lower(*args).compile()
    if len(_EXECUTABLES) > 64:
        _EXECUTABLES.clear()
    _EXECUTABLES[key] = exe
    return exe, time.perf_counter() - t0


@functools.lru_cache(maxsize=8)
def _tabulate_fn():
    return jax.jit(tabulate)


@functools.lru_cache(maxsize=8)
def _stiffness_fn():
    def jac(veh, v, controller):
        # At rest on straight track, and with the spring at its stop's stiffness (the stiffest
        # state the piecewise-linear spring reaches; contact loss only removes stiffness).
        n = N_STATES + (0 if controller is None else controller.n_states)
        stop = eqx.tree_at(lambda p: p.K_g, veh, jnp.maximum(veh.K_g, veh.K_stop))
        return jnp.stack([jax.jacfwd(vector_field, argnums=1)(
            0.0, jnp.zeros(n), Model(p, _Straight(), v, 0.0, controller)) for p in (veh, stop)])
    return jax.jit(jax.vmap(jac, in_axes=(0, 0, None)))


# ------------------------------------------------------------------------- the result

@dataclasses.dataclass
class SweepResult:
    """The outcome of :func:`sweep`: arrays over a grid with named axes.

    Attributes:
        axes: axis name -> 1-D values, in grid order (``speed`` first, then the fields in the
            order given), e.g. ``{"speed": [12, ..., 20], "K_g": [...]}``.
        units: axis name -> unit.
        summary: quantity -> array of the grid's shape: ``peak_<q>`` (signed value of largest
            magnitude), ``steady_<q>`` (mean over the last ``steady_fraction`` of the run),
            ``min_guide_tire_deflection_m``, ``contact_lost`` (bool), ``duration_s``,
            ``num_steps``; ``<q>`` as in :data:`QUANTITIES` (unit in the name).
        failed: bool array of the grid's shape; failed members are NaN in ``summary``.
        histories: quantity -> array of shape ``grid + (n_save,)``, or None when not asked.
        tau: (n_save,) normalised sample times ``t / duration``.
        info: how it was computed (method, steps, chunks, devices, timings).
    """

    axes: dict[str, np.ndarray]
    units: dict[str, str]
    summary: dict[str, np.ndarray]
    failed: np.ndarray
    histories: dict[str, np.ndarray] | None
    tau: np.ndarray
    info: dict[str, Any]

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(v) for v in self.axes.values())

    def times(self) -> np.ndarray:
        """Sample times [s] of every member, shape ``grid + (n_save,)``."""
        return self.summary["duration_s"][..., None] * self.tau

    def sel(self, **coords: float) -> SweepResult:
        """The sub-result at given axis values, e.g. ``res.sel(speed=20.0)`` (axes dropped).

        Values must match an axis value to 1e-9 relative; ``ValueError`` lists the choices.
        """
        index: list[Any] = [slice(None)] * len(self.axes)
        names = list(self.axes)
        for name, value in coords.items():
            if name not in self.axes:
                raise ValueError(f"sel: no axis {name!r}; axes: {', '.join(names)}")
            vals = self.axes[name]
            hit = np.flatnonzero(np.isclose(vals, value, rtol=1e-9, atol=0.0))
            if not hit.size:
                raise ValueError(f"sel: {name} = {value} {self.units[name]} is not on the axis "
                                 f"{vals.tolist()}")
            index[names.index(name)] = int(hit[0])
        idx = tuple(index)
        keep = {n: v for n, v in self.axes.items() if n not in coords}
        hist = None if self.histories is None else {k: v[idx] for k, v in self.histories.items()}
        return SweepResult(keep, {n: self.units[n] for n in keep},
                           {k: np.asarray(v[idx]) for k, v in self.summary.items()},
                           np.asarray(self.failed[idx]), hist, self.tau, self.info)

    def _grid_columns(self) -> dict[str, np.ndarray]:
        mesh = np.meshgrid(*self.axes.values(), indexing="ij")
        return {column_name(n): m.ravel() for n, m in zip(self.axes, mesh, strict=True)}

    def to_csv(self, path: str | Path) -> None:
        """Long form: one row per grid point; axis columns, ``failed``, then the summary."""
        cols = self._grid_columns()
        cols["failed"] = self.failed.ravel().astype(float)
        cols.update({k: np.asarray(v, float).ravel() for k, v in self.summary.items()})
        write_csv(path, cols)

    def histories_to_csv(self, path: str | Path) -> None:
        """Long form time histories: one row per (grid point, sample)."""
        if self.histories is None:
            raise ValueError("no histories: run sweep(..., histories=True)")
        n = len(self.tau)
        cols = {k: np.repeat(v, n) for k, v in self._grid_columns().items()}
        cols["tau"] = np.tile(self.tau, self.failed.size)
        cols["t_s"] = self.times().ravel()
        cols.update({k: np.asarray(v, float).ravel() for k, v in self.histories.items()})
        write_csv(path, cols)

    def axes_dict(self) -> dict[str, Any]:
        """The axes as plain data (the axes JSON)."""
        def describe(n):
            meta = FIELDS.get(n)
            return ("forward speed" if n == "speed" else meta.description if meta
                    else "track smoothing window")
        return {
            "order": list(self.axes),
            "shape": list(self.shape),
            "axes": {n: {"values": v.tolist(), "unit": self.units[n], "column": column_name(n),
                         "description": describe(n)} for n, v in self.axes.items()},
            "tau": self.tau.tolist(),
            "info": self.info,
        }

    def to_json(self, path: str | Path) -> None:
        """The axes JSON (names, values, units, sample fractions, how it was computed)."""
        write_json(path, self.axes_dict())

    def save(self, directory: str | Path) -> list[Path]:
        """Write ``sweep.csv``, ``axes.json``, ``summary.json`` (and ``histories.csv``)."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        paths = [d / "sweep.csv", d / "axes.json", d / "summary.json"]
        self.to_csv(paths[0])
        self.to_json(paths[1])
        write_json(paths[2], {"axes": {n: v.tolist() for n, v in self.axes.items()},
                              "failed": self.failed.tolist(),
                              "summary": {k: np.asarray(v).tolist()
                                          for k, v in self.summary.items()}})
        if self.histories is not None:
            paths.append(d / "histories.csv")
            self.histories_to_csv(paths[-1])
        return paths


# -------------------------------------------------------------------------- planning

def _available_bytes(device) -> float:
    """Free memory of ``device`` (accelerator stats, else the host's MemAvailable)."""
    try:
        stats = device.memory_stats()
        if stats and "bytes_limit" in stats:
            return float(stats["bytes_limit"] - stats.get("bytes_in_use", 0))
    except Exception:  # CPU devices have no memory stats
        pass
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    return 4e9


def bytes_per_member(method: str, n_save: int, n_states: int, histories: bool) -> float:
    """Estimated peak memory of one member in a chunk [bytes] (for the chunk size).

    Samples of the quantities (stacked by the scan and reduced), the saved states and loads
    of the adaptive solver, with a factor 2 for XLA's temporaries.
    """
    n_q = len(QUANTITIES)
    per_sample = 3 * n_q + (n_q if histories else 0)
    if method == "adaptive":
        per_sample += 2 * n_states + 80  # saved states, their loads (Loads fields) over time
    return 2 * 8 * n_save * per_sample + 64e3


def _progress(done: int, total: int, chunk: int, n_chunks: int, t0: float, enabled: bool,
              final: bool = False) -> None:
    if not enabled:
        return
    el = time.perf_counter() - t0
    frac = done / total
    bar = "#" * int(round(20 * frac))
    eta = f", ETA {el / frac - el:.0f} s" if 0 < frac < 1 else ""
    tty = sys.stderr.isatty()
    start, end = ("\r" if tty else ""), ("\n" if final or not tty else "")
    sys.stderr.write(f"{start}sweep [{bar:<20}] {done}/{total} runs, chunk {chunk}/{n_chunks}, "
                     f"{el:.1f} s{eta}{end}")
    sys.stderr.flush()


def _put(tree, sharding, n_processes: int):
    """Place a pytree of arrays with ``sharding``; with several processes each one supplies
    the shards of its own devices (every process holds the same values)."""
    if n_processes == 1:
        return jax.device_put(tree, sharding)

    def one(x):
        x = np.asarray(x)
        return jax.make_array_from_callback(x.shape, sharding, lambda idx: x[idx])

    return jax.tree.map(one, tree)


def _fetch(tree, n_processes: int):
    if n_processes > 1:
        from jax.experimental import multihost_utils

        return jax.tree.map(np.asarray, multihost_utils.process_allgather(tree, tiled=True))
    return jax.tree.map(np.asarray, tree)


# ----------------------------------------------------------------------------- sweep

def sweep(vehicle: VehicleParams | None = None, track: Track | None = None, *,
          speeds: Any = 20.0, controller=None, s0: float = 0.0,
          duration: float | None = None, n_save: int = 1201, method: str = "rk4",
          rk4_steps: int = 48_000, max_step: float | None = None,
          settings: SolverSettings | None = None,
          ties: dict[str, str] | None = None, histories: bool = False,
          chunk_size: int | None = None, devices=None,
          progress: bool = True, steady_fraction: float = 0.1, **grid: Any) -> SweepResult:
    """Run the model over the Cartesian product of ``speeds`` and the ``grid`` fields.

    Example: ``sweep(speeds=jnp.linspace(12, 20, 9), K_g=jnp.linspace(150e3, 300e3, 7))``
    gives a :class:`SweepResult` of shape (9, 7).

    Args:
        vehicle: base :class:`~jaxtrack.VehicleParams` (default: the paper's).
        track: :class:`~jaxtrack.Track` (default: the paper's).
        speeds: forward speeds [m/s], scalar or 1-D (always the first axis).
        controller: optional :class:`~jaxtrack.Controller`, the same for every member.
        s0: station of the C.G. at t = 0 [m].
        duration: fixed duration of every run [s]; default: each member runs until its C.G.
            reaches the end of the track, ``(L - s0) / v``.
        n_save: samples per run, at the same fractions of each member's duration (static).
        method: ``"rk4"`` (default, fastest: fixed steps, shared track evaluation) or
            ``"adaptive"`` (diffrax with ``settings``, as :func:`jaxtrack.simulate`).
        rk4_steps: RK4 steps per run (static: part of the compiled shape), each member's
            step being its own duration / ``rk4_steps``. The default 48 000 gives 0.42 ms on
            the paper's longest run (12 m/s, 20 s) and guide forces within 7e-6 N (12 m/s) and
            3e-6 N (20 m/s) of a tight reference: at least the accuracy of
            :func:`jaxtrack.simulate`'s default (8e-6 N, 1.5e-5 N; docs/sweeps.md). Raised,
            which recompiles, only where RK4's stability limit (from the Jacobian at rest of
            every member) needs more.
        max_step: optional largest RK4 step [s]: raises the step count to reach it (then the
            count depends on the slowest member's duration, so new speeds may recompile).
        settings: :class:`~jaxtrack.SolverSettings` of the adaptive method (default: default).
        ties: ``{field: axis}``: fields that take, in every run, the value of a swept axis
            of the same unit, e.g. ``{"l_r": "l_x"}`` to move the running tires with the guide
            arms (the paper's eq. (4) places both at l_x).
        histories: also return the time series of every quantity (memory: n_save per
            member and quantity).
        chunk_size: members per compiled call; default: from free memory and
            :func:`bytes_per_member`, at most the members sharing one step grid. Rounded up to
            a multiple of the device count; the last chunk is padded (one compilation).
        devices: devices to shard the batch over (default: ``jax.devices()``, every local
            device; after ``jax.distributed.initialize()``, every device of every process).
        progress: print a progress line to stderr.
        steady_fraction: fraction of each run averaged for the steady values.
        **grid: ``name=values`` for numeric VehicleParams fields (``K_g``, ``l_x``, ``F_p``,
            ...) or the track's ``smoothing``, each a 1-D array.

    Multi-host: call ``jax.distributed.initialize()`` in every process first and run the same
    ``sweep`` call in each; the mesh then spans ``jax.devices()`` of all hosts, each process
    places only the shards of its own devices, and every process receives the whole result
    (write files from process 0). See docs/sweeps.md.

    Failed members (solver failure, non-finite state) do not stop the sweep: they are NaN in
    ``summary``, True in ``failed``, and listed in a warning.

    Raises:
        ValueError: bad grid input (the field, the value and the unit are named) or bad
            arguments.
    """
    t_start = time.perf_counter()
    vehicle = VehicleParams.paper() if vehicle is None else vehicle
    track = Track.paper() if track is None else track
    settings = settings or SolverSettings()
    if method not in METHODS:
        raise ValueError(f"sweep: method = {method!r} must be one of {METHODS}")
    if not (isinstance(n_save, int | np.integer) and n_save >= 2):
        raise ValueError(f"sweep: n_save = {n_save!r} must be an integer >= 2")
    if max_step is not None and not (max_step > 0 and math.isfinite(max_step)):
        raise ValueError(f"sweep: max_step = {max_step} s must be positive and finite")
    if not (isinstance(rk4_steps, int | np.integer) and rk4_steps >= 1):
        raise ValueError(f"sweep: rk4_steps = {rk4_steps!r} must be a positive integer")
    if not 0 < steady_fraction <= 1:
        raise ValueError(f"sweep: steady_fraction = {steady_fraction} must be in (0, 1]")
    if duration is not None and not (duration > 0 and math.isfinite(duration)):
        raise ValueError(f"sweep: duration = {duration} s must be positive and finite")
    axes, units = grid_axes(speeds, grid)
    if method == "rk4" and not isinstance(track, Track):
        raise ValueError("sweep: method='rk4' needs a jaxtrack.Track (its segment boundaries "
                         "place the steps); use method='adaptive' for other track objects")
    length = float(track.length) if duration is None else float(getattr(track, "length", 0.0))
    if duration is None and not 0 <= s0 < length:
        raise ValueError(f"sweep: s0 = {s0} m must lie on the track [0, {length} m)")
    devices = list(jax.devices() if devices is None else devices)
    n_dev = len(devices)
    n_proc = jax.process_count()
    mesh = Mesh(np.array(devices), ("batch",))
    direction = main_curve_direction(track)
    labels = unit_labels(direction)
    order = tuple(labels.index(u) for u in UNITS_ORDER)
    names = list(axes)
    shape = tuple(len(axes[n]) for n in names)
    n_total = int(np.prod(shape))
    idx = np.indices(shape).reshape(len(shape), -1).T  # (N, n_axes) grid indices, C order
    values = {n: axes[n][idx[:, j]] for j, n in enumerate(names)}
    n_states = N_STATES + (0 if controller is None else controller.n_states)

    ties = _check_ties(ties or {}, axes)
    for target, source in ties.items():
        values[target] = values[source]

    # Group axes: fields that move the stations at which the track is read (RK4 shares one
    # step grid and one track table per group).
    station = ("l_x", "l_g", "smoothing")
    if method == "rk4":
        group_axes = [n for n in names if n in station
                      or (n == "speed" and duration is not None)
                      or any(t in station and s == n for t, s in ties.items())]
    else:
        group_axes = []
    shared_keys = group_axes + [t for t, s in ties.items() if s in group_axes]
    vehicle_fields = [n for n in names if n in FIELDS] + list(ties)
    shared_names = tuple(n for n in shared_keys if n in FIELDS)
    member_names = tuple(n for n in vehicle_fields if n not in shared_names)
    smoothing = ("fixed" if "smoothing" not in names else
                 "group" if "smoothing" in group_axes else "member")
    gcols = [names.index(n) for n in group_axes]
    gkey = (np.ravel_multi_index(idx[:, gcols].T, [shape[c] for c in gcols]) if gcols
            else np.zeros(n_total, int))
    groups = [np.flatnonzero(gkey == g) for g in np.unique(gkey)]
    group_size = max(len(g) for g in groups)

    # Chunk size: free memory / per-member estimate, a multiple of the device count. On a CPU
    # device, batches beyond a few hundred runs no longer fit the caches (measured on the
    # paper's run, 2 cores: 1024 runs per chunk ~1.4x slower per run than 32..256).
    if chunk_size is None:
        budget = 0.25 * _available_bytes(devices[0]) * n_dev
        chunk_size = int(budget // bytes_per_member(method, n_save, n_states, histories))
        cap = 256 * n_dev if devices[0].platform == "cpu" else 8192
        chunk_size = max(1, min(chunk_size, group_size, cap))
    elif not (isinstance(chunk_size, int | np.integer) and chunk_size >= 1):
        raise ValueError(f"sweep: chunk_size = {chunk_size!r} must be a positive integer")
    chunk_size = int(n_dev * math.ceil(chunk_size / n_dev))
    steady_k = max(1, int(round(steady_fraction * n_save)))

    # RK4: the step count (static), raised where a member's stability limit needs it.
    n_sub = 0
    t1_all = (np.full(n_total, float(duration)) if duration is not None
              else (length - s0) / values["speed"])
    plans = {}
    if method == "rk4":
        rho = _spectral_radius(vehicle, values, vehicle_fields, controller)
        h_stab = _RK4_STABILITY / rho  # largest stable step of each member [s]
        dt_save = t1_all / (n_save - 1)
        n_sub = math.ceil(rk4_steps / (n_save - 1))
        if max_step is not None:
            n_sub = max(n_sub, _bucket(int(np.max(np.ceil(dt_save / max_step)))))
        need = int(np.max(np.ceil(dt_save / h_stab)))
        if need > n_sub:
            n_sub = _bucket(need)
        limit = np.minimum(h_stab, np.inf if max_step is None else 1.25 * max_step)
        for _ in range(len(_STEP_BUCKETS) + 8):
            try:
                plans = {g: _group_plan(track, vehicle, values, members[0], shared_keys, s0,
                                        duration, length, n_save, n_sub)
                         for g, members in enumerate(groups)}
            except ValueError:  # more breaks in one save interval than steps
                n_sub = _bucket(n_sub + 1)
                continue
            worst = max(np.max(t1_all[m] * plans[g][0].max() / limit[m])
                        for g, m in enumerate(groups))
            if worst <= 1.0:
                break
            n_sub = _bucket(n_sub + 1)

    cfg = _Config(method, shared_names, member_names, smoothing, int(n_save), n_sub, steady_k,
                  order, bool(histories), settings, duration is not None, mesh)
    repl = NamedSharding(mesh, P())
    batch = NamedSharding(mesh, P("batch"))
    dur = jnp.asarray(0.0 if duration is None else duration, float)
    rows = np.full((n_total, len(summary_names())), np.nan)
    ok = np.zeros(n_total, bool)
    steps = np.zeros(n_total, int)
    dur_out = np.full(n_total, np.nan)
    Q_all = np.full((n_total, n_save, len(QUANTITIES)), np.nan) if histories else None
    chunks = [(g, m[i:i + chunk_size]) for g, m in enumerate(groups)
              for i in range(0, len(m), chunk_size)]
    compile_s, run_s = 0.0, 0.0
    t0 = time.perf_counter()
    _progress(0, n_total, 0, len(chunks), t0, progress)
    done = 0
    compiled = None
    current_group = None
    fixed_args = None
    for c, (g, mem) in enumerate(chunks):
        pad = np.concatenate([mem, np.repeat(mem[:1], chunk_size - len(mem))])
        shared = {n: jnp.asarray(values[n][mem[0]], float) for n in shared_keys}
        keys = ["speed", *member_names] + (["smoothing"] if smoothing == "member" else [])
        members = {n: _put(values[n][pad], batch, n_proc) for n in keys}
        if g != current_group:
            current_group = g
            common = (vehicle, track, controller, jnp.asarray(s0, float), dur)
            if method == "rk4":
                h, tau0, tables = _group_tables(plans[g], track, vehicle, shared, shared_keys,
                                                s0, duration, length)
                common = common + ((jnp.asarray(h), jnp.asarray(tau0)), tables)
            fixed_args = _put(common, repl, n_proc)
        args = (_put(shared, repl, n_proc), members, *fixed_args)
        if compiled is None:
            compiled, compile_s = _compiled(cfg, args)
        tr = time.perf_counter()
        out = _fetch(compiled(*args), n_proc)
        run_s += time.perf_counter() - tr
        k = len(mem)
        rows[mem] = out["rows"][:k]
        ok[mem] = out["ok"][:k]
        steps[mem] = out["steps"][:k]
        dur_out[mem] = out["duration"][:k]
        if histories:
            Q_all[mem] = out["Q"][:k]
        done += k
        _progress(done, n_total, c + 1, len(chunks), t0, progress, final=c + 1 == len(chunks))

    failed = ~ok
    rows[failed] = np.nan
    if histories:
        Q_all[failed] = np.nan
    summary = {n: rows[:, j].reshape(shape) for j, n in enumerate(summary_names())}
    summary["contact_lost"] = np.where(failed, False, rows[:, -1] < 0).reshape(shape)
    summary["duration_s"] = dur_out.reshape(shape)
    summary["num_steps"] = steps.reshape(shape)
    hist = None
    if histories:
        hist = {q: Q_all[:, :, j].reshape(shape + (n_save,)) for j, q in enumerate(QUANTITIES)}
    if failed.any():
        bad = np.flatnonzero(failed)
        listed = "; ".join(", ".join(f"{n}={values[n][i]:g} {units[n]}" for n in names)
                           for i in bad[:10])
        more = f" (and {bad.size - 10} more)" if bad.size > 10 else ""
        warnings.warn(f"sweep: {bad.size} of {n_total} runs failed (solver failure or "
                      f"non-finite state); their results are NaN, see .failed: {listed}{more}",
                      RuntimeWarning, stacklevel=2)
    info = {
        "method": method, "n_save": int(n_save), "steady_fraction": steady_fraction,
        "steady_samples": steady_k, "steps_per_save": n_sub if method == "rk4" else None,
        "rk4_steps": int(n_sub * (n_save - 1)) if method == "rk4" else None,
        "settings": None if method == "rk4" else {
            f: getattr(settings, f) for f in ("solver", "rtol", "atol", "max_steps", "dtmax")},
        "chunk_size": chunk_size, "n_chunks": len(chunks), "n_groups": len(groups),
        "devices": [str(d) for d in devices], "n_processes": n_proc,
        "direction": "left" if direction >= 0 else "right",
        "duration": "fixed" if duration is not None else "track length / speed",
        "s0_m": float(s0), "ties": ties, "compile_s": compile_s, "run_s": run_s,
        "total_s": time.perf_counter() - t_start, "failed": int(failed.sum()),
    }
    return SweepResult(axes, units, summary, failed.reshape(shape), hist,
                       np.linspace(0.0, 1.0, n_save), info)


def _check_ties(ties: dict[str, str], axes: dict[str, np.ndarray]) -> dict[str, str]:
    for target, source in ties.items():
        if target not in FIELDS:
            raise ValueError(f"sweep: ties: {_why_not_a_field(target)}")
        if target in axes:
            raise ValueError(f"sweep: ties: {target} is itself swept; tie it or sweep it")
        if source not in axes or source not in FIELDS:
            swept = ", ".join(a for a in axes if a in FIELDS)
            raise ValueError(f"sweep: ties: {target} -> {source!r}: the source must be a "
                             f"swept VehicleParams field ({swept})")
        if FIELDS[source].unit != FIELDS[target].unit:
            raise ValueError(f"sweep: ties: {target} [{FIELDS[target].unit}] cannot take the "
                             f"values of {source} [{FIELDS[source].unit}]")
    return dict(ties)


def _spectral_radius(vehicle, values, vehicle_fields, controller) -> np.ndarray:
    """Largest |eigenvalue| [1/s] of each member's Jacobian at rest on straight track (also
    with the guide spring at its stop's stiffness)."""
    n = len(values["speed"])
    out = np.empty(n)
    f = _stiffness_fn()
    step = 256  # one compiled shape, padded
    for i in range(0, n, step):
        sl = np.arange(i, i + step).clip(max=n - 1)
        vehs = jax.tree.map(lambda x: jnp.broadcast_to(x, (step,) + jnp.shape(x)), vehicle)
        vehs = _with(vehs, tuple(vehicle_fields), [values[k][sl] for k in vehicle_fields])
        J = np.asarray(f(vehs, jnp.asarray(values["speed"][sl]), controller))
        out[i:i + step] = np.max(np.abs(np.linalg.eigvals(J)), axis=(-2, -1))[:n - i]
    return out


def _group_floats(vehicle, values, i, group_axes) -> dict[str, float]:
    veh = {"l_x": float(vehicle.l_x), "l_g": float(vehicle.l_g)}
    for n in ("l_x", "l_g"):
        if n in group_axes:
            veh[n] = float(values[n][i])
    return veh


def _group_scale(values, i, s0, duration, length) -> float:
    return (length - s0) if duration is None else float(values["speed"][i]) * duration


def _group_plan(track, vehicle, values, i, group_axes, s0, duration, length, n_save, n_sub):
    """Step table of the group of member ``i`` (numpy)."""
    tr = track
    if "smoothing" in group_axes:
        tr = _with(track, ("smoothing",), [values["smoothing"][i]])
    jumps = jump_fractions(tr, _group_floats(vehicle, values, i, group_axes), s0,
                           _group_scale(values, i, s0, duration, length))
    return step_table(n_save, n_sub, jumps) + (jumps,)


def _group_tables(plan, track, vehicle, shared, group_axes, s0, duration, length):
    """Step arrays and the track tabulated at every stage of the group's steps.

    RK4 reads the track at the start (just inside), the middle and the end (just inside) of
    each step. Where a step ends at a smooth point its end stage reads the next step's start
    entry (the stations differ by 2e-6 of a step, well inside the lookup tolerance, on the same
    smooth piece), so only the ends at breaks, and at the end of the run, are tabulated apart:
    two track evaluations per step instead of three.
    """
    h, tau0, jumps = plan
    veh = _with(vehicle, tuple(n for n in group_axes if n in FIELDS),
                [shared[n] for n in group_axes if n in FIELDS])
    tr = _with(track, ("smoothing",), [shared["smoothing"]]) if "smoothing" in shared else track
    scale = (length - s0) if duration is None else float(shared["speed"]) * duration
    key = (jax.tree.structure(tr), tuple(np.asarray(x).tobytes() for x in jax.tree.leaves(tr)),
           float(veh.l_x), float(veh.l_g), float(s0), float(scale), h.tobytes(), tau0.tobytes())
    if key in _TABLES:
        return h, tau0, _TABLES[key]
    d = 1e-6 * h
    ends = (tau0 + h).ravel()
    k = np.searchsorted(ends, jumps)
    lo, hi = np.clip(k - 1, 0, ends.size - 1), np.clip(k, 0, ends.size - 1)
    hit = np.where(np.abs(ends[lo] - jumps) < np.abs(ends[hi] - jumps), lo, hi)
    if np.any(np.abs(ends[hit] - jumps) > 1e-12):
        raise RuntimeError("internal: a break of the track inputs is not a step end")
    left = np.unique(np.append(hit, ends.size - 1))
    m = h.size
    # One flat call: starts, middles, left ends at breaks, samples; padded so that nearby
    # break counts share a compilation.
    taus = np.concatenate([(tau0 + d).ravel(), (tau0 + h / 2).ravel(), (ends - d.ravel())[left],
                           np.linspace(0.0, 1.0, h.shape[0] + 1)])
    n_flat = taus.size
    taus = np.pad(taus, (0, -n_flat % 4096), mode="edge")
    flat = _tabulate_fn()(tr, veh, s0, scale, jnp.asarray(taus))
    flat = (flat.stations, flat.table)

    def rows(a, b, shape=None):
        return jax.tree.map(lambda q: q[a:b] if shape is None else q[a:b].reshape(
            shape + q.shape[1:]), flat)

    start = rows(0, m)
    end = jax.tree.map(lambda q, e: jnp.concatenate([q[1:], q[-1:]]).at[left].set(e),
                       start, rows(2 * m, 2 * m + left.size))
    tables = tuple(jax.tree.map(lambda q: q.reshape(h.shape + q.shape[1:]), t)
                   for t in (start, rows(m, 2 * m), end)) + (
        rows(2 * m + left.size, n_flat),)
    if len(_TABLES) >= 4:  # ~80 MB each for the paper's run at 48 000 steps
        _TABLES.pop(next(iter(_TABLES)))
    _TABLES[key] = tables
    return h, tau0, tables


__all__ = ["sweep", "SweepResult", "QUANTITIES", "TabulatedTrack", "grid_axes",
           "summary_names", "bytes_per_member", "station_offsets"]
