"""Scalar costs of a rollout: peaks, RMS values, the LQR cost, weighted sums, robust versions.

A rollout is one :func:`jaxtrack.rollout` of the vehicle along a track at one speed, from rest
at ``s = 0`` to the end of the track (``t1 = L / v``, a traced value, with the same number of
saved points at every speed). Every metric of :data:`METRICS` is computed from the saved samples
in two versions:

* **exact** (reports): the plain maximum over the samples, the RMS, the trapezoidal integral;
* **smooth** (gradients): the peaks are replaced by a log-sum-exp soft maximum

  .. math:: \\operatorname{smax}_T(v) = T \\log \\sum_i e^{v_i / T}
            \\in [\\max v,\\ \\max v + T \\log n],

  with a temperature ``T`` in the metric's own unit (:attr:`Objective.temperatures`); a peak of
  a magnitude uses ``smax_T([v, -v])``, which is smooth where ``|v|`` is not. The default
  temperature is 2 % of the metric's dynamic range at the reference point
  (:meth:`Objective.normalized`): of the value itself, or for a guide-spring force of its
  deviation from the preload (log-sum-exp is shift invariant, so the 3 kN preload does not
  blur the soft maximum). RMS values and the LQR cost are smooth already.

An :class:`Objective` is a weighted sum ``sum_k w_k m_k / s_k`` of smooth metrics ``m_k``
normalised by scales ``s_k``, plus penalties (actuator force limit, guide force limit,
closed-loop spectral abscissa), evaluated at every speed of a set in one vmapped call and
aggregated by the mean or the (soft) maximum over speeds. Weights, scales, temperatures, limits
and speeds are array leaves, so one compiled function serves every objective of the same shape
(and the same integration settings, whose substeps :meth:`Objective.create` fixes).

A rollout that fails (``Rollout.ok`` false: a non-finite state, a step stiffer than the
exponential integrator's squaring budget, an adaptive solver's failure) is data, not an
exception: its states and loads are replaced by zeros before anything is computed from them,
its cost by :data:`FAIL_COST`, and the caller (:mod:`tuning.optimize`) zeroes its gradient.

Integration: :data:`TUNING_SETTINGS` (jaxtrack's exponential integrator on a fixed grid; see
:func:`tuning_settings` for its step). It is a ``lax.scan``, so reverse mode (``jax.grad``) and
forward mode (``jax.jvp``) both work as they are; adaptive settings differentiate in the mode
their ``SolverSettings.adjoint`` names (``"forward"`` for ``jax.jvp``), which the ``adjoint``
keyword of :func:`rollout_metrics` and its callers overrides.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import jaxtrack as jt
from jaxtrack.numerics.xla import filter_jit

from .metrics import (  # noqa: F401  (re-exported: the metrics are part of this module's API)
    FORCE_PEAKS,
    INDEX,
    METRICS,
    PEAKS,
    Rollout,
    closed_loop_abscissa,
    closed_loop_matrix,
    main_curve_direction,
    metric_name,
    parse_weights,
    rollout_metrics,
    rollout_table,
    smooth_abs_max,
    smooth_max,
)

#: Cost of a speed whose solve failed, in normalised cost units (an initial objective is ~1).
FAIL_COST = 1e3
#: The printed weights of eq. (10) (section 4): Q = diag(1, 4, 5, 1) on [y, dy, phi, dphi]
#: [1/m^2, s^2/m^2, 1/rad^2, s^2/rad^2] and R = 1e-10 I [1/N^2].
PAPER_Q_DIAG = jt.paper.Q_DIAG_PRINTED  # from the one home of the printed numbers
PAPER_R = jt.paper.R
#: Default speed set of the robust objectives [m/s] (the paper's Figure 5 range).
DEFAULT_SPEEDS = (12.0, 14.0, 16.0, 18.0, 20.0)
#: Default integration settings of tuning runs: jaxtrack's exponential integrator (the linear
#: part exact, fixed grid), its step set when an objective is created (:func:`tuning_settings`:
#: one step per save interval, halved until at most :data:`MAX_STEP`). Accuracy against a
#: Dopri8 rtol-1e-12 rollout (atol 1e-14, dtmax 2 ms), as the largest difference of the four
#: guide-spring forces over the saved samples, passive and with the LQR gain, at 12 and 20 m/s:
#: short test track (50 m, 101 samples; steps of 42 and 25 ms) 0.045 N at most (0.010 N at
#: 20 m/s); the 80 m tuning track (201 samples; 33 and 20 ms) 0.011 N; the paper track (201
#: samples; 50 ms at 12 m/s) 0.032 N. The rollouts' own error estimates
#: (``Rollout.error_estimate``, reported per speed) were 1.5-4x these, at most 0.12 N.
#: ``guide_force_tol`` states that accuracy (``jaxtrack.simulate`` with these settings holds its
#: run to it); the guide-force peaks' soft-maximum temperatures are ~5 N. All at the paper's
#: preload F_p = 3000 N: below about 2650 N (on the R = 720 m arc) the error is ~5 N at one step
#: per interval (80 m track, F_p 2000 and 2500 N), 0.1-1.3 N at four, and the estimate says so
#: (``max_error_estimate_N`` of :func:`report`): the integrator's forcing is evaluated at the
#: rest state, where those preloads leave a guiding tire off the curved rail.
TUNING_SETTINGS = jt.SolverSettings(guide_force_tol=0.25)
#: Largest step [s] of the exponential integrator in tuning runs (:func:`tuning_settings`): at
#: 60 ms (the paper track at 20 m/s, 201 samples, one step each) the guide forces were 0.11 N
#: off the reference; at 100 ms (12 m/s) the step exceeds the phi-functions' squaring budget
#: (balanced 1-norm of h A ~ 140 > 0.5 * 2**8: the linearised model's balanced 1-norm is
#: 1390-1520 1/s at every speed, passive to three times the LQR gain) and the run fails.
MAX_STEP = 0.05


def tuning_settings(settings, track, speeds, n_save: int):
    """``settings`` (default :data:`TUNING_SETTINGS`) with the exponential integrator's substeps
    fixed for rollouts over ``track`` at ``speeds`` [m/s] with ``n_save`` samples: the smallest
    power of two that keeps the step at the slowest speed at most :data:`MAX_STEP` [s]. Settings
    that name their substeps, and adaptive settings, are returned unchanged."""
    settings = TUNING_SETTINGS if settings is None else settings
    if settings.adaptive or settings.substeps is not None:
        return settings
    interval = float(track.length) / float(np.min(speeds)) / (n_save - 1)
    sub = 1
    while interval / sub > MAX_STEP * (1 + 1e-12):
        sub *= 2
    return dataclasses.replace(settings, substeps=sub)


class Objective(eqx.Module):
    """A rollout cost over a set of speeds, with constraint penalties.

    Build it with :meth:`create`; :meth:`normalized` sets scales and temperatures from a
    reference design. At each speed ``v`` the cost is

    .. math:: c(v) = \\sum_k w_k \\frac{m_k(v) - o_k}{s_k}
              + \\rho\\,[\\max(0, \\hat u(v)/u_{lim} - 1)^2
              + \\max(0, \\hat F(v)/F_{lim} - 1)^2
              + \\max(0, \\alpha(v) - \\alpha_{max})^2 \\cdot 1\\,\\mathrm{s}^2]

    with smooth metrics ``m_k``, soft peak actuator force ``u^`` and guide force ``F^`` (all
    four units), and the closed-loop spectral abscissa ``alpha`` (:func:`closed_loop_abscissa`).
    The speeds' costs are aggregated by their mean (``aggregate="mean"``) or their soft
    maximum with temperature ``speed_temperature`` (``"max"``; reports give the exact max).

    Attributes:
        track: the :class:`jaxtrack.Track` every rollout runs over.
        speeds: speeds [m/s], shape (n_speeds,).
        weights: ``w_k``, shape (n_metrics,) in the order of :data:`METRICS`.
        scales: ``s_k`` in each metric's unit (default 1).
        offsets: ``o_k`` in each metric's unit (default 0; the preload for guide-force peaks
            after :meth:`normalized`).
        temperatures: soft-maximum temperatures in each metric's unit.
        Q_diag: LQR-cost state weights on ``[y_b, dy_b, phi_b, dphi_b]`` (printed Q).
        R: LQR-cost input weight [1/N^2] (``R I``, printed 1e-10).
        u_limit: actuator force limit [N] of the penalty (inf: none).
        guide_force_limit: guide-spring force limit [N] of the penalty (inf: none).
        max_abscissa: largest allowed closed-loop spectral abscissa [1/s].
        penalty_weight: ``rho``.
        speed_temperature: soft maximum over speeds, in normalised cost units.
        mean_aggregate: 1.0 to aggregate the speeds by their mean, 0.0 by their soft maximum
            (an array leaf: switching it does not recompile; :attr:`aggregate` names it).
        n_save: saved samples per rollout (static).
        settings: :class:`jaxtrack.SolverSettings` (static).
        direction: +1.0 if the track's main curve turns left, -1.0 right (names the inner
            units; set from the track by :meth:`create`).
    """

    track: Any
    speeds: Any
    weights: Any
    scales: Any
    offsets: Any
    temperatures: Any
    Q_diag: Any
    R: Any
    u_limit: Any
    guide_force_limit: Any
    max_abscissa: Any
    penalty_weight: Any
    speed_temperature: Any
    direction: Any
    mean_aggregate: Any
    n_save: int = eqx.field(static=True, default=201)
    settings: Any = eqx.field(static=True, default=TUNING_SETTINGS)

    @classmethod
    def create(cls, weights, track=None, speeds=DEFAULT_SPEEDS, *, aggregate: str = "max",
               n_save: int = 201, settings=None, u_limit: float = math.inf,
               guide_force_limit: float = math.inf, max_abscissa: float = -0.5,
               penalty_weight: float = 100.0, speed_temperature: float = 0.01,
               Q_diag=PAPER_Q_DIAG, R: float = PAPER_R, temperatures=None,
               scales=None) -> Objective:
        """Build an objective.

        Args:
            weights: ``{"metric": w}`` or ``"metric=w,..."`` (names of :data:`METRICS`, the
                unit suffix optional).
            track: :class:`jaxtrack.Track` (default: the paper's).
            speeds: speeds [m/s] (one or more; 12-20 m/s is the paper's range).
            aggregate: ``"max"`` (worst speed) or ``"mean"``.
            n_save: saved samples per rollout (peaks are taken over them).
            settings: :class:`jaxtrack.SolverSettings` (default :data:`TUNING_SETTINGS`;
                exponential settings without ``substeps`` get them from
                :func:`tuning_settings`).
            u_limit: actuator force limit [N] (penalty; inf: none).
            guide_force_limit: guide-spring force limit [N] (penalty; inf: none).
            max_abscissa: required closed-loop spectral abscissa [1/s] (default -0.5: every
                mode decays at least as e^{-t/2s}).
            penalty_weight: weight of the squared constraint violations.
            speed_temperature: soft maximum over speeds (normalised units).
            Q_diag, R: weights of the ``lqr_cost`` metric (default: the printed ones).
            temperatures: ``{"metric": T}`` in the metric's unit (default: nominal values;
                :meth:`normalized` resets them from a reference).
            scales: ``{"metric": s}`` (default 1: weights carry the units).
        """
        if aggregate not in ("max", "mean"):
            raise ValueError(f"aggregate must be 'max' or 'mean', got {aggregate!r}")
        if n_save < 2:
            raise ValueError(f"n_save = {n_save} must be at least 2")
        track = jt.Track.paper() if track is None else track
        v = np.atleast_1d(np.asarray(speeds, dtype=float))
        if v.ndim != 1 or not np.all(np.isfinite(v) & (v > 0)):
            raise ValueError(f"speeds = {speeds} m/s must be positive and finite")
        w = np.zeros(len(METRICS))
        for name, wk in parse_weights(weights).items():
            w[INDEX[name]] = wk
        for name, lim, unit in (("u_limit", u_limit, "N"),
                                ("guide_force_limit", guide_force_limit, "N")):
            if not lim > 0:
                raise ValueError(f"{name} = {lim} {unit} must be positive (inf: none)")
        T = _nominal_temperatures()
        for name, t in (temperatures or {}).items():
            T[INDEX[metric_name(name)]] = float(t)
        s = np.ones(len(METRICS))
        for name, sk in (scales or {}).items():
            s[INDEX[metric_name(name)]] = float(sk)
        if not (np.all(T > 0) and np.all(s > 0)):
            raise ValueError("temperatures and scales must be positive")
        f = lambda x: jnp.asarray(x, dtype=float)
        return cls(track, f(v), f(w), f(s), f(np.zeros(len(METRICS))), f(T), f(Q_diag), f(R),
                   f(u_limit), f(guide_force_limit), f(max_abscissa), f(penalty_weight),
                   f(speed_temperature), f(main_curve_direction(track)),
                   f(1.0 if aggregate == "mean" else 0.0), int(n_save),
                   tuning_settings(settings, track, v, n_save))

    @property
    def aggregate(self) -> str:
        """``"mean"`` or ``"max"``: how the speeds' costs are aggregated (read eagerly)."""
        return "mean" if float(self.mean_aggregate) > 0.5 else "max"

    @property
    def terms(self) -> dict[str, float]:
        """The nonzero weights by metric name."""
        w = np.asarray(self.weights)
        return {m: float(w[i]) for i, m in enumerate(METRICS) if w[i] != 0}

    def normalized(self, vehicle, controller, *, temperature: float = 0.02) -> Objective:
        """A copy with scales and temperatures taken from a reference design.

        Each scale becomes the metric's exact value at the reference, aggregated over the
        speeds like the cost (so the reference's exact objective is ``sum_k w_k`` with the
        mean, at most that with the max). A guide-
        spring peak is measured from the reference preload (offset ``F_p``, scale the peak
        deviation from it), so that a unit weight values a relative change of the dynamic
        guide force as much as the same relative change of any other metric. Each temperature
        becomes ``temperature`` times the scale.
        """
        return self.normalized_from(speed_costs(self, vehicle, controller).rollout,
                                    float(vehicle.F_p), temperature=temperature)

    def normalized_from(self, rollout: Rollout, F_p: float, *,
                        temperature: float = 0.02) -> Objective:
        """:meth:`normalized` from the reference's per-speed :class:`Rollout` (vmapped) and
        preload ``F_p`` [N]: no new rollout, no new compilation."""
        if not bool(np.all(rollout.ok)):
            raise ValueError("the reference design's rollout failed at speeds "
                             f"{np.asarray(self.speeds)[~np.asarray(rollout.ok)]} m/s")
        ex = np.asarray(rollout.exact)
        agg = ex.max(axis=0) if self.aggregate == "max" else ex.mean(axis=0)
        offsets = np.zeros(len(METRICS))
        for m in FORCE_PEAKS:
            offsets[INDEX[m]] = F_p
        dyn = np.abs(agg - offsets)
        scales = np.where(dyn > 0, dyn, 1.0)
        temps = np.where(dyn > 0, temperature * dyn, np.asarray(self.temperatures))
        return eqx.tree_at(lambda o: (o.scales, o.offsets, o.temperatures), self,
                           tuple(jnp.asarray(x) for x in (scales, offsets, temps)))


def _nominal_temperatures() -> np.ndarray:
    """Soft-maximum temperatures for an objective without a reference: ~1 % of the passive
    paper vehicle's peaks on a short curve entry at 12-20 m/s (in each metric's unit)."""
    nominal = {"y_peak_m": 5e-5, "yaw_peak_rad": 5e-6, "yaw_rate_peak_rad_s": 1e-5,
               "guide_force_front_inner_peak_N": 5.0, "guide_force_rear_inner_peak_N": 5.0,
               "guide_force_peak_N": 5.0, "lat_accel_peak_m_s2": 4e-3,
               "actuator_force_peak_N": 5.0}
    return np.array([nominal.get(m, 1.0) for m in METRICS])


def _rollout(objective: Objective, vehicle, controller, speed, adjoint=None,
             table=None) -> Rollout:
    o = objective
    return rollout_metrics(vehicle, controller, o.track, speed, n_save=o.n_save,
                           settings=o.settings, temperatures=o.temperatures, Q_diag=o.Q_diag,
                           R=o.R, direction=o.direction, adjoint=adjoint, table=table)


def speed_table(objective: Objective, vehicle, speed):
    """The track table of the rollout at ``speed`` (:func:`~tuning.metrics.rollout_table`)."""
    return rollout_table(vehicle, objective.track, speed, n_save=objective.n_save,
                         settings=objective.settings)


class SpeedCost(NamedTuple):
    """The cost at one speed and its parts (see :class:`Objective`).

    Attributes:
        cost: total (weighted metrics + penalties), normalised units; FAIL_COST if not ok.
        metrics_cost: the weighted sum of smooth metrics.
        metrics_cost_exact: the same with exact peaks (reports).
        penalty_actuator, penalty_guide_force, penalty_stability: the three penalties.
        abscissa: closed-loop spectral abscissa [1/s].
        rollout: the :class:`Rollout`.
    """

    cost: Any
    metrics_cost: Any
    metrics_cost_exact: Any
    penalty_actuator: Any
    penalty_guide_force: Any
    penalty_stability: Any
    abscissa: Any
    rollout: Rollout


def speed_cost(objective: Objective, vehicle, controller, speed, adjoint=None,
               table=None) -> SpeedCost:
    """The cost of ``(vehicle, controller)`` at one speed (differentiate this, vmap over speed).

    ``table``: the rollout's track table (:func:`speed_table`) when made outside, e.g. outside
    the gradient when the varied fields do not move where the model reads the track.

    Failed rollouts (``rollout.ok`` false) cost :data:`FAIL_COST`; the cost is then a
    constant, but a gradient taken through the failed solve may still be non-finite and must
    be discarded by the caller (see :func:`tuning.optimize.value_and_grad`).
    """
    o = objective
    r = _rollout(o, vehicle, controller, speed, adjoint, table)
    norm = o.weights / o.scales
    mc, mce = jnp.dot(norm, r.smooth - o.offsets), jnp.dot(norm, r.exact - o.offsets)
    relu2 = lambda x: jnp.maximum(x, 0.0) ** 2
    p_u = relu2(r.smooth[INDEX["actuator_force_peak_N"]] / o.u_limit - 1.0)
    p_f = relu2(r.smooth[INDEX["guide_force_peak_N"]] / o.guide_force_limit - 1.0)
    alpha = r.abscissa
    alpha_safe = jnp.where(jnp.isfinite(alpha), alpha, 0.0)
    p_s = relu2(alpha_safe - o.max_abscissa)
    total = mc + o.penalty_weight * (p_u + p_f + p_s)
    good = r.ok & jnp.isfinite(total) & jnp.isfinite(alpha)
    cost = jnp.where(good, total, FAIL_COST)
    return SpeedCost(cost, mc, mce, p_u, p_f, p_s, alpha, r._replace(ok=good))


def aggregate_costs(objective: Objective, costs):
    """Aggregate per-speed costs: ``(value, d value / d cost_i)`` (mean or soft max)."""
    n = costs.shape[0]
    T = objective.speed_temperature
    # both, selected by the array leaf mean_aggregate: one compiled program for either choice
    is_mean = objective.mean_aggregate > 0.5
    value = jnp.where(is_mean, jnp.mean(costs), smooth_max(costs, T))
    return value, jnp.where(is_mean, jnp.full(n, 1.0 / n), jax.nn.softmax(costs / T))


@filter_jit
def speed_rollouts(objective: Objective, vehicle, controller, adjoint=None) -> Rollout:
    """The :class:`Rollout` of every speed of ``objective`` (one vmapped, compiled call)."""
    return jax.vmap(lambda v: _rollout(objective, vehicle, controller, v, adjoint))(
        objective.speeds)


@filter_jit
def speed_costs(objective: Objective, vehicle, controller) -> SpeedCost:
    """The :class:`SpeedCost` of every speed (vmapped, compiled)."""
    return jax.vmap(lambda v: speed_cost(objective, vehicle, controller, v))(objective.speeds)


def passive_controller(n_feedback: int = 4):
    """A zero-gain controller: the passive vehicle, sharing the active runs' compiled code."""
    return jt.Controller(jnp.zeros((4, n_feedback)))


def evaluate(objective: Objective, vehicle, controller=None) -> dict[str, Any]:
    """Exact report of a design: per-speed metrics, costs, penalties and stability.

    ``controller=None`` is the passive vehicle. See :func:`report` for the contents.
    """
    controller = passive_controller() if controller is None else controller
    return report(objective, vehicle, controller, speed_costs(objective, vehicle, controller))


def _finite_max(x) -> float | None:
    """The largest finite entry of ``x`` (None if none: the adaptive solvers' NaN estimates)."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(x.max()) if x.size else None


def report(objective: Objective, vehicle, controller, sc: SpeedCost) -> dict[str, Any]:
    """The JSON-friendly report of per-speed costs ``sc`` (from :func:`speed_costs`, or the
    tuning loop's own evaluation).

    Contains ``objective_exact`` (the exact peaks' weighted sum, aggregated by the exact max
    or mean over speeds), ``objective`` (the smooth value that gradients see),
    ``worst_over_speeds`` (each metric's largest value over the speeds), ``per_speed`` rows
    and ``stable``: every speed's closed-loop spectral abscissa below ``max_abscissa``,
    recomputed here eagerly with NumPy's ``eigvals`` on the linearisation, independently of
    the traced value; ``max_error_estimate_N``, the largest of the rollouts' error estimates of
    the guide forces [N] (None for the adaptive solvers; compare it with the settings'
    ``guide_force_tol``).
    """
    speeds = np.asarray(objective.speeds)
    ex = np.asarray(sc.rollout.exact)
    ok = np.asarray(sc.rollout.ok)
    value, _ = aggregate_costs(objective, jnp.asarray(sc.cost))
    mce = np.where(ok, np.asarray(sc.metrics_cost_exact), np.inf)
    exact = float(mce.max() if objective.aggregate == "max" else mce.mean())
    abscissa = [float(np.max(np.linalg.eigvals(
        np.asarray(closed_loop_matrix(vehicle, controller, float(v)))).real)) for v in speeds]
    rows = []
    for i, v in enumerate(speeds):
        rows.append(dict(speed_m_s=float(v), ok=bool(ok[i]), cost=float(sc.cost[i]),
                         metrics_cost_exact=float(sc.metrics_cost_exact[i]),
                         penalty_actuator=float(sc.penalty_actuator[i]),
                         penalty_guide_force=float(sc.penalty_guide_force[i]),
                         penalty_stability=float(sc.penalty_stability[i]),
                         abscissa_1_s=abscissa[i], num_steps=int(sc.rollout.num_steps[i]),
                         error_estimate_N=_finite_max(sc.rollout.error_estimate[i]),
                         metrics={m: float(ex[i, j]) for j, m in enumerate(METRICS)}))
    worst = {m: float(ex[:, j].max()) for j, m in enumerate(METRICS)}
    return dict(objective=float(value), objective_exact=exact, terms=objective.terms,
                aggregate=objective.aggregate, speeds_m_s=speeds.tolist(),
                all_ok=bool(ok.all()), stable=bool(max(abscissa) < float(objective.max_abscissa)),
                max_abscissa_1_s=max(abscissa),
                max_error_estimate_N=_finite_max(sc.rollout.error_estimate),
                required_abscissa_1_s=float(objective.max_abscissa),
                u_limit_N=float(objective.u_limit),
                guide_force_limit_N=float(objective.guide_force_limit),
                worst_over_speeds=worst, per_speed=rows)


__all__ = ["METRICS", "PEAKS", "FAIL_COST", "DEFAULT_SPEEDS", "TUNING_SETTINGS", "MAX_STEP",
           "Objective", "Rollout", "SpeedCost", "rollout_metrics", "closed_loop_abscissa",
           "speed_cost", "speed_table", "speed_costs", "speed_rollouts", "aggregate_costs",
           "evaluate", "report",
           "smooth_max", "smooth_abs_max", "parse_weights", "metric_name", "tuning_settings",
           "passive_controller", "main_curve_direction"]
