"""Gradient-based tuning of the guidance: any optax optimiser over the gain and the vehicle.

Decision variables (``vary``: ``"K"`` and/or any physical :class:`jaxtrack.VehicleParams`
field by name, :func:`tuning.fields.tunable_fields`):

* ``K``: the feedback gain, (4, 4) on the body states or (4, 20) on all plant states
  (``feedback="body"`` / ``"full"``), started from the LQR gain of the printed weights at the
  design speed, from zero, from the paper's printed gain, or from a given matrix. It is
  optimised as ``K = K_0 + z * c``, ``c`` the column RMS of the LQR gain (N/m, N s/m, N/rad,
  N s/rad), so that one unit of ``z`` is the LQR's own size in every column.
* any physical field (``K_g``, ``C_g``, ``F_p``, ``m_e``, ``K_alpha``, ...), in its unit from
  :data:`jaxtrack.FIELDS`, kept inside its bounds (``Field.bounds``, or ``bounds=``) by
  ``x = lo + (hi - lo) sigmoid(z)`` (:class:`tuning.fields.FieldMap`). A numerical field
  (``contact_width``, ``stop_width``) or ``g`` is refused by name.

Every tunable field stays in the parameter vector, the unvaried ones with a zero mask, so every
choice of ``vary`` shares one compiled function (reverse mode costs the same whatever the mask;
forward mode would pay one tangent per tunable field). Each step evaluates every speed of the
objective in one vmapped ``value_and_grad``; a speed whose solve failed costs ``FAIL_COST``
and its gradient is discarded (a failed solve can leave NaN in its gradient however its cost is
masked), so one bad candidate cannot end a run; ``on_failure="revert"`` additionally returns to
the best point so far when any speed failed. The result is the best point (lowest objective
with every speed successful), its exact report, and the history of every step.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

import jaxtrack as jt
from jaxtrack.numerics.xla import filter_jit

from .fields import FieldMap, check_fields, tunable_fields, values_of
from .objectives import FAIL_COST, Objective, aggregate_costs, report, speed_cost, speed_table
from .result import Design, TuneResult, speed_cost_key

K_STARTS = ("lqr", "zero", "paper")
FEEDBACKS = ("body", "full")


class Parametrization(eqx.Module):
    """The map from unconstrained parameters ``z = {"K", "phys"}`` to a :class:`Design`."""

    K_start: Any  # (4, n) [N per state unit]
    K_scale: Any  # (4, n) scale of each gain entry [N per state unit]
    mask_K: Any  # 1.0 if K is varied
    fields: FieldMap  # every tunable field, the varied ones by its mask

    def decode(self, z) -> Design:
        K = self.K_start + self.mask_K * z["K"] * self.K_scale
        return Design(K, self.fields.values(z["phys"]))

    def encode(self, d: Design):
        return {"K": (jnp.asarray(d.K) - self.K_start) / self.K_scale,
                "phys": self.fields.encode(d.phys)}


class Problem(eqx.Module):
    """Everything one tuning step needs, as one pytree (traced, so one compile serves all)."""

    param: Parametrization
    objective: Objective
    vehicle: Any  # base jaxtrack.VehicleParams
    template: Any  # jaxtrack.Controller: u_max, tau, lag of the tuned controller


def _member(z, speed, table, problem: Problem):
    d = problem.param.decode(z)
    sc = speed_cost(problem.objective, d.vehicle(problem.vehicle),
                    d.controller(problem.template), speed, table=table)
    return sc.cost, sc


def _tables(z, problem: Problem):
    """The track table of every speed's rollout, made outside the differentiated function
    when the varied fields leave the stations the model reads unmoved (else ``None``: each
    rollout tabulates inside, and the gradient follows the table). Tracing the track's
    evaluation once instead of through the gradient's linearisation shortened the tuning
    gradient's tracing by 29 % (6.30 -> 4.45-4.51 s, benchmarks/gradient_compile.py)."""
    if problem.param.fields.moves_readings:
        return None
    vehicle = problem.param.decode(jax.lax.stop_gradient(z)).vehicle(problem.vehicle)
    return jax.vmap(lambda v: speed_table(problem.objective, vehicle, v))(
        problem.objective.speeds)


@filter_jit
def track_tables(z, problem: Problem):
    """The track tables of ``problem``'s speeds (``None`` when the field map
    ``moves_readings``: each rollout then tabulates inside the gradient). They depend on the
    speeds, the track and the reading fields only, so one serves a whole tuning run."""
    return _tables(z, problem)


def value_and_grad(z, problem: Problem, tables=None):
    """Objective, sanitised gradient and per-speed :class:`SpeedCost` at ``z``.

    One vmapped ``value_and_grad`` over the speeds; each speed's gradient is kept only if its
    rollout succeeded and the gradient is finite (else zero, with cost ``FAIL_COST``), then
    combined by the chain rule of the aggregation (mean weights or soft-max weights).

    ``tables``: :func:`track_tables` of ``(z, problem)``, made here (a program of its own) when
    ``None``; pass them to reuse them over a run (:func:`tune` does). The track's evaluation
    thus stays out of the gradient's program, whose tracing and XLA compilation it lengthened
    by a third (benchmarks/gradient_compile.py; docs/sweeps.md, "Compile options").
    """
    if tables is None and not problem.param.fields.moves_readings:
        tables = track_tables(z, problem)
    return _value_and_grad(z, problem, tables)


@filter_jit
def _value_and_grad(z, problem: Problem, tables):
    if tables is None:  # the field map moves the stations read: tabulate inside
        tables = _tables(z, problem)
    (c, sc), g = jax.vmap(jax.value_and_grad(_member, has_aux=True),
                          in_axes=(None, 0, 0, None))(
        z, problem.objective.speeds, tables, problem)
    finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(x.reshape(x.shape[0], -1)), axis=1)
                                for x in jax.tree_util.tree_leaves(g)]), axis=0)
    good = sc.rollout.ok & finite & jnp.isfinite(c)
    c = jnp.where(good, c, FAIL_COST)
    g = jax.tree_util.tree_map(
        lambda x: jnp.where(good.reshape((-1,) + (1,) * (x.ndim - 1)), x, 0.0), g)
    value, w = aggregate_costs(problem.objective, c)
    grad = jax.tree_util.tree_map(lambda x: jnp.tensordot(w, x, axes=1), g)
    sc = sc._replace(cost=c, rollout=sc.rollout._replace(ok=good))
    return value, grad, sc


def objective_value(z, problem: Problem, adjoint=None, tables=None):
    """The plain (unsanitised) objective at ``z``, for ``jax.grad`` and ``jax.jvp``.

    With the exponential integrator (the default) both modes work as they are. With adaptive
    settings the objective's ``SolverSettings.adjoint`` decides (reverse mode by default);
    ``adjoint="forward"`` overrides it for ``jax.jvp`` (``"recursive"``, ``"direct"``: reverse).
    ``tables``: :func:`track_tables` of ``(z, problem)`` (default: made here).
    """
    def member(v, table):
        d = problem.param.decode(z)
        return speed_cost(problem.objective, d.vehicle(problem.vehicle),
                          d.controller(problem.template), v, adjoint, table).cost

    if tables is None:
        tables = _tables(z, problem)
    costs = jax.vmap(member)(problem.objective.speeds, tables)
    return aggregate_costs(problem.objective, costs)[0]


@jax.custom_vjp
def loss(z, problem: Problem, tables=None):
    """The objective as a differentiable function whose gradient is :func:`value_and_grad`'s
    sanitised one (for optimisers that differentiate a value function, e.g. L-BFGS)."""
    return value_and_grad(z, problem, tables)[0]


def _loss_fwd(z, problem, tables):
    value, grad, _ = value_and_grad(z, problem, tables)
    return value, (grad, problem, tables)


def _loss_bwd(res, ct):
    grad, problem, tables = res
    return (jax.tree_util.tree_map(lambda g: ct * g, grad),
            jax.tree_util.tree_map(jnp.zeros_like, problem),
            jax.tree_util.tree_map(jnp.zeros_like, tables))


loss.defvjp(_loss_fwd, _loss_bwd)


@filter_jit
def _update(optimizer, grad, state, z, value, problem, shrink, tables=None):
    updates, state = optimizer.update(grad, state, z, value=value, grad=grad,
                                      value_fn=lambda x: loss(x, problem, tables))
    updates = jax.tree_util.tree_map(lambda u: shrink * u, updates)
    return optax.apply_updates(z, updates), state


OPTIMIZERS = ("adam", "lbfgs")
# One instance: the optimiser is a static argument of the compiled update, and L-BFGS's update
# holds the line search's gradient evaluations, so a new instance per run would recompile them.
_LBFGS = optax.lbfgs()


def default_optimizer(steps: int, learning_rate: float = 0.05) -> optax.GradientTransformation:
    """Adam with a cosine decay of the step size to 10 % over ``steps``."""
    return optax.adam(optax.cosine_decay_schedule(learning_rate, max(steps, 1), alpha=0.1))


def _optimizer(optimizer, steps: int, learning_rate: float):
    """``(transformation, name)`` from an optax transformation or a name of OPTIMIZERS."""
    if optimizer == "adam":
        return (default_optimizer(steps, learning_rate),
                f"adam(cosine decay {learning_rate:g} -> {0.1 * learning_rate:g})")
    if optimizer is None or optimizer == "lbfgs":
        return _LBFGS, "lbfgs(zoom line search)"
    if isinstance(optimizer, str):
        raise ValueError(f"optimizer must be one of {OPTIMIZERS} or an optax transformation, "
                         f"got {optimizer!r}")
    return optimizer, type(optimizer).__name__


def initial_gain(vehicle, start, *, feedback: str = "body", design_speed: float = 20.0):
    """The starting gain ``K`` (4, 4 or 4, 20) and the LQR gain that sets the column scales.

    ``start``: ``"lqr"`` (printed Q, R on the condensed body model, or the full model with
    the printed Q on its body states for ``feedback="full"``, at ``design_speed``), ``"zero"``,
    ``"paper"`` (the printed K, positions-first reading; body feedback only), or a matrix.
    """
    if feedback not in FEEDBACKS:
        raise ValueError(f"feedback must be one of {FEEDBACKS}, got {feedback!r}")
    n = 4 if feedback == "body" else 20
    K_lqr = np.asarray(jt.lqr_controller(vehicle, design_speed,
                                         model="body" if n == 4 else "full").K)
    if isinstance(start, str):
        if start == "lqr":
            K0 = K_lqr
        elif start == "zero":
            K0 = np.zeros((4, n))
        elif start == "paper":
            if n != 4:
                raise ValueError("the printed gain acts on the body states: use feedback='body'")
            K0 = np.asarray(jt.paper_gain())
        else:
            raise ValueError(f"K start must be one of {K_STARTS} or a matrix, got {start!r}")
    else:
        K0 = np.asarray(start, dtype=float)
        if K0.shape != (4, n):
            raise ValueError(f"the starting gain must have shape (4, {n}) for feedback="
                             f"{feedback!r}, got {K0.shape}")
    return K0, K_lqr


SCALINGS = ("column", "entry")


def gain_scale(K_lqr, scaling: str = "column") -> np.ndarray:
    """The (4, n) scale of each gain entry: one unit of ``z`` is this much gain.

    ``"column"``: the column RMS of ``K_lqr`` (the same for the four actuators); ``"entry"``:
    each entry's own magnitude in ``K_lqr``, at least 10 % of its column RMS (so a small
    entry is not frozen), which makes ``z`` a relative change of the gain.
    """
    if scaling not in SCALINGS:
        raise ValueError(f"scaling must be one of {SCALINGS}, got {scaling!r}")
    K_lqr = np.asarray(K_lqr, dtype=float)
    c = np.sqrt(np.mean(K_lqr**2, axis=0))
    c = np.where(c > 1e-9 * c.max(), c, c.max())
    if scaling == "column":
        return np.broadcast_to(c, K_lqr.shape).copy()
    return np.maximum(np.abs(K_lqr), 0.1 * c)


def check_vary(vary) -> tuple[str, ...]:
    """``vary`` as a tuple: ``"K"`` and/or tunable field names (a ``ValueError`` names any
    other and lists the allowed ones)."""
    return check_fields(vary, extra=("K",), what="vary")


def make_problem(objective: Objective, vehicle, *, vary=("K",), K0=None, K_scale=None,
                 bounds=None, u_max: float = math.inf, tau: float = 0.0, template=None):
    """The :class:`Problem` and starting ``z`` for a design started at ``vehicle`` and ``K0``.

    ``K_scale`` (4, n), or (n,) per column, sets the gain's scales (default: the column RMS of
    ``K0``, or 1e5 where that is zero). ``template``: a controller with its own states
    (:class:`jaxtrack.ObserverController`) whose gain ``K`` is tuned, its observer fixed
    (default: a :class:`jaxtrack.Controller` with ``u_max`` and ``tau``).
    """
    vary = check_vary(vary)
    K0 = np.zeros((4, 4)) if K0 is None else np.asarray(K0, dtype=float)
    if K_scale is None:
        K_scale = gain_scale(K0) if np.any(K0) else np.full(K0.shape[1], 1e5)
    K_scale = np.broadcast_to(np.asarray(K_scale, dtype=float), K0.shape)
    fields = FieldMap.create(vehicle, vary, bounds=bounds)
    f = lambda x: jnp.asarray(x, dtype=float)
    param = Parametrization(f(K0), f(K_scale), f(1.0 if "K" in vary else 0.0), fields)
    if template is None:
        template = jt.Controller(K0, u_max=u_max, tau=tau, lag=bool(tau != 0))  # tau < 0: error
    else:
        template = template.with_gain(K0)
    z0 = param.encode(Design(f(K0), f(values_of(vehicle))))
    return Problem(param, objective, vehicle, template), z0


def _row(step, value, grad, sc, design: Design, vary, elapsed, objective) -> dict[str, Any]:
    ok = np.asarray(sc.rollout.ok)
    mce = np.where(ok, np.asarray(sc.metrics_cost_exact), np.inf)
    ex = np.asarray(sc.rollout.exact)
    from .objectives import INDEX

    row = dict(step=step, objective=float(value),
               objective_exact=float(mce.max() if objective.aggregate == "max" else mce.mean()),
               grad_norm=float(optax.tree.norm(grad)),
               penalty=float(np.max(np.asarray(sc.penalty_actuator + sc.penalty_guide_force
                                               + sc.penalty_stability))),
               max_abscissa_1_s=float(np.max(np.asarray(sc.abscissa))),
               actuator_force_peak_N=float(ex[:, INDEX["actuator_force_peak_N"]].max()),
               guide_force_peak_N=float(ex[:, INDEX["guide_force_peak_N"]].max()),
               n_failed=int((~ok).sum()), time_s=float(elapsed))
    row.update({speed_cost_key(v): float(c) for v, c in zip(
        np.asarray(objective.speeds), np.asarray(sc.cost), strict=True)})
    if "K" in vary:
        K = np.asarray(design.K)
        row.update({f"K_{i}_{j}": float(K[i, j]) for i in range(K.shape[0])
                    for j in range(K.shape[1])})
    for n in vary:
        if n != "K":
            row[n] = design.value(n)
    return row


def tune(objective: Objective, *, vary=("K",), vehicle=None, K0="lqr", feedback: str = "body",
         design_speed: float = 20.0, bounds: dict | None = None, optimizer=None,
         learning_rate: float = 0.05, steps: int = 50, log_every: int = 10,
         out: str | Path | None = None, normalize: bool = True, u_max: float = math.inf,
         tau: float = 0.0, on_failure: str = "revert", log=None,
         scaling: str = "column", template=None) -> TuneResult:
    """Minimise ``objective`` over the decision variables ``vary`` with an optax optimiser.

    Args:
        objective: a :class:`tuning.Objective` (speeds, track, weights, limits).
        vary: ``"K"`` and/or physical :class:`jaxtrack.VehicleParams` fields by name (a
            tuple, or ``"K,K_g,m_e"``; :func:`tuning.fields.tunable_fields` lists them).
        vehicle: the base :class:`jaxtrack.VehicleParams` (default: the paper's).
        K0: starting gain: ``"lqr"``, ``"zero"``, ``"paper"`` or a (4, n) matrix; also the
            gain of a run that does not vary K (use ``"zero"`` for a passive run).
        feedback: ``"body"`` (K 4x4 on the body states) or ``"full"`` (4x20).
        design_speed: speed of the LQR design [m/s] (start and column scales).
        bounds: ``{"K_g": (lo, hi), ...}`` [each field's unit] overriding the defaults of
            :data:`jaxtrack.FIELDS` (``Field.bounds``).
        optimizer: any optax ``GradientTransformation``, or ``"lbfgs"`` (the default:
            ``optax.lbfgs()`` with its zoom line search, which differentiates :func:`loss`,
            i.e. reuses the sanitised gradient) or ``"adam"`` (:func:`default_optimizer`).
            L-BFGS is the default because it converges in far fewer steps: on the CLI's
            default problem (docs/tuning.md, "Convergence") 4 steps (14 gradient
            evaluations) to 90 % of the final improvement, against 70 for Adam at 0.05 and
            25 at 0.2; its compiled update holds the line search's own gradient, one more
            compilation of the rollout's gradient than Adam.
        learning_rate: of Adam (``optimizer="adam"``).
        steps: optimiser steps (one vmapped gradient over the speeds each, plus the line
            search's evaluations for L-BFGS).
        log_every: print a progress line to ``log`` every this many steps (0: never).
        out: directory to save the history and the result to (see :meth:`TuneResult.save`).
        normalize: set the objective's scales and temperatures at the starting design
            (:meth:`Objective.normalized`), so the starting objective is about ``sum w``.
        u_max: hard actuator saturation of the tuned controller [N] (inf: none; the
            objective's ``u_limit`` is the smooth penalty).
        tau: actuator time constant [s] (0: no lag; > 0 adds the lag; negative or
            NaN is refused).
        on_failure: ``"revert"`` (when any speed fails: return to the best point, restart the
            optimiser's state and halve its steps from then on) or ``"continue"``.
        log: stream for the progress lines (default: ``sys.stderr`` at the time of the call).
        scaling: the gain's variable scaling, ``"column"`` or ``"entry"`` (:func:`gain_scale`).
        template: an observer-based controller (:class:`jaxtrack.ObserverController`, e.g.
            :func:`jaxtrack.lqg_controller`) whose gain is tuned (``K0`` a (4, n_z) matrix with
            ``feedback="full"`` for the LQG's 20 estimated states); its observer is fixed and
            the gradient runs through the observer and the plant in the rollout.

    Returns:
        A :class:`TuneResult` with the best design (lowest objective, every speed solved).
    """
    if on_failure not in ("revert", "continue"):
        raise ValueError(f"on_failure must be 'revert' or 'continue', got {on_failure!r}")
    if steps < 0:
        raise ValueError(f"steps = {steps} must be >= 0")
    vary = check_vary(vary)
    log = sys.stderr if log is None else log
    vehicle = jt.VehicleParams.paper() if vehicle is None else vehicle
    K_start, K_lqr = initial_gain(vehicle, K0, feedback=feedback, design_speed=design_speed)
    problem, z = make_problem(objective, vehicle, vary=vary, K0=K_start,
                              K_scale=gain_scale(K_lqr, scaling), bounds=bounds, u_max=u_max,
                              tau=tau, template=template)
    t_start = time.perf_counter()
    tab = track_tables(z, problem)  # once per run: the speeds, track and reading fields stay put
    value, grad, sc = value_and_grad(z, problem, tab)
    if normalize:
        problem = eqx.tree_at(lambda p: p.objective, problem, problem.objective.normalized_from(
            sc.rollout, float(vehicle.F_p)))
        value, grad, sc = value_and_grad(z, problem, tab)
    objective = problem.objective
    if not bool(np.all(np.asarray(sc.rollout.ok))):
        raise ValueError("the starting design fails at speeds "
                         f"{np.asarray(objective.speeds)[~np.asarray(sc.rollout.ok)]} m/s")
    d0 = problem.param.decode(z)
    initial = report(objective, d0.vehicle(vehicle), d0.controller(problem.template), sc)
    optimizer, optimizer_name = _optimizer(optimizer, steps, learning_rate)
    state = optimizer.init(z)
    history, best, shrink = [], (float(value), z, sc), 1.0
    evaluations = 1  # gradient evaluations of the optimisation so far (line searches included)
    for step in range(steps + 1):
        design = problem.param.decode(z)
        history.append(_row(step, value, grad, sc, design, vary,
                            time.perf_counter() - t_start, objective))
        history[-1]["evaluations"] = evaluations
        all_ok = bool(np.all(np.asarray(sc.rollout.ok)))
        if all_ok and float(value) < best[0]:
            best = (float(value), z, sc)
        if log_every and (step % log_every == 0 or step == steps):
            r = history[-1]
            print(f"tune step {step:4d}/{steps}  J = {r['objective']:.6g} (exact "
                  f"{r['objective_exact']:.6g})  |g| = {r['grad_norm']:.3g}  abscissa "
                  f"{r['max_abscissa_1_s']:.3f} 1/s  u_peak {r['actuator_force_peak_N']:.0f} N  "
                  f"failed {r['n_failed']}  {r['time_s']:.1f} s", file=log, flush=True)
        if step == steps:
            break
        if not all_ok and on_failure == "revert":
            z, shrink = best[1], shrink / 2
            state = optimizer.init(z)
            value, grad, sc = value_and_grad(z, problem, tab)
        z, state = _update(optimizer, grad, state, z, value, problem, jnp.asarray(shrink), tab)
        value, grad, sc = value_and_grad(z, problem, tab)
        ls = optax.tree_utils.tree_get(state, "num_linesearch_steps")  # L-BFGS's zoom search
        evaluations += 1 + (0 if ls is None else int(ls))
    _, z_best, sc_best = best
    d = problem.param.decode(z_best)
    design = Design(np.asarray(d.K), np.asarray(d.phys))
    veh, ctrl = d.vehicle(vehicle), d.controller(problem.template)
    final = report(objective, veh, ctrl, sc_best)
    config = dict(vary=list(vary), steps=steps, K0=K0 if isinstance(K0, str) else "matrix",
                  feedback=feedback, design_speed_m_s=design_speed,
                  bounds={n: [float(problem.param.fields.lower[i]),
                                  float(problem.param.fields.upper[i])]
                          for i, n in enumerate(tunable_fields()) if n in vary},
                  units={n: jt.FIELDS[n].unit for n in vary if n != "K"},
                  optimizer=optimizer_name, scaling=scaling,
                  learning_rate=learning_rate, normalize=normalize,
                  u_max_N=u_max, tau_s=tau, objective=dict(
                      terms=objective.terms, aggregate=objective.aggregate,
                      speeds_m_s=np.asarray(objective.speeds).tolist(),
                      u_limit_N=float(objective.u_limit),
                      guide_force_limit_N=float(objective.guide_force_limit),
                      max_abscissa_1_s=float(objective.max_abscissa),
                      n_save=objective.n_save, solver=objective.settings.solver,
                      substeps=objective.settings.substeps,
                      guide_force_tol_N=objective.settings.guide_force_tol,
                      rtol=objective.settings.rtol,
                      scales=np.asarray(objective.scales).tolist(),
                      offsets=np.asarray(objective.offsets).tolist(),
                      temperatures=np.asarray(objective.temperatures).tolist()),
                  wall_time_s=time.perf_counter() - t_start)
    result = TuneResult(design, veh, ctrl, initial, final, history, config, objective,
                        d0.vehicle(vehicle), d0.controller(problem.template))
    if out is not None:
        result.save(out)
    return result


__all__ = ["check_vary", "Parametrization", "Problem", "tune", "make_problem", "value_and_grad",
           "loss", "objective_value", "initial_gain", "gain_scale", "default_optimizer",
           "Design", "TuneResult"]
