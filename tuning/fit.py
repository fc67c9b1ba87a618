"""Identification from measured runs: weighted least squares through the rollout.

The unknowns ``z`` (all unconstrained, each O(1)):

* the chosen physical :class:`jaxtrack.VehicleParams` fields, by name through
  :class:`tuning.fields.FieldMap` (``log``: ``x = exp(z)``, positive; or ``sigmoid``: inside
  bounds), so ``z`` is a relative change and the Jacobian is already scaled;
* optionally a time offset of the sensors' clock, ``dt = DT_SCALE z`` [s] (the model is read at
  the sample's station minus ``v dt``);
* optionally one bias per channel and run, ``b = sigma z`` [channel unit].

The residual of run ``r``, channel ``c``, sample ``i`` is
``(x_rci - m_rc(s_ri - v_r dt) - b_rc) / sigma_rc``: ``m`` the rollout's output interpolated
linearly to the sample's station, ``sigma`` the channel's noise level (the run's TOML, or a
model-free estimate, :meth:`tuning.measured.MeasuredRun.sigma`). Runs that share a track layout
go through one vmapped rollout (different speeds of one vehicle); others are concatenated.

Solver: optimistix's Levenberg-Marquardt (trust region on the Gauss-Newton model, QR of the
forward-mode Jacobian): docs/identification.md says why. Uncertainty at the optimum
(:func:`uncertainty`): the i.i.d. covariance ``s^2 (J^T J)^+``, the HAC (Newey-West, Bartlett
weights, Andrews' AR(1) plug-in bandwidth) sandwich over each run's time series of scores, the
correlation matrix, the singular values of the scaled Jacobian and the combinations the data
cannot separate.
"""

from __future__ import annotations

import math
import time
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

import jaxtrack as jt
from jaxtrack.numerics.rollout import table_for
from jaxtrack.numerics.xla import filter_jit
from jaxtrack.studies.measured import MeasuredRun, channel_values

from .fields import FieldMap, check_fields, tunable_fields

DT_SCALE = 0.01  # [s] per unit of the time-offset parameter
DS_SCALE = 0.1  # [m] per unit of the station-offset parameter
Z95 = 1.959963984540054
#: A combination of log-parameters whose standard error exceeds this is "not identified": its
#: 95 % interval spans more than a factor exp(1.96 * 0.5) = 2.7 either way.
UNIDENTIFIED_SE = 0.5
#: Singular values below this fraction of the largest are treated as exactly zero.
RCOND = 1e-10
#: Draws of a stated survey error propagated to the estimates (:func:`survey_covariance`).
SURVEY_DRAWS = 32


class _Observe(eqx.Module):
    names: tuple[str, ...] = eqx.field(static=True)
    direction: int = eqx.field(static=True, default=1)

    def __call__(self, L, a, y):
        v = channel_values(L, a, y, 0.0, self.direction)  # + v kappa added after the rollout
        # the body's yaw moment: an accelerometer ahead of the C.G. (added after the rollout)
        return jnp.stack([v[n] for n in self.names]), L.curvature, L.body_moment


class Group(eqx.Module):
    """Runs that share a track layout, stacked over a leading run axis (traced data)."""

    track: Any
    speed: Any  # (R,) [m/s]
    s0: Any  # (R,) [m]
    t1: Any  # (R,) [s]
    station: Any  # (R, n) measured stations [m] (padded by the last one)
    values: Any  # (R, n, C) measured values
    mask: Any  # (R, n) 1 for real samples
    sigma: Any  # (R, C)
    bias_index: Any  # (R,) int: the first bias parameter of each run
    v_local: Any  # (R, n) the run's speed at each sample [m/s] (its speed history)
    piece_s0: Any  # (R, P) start station of each constant-speed piece of the model [m]
    piece_v: Any  # (R, P) its speed [m/s]
    piece_t: Any  # (R, P) its duration [s]
    v_model: Any  # (R, n) the model's speed at each sample (its piece's) [m/s]
    sensor_x: Any  # (R, C) where each channel's accelerometer sits, ahead of the C.G. [m]
    n_save: int = eqx.field(static=True)  # saves per piece
    substeps: int = eqx.field(static=True)
    observe: _Observe = eqx.field(static=True)
    # the track tables of every piece's rollout, leaves (R, P, ...), made once when building
    # the problem if no fitted quantity moves them (None: each rollout tabulates its own)
    tables: Any = None


class Problem(eqx.Module):
    """Everything the residual needs (one pytree; the structure is static)."""

    fmap: FieldMap
    vehicle: Any
    fit_index: Any  # (p_phys,) int: positions of the fitted fields in tunable_fields()
    z_base: Any  # (n_tunable,) encoded base values
    groups: tuple
    n_phys: int = eqx.field(static=True)
    fit_offset: bool = eqx.field(static=True)
    fit_bias: bool = eqx.field(static=True)
    fit_station_offset: bool = eqx.field(static=True, default=False)
    fit_smoothing: bool = eqx.field(static=True, default=False)
    abs_yaw: Any = None  # (C,) 1.0 for yaw_rate_abs_body_rad_s
    lat: Any = None  # (C,) 1.0 for lat_accel_body_m_s2


def _vehicle(z, pb: Problem):
    zf = pb.z_base.at[pb.fit_index].set(z[:pb.n_phys])
    return pb.fmap.vehicle(zf, pb.vehicle)


def _n_offsets(pb: Problem) -> int:
    return int(pb.fit_offset) + int(pb.fit_station_offset) + int(pb.fit_smoothing)


def _smoothing_factor(z, pb: Problem):
    """The track smoothing window's factor on the track file's, ``exp(z)`` (1 unless fitted)."""
    if not pb.fit_smoothing:
        return jnp.ones(())
    return jnp.exp(z[pb.n_phys + int(pb.fit_offset) + int(pb.fit_station_offset)])


def _with_smoothing(track, factor):
    """``track`` (a design track, or a Guideway on one) with its smoothing window scaled."""
    if isinstance(track, jt.Guideway):
        return eqx.tree_at(lambda t: t.track.smoothing, track, track.track.smoothing * factor)
    return eqx.tree_at(lambda t: t.smoothing, track, track.smoothing * factor)


def _offset(z, pb: Problem):
    """``(dt [s], ds [m])``: the sensors' clock lag and the odometer's zero error."""
    dt = z[pb.n_phys] * DT_SCALE if pb.fit_offset else jnp.zeros(())
    ds = z[pb.n_phys + int(pb.fit_offset)] * DS_SCALE if pb.fit_station_offset else jnp.zeros(())
    return dt, ds


def _rollout_pieces(vehicle, g: Group, track, ps0, pv, pt, abs_yaw, tables, x_lat):
    """The model over the run's constant-speed pieces, the state carried from one piece's end
    to the next's start: ``(stations (m,), outputs (m, C), ok)`` (outputs with the yaw rate's
    kinematic part ``v kappa`` at the piece's speed; ``x_lat`` (C,): an accelerometer
    ``x_lat`` [m] ahead of the C.G. adds ``x_lat M_b / J_bz``, the body's absolute yaw
    acceleration times the lever)."""
    settings = jt.SolverSettings(substeps=g.substeps)

    def piece(y, xs):
        v, s0, t1, table = xs
        r = jt.rollout(jt.Model(vehicle, track, v, s0), t1, g.n_save, settings, y0=y,
                       observe=g.observe, table=table)
        vals, kappa, moment = r.observed
        vals = (vals + abs_yaw[None, :] * v * kappa[:, None]
                + x_lat[None, :] * (moment / vehicle.J_bz)[:, None])
        return r.ys[-1], (s0 + v * r.ts, vals, r.ok)

    if ps0.shape[0] == 1:  # one constant speed: a single rollout from rest
        first = None if tables is None else jax.tree.map(lambda q: q[0], tables)
        _, (s, vals, ok) = piece(None, (pv[0], ps0[0], pt[0], first))
        return s, vals, ok
    _, (s, vals, ok) = jax.lax.scan(piece, jnp.zeros(jt.N_STATES), (pv, ps0, pt, tables))
    # each piece's last save is the next piece's first station: keep the later piece's
    s = jnp.concatenate([s[:, :-1].ravel(), s[-1, -1:]])
    vals = jnp.concatenate([vals[:, :-1].reshape(-1, vals.shape[-1]), vals[-1, -1:]])
    return s, vals, jnp.all(ok)


def _predict_run(vehicle, g: Group, track, ps0, pv, pt, station, v_local, v_model, offsets,
                 abs_yaw, lat, tables, sensor_x):
    dt, ds = offsets
    x_lat = sensor_x * lat  # (C,): the accelerometer's lever, 0 for the other channels
    s_model, vals, ok = _rollout_pieces(vehicle, g, track, ps0, pv, pt, abs_yaw, tables,
                                        x_lat)
    pred = jax.vmap(lambda col: jnp.interp(station - v_model * dt - ds, s_model, col),
                    in_axes=1, out_axes=1)(vals)
    # the kinematic parts at the sample's own speed where it differs from the model's (the
    # mean speed, or the piece's): yaw rate + (v_i - v) kappa, lateral acceleration
    # + (v_i^2 - v^2) kappa cos(theta)
    ti = jax.vmap(track.inputs)(station)
    dv = v_local - v_model
    pred = pred + (abs_yaw[None, :] * (dv * ti.curvature)[:, None]
                   + lat[None, :] * ((v_local**2 - v_model**2) * ti.curvature
                                     * jnp.cos(ti.cant))[:, None]
                   # an accelerometer ahead: its part x v^2 kappa' of the yaw term
                   + x_lat[None, :] * ((v_local**2 - v_model**2) * ti.dcurvature_ds)[:, None])
    return pred, ok


def predictions(z, pb: Problem):
    """The model at every measured sample, per group: a list of ``(R, n, C)`` and ``ok`` (R,)."""
    vehicle = _vehicle(z, pb)
    dt = _offset(z, pb)  # (dt, ds)
    fs = _smoothing_factor(z, pb)
    out = []
    for g in pb.groups:
        track = _with_smoothing(g.track, fs) if pb.fit_smoothing else g.track
        pred, ok = jax.vmap(
            lambda tr, ps0, pv, pt, st, vl, vm, tb, sx, g=g: _predict_run(
                vehicle, g, tr, ps0, pv, pt, st, vl, vm, dt, pb.abs_yaw, pb.lat, tb, sx))(
            track, g.piece_s0, g.piece_v, g.piece_t, g.station, g.v_local, g.v_model,
            g.tables, g.sensor_x)
        out.append((pred, ok))
    return out


def _biases(z, pb: Problem, g: Group):
    C = g.values.shape[-1]
    if not pb.fit_bias:
        return jnp.zeros(g.values.shape[::2])
    start = pb.n_phys + _n_offsets(pb)
    zb = jax.vmap(lambda i: jax.lax.dynamic_slice(z, (start + i,), (C,)))(g.bias_index)
    return zb * g.sigma


def residual_blocks(z, pb: Problem):
    """Weighted residuals per group, ``(R, n, C)`` (zero at padded samples; NaN where a
    rollout failed)."""
    out = []
    for g, (pred, ok) in zip(pb.groups, predictions(z, pb), strict=True):
        b = _biases(z, pb, g)
        res = (g.values - pred - b[:, None, :]) / g.sigma[:, None, :] * g.mask[..., None]
        res = jnp.where(ok[:, None, None], res, jnp.nan)
        out.append(res)
    return out


def residuals(z, pb: Problem):
    """All weighted residuals as one vector (the least-squares residual)."""
    return jnp.concatenate([r.ravel() for r in residual_blocks(z, pb)])


def _residual_fn(z, pb):
    return residuals(z, pb)


jacobian = filter_jit(jax.jacfwd(_residual_fn))


def _unflatten(res, pb: Problem):
    out, k = [], 0
    for g in pb.groups:
        size = int(np.prod(g.values.shape))
        out.append(np.asarray(res[k:k + size]).reshape(g.values.shape))
        k += size
    return out


def _model_values(res, z, pb: Problem):
    """The model at the samples from the weighted residuals (no second compilation):
    ``m = x - b - sigma e`` per group, (R, n, C)."""
    out = []
    for g, e in zip(pb.groups, _unflatten(res, pb), strict=True):
        b = np.asarray(_biases(jnp.asarray(z), pb, g))
        out.append(np.asarray(g.values) - b[:, None, :] - np.asarray(g.sigma)[:, None, :] * e)
    return out
residuals_jit = filter_jit(_residual_fn)

# --- the solver and its history ---------------------------------------------------------------

_HISTORY: list[tuple[float, ...]] = []
_PROGRESS: dict[str, Any] = {"stream": None, "t0": 0.0}


def _record(step, accepted, loss_eval, loss_acc, y_eval):
    _HISTORY.append((int(step), int(accepted), float(loss_eval), float(loss_acc),
                     *np.asarray(y_eval, float).tolist()))
    s = _PROGRESS["stream"]
    if s is not None:
        best = f" (last accepted {2 * float(loss_acc):.6g})" if float(loss_acc) > 0 else ""
        print(f"  LM step {int(step):3d}: cost {2 * float(loss_eval):.6g}{best}, "
              f"{time.monotonic() - _PROGRESS['t0']:.1f} s", file=s, flush=True)


def _verbose(**kw):
    jax.debug.callback(_record, kw["num_steps"][1], kw["accepted_steps"][1],
                       kw["loss_this_step"][1], kw["loss_last_accepted_step"][1], kw["y"][1])


SOLVER = optx.LevenbergMarquardt(rtol=1e-5, atol=1e-5, verbose=_verbose)


def solve(z0, pb: Problem, *, max_steps: int = 60, progress=None):
    """Levenberg-Marquardt from ``z0``; returns ``(z, steps, result_message, history)``.

    ``history`` (k, 4 + p): step, accepted steps, cost at the trial point, cost at the last
    accepted point (cost = sum of squared weighted residuals), trial ``z``."""
    _HISTORY.clear()
    _PROGRESS.update(stream=progress, t0=time.monotonic())
    sol = optx.least_squares(_residual_fn, SOLVER, jnp.asarray(z0, float), pb,
                             max_steps=max_steps, throw=False)
    jax.block_until_ready(sol.value)
    hist = np.array(sorted(_HISTORY), float) if _HISTORY else np.zeros((0, 4 + len(z0)))
    msg = "" if sol.result == optx.RESULTS.successful else optx.RESULTS[sol.result]
    return np.asarray(sol.value), int(sol.stats["num_steps"]), msg, hist


# --- building the problem ---------------------------------------------------------------------

#: At most this many constant-speed pieces per run (a denser speed history is merged).
MAX_SPEED_PIECES = 64


def speed_pieces(run: MeasuredRun, follow_speed: bool = True,
                 max_pieces: int = MAX_SPEED_PIECES) -> tuple[np.ndarray, ...]:
    """The model's constant-speed pieces of ``run``: ``(start station [m], speed [m/s],
    duration [s])`` per piece.

    A run at a constant speed, or any run with ``follow_speed`` False, is one piece at the
    run's (mean) speed. A run with a speed history is cut at the history's knots (their stations
    from the run's time and station axes; at most ``max_pieces`` pieces, consecutive knot
    intervals merged evenly beyond that); each piece runs at the time average of the
    piecewise-linear history over it (exact for a history that is linear between knots where it
    is constant: a step in speed is two knots one sample apart); neighbouring pieces at the
    same speed are merged."""
    s_start, s_end = float(run.s0), float(run.station[-1])
    if run.speed_history is None or not follow_speed:
        return (np.array([s_start]), np.array([float(run.speed)]),
                np.array([(s_end - s_start) / float(run.speed)]))
    ht, hv = (np.asarray(x, float) for x in run.speed_history)
    t_of = lambda s: np.interp(s, run.station, run.time)
    s_of = lambda t: np.interp(t, run.time, run.station)
    t_a, t_b = float(t_of(s_start)), float(t_of(s_end))
    knots = ht[(ht > t_a) & (ht < t_b)]
    if knots.size + 1 > max_pieces:  # merge: every k-th knot
        k = -(-(knots.size + 1) // max_pieces)
        knots = knots[k - 1::k]
    te = np.concatenate([[t_a], knots, [t_b]])
    se = np.concatenate([[s_start], s_of(knots), [s_end]])
    keep = np.concatenate([[True], np.diff(se) > 1e-9])  # drop zero-length pieces
    keep[-1] = True
    te, se = te[keep], se[keep]
    grid = np.union1d(te, ht[(ht > t_a) & (ht < t_b)])
    vg = np.interp(grid, ht, hv)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (vg[1:] + vg[:-1]) * np.diff(grid))])
    dist = np.diff(np.interp(te, grid, cum))  # the history's distance over each piece
    v = dist / np.diff(te)  # its time average there
    # neighbours at the same speed are one piece (a constant history is one rollout)
    same = np.abs(np.diff(v)) <= 1e-12 * v[1:]
    keep = np.concatenate([[True], ~same, [True]])
    te, se = te[keep], se[keep]
    v = v[np.concatenate([[True], ~same])]
    return se[:-1], v, np.diff(se) / v


def _structure(run: MeasuredRun):
    tr = run.track if run.rails is None else jt.Guideway(run.track, run.rails)
    return tr, jax.tree_util.tree_structure(tr), tuple(
        np.shape(x) for x in jax.tree_util.tree_leaves(tr))


def build_problem(runs, fit, *, vehicle=None, fit_offset: bool = False,
                  fit_bias: bool = False, fit_station_offset: bool = False,
                  transform: str = "log", bounds=None,
                  dt_model: float = 0.01, follow_speed: bool = True,
                  fit_smoothing: bool = False) -> tuple[Problem, np.ndarray, dict]:
    """The :class:`Problem` of fitting ``fit`` (field names) to ``runs`` and its start ``z0``.

    ``follow_speed``: a run with a speed history is simulated as consecutive constant-speed
    pieces that follow it (:func:`speed_pieces`); False: one rollout at its mean speed.
    ``fit_smoothing``: also fit the design track's moving-average window, ``w = w_file exp(z)``
    (one factor for every run's track; the track files must give a window > 0).

    Every run must carry the same channels. ``dt_model`` [s] is the model's save interval (the
    rollout's output is interpolated from it to the samples; one exponential step per
    interval, two below 5 m/s... see docs/identification.md). Returns ``(problem, z0, info)``.
    """
    runs = list(runs)
    if not runs:
        raise ValueError("identify: give at least one measured run")
    fit = check_fields(fit, what="--fit")
    names = tuple(runs[0].channels)
    for r in runs[1:]:
        if tuple(r.channels) != names:
            raise ValueError(f"{r.source}: columns {list(r.channels)} differ from "
                             f"{runs[0].source}'s {list(names)}: every run of one fit must "
                             "carry the same channels, in the same order")
    vehicle = runs[0].vehicle if vehicle is None else vehicle
    if fit_smoothing:
        for r in runs:
            if not float(r.track.smoothing) > 0:
                raise ValueError(f"{r.source}: the track's smoothing window is "
                                 f"{float(r.track.smoothing):g} m: fitting it needs a window > 0 "
                                 "in the track file (it is fitted as a factor on it)")
        if len({float(r.track.smoothing) for r in runs}) > 1:
            raise ValueError("identify: fitting the track smoothing needs one smoothing window "
                             "in every run's track file")
    fmap = FieldMap.create(vehicle, fit, bounds=bounds, transform=transform)
    allf = tunable_fields()
    idx = np.array([allf.index(n) for n in fit])
    z_base = fmap.encode(np.array([float(getattr(vehicle, n)) for n in allf]))
    C = len(names)
    abs_yaw = jnp.asarray([1.0 if n == "yaw_rate_abs_body_rad_s" else 0.0 for n in names])
    lat = jnp.asarray([1.0 if n == "lat_accel_body_m_s2" else 0.0 for n in names])
    # groups of runs with the same track layout
    keyed: dict[Any, list[int]] = {}
    tracks, pieces = [], []
    for i, r in enumerate(runs):
        tr, treedef, shapes = _structure(r)
        tracks.append(tr)
        pieces.append(speed_pieces(r, follow_speed))
        keyed.setdefault((treedef, shapes, len(pieces[-1][0])), []).append(i)
    groups, order = [], []
    n_bias0 = 0
    for members in keyed.values():
        rs = [runs[i] for i in members]
        # shapes rounded up (samples to 256, saves to 64) so that runs of nearly the same
        # length share one compiled fit (the padded samples carry zero weight)
        n = -(-max(len(r.station) for r in rs) // 256) * 256
        ps0, pv, pt = (np.stack([pieces[i][j] for i in members]) for j in range(3))
        # saves per piece: one per dt_model over the longest piece, rounded up (to 64 for a
        # single piece, to 32 per piece otherwise)
        t1 = np.max(pt)
        q = 64 if pt.shape[1] == 1 else 32
        n_save = -(-(int(math.ceil(float(t1) / dt_model)) + 1) // q) * q
        interval = float(t1) / (n_save - 1)
        sub = 1 if interval <= 0.05 else int(2 ** math.ceil(math.log2(interval / 0.05)))
        pad = lambda a, m=n: np.concatenate([a, np.full((m - len(a),) + a.shape[1:], a[-1])])
        station = np.stack([pad(r.station) for r in rs])
        values = np.stack([pad(np.column_stack([r.channels[c] for c in names])) for r in rs])
        mask = np.stack([np.concatenate([np.ones(len(r.station)),
                                         np.zeros(n - len(r.station))]) for r in rs])
        sig = np.stack([[r.sigma()[c] for c in names] for r in rs])
        v_local = np.stack([pad(r.speed_at_samples()) for r in rs])
        v_model = np.stack([pad(pieces[i][1][np.clip(np.searchsorted(
            pieces[i][0], r.station, side="right") - 1, 0, None)]) for i, r in
            zip(members, rs, strict=True)])
        direction = _main_direction(rs[0].track)
        track = jax.tree.map(lambda *x: jnp.stack(x), *[tracks[i] for i in members])
        f = lambda x: jnp.asarray(x, float)
        groups.append(Group(track, f([r.speed for r in rs]), f([r.s0 for r in rs]),
                            f([r.duration for r in rs]),
                            f(station), f(values), f(mask), f(sig),
                            jnp.asarray(n_bias0 + C * np.arange(len(rs))), f(v_local),
                            f(ps0), f(pv), f(pt), f(v_model),
                            f([[r.sensor_x.get(c, 0.0) for c in names] for r in rs]),
                            n_save, sub,
                            _Observe(names, direction)))
        if not fit_smoothing and not fmap.moves_readings:
            groups[-1] = _with_tables(groups[-1], vehicle)
        n_bias0 += C * len(rs)
        order += members
    pb = Problem(fmap, vehicle, jnp.asarray(idx), z_base, tuple(groups), len(fit),
                 bool(fit_offset), bool(fit_bias), bool(fit_station_offset), bool(fit_smoothing),
                 abs_yaw, lat)
    z0 = np.concatenate([np.asarray(z_base)[idx], [0.0] * _n_offsets(pb),
                         [0.0] * (n_bias0 if fit_bias else 0)])
    labels = (list(fit) + (["time_offset"] if fit_offset else [])
              + (["station_offset"] if fit_station_offset else [])
              + (["track_smoothing"] if fit_smoothing else []))
    if fit_bias:
        for i in order:
            labels += [f"bias[{runs[i].name}].{c}" for c in names]
    return pb, z0, dict(labels=labels, channels=list(names), order=order)


@filter_jit
def _piece_tables(vehicle, g: Group):
    """The track table of every piece of every run of ``g`` (leaves (R, P, ...))."""
    def one(track, s0, v, t1):
        return table_for(jt.Model(vehicle, track, v, s0), t1, g.n_save, g.substeps)

    per_run = lambda tr, s0, v, t1: jax.vmap(lambda a, b, c: one(tr, a, b, c))(s0, v, t1)
    return jax.vmap(per_run)(g.track, g.piece_s0, g.piece_v, g.piece_t)


def _with_tables(g: Group, vehicle) -> Group:
    """``g`` with its pieces' track tables made once (for a fit whose quantities do not move
    the stations the model reads, nor the track: the tables are then constants of the fit, and
    the residuals and their Jacobian neither trace nor differentiate the track's code)."""
    return eqx.tree_at(lambda q: q.tables, g, _piece_tables(vehicle, g),
                       is_leaf=lambda x: x is None)


def _main_direction(track):
    from jaxtrack.studies.simulate import main_curve_direction

    return main_curve_direction(track)


# --- uncertainty ------------------------------------------------------------------------------

def andrews_bandwidth(scores: np.ndarray) -> float:
    """Andrews' (1991) AR(1) plug-in bandwidth of the Bartlett kernel for scores (T, p):
    ``1.1447 (alpha T)^(1/3)``, ``alpha = sum 4 rho^2 s^4 / ((1-rho)^6 (1+rho)^2) /
    sum s^4 / (1-rho)^4`` over the components (rho, s^2: each component's AR(1) fit)."""
    T = scores.shape[0]
    num = den = 0.0
    for a in range(scores.shape[1]):
        x = scores[:, a]
        if not np.any(x):
            continue
        x0, x1 = x[:-1], x[1:]
        rho = float(np.clip(np.dot(x0, x1) / max(np.dot(x0, x0), 1e-300), -0.97, 0.97))
        s2 = float(np.mean((x1 - rho * x0) ** 2))
        num += 4 * rho**2 * s2**2 / ((1 - rho) ** 6 * (1 + rho) ** 2)
        den += s2**2 / (1 - rho) ** 4
    alpha = num / den if den > 0 else 0.0
    return float(min(1.1447 * (alpha * T) ** (1.0 / 3.0), T - 1))


def newey_west(scores: np.ndarray, bandwidth: float) -> np.ndarray:
    """``sum_{|l| <= L} (1 - |l|/(L+1)) Gamma_l`` of scores (T, p), Bartlett weights."""
    S = scores.T @ scores
    L = int(math.floor(bandwidth))
    for lag in range(1, L + 1):
        w = 1.0 - lag / (L + 1.0)
        G = scores[lag:].T @ scores[:-lag]
        S += w * (G + G.T)
    return S


def uncertainty(J: np.ndarray, res: np.ndarray, blocks, labels, n_phys: int,
                bandwidth: float | None = None,
                cov_input: np.ndarray | None = None) -> dict[str, Any]:
    """Standard errors of ``z`` (i.i.d. and HAC), correlation, singular values, null space.

    With ``cov_input`` (the covariance of ``z`` from an error in the model's input, e.g. the
    rail survey's: :func:`survey_covariance`), the reported covariance ``cov`` and standard
    errors ``se`` are the HAC ones plus it (``cov_hac``, ``se_hac``: the HAC part alone); the
    correlation, the combinations and the identifiability are those of ``cov``.

    Args:
        J: (N, p) Jacobian of the weighted residuals with respect to ``z``.
        res: (N,) the weighted residuals at the optimum.
        blocks: shapes ``(R, n, C)`` of the residual blocks (to cut the scores into runs).
        labels: the names of ``z``.
        n_phys: how many of ``z`` are log (or logit) physical parameters.
        bandwidth: Newey-West lag window; None: Andrews' plug-in per run.
    """
    N, p = J.shape
    U, S, Vt = np.linalg.svd(J, full_matrices=False)
    keep = S > RCOND * S[0]
    inv = (Vt[keep].T / S[keep] ** 2) @ Vt[keep]  # (J^T J)^+
    dof = max(int(np.count_nonzero(res)) - p, 1)  # padded samples carry exact zeros
    s2 = float(res @ res) / dof
    cov_iid = s2 * inv
    meat = np.zeros((p, p))
    bws = []
    k = 0
    for shape in blocks:
        R, n, C = shape
        size = R * n * C
        Jb = J[k:k + size].reshape(R, n, C, p)
        rb = res[k:k + size].reshape(R, n, C)
        k += size
        for r in range(R):
            g = np.einsum("icp,ic->ip", Jb[r], rb[r])  # score of each sample (time)
            bw = andrews_bandwidth(g) if bandwidth is None else float(bandwidth)
            bws.append(bw)
            meat += newey_west(g, bw)
    cov_hac = inv @ meat @ inv
    cov = cov_hac if cov_input is None else cov_hac + np.asarray(cov_input)
    # fixed-b critical value of the Bartlett-kernel t statistic (Kiefer and Vogelsang 2005):
    # the HAC interval is +- crit * se with b = (M + 1) / T, the largest over the runs
    b = max(((bw + 1.0) / blocks_T for bw, blocks_T in zip(bws, _lengths(blocks),
                                                           strict=True)), default=0.0)
    crit = fixed_b_critical_value(b)
    null = ~keep
    se_iid = np.sqrt(np.maximum(np.diag(cov_iid), 0))
    se_hac = np.sqrt(np.maximum(np.diag(cov_hac), 0))
    se = np.sqrt(np.maximum(np.diag(cov), 0))
    loads_null = np.any(np.abs(Vt[null]) > 0.1, axis=0) if null.any() else np.zeros(p, bool)
    se_iid[loads_null] = np.inf
    se_hac[loads_null] = np.inf
    se[loads_null] = np.inf
    d = np.sqrt(np.maximum(np.diag(cov), 1e-300))
    corr = cov / np.outer(d, d)
    # combinations: each right singular vector, with the standard error (of cov) along it
    combos = []
    for i in range(p):
        v = Vt[i]
        se_v = math.inf if not keep[i] else float(np.sqrt(max(v @ cov @ v, 0.0)))
        comp = {labels[j]: float(v[j]) for j in np.argsort(-np.abs(v)) if abs(v[j]) > 0.1}
        combos.append(dict(singular_value=float(S[i]),
                           relative_singular_value=float(S[i] / S[0]), direction=comp,
                           se=se_v, identified=bool(keep[i] and se_v <= UNIDENTIFIED_SE)))
    ident = np.ones(p, bool)
    for c, v in zip(combos, Vt, strict=True):
        if not c["identified"]:
            ident &= ~(np.abs(v) > 0.3)
    ident &= se <= UNIDENTIFIED_SE
    ident[n_phys:] = np.isfinite(se[n_phys:])  # offsets, biases: finite is enough
    return dict(cov_iid=cov_iid, cov_hac=cov_hac, se_iid=se_iid, se_hac=se_hac, corr=corr,
                cov=cov, se=se, cov_input=cov_input,
                singular_values=S, right_singular_vectors=Vt, combinations=combos,
                identified=ident, bandwidths=bws, s2=s2, dof=dof, critical_value=crit,
                fixed_b=b)


def _lengths(blocks):
    return [n for (R, n, C) in blocks for _ in range(R)]


def fixed_b_critical_value(b: float) -> float:
    """The 97.5 % quantile of the Bartlett-kernel HAC t statistic under fixed-b asymptotics,
    ``1.96 + 2.9694 b + 0.4160 b^2 - 0.5324 b^3`` (Kiefer and Vogelsang 2005's fitted
    polynomial), ``b`` = (bandwidth + 1) / sample count; 1.96 at b = 0."""
    b = float(min(max(b, 0.0), 1.0))
    return 1.96 + 2.9694 * b + 0.4160 * b**2 - 0.5324 * b**3


def statement(combos, labels, n_phys: int) -> list[str]:
    """Plain sentences: which combinations of the physical parameters the data cannot
    separate (log units: a combination ``sum v_j ln x_j`` is a product of powers)."""
    out = []
    for c in combos:
        if c["identified"]:
            continue
        phys = {k: v for k, v in c["direction"].items() if labels.index(k) < n_phys}
        if not phys:
            continue
        terms = " * ".join(f"{k}^{v:+.2f}" for k, v in phys.items())
        if len(phys) == 1:
            (k,) = phys
            what = f"{k} is not identified by these runs"
        else:
            what = f"the data cannot separate {', '.join(phys)}: the product {terms}"
        se = c["se"]
        out.append(f"{what} (standard error of its logarithm "
                   f"{'infinite: no information' if not math.isfinite(se) else f'{se:.3g}'}, "
                   f"relative singular value {c['relative_singular_value']:.2e})")
    if not out:
        out.append("every fitted parameter and combination is identified (standard error "
                   f"of each log-combination <= {UNIDENTIFIED_SE})")
    return out


def _with_rails(pb: Problem, runs, order, rails) -> Problem:
    """``pb`` with run ``i`` on the rails ``rails[i]`` (its tables remade where it has them)."""
    groups = []
    for g, members in zip(pb.groups, _members(order, pb), strict=True):
        tracks = [runs[i].track if rails[i] is None else jt.Guideway(runs[i].track, rails[i])
                  for i in members]
        g2 = eqx.tree_at(lambda q: q.track, g, jax.tree.map(lambda *x: jnp.stack(x), *tracks))
        groups.append(g2 if g.tables is None else _with_tables(g2, pb.vehicle))
    return eqx.tree_at(lambda q: q.groups, pb, tuple(groups))


def survey_covariance(z, pb: Problem, runs, order, n_draws: int = SURVEY_DRAWS,
                      seed: int = 0, progress=None) -> tuple[np.ndarray, np.ndarray] | None:
    """The covariance of ``z`` from the rail survey's error (an error in the model's input).

    For each run whose survey error is stated (``MeasuredRun.survey_noise_m``, its rails the
    Wiener-smoothed survey), ``n_draws`` draws of what that error leaves in the smoothed rails
    (:func:`jaxtrack.survey_error_draws`: white error of the stated level through the same
    smoother) are added to the rails, and the estimate's change is one Gauss-Newton step from
    ``z`` on the moved rails, ``dz = -J_b^+ r_b(z)`` (the residuals and the Jacobian both on
    the moved rails: at the optimum ``J^T r = 0``, and the change of ``J^T r`` is
    ``J^T dr + dJ^T r``, whose second term is not small where the residuals are not; on the
    field test a step with the unmoved Jacobian got C_g's change wrong in sign, this one is
    within 10 % of a full refit: ``tests/test_fit.py``). The covariance is the draws' second
    moment ``mean(dz dz^T)`` (their mean, the part of the survey error's effect that is a
    bias, is in it and is returned too). The HAC sandwich sees the same error only through
    the residuals of each run, where its response is correlated over the rails' longest
    wavelengths, about the run's length, which no HAC bandwidth resolves.

    Returns:
        ``(second_moment, mean)`` of ``dz`` over the draws, or None if no run states its
        survey's error (or ``n_draws`` is 0).
    """
    idx = [i for i, r in enumerate(runs) if r.survey_noise_m and r.survey is not None]
    if not idx or n_draws < 1:
        return None
    zj = jnp.asarray(z)
    draws = {i: jt.survey_error_draws(runs[i].survey, runs[i].survey_noise_m, n_draws,
                                      seed + 7 * i) for i in idx}
    dz = np.zeros((n_draws, len(z)))
    for b in range(n_draws):
        rails = [r.rails for r in runs]
        for i in idx:
            ri = runs[i].rails
            rails[i] = jt.RailIrregularity(ri.s_start, ri.ds, np.asarray(ri.left) + draws[i][b, 0],
                                           np.asarray(ri.right) + draws[i][b, 1])
        pb_b = _with_rails(pb, runs, order, rails)
        rb = np.asarray(residuals_jit(zj, pb_b))
        Jb = np.asarray(jacobian(zj, pb_b))
        if not (np.all(np.isfinite(rb)) and np.all(np.isfinite(Jb))):
            raise ValueError("identify: the rollout fails on the rails of a survey-error draw "
                             f"({b + 1} of {n_draws})")
        dz[b] = -np.linalg.lstsq(Jb, rb, rcond=RCOND)[0]
        if progress is not None and ((b + 1) % 8 == 0 or b + 1 == n_draws):
            print(f"identify: the survey's error, draw {b + 1} of {n_draws}", file=progress,
                  flush=True)
    return dz.T @ dz / n_draws, dz.mean(axis=0)


# --- the whole identification -----------------------------------------------------------------

def identify(runs, fit, *, vehicle=None, fit_offset: bool = False, fit_bias: bool = False,
             fit_station_offset: bool = False,
             transform: str = "log", bounds=None, start=None, max_steps: int = 60,
             dt_model: float = 0.01, bandwidth: float | None = None,
             follow_speed: bool = True, fit_smoothing: bool = False,
             survey_draws: int = SURVEY_DRAWS, progress=None) -> dict[str, Any]:
    """Fit ``fit`` to the measured ``runs`` (:class:`tuning.measured.MeasuredRun`) and report.

    Args:
        runs: measured runs (same channels).
        fit: field names (``"K_g,C_g"`` or a sequence), physical fields only.
        vehicle: the base vehicle (default: the first run's).
        fit_offset, fit_bias: also fit a time offset [s] / one bias per channel and run.
        follow_speed: simulate a run with a speed history as constant-speed pieces that
            follow it (:func:`speed_pieces`; False: one rollout at its mean speed).
        fit_smoothing: also fit the design track's smoothing window (a factor on the track
            file's, :func:`build_problem`; reported as ``track_smoothing_m``).
        transform: ``"log"`` (positive) or ``"sigmoid"`` (inside ``bounds``).
        start: ``{field: value}`` starting values (default: the base vehicle's).
        survey_draws: draws of a stated rail-survey error propagated to the estimates
            (:func:`survey_covariance`; 0: none, the HAC errors alone).
        progress: a stream for progress lines (e.g. ``sys.stderr``) or None.

    Returns a dict: ``values``, ``se`` (HAC plus the survey's input error, delta method),
    ``se_hac`` and ``se_survey`` (its two parts), ``se_iid``, ``ci95`` (from ``se``, mapped
    through the transform), ``corr``, ``singular_values``, ``statements``, ``vehicle``, the
    residuals, predictions and the history; raises ``ValueError`` if the fit fails or leaves
    non-finite numbers.
    """
    runs = list(runs)
    vehicle = runs[0].vehicle if vehicle is None else vehicle
    fit = check_fields(fit, what="--fit")
    if start:
        vehicle = vehicle.replace(**{k: float(v) for k, v in start.items()})
    t0 = time.monotonic()
    pb, z0, info = build_problem(runs, fit, vehicle=vehicle, fit_offset=fit_offset,
                                 fit_bias=fit_bias, fit_station_offset=fit_station_offset,
                                 transform=transform, bounds=bounds,
                                 dt_model=dt_model, follow_speed=follow_speed,
                                 fit_smoothing=fit_smoothing)
    labels = info["labels"]
    r0 = np.asarray(residuals_jit(jnp.asarray(z0), pb))
    if not np.all(np.isfinite(r0)):
        at = ", ".join(f"{n} = {float(getattr(vehicle, n)):g} {jt.FIELDS[n].unit}" for n in fit)
        raise ValueError(f"identify: the rollout fails at the starting parameters ({at})")
    if progress is not None:
        print(f"identify: {len(runs)} run(s), {r0.size} residuals, {len(z0)} unknowns "
              f"({', '.join(labels[:8])}{', ...' if len(labels) > 8 else ''}); start cost "
              f"{float(r0 @ r0):.6g}", file=progress, flush=True)
    z, steps, msg, hist = solve(z0, pb, max_steps=max_steps, progress=progress)
    res = np.asarray(residuals_jit(jnp.asarray(z), pb))
    if not np.all(np.isfinite(z)) or not np.all(np.isfinite(res)):
        raise ValueError(f"identify: the fit ended on non-finite numbers ({msg or 'rollout '}"
                         "failed); try other starting values (--start) or fewer parameters")
    J = np.asarray(jacobian(jnp.asarray(z), pb))
    if not np.all(np.isfinite(J)):
        raise ValueError("identify: the Jacobian at the optimum is not finite")
    blocks = [tuple(g.values.shape) for g in pb.groups]
    sv = survey_covariance(z, pb, runs, info["order"], survey_draws, progress=progress)
    cov_survey, shift_survey = (None, None) if sv is None else sv
    u = uncertainty(J, res, blocks, labels, len(fit), bandwidth, cov_input=cov_survey)
    fitted_vehicle = _vehicle(jnp.asarray(z), pb)
    n = len(fit)
    values, se, se_iid, ci, se_hac, se_survey = {}, {}, {}, {}, {}, {}
    crit = u["critical_value"]
    sz = u["se"]
    sz_survey = (np.sqrt(np.maximum(np.diag(cov_survey), 0.0)) if cov_survey is not None
                 else np.zeros(len(z)))
    # delta method: dx/dz of the transform
    allf = tunable_fields()
    for j, name in enumerate(fit):
        x = float(getattr(fitted_vehicle, name))
        values[name] = x
        if transform == "log":
            dxdz = x
            lo, hi = math.exp(z[j] - crit * sz[j]), math.exp(z[j] + crit * sz[j])
        else:
            a, b = float(pb.fmap.lower[allf.index(name)]), float(pb.fmap.upper[allf.index(name)])
            sg = 1 / (1 + math.exp(-z[j]))
            dxdz = (b - a) * sg * (1 - sg)
            f = lambda t, a=a, b=b: a + (b - a) / (1 + math.exp(-t)) if math.isfinite(t) else (
                b if t > 0 else a)
            lo, hi = f(z[j] - crit * sz[j]), f(z[j] + crit * sz[j])
        se[name] = dxdz * float(sz[j])
        se_hac[name] = dxdz * float(u["se_hac"][j])
        se_survey[name] = dxdz * float(sz_survey[j])
        se_iid[name] = dxdz * float(u["se_iid"][j])
        ci[name] = (lo, hi)
    extra = {}
    if fit_offset:
        extra["time_offset_s"] = dict(value=float(z[n] * DT_SCALE),
                                      se=float(sz[n] * DT_SCALE),
                                      se_iid=float(u["se_iid"][n] * DT_SCALE))
    if fit_station_offset:
        m = n + int(fit_offset)
        extra["station_offset_m"] = dict(value=float(z[m] * DS_SCALE),
                                         se=float(sz[m] * DS_SCALE),
                                         se_iid=float(u["se_iid"][m] * DS_SCALE))
    if fit_smoothing:
        m = n + int(fit_offset) + int(fit_station_offset)
        w = float(runs[0].track.smoothing) * math.exp(z[m])
        extra["track_smoothing_m"] = dict(
            value=w, se=w * float(sz[m]), se_iid=w * float(u["se_iid"][m]),
            ci95=(w * math.exp(-crit * sz[m]), w * math.exp(crit * sz[m])))
    if fit_bias:
        k = n + _n_offsets(pb)
        for g in pb.groups:
            sig = np.asarray(g.sigma)
            for rr in range(sig.shape[0]):
                for c in range(sig.shape[1]):
                    extra[labels[k]] = dict(value=float(z[k] * sig[rr, c]),
                                            se=float(sz[k] * sig[rr, c]),
                                            se_iid=float(u["se_iid"][k] * sig[rr, c]))
                    k += 1
    # predictions and residuals in the channels' units, per run
    preds = _model_values(res, z, pb)
    preds0 = _model_values(r0, z0, pb)
    per_run = []
    for g, p, p0, members in zip(pb.groups, preds, preds0, _members(info["order"], pb),
                                 strict=True):
        b = np.asarray(_biases(jnp.asarray(z), pb, g))
        for rr, i in enumerate(members):
            m = len(runs[i].station)
            run = runs[i]
            per_run.append(dict(
                name=run.name, source=run.source, speed_m_s=run.speed, axis=run.axis,
                station_m=run.station, time_s=run.time,
                measured={c: run.channels[c] for c in info["channels"]},
                fitted={c: np.asarray(p[rr, :m, k]) + b[rr, k]
                        for k, c in enumerate(info["channels"])},
                start={c: np.asarray(p0[rr, :m, k]) for k, c in enumerate(info["channels"])},
                sigma={c: float(g.sigma[rr, k]) for k, c in enumerate(info["channels"])}))
    per_run.sort(key=lambda d: [r.name for r in runs].index(d["name"]))
    hist_vals = {}
    if hist.size:
        zs = hist[:, 4:]
        for j, name in enumerate(fit):
            zz = np.tile(np.asarray(pb.z_base), (zs.shape[0], 1))
            zz[:, allf.index(name)] = zs[:, j]
            hist_vals[name] = np.asarray(jax.vmap(pb.fmap.values)(jnp.asarray(zz)))[
                :, allf.index(name)]
    report = dict(
        fit=list(fit), labels=labels, transform=transform, values=values,
        units={k: jt.FIELDS[k].unit for k in fit}, se=se, se_hac=se_hac, se_survey=se_survey,
        se_iid=se_iid, ci95=ci,
        identified={lab: bool(u["identified"][j]) for j, lab in enumerate(labels)},
        start={k: float(getattr(vehicle, k)) for k in fit},
        z=z, z_start=z0, se_z=sz, se_z_hac=u["se_hac"], se_z_iid=u["se_iid"],
        se_z_survey=sz_survey, corr=u["corr"], cov_z=u["cov"], cov_z_hac=u["cov_hac"],
        cov_z_survey=cov_survey, shift_z_survey=shift_survey, cov_z_iid=u["cov_iid"],
        survey_draws=int(survey_draws) if cov_survey is not None else 0,
        singular_values=u["singular_values"], combinations=u["combinations"],
        statements=statement(u["combinations"], labels, n), bandwidths=u["bandwidths"],
        critical_value=crit, fixed_b=u["fixed_b"],
        bandwidth_rule="Andrews (1991) AR(1) plug-in, Bartlett kernel" if bandwidth is None
        else f"fixed {bandwidth}", cost_start=float(r0 @ r0), cost=float(res @ res),
        n_residuals=int(res.size), dof=u["dof"], s2=u["s2"], steps=steps,
        solver="optimistix.LevenbergMarquardt", solver_message=msg or "converged",
        history=dict(step=hist[:, 0] if hist.size else np.zeros(0),
                     cost=2 * hist[:, 2] if hist.size else np.zeros(0),
                     cost_accepted=2 * hist[:, 3] if hist.size else np.zeros(0),
                     values=hist_vals),
        extra=extra, runs=per_run, channels=info["channels"],
        vehicle=fitted_vehicle, seconds=time.monotonic() - t0)
    if progress is not None:
        print(f"identify: {steps} LM steps ({report['solver_message']}), cost "
              f"{report['cost_start']:.6g} -> {report['cost']:.6g} in {report['seconds']:.1f} s",
              file=progress, flush=True)
    return report


def coverage_study(seeds, fit=("K_g", "C_g", "K_alpha"), *, speeds=(15.0,),
                   fit_bias: bool = True, follow_speed: bool = True,
                   fit_smoothing: bool = False, survey_draws: int = SURVEY_DRAWS,
                   progress=None, **field_kwargs) -> dict[str, Any]:
    """Fit the synthetic field test (:func:`jaxtrack.studies.fieldtest.field_run`, with every
    mismatch) for each seed and count how often the 95 % intervals contain the hidden values:
    ``hac``, the intervals :func:`identify` reports (HAC plus the survey's input error, with
    the fixed-b critical value), ``hac_only`` (the HAC part alone, the same critical value)
    and ``iid`` (``z +- 1.96 se_iid``). Returns the counts per field, the number of fits and
    the records (``z_error``: the error in reported standard errors); the binomial spread of
    a count at 95 % is ``sqrt(n 0.95 0.05)``."""
    from jaxtrack.studies.fieldtest import field_run

    records = []
    for seed in seeds:
        runs, hidden = [], None
        for v in speeds:
            fr = field_run(None, seed, v0=v, **field_kwargs)
            runs.append(fr["run"])
            hidden = fr["truth"]["hidden"]
        rep = identify(runs, fit, fit_bias=fit_bias, follow_speed=follow_speed,
                       fit_smoothing=fit_smoothing, survey_draws=survey_draws)
        rec = dict(seed=seed, values=rep["values"], hidden={k: hidden[k] for k in fit},
                   in_hac={}, in_hac_only={}, in_iid={}, z_error={},
                   track_smoothing_m=rep["extra"].get("track_smoothing_m"))
        for j, k in enumerate(fit):
            zt = math.log(hidden[k])
            zh = float(rep["z"][j])
            rec["in_hac"][k] = bool(rep["ci95"][k][0] <= hidden[k] <= rep["ci95"][k][1])
            rec["in_hac_only"][k] = bool(abs(zh - zt) <= rep["critical_value"]
                                         * float(rep["se_z_hac"][j]))
            rec["in_iid"][k] = bool(abs(zh - zt) <= Z95 * float(rep["se_z_iid"][j]))
            rec["z_error"][k] = (zh - zt) / float(rep["se_z"][j])
        records.append(rec)
        if progress is not None:
            print(f"coverage: seed {seed}: " + ", ".join(
                f"{k} {rec['values'][k]:.4g} (hidden {rec['hidden'][k]:.4g}, "
                f"{'in' if rec['in_hac'][k] else 'OUT'})" for k in fit), file=progress,
                flush=True)
    n = len(records)
    return dict(n=n, fit=list(fit), speeds=list(speeds),
                hac={k: sum(r["in_hac"][k] for r in records) for k in fit},
                hac_only={k: sum(r["in_hac_only"][k] for r in records) for k in fit},
                iid={k: sum(r["in_iid"][k] for r in records) for k in fit},
                expected=0.95 * n, binomial_sd=math.sqrt(n * 0.95 * 0.05), records=records)


def _members(order, pb):
    out, k = [], 0
    for g in pb.groups:
        R = g.values.shape[0]
        out.append(order[k:k + R])
        k += R
    return out


def report_json(rep: dict[str, Any]) -> dict[str, Any]:
    """The report without arrays of the time histories (for result.json)."""
    keep = {k: v for k, v in rep.items() if k not in ("runs", "vehicle", "history")}
    keep["vehicle"] = rep["vehicle"].as_floats()
    keep["history"] = {k: v for k, v in rep["history"].items()}
    keep["runs"] = [{k: v for k, v in r.items()
                     if k not in ("measured", "fitted", "start", "station_m", "time_s")}
                    | {"rms_residual": {c: float(np.sqrt(np.mean(
                        (r["measured"][c] - r["fitted"][c]) ** 2))) for c in r["measured"]}}
                    for r in rep["runs"]]
    return keep


__all__ = ["DT_SCALE", "UNIDENTIFIED_SE", "Problem", "Group", "build_problem", "residuals",
           "jacobian", "solve", "identify", "uncertainty", "andrews_bandwidth", "newey_west",
           "statement", "report_json", "SOLVER", "coverage_study", "fixed_b_critical_value",
           "speed_pieces", "MAX_SPEED_PIECES"]
