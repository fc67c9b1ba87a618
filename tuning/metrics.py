"""The metrics of one rollout: peaks, RMS values and the LQR cost, exact and smooth.

Split from :mod:`tuning.objectives` (which weighs them into an objective): see its docstring for
the definitions (exact maximum in reports, log-sum-exp soft maximum with a temperature in the
metric's unit for gradients) and for how a failed rollout is handled.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

import jaxtrack as jt
from jaxtrack.numerics.rollout import table_for

#: The metrics of one rollout, with their SI unit in the name. "front inner" / "rear inner"
#: are the units on the inside of the track's main curve (units 0 / 2 of a left curve, 1 / 3
#: of a right one). Guide-spring RMS values are of the deviation from the preload F_p.
METRICS: tuple[str, ...] = (
    "y_peak_m",  # max |y_b|, body lateral displacement
    "y_rms_m",
    "yaw_peak_rad",  # max |phi_b|
    "yaw_rms_rad",
    "yaw_rate_peak_rad_s",  # max |dphi_b/dt|, relative to the track (not v kappa + dphi_b/dt)
    "yaw_rate_rms_rad_s",
    "guide_force_front_inner_peak_N",  # max F_s of the front inner guide spring (with preload)
    "guide_force_front_inner_rms_N",  # RMS of F_s - F_p of the front inner spring
    "guide_force_rear_inner_peak_N",
    "guide_force_peak_N",  # max F_s over the four guide springs
    "lat_accel_peak_m_s2",  # max |a_y| felt at the body C.G.
    "lat_accel_rms_m_s2",
    "actuator_force_peak_N",  # max |u| over the four actuators
    "actuator_force_rms_N",  # RMS over time and the four actuators
    "lqr_cost",  # int_0^t1 (x_b' Q x_b + u' R u) dt, x_b = [y_b, dy_b, phi_b, dphi_b]
)
INDEX = {name: i for i, name in enumerate(METRICS)}
#: Metrics that are peaks (soft maximum for the gradient, exact maximum in reports).
PEAKS = tuple(m for m in METRICS if "_peak_" in m)
#: Guide-force peaks: their temperature is taken from the deviation from the preload.
FORCE_PEAKS = tuple(m for m in PEAKS if m.startswith("guide_force"))


def _short(metric: str) -> str:
    """A metric's name without its unit suffix: ``y_peak_m`` -> ``y_peak``."""
    for tag in ("_peak", "_rms"):
        if tag in metric:
            return metric[: metric.index(tag) + len(tag)]
    return metric


def metric_name(name: str) -> str:
    """The full name of a metric, accepting the name without its unit suffix."""
    if name in INDEX:
        return name
    hits = [m for m in METRICS if _short(m) == name]
    if len(hits) == 1:
        return hits[0]
    raise ValueError(f"unknown metric {name!r}; known: {', '.join(METRICS)} (the unit suffix "
                     "may be left out)")


def parse_weights(spec: str | dict[str, float]) -> dict[str, float]:
    """Weights from ``{"metric": w}`` or the CLI form ``"metric=w,metric=w"`` (w default 1)."""
    if isinstance(spec, dict):
        items = list(spec.items())
    else:
        items = []
        for part in str(spec).split(","):
            part = part.strip()
            if not part:
                continue
            name, _, w = part.partition("=")
            try:
                items.append((name.strip(), float(w) if w else 1.0))
            except ValueError:
                raise ValueError(f"objective term {part!r}: weight {w!r} is not a number"
                                 ) from None
    out: dict[str, float] = {}
    for name, w in items:
        w = float(w)
        if not math.isfinite(w):
            raise ValueError(f"objective weight of {name!r} = {w} must be finite")
        out[metric_name(name)] = w
    if not out:
        raise ValueError("the objective has no terms; give e.g. 'guide_force_front_inner_peak=1'")
    return out


def smooth_max(v, temperature, axis=None):
    """Log-sum-exp soft maximum ``T log sum exp(v/T)`` (>= max, by at most ``T log n``)."""
    m = jax.lax.stop_gradient(jnp.max(v, axis=axis, keepdims=True))  # shift: exact, stable
    s = temperature * jnp.log(jnp.sum(jnp.exp((v - m) / temperature), axis=axis, keepdims=True))
    return jnp.squeeze(m + s, axis=axis) if axis is not None else jnp.squeeze(m + s)


def smooth_abs_max(v, temperature):
    """Soft maximum of ``|v|`` over all entries: ``smax_T([v, -v])``."""
    v = jnp.ravel(v)
    return smooth_max(jnp.concatenate([v, -v]), temperature)


def _safe_sqrt(x):
    # sqrt'(0) is infinite: a zero-weighted RMS of an identically zero signal (the actuator
    # force of a passive run) would turn its zero cotangent into NaN.
    return jnp.sqrt(x + 1e-200)


def _trapezoid(v, dt):
    """Trapezoidal integral over the first axis of equally spaced samples."""
    return dt * (jnp.sum(v, axis=0) - 0.5 * (v[0] + v[-1]))


def main_curve_direction(track) -> int:
    """+1 if the largest curvature of ``track`` turns left, -1 if right (+1 if straight)."""
    s = np.linspace(0.0, float(track.length), 2001)
    k = np.asarray(jax.vmap(track.curvature)(jnp.asarray(s)))
    return -1 if k[int(np.argmax(np.abs(k)))] < 0 else 1


class Rollout(NamedTuple):
    """The metrics of one rollout (one speed), in the order of :data:`METRICS`.

    Attributes:
        exact: exact values (the reports' numbers), shape (n_metrics,).
        smooth: the same with soft maxima for the peaks (what gradients see).
        ok: whether the rollout succeeded with finite states.
        num_steps: integration steps.
        error_estimate: the rollout's estimate of its guide-spring force error [N]
            (exponential integrator; NaN for the adaptive solvers).
        abscissa: closed-loop spectral abscissa [1/s] at the rollout's speed: of the linear
            part the exponential integrator took exactly (``jaxtrack.Rollout.linear_part``, no
            second linearisation in the program), or of :func:`closed_loop_matrix` for the
            adaptive solvers.
    """

    exact: Any
    smooth: Any
    ok: Any
    num_steps: Any
    error_estimate: Any
    abscissa: Any


def rollout_metrics(vehicle, controller, track, speed, *, n_save: int, settings,
                    temperatures, Q_diag, R, direction: int = 1, adjoint=None,
                    table=None) -> Rollout:
    """Run one rollout from rest over the whole track at ``speed`` and compute its metrics.

    Pure and jit/vmap/grad friendly. ``controller`` is a :class:`jaxtrack.Controller` (use a
    zero gain for a passive run, so passive and active rollouts share one compiled function).
    ``temperatures`` (n_metrics,) are the soft-maximum temperatures in each metric's unit;
    ``Q_diag`` (4,) and ``R`` (scalar, ``R I``) weigh the LQR cost; ``direction`` (+1 left,
    -1 right; may be traced) names the inner units: 0 and 2 (the left ones) in a left curve.
    ``settings``: :class:`jaxtrack.SolverSettings`; ``adjoint`` (``"recursive"``,
    ``"forward"``, ``"direct"``) overrides its ``adjoint`` (adaptive solvers only; ``"forward"``
    for ``jax.jvp``); the exponential integrator differentiates in both modes as it is.
    ``table``: the track tabulated for this rollout (:func:`rollout_table`), made once outside
    a differentiated function; default: tabulated here.
    """
    t1 = track.length / speed
    model = jt.Model(vehicle, track, speed, jnp.zeros(()), controller)
    if adjoint is not None and adjoint != settings.adjoint:
        settings = dataclasses.replace(settings, adjoint=adjoint)
    r = jt.rollout(model, t1, n_save, settings, table=table)
    ok = r.ok
    # a failed rollout may leave inf/NaN: never let them through
    ys, (loads, a_y) = jax.tree.map(lambda x: jnp.where(ok, x, 0.0), (r.ys, r.observed))
    dt = t1 / (n_save - 1)

    T = {name: temperatures[i] for i, name in enumerate(METRICS)}
    y, yaw, yaw_rate = ys[:, 0], ys[:, 2], ys[:, 3]
    F_s, u = loads.spring_force, loads.actuator_force
    left = jnp.asarray(direction) >= 0
    F_fi = jnp.where(left, F_s[:, 0], F_s[:, 1])  # front inner
    F_ri = jnp.where(left, F_s[:, 2], F_s[:, 3])  # rear inner
    rms = lambda v: _safe_sqrt(_trapezoid(jnp.mean(v**2, axis=tuple(range(1, v.ndim))), dt) / t1)
    x_b = ys[:, :4]
    power = x_b**2 @ jnp.asarray(Q_diag) + R * jnp.sum(u**2, axis=1)

    exact, smooth = {}, {}

    def peak_abs(name, v):
        exact[name] = jnp.max(jnp.abs(v))
        smooth[name] = smooth_abs_max(v, T[name])

    def peak(name, v):  # signed peak (compressive force)
        exact[name] = jnp.max(v)
        smooth[name] = smooth_max(jnp.ravel(v), T[name])

    def value(name, v):
        exact[name] = smooth[name] = v

    peak_abs("y_peak_m", y)
    value("y_rms_m", rms(y))
    peak_abs("yaw_peak_rad", yaw)
    value("yaw_rms_rad", rms(yaw))
    peak_abs("yaw_rate_peak_rad_s", yaw_rate)
    value("yaw_rate_rms_rad_s", rms(yaw_rate))
    peak("guide_force_front_inner_peak_N", F_fi)
    value("guide_force_front_inner_rms_N", rms(F_fi - vehicle.F_p))
    peak("guide_force_rear_inner_peak_N", F_ri)
    peak("guide_force_peak_N", F_s)
    peak_abs("lat_accel_peak_m_s2", a_y)
    value("lat_accel_rms_m_s2", rms(a_y))
    peak_abs("actuator_force_peak_N", u)
    value("actuator_force_rms_N", rms(u))
    value("lqr_cost", _trapezoid(power, dt))
    stack = lambda d: jnp.stack([d[m] for m in METRICS])
    if r.linear_part is None:
        abscissa = closed_loop_abscissa(vehicle, controller, speed)
    else:
        abscissa = jnp.max(jnp.linalg.eigvals(r.linear_part).real)
    return Rollout(stack(exact), stack(smooth), ok, r.num_steps, r.error_estimate, abscissa)


def rollout_table(vehicle, track, speed, *, n_save: int, settings):
    """The track tabulated on the grid of :func:`rollout_metrics`'s rollout of ``vehicle`` over
    ``track`` at ``speed`` (``None`` for adaptive settings, which read the track as they go).

    It depends on the vehicle's ``READING_FIELDS`` only (``jaxtrack.model.dynamics``), so a
    tuning or fit that does not vary them makes it once, outside the gradient: the gradient's
    program then neither traces nor compiles the track's derivatives.
    """
    if settings.adaptive:
        return None
    model = jt.Model(vehicle, track, speed, jnp.zeros(()), None)
    return table_for(model, track.length / speed, n_save, settings.substeps or 1)


def closed_loop_abscissa(vehicle, controller, speed):
    """Spectral abscissa [1/s] of the linearised closed loop at ``speed``.

    Largest real part of the eigenvalues of ``A - B K`` of the full 20-state linearisation
    (:func:`jaxtrack.linearize`; with the actuator lag, of the 24-state model with
    ``tau du/dt = -K x - u``), by ``jnp.linalg.eigvals`` (CPU). Differentiable where the
    rightmost eigenvalue is simple (a complex pair shares one real part).
    """
    return jnp.max(jnp.linalg.eigvals(closed_loop_matrix(vehicle, controller, speed)).real)


def closed_loop_matrix(vehicle, controller, speed):
    """``A - B K`` of the full linearisation at ``speed`` (24 states with the actuator lag;
    plant and controller states for an observer-based controller,
    :func:`jaxtrack.observer_closed_loop`)."""
    if hasattr(controller, "rates"):
        return jt.observer_closed_loop(vehicle, controller, speed)
    ss = jt.linearize(vehicle, speed)
    K = ss.full_gain(controller.K)
    if controller.lag:
        tau = controller.tau
        return jnp.block([[ss.A, ss.B], [-K / tau, -jnp.eye(4) / tau]])
    return ss.A - ss.B @ K


__all__ = ["METRICS", "INDEX", "PEAKS", "FORCE_PEAKS", "metric_name", "parse_weights",
           "smooth_max", "smooth_abs_max", "main_curve_direction", "Rollout", "rollout_metrics",
           "rollout_table",
           "closed_loop_abscissa", "closed_loop_matrix"]
