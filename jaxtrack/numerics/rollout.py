"""The one rollout: every simulation, sweep member, tuning objective and study runs through it.

``rollout(model, t1, n_save, settings)`` integrates a :class:`~jaxtrack.Model` from rest (or
``y0``) over ``[0, t1]`` and returns a :class:`Rollout`: the save times, the states, whatever
``observe`` extracts from the loads at each save time (by default the :class:`~jaxtrack.Loads`
and the felt lateral acceleration), a success flag, the step count and an error estimate in
newtons. It is pure and jit/vmap/grad friendly; it never raises on values (a failed run has
``ok`` False). This module is the only caller of ``diffrax.diffeqsolve`` in jaxtrack.

Integrators (``SolverSettings.solver``, chosen here and nowhere else):

* ``"exponential"`` (default): the linear part of the model taken exactly, the track's forcing
  convolved exactly as a piecewise cubic with its breaks removed analytically, the small
  remainder by exponential Adams-Bashforth 2, on a fixed grid of ``substeps`` steps per save
  interval (:mod:`jaxtrack.numerics.exponential`; docs/model.md, "Numerics").
* ``"tsit5"``, ``"dopri8"``, ``"kvaerno5"``, ``"kvaerno3"``: diffrax's adaptive solvers, the
  reference, with step-size control on ``rtol``/``atol``.

Accuracy in physical units: ``SolverSettings.guide_force_tol`` [N] (default 0.01 N) is the
error the user accepts on the guide-spring forces. :func:`rollout_to_tolerance` runs the
exponential integrator on the ladder ``substeps = 1, 2, 4, ...`` until its error estimate is
within the tolerance (and the run succeeded), and falls back to the adaptive reference with
tolerances derived from it otherwise.
"""

from __future__ import annotations

import math
from typing import Any

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxtrack.model.dynamics import (  # noqa: F401  (READING_FIELDS: for tuning)
    READING_FIELDS,
    Model,
    outputs,
    reading_offsets,
    track_sample,
    vector_field,
)
from jaxtrack.numerics import exponential, xla

ADAPTIVE = {
    "tsit5": diffrax.Tsit5,
    "dopri8": diffrax.Dopri8,
    "kvaerno5": diffrax.Kvaerno5,
    "kvaerno3": diffrax.Kvaerno3,
}
SOLVERS = ("exponential", *ADAPTIVE)
IMPLICIT = ("kvaerno5", "kvaerno3")
ADJOINTS = {
    "recursive": diffrax.RecursiveCheckpointAdjoint,
    "forward": diffrax.ForwardMode,
    "direct": diffrax.DirectAdjoint,
}
#: The ladder accepts a run whose error estimate is within guide_force_tol / SAFETY.
SAFETY = 2.0
#: Adaptive tolerances per newton of ``guide_force_tol`` (measured in tests/test_rollout.py:
#: Tsit5 at these tolerances keeps the guide forces within the requested error on the paper
#: run, passive and active, and on stop-contact, saturation and contact-loss runs).
RTOL_PER_N = 1e-6
ATOL_PER_N = 1e-9  # [m per N]


class SolverSettings(eqx.Module):
    """How a rollout is integrated (static: changing a setting recompiles).

    Attributes:
        solver: ``"exponential"`` (default) or an adaptive diffrax solver: ``"tsit5"``,
            ``"dopri8"``, ``"kvaerno5"``, ``"kvaerno3"``.
        guide_force_tol: accepted error of the guide-spring forces [N] (default 0.01 N).
        substeps: exponential integrator: steps per save interval; None (default): the
            smallest of 1, 2, 4, ... that meets ``guide_force_tol`` (:func:`rollout_to_tolerance`).
        max_substeps: the top of that ladder; beyond it the adaptive reference takes over.
        rtol, atol: adaptive solvers: tolerances of the PID step-size controller (atol in state
            units: m, m/s, rad, rad/s); None: ``RTOL_PER_N * guide_force_tol`` and
            ``ATOL_PER_N * guide_force_tol``.
        max_steps: adaptive solvers: step limit of one solve.
        dtmax: adaptive solvers: largest step [s]; None: 3 ms for the explicit ones (Tsit5's
            stability interval is about [-3.5, 0] and the fastest eigenvalue of the linearised
            model is about -1040 1/s: at most 3.4 ms), 50 ms for the implicit ones.
        adjoint: adaptive solvers: how diffrax differentiates the solve: ``"recursive"``
            (reverse mode with checkpoints, default), ``"direct"``, or ``"forward"`` (forward
            mode, for ``jax.jvp``/``jax.jacfwd``). The exponential integrator is a
            ``lax.scan`` and supports both modes as it is.
        max_squarings: exponential integrator: squarings available to the matrix
            phi-functions (a member stiffer than ``0.5 * 2**max_squarings`` per step fails and
            is retried with more substeps).
    """

    solver: str = eqx.field(static=True, default="exponential")
    guide_force_tol: float = eqx.field(static=True, default=0.01)
    substeps: int | None = eqx.field(static=True, default=None)
    max_substeps: int = eqx.field(static=True, default=16)
    rtol: float | None = eqx.field(static=True, default=None)
    atol: float | None = eqx.field(static=True, default=None)
    max_steps: int = eqx.field(static=True, default=200_000)
    dtmax: float | None = eqx.field(static=True, default=None)
    adjoint: str = eqx.field(static=True, default="recursive")
    max_squarings: int = eqx.field(static=True, default=8)

    def __check_init__(self) -> None:
        if self.solver not in SOLVERS:
            raise ValueError(f"SolverSettings.solver = {self.solver!r}: must be one of "
                             f"{', '.join(SOLVERS)}")
        if self.adjoint not in ADJOINTS:
            raise ValueError(f"SolverSettings.adjoint = {self.adjoint!r}: must be one of "
                             f"{', '.join(ADJOINTS)}")
        if not (self.guide_force_tol > 0 and math.isfinite(self.guide_force_tol)):
            raise ValueError(f"SolverSettings.guide_force_tol = {self.guide_force_tol} N must be "
                             "positive and finite")
        for name, unit in (("rtol", "(relative)"), ("atol", "(m, m/s, rad, rad/s)"),
                           ("dtmax", "s")):
            v = getattr(self, name)
            if v is not None and not (v > 0 and math.isfinite(v)):
                raise ValueError(f"SolverSettings.{name} = {v} {unit} must be positive and finite")
        if self.rtol is not None and not self.rtol < 1:
            raise ValueError(f"SolverSettings.rtol = {self.rtol} must be below 1 (relative)")
        for name in ("substeps", "max_substeps", "max_steps", "max_squarings"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, int | np.integer) and v >= 1):
                raise ValueError(f"SolverSettings.{name} = {v!r} must be a positive integer")
        if self.solver == "exponential" and (self.rtol is not None or self.atol is not None):
            raise ValueError("SolverSettings: rtol/atol apply to the adaptive solvers; the "
                             "exponential integrator takes guide_force_tol [N] (or substeps)")

    @property
    def adaptive(self) -> bool:
        return self.solver in ADAPTIVE

    @property
    def tolerances(self) -> tuple[float, float]:
        """``(rtol, atol)`` of the adaptive solvers."""
        rtol = self.rtol if self.rtol is not None else min(1e-3, RTOL_PER_N * self.guide_force_tol)
        atol = self.atol if self.atol is not None else ATOL_PER_N * self.guide_force_tol
        return rtol, atol

    @property
    def max_step(self) -> float:
        """The step cap of the adaptive solvers [s] (see ``dtmax``)."""
        if self.dtmax is not None:
            return self.dtmax
        return 0.05 if self.solver in IMPLICIT else 0.003

    def reference(self) -> SolverSettings:
        """The adaptive settings that back up this one (same tolerance in newtons)."""
        if self.adaptive:
            return self
        return SolverSettings("tsit5", self.guide_force_tol, max_steps=self.max_steps,
                              dtmax=self.dtmax, adjoint=self.adjoint)


class Rollout(eqx.Module):
    """The result of :func:`rollout`.

    Attributes:
        ts: save times [s], (n_save,).
        ys: states at the save times, (n_save, n_states), in the order of ``STATE_NAMES``.
        observed: ``observe(loads, lat_accel, y)`` at each save time (leading axis n_save); by
            default ``(Loads, lat_accel)``.
        ok: the run succeeded: solver success and finite states (bool).
        num_steps: integration steps taken.
        error_estimate: estimated error of the guide-spring forces [N] (exponential
            integrator; NaN for the adaptive solvers, whose control is on rtol/atol).
        nonlinear_steps: exponential integrator: steps taken with a tire out of contact, a
            spring on its stop or an actuator saturated (0 for the adaptive solvers).
        result: diffrax's result code for the adaptive solvers (0: success), else 0.
        linear_part: exponential integrator: the linear part ``A`` it took exactly, (n_states,
            n_states): the model with its controller linearised at rest on straight level
            track with every guiding tire in contact (the closed-loop matrix; its eigenvalues
            are the closed loop's at ``model.speed``); ``None`` for the adaptive solvers.
    """

    ts: Any
    ys: Any
    observed: Any
    ok: Any
    num_steps: Any
    error_estimate: Any
    nonlinear_steps: Any
    result: Any
    linear_part: Any = None


def default_observe(L, a, y):
    """Save the loads and the felt lateral acceleration."""
    return L, a


def jump_times(model: Model):
    """Times [s] at which the track inputs at the C.G. are not smooth (``track.breaks()``),
    under ``stop_gradient``: step placement is not part of the solution's derivative."""
    return jax.lax.stop_gradient((breaks_of(model.track) - model.s0) / model.speed)


def breaks_of(track):
    """The track's break stations [m] (empty for a track without ``breaks``)."""
    if hasattr(track, "breaks"):
        return jnp.asarray(track.breaks(), float)
    return jnp.zeros((0,), float)


def break_stations(track, vehicle):
    """C.G. stations [m] at which some station the model reads crosses a break of the track:
    the C.G. itself and every quadrature node of the rail offsets (``reading_offsets``)."""
    return jnp.ravel(breaks_of(track)[:, None] - reading_offsets(vehicle)[None, :])


def table_for(model: Model, t1, n_save: int, substeps: int) -> exponential.Table:
    """The track tabulated on the exponential integrator's grid for ``model``."""
    n_int = (n_save - 1) * substeps
    t_k = (jnp.arange(n_int + 3) - 1.0) * (t1 / n_int)
    return exponential.tabulate(lambda s: track_sample(model.track, s, model.vehicle),
                                model.s0 + model.speed * t_k,
                                break_stations(model.track, model.vehicle))


def rollout(model: Model, t1, n_save: int, settings: SolverSettings | None = None, *,
            substeps: int | None = None, observe=default_observe, y0=None,
            table: exponential.Table | None = None) -> Rollout:
    """Integrate ``model`` over ``[0, t1]`` [s] and observe it at ``n_save`` equal intervals.

    Args:
        model: :class:`~jaxtrack.Model` (vehicle, track, speed, s0, controller).
        t1: duration [s] (may be traced).
        n_save: number of save times, >= 2 (static).
        settings: :class:`SolverSettings`.
        substeps: exponential integrator: steps per save interval (static); default
            ``settings.substeps`` or 1.
        observe: ``observe(loads, lat_accel, y) -> pytree`` saved at each save time (static).
        y0: initial state (default rest).
        table: the track pre-tabulated on the grid (:func:`table_for`), e.g. shared by a batch
            whose members read the same stations; default: tabulated here.

    Returns:
        A :class:`Rollout`. Never raises on values.
    """
    settings = settings or SolverSettings()
    if settings.adaptive:
        return _adaptive(model, t1, n_save, settings, observe, y0)
    sub = substeps or settings.substeps or 1
    if table is None:
        table = table_for(model, t1, n_save, sub)
    r = exponential.integrate(model, t1, n_save, sub, table, observe, y0,
                              settings.max_squarings)
    ts = jnp.linspace(0.0, 1.0, n_save) * t1
    return Rollout(ts, r.ys, r.observed, r.ok, jnp.asarray((n_save - 1) * sub),
                   r.error_estimate, r.nonlinear_steps, jnp.zeros((), int), r.linear_part)


def _adaptive(model, t1, n_save, settings, observe, y0):
    if y0 is None:
        y0 = jnp.zeros(model.n_states)
    ts = jnp.linspace(0.0, 1.0, n_save) * t1
    rtol, atol = settings.tolerances
    pid = diffrax.PIDController(rtol=rtol, atol=atol, dtmax=settings.max_step)
    # The track inputs are only piecewise smooth: stepping exactly onto their breaks keeps the
    # error estimate meaningful (without it Kvaerno5's step size collapses at the first one).
    jumps = jump_times(model)  # (diffrax refuses an empty jump_ts: a track without breaks)
    controller = diffrax.ClipStepSizeController(pid, jump_ts=jumps if jumps.size else None)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field), ADAPTIVE[settings.solver](), t0=0.0, t1=t1, dt0=1e-3,
        y0=y0, args=model, saveat=diffrax.SaveAt(ts=ts), stepsize_controller=controller,
        max_steps=settings.max_steps, throw=False, adjoint=ADJOINTS[settings.adjoint]())
    ok = (sol.result == diffrax.RESULTS.successful) & jnp.all(jnp.isfinite(sol.ys))
    ys = sol.ys  # after a failure diffrax fills inf: with ok False, never taken as numbers
    observed = jax.vmap(lambda t, y: observe(*outputs(t, y, model), y))(ts, ys)
    code = jnp.asarray(sol.result._value, int)  # noqa: SLF001  (diffrax's enumeration value)
    return Rollout(ts, ys, observed, ok, sol.stats["num_accepted_steps"],
                   jnp.full((), jnp.nan), jnp.zeros((), int), code)


_rollout_jit = xla.filter_jit(rollout)


def ladder(settings: SolverSettings) -> list[int]:
    """The substep counts tried for ``settings`` (1, 2, 4, ... up to ``max_substeps``)."""
    if settings.substeps is not None:
        return [settings.substeps]
    out, k = [], 1
    while k <= settings.max_substeps:
        out.append(k)
        k *= 2
    return out


def reachable(est_before, est, substeps: int, top: int, tol: float):
    """Whether halving the step from ``substeps`` up to ``top`` can bring the estimate ``est``
    within ``tol / SAFETY``, at the rate observed from ``est_before`` (at half the substeps).

    Outside the linear regime (a tire off the rail, a spring on its stop, a saturated actuator)
    the remainder is not smooth and the rate falls to first order: such runs go to the
    adaptive reference after two rungs instead of climbing to the top (works on arrays too).
    """
    rate = np.maximum(np.asarray(est_before) / np.maximum(np.asarray(est), 1e-300), 1.0)
    halvings = np.log2(top / substeps)
    return SAFETY * np.asarray(est) / rate**halvings <= tol


def rollout_to_tolerance(model: Model, t1, n_save: int, settings: SolverSettings | None = None,
                         *, observe=default_observe, y0=None) -> tuple[Rollout, dict]:
    """:func:`rollout` held to ``settings.guide_force_tol`` (eager: decides on values).

    The exponential integrator with 1, 2, 4, ... substeps until a successful run's error
    estimate (times ``SAFETY``) is within the tolerance (on a track with irregular rails, the
    larger of the estimate and the guide-force difference to the rung below); a failed run,
    or the top of the ladder, hands over to the adaptive reference (``settings.reference()``).
    Returns the rollout and a record of the attempts (substeps, estimate, ok) and the choice.
    """
    settings = settings or SolverSettings()
    tried = []
    # Irregular rails: the estimate has been seen to miss the error of a coarse rung
    # (benchmarks/ride.py: 2.2 N estimated, 17.8 N true at one substep), so a rung is also
    # held to its guide-force difference from the rung below (in the asymptotic regime an
    # upper bound of its error for any scheme of order >= 1); tests/test_rails.py checks the
    # accepted run against Dopri8.
    cross = hasattr(model.track, "rail_irregularity") and observe is default_observe
    if not settings.adaptive:
        rungs = ladder(settings)
        cross = cross and len(rungs) > 1  # substeps fixed by the user: the estimate decides
        previous = None
        # The rung's program reads max_squarings alone (its substeps are passed): settings that
        # differ in a tolerance or the ladder share one compiled program per rung.
        rung_settings = SolverSettings(max_squarings=settings.max_squarings)
        for i, sub in enumerate(rungs):
            r = _rollout_jit(model, t1, n_save, rung_settings, substeps=sub, observe=observe,
                             y0=y0)
            est, ok = float(r.error_estimate), bool(r.ok)
            tried.append({"substeps": sub, "error_estimate_N": est, "ok": ok,
                          "nonlinear_steps": int(r.nonlinear_steps)})
            if cross:
                F = np.asarray(r.observed[0].spring_force)
                diff = (float(np.max(np.abs(F - previous))) if previous is not None
                        else math.inf)
                tried[-1]["difference_to_previous_rung_N"] = diff
                previous = F
            accept = max(est, diff) if cross else est
            if ok and SAFETY * accept <= settings.guide_force_tol:
                return r, {"solver": "exponential", "substeps": sub, "attempts": tried}
            if not ok:  # a failed run (non-finite state, stiffer than the squaring budget)
                break  # goes to the adaptive reference, which names its failure
            if i and not reachable(tried[-2]["error_estimate_N"], est, sub, rungs[-1],
                                   settings.guide_force_tol):
                break  # the observed convergence cannot reach the tolerance on the ladder
    ref = settings.reference()
    r = _rollout_jit(model, t1, n_save, ref, observe=observe, y0=y0)
    return r, {"solver": ref.solver, "substeps": None, "attempts": tried,
               "rtol": ref.tolerances[0], "atol": ref.tolerances[1]}


__all__ = ["SolverSettings", "Rollout", "rollout", "rollout_to_tolerance", "table_for",
           "jump_times", "default_observe"]
