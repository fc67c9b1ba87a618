"""Identification: the unpublished spring parameters and the weights behind the printed gain.

Two inverse problems, solved with the same machinery (a loss of log-parameters, its gradient by
JAX, an optax optimiser, a history, a report with the remaining mismatch):

1. **Guide spring K_g, C_g from the printed passive eigenvalues.** The paper gives the passive
   body eigenvalues (-3.86 +- 10.36i, -2.41 +- 9.35i, section 4) but not K_g or C_g. The loss
   is the relative RMS distance between the model's two slowest complex pairs (by modulus, of
   the full 20-state linearisation at 20 m/s; matched sorted by imaginary part) and the
   printed ones, differentiated through ``jnp.linalg.eigvals`` (CPU).
2. **Weights Q, R from the printed gain.** The loss is the relative Frobenius distance between
   ``lqr(A, B, diag(q), r I)`` on the condensed body model and the printed K, differentiated
   through the Riccati solve (:func:`jaxtrack.lqr`, implicit derivatives), for both readings of
   the printed columns (``[y, dy, phi, dphi]`` as stated, or positions first). The gain depends
   only on ``Q / r``: scaling Q and R together leaves K unchanged, so the scale of R is not
   identifiable from K; the fit is reported as ``Q / r`` and as Q at the printed R = 1e-10.

:func:`identify_all` runs both, writes ``tuning/identified.json``; :func:`identified_vehicle`
and :func:`identified_weights` read it back.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

import jaxtrack as jt

from .fields import FieldMap, check_fields, tunable_fields, values_of

# The paper's printed numbers, from their one home (jaxtrack.paper, with their sources).
PAPER_PASSIVE_EIGENVALUES = jt.paper.PASSIVE_EIGENVALUES  # [1/s], larger imaginary part first
PAPER_ACTIVE_EIGENVALUES = jt.paper.ACTIVE_EIGENVALUES  # [1/s], at 20 m/s
PAPER_Q_DIAG = jt.paper.Q_DIAG_PRINTED
PAPER_R = jt.paper.R
COLUMN_ORDERS = ("stated", "positions_first")
IDENTIFIED_JSON = Path(__file__).with_name("identified.json")
EIGEN_SPEED = 20.0  # the paper's speed of section 4 [m/s]


class Fit(NamedTuple):
    """Result of one :func:`fit`.

    Attributes:
        theta: the optimised log-parameters.
        loss: the loss there.
        loss_start: the loss at the start.
        history: ``{"loss": (steps + 1,), "grad_norm": (steps + 1,), "theta": (steps + 1, n)}``.
    """

    theta: np.ndarray
    loss: float
    loss_start: float
    history: dict[str, np.ndarray]


_LBFGS = optax.lbfgs()  # one instance: optimisers are static arguments of the compiled fit


def fit(loss_fn, theta0, data=None, *, steps: int = 200, optimizer=None) -> Fit:
    """Minimise ``loss_fn(theta, data)`` from ``theta0`` with optax (default L-BFGS), in one
    compiled scan.

    ``data`` (a pytree of arrays) is traced, so one compilation serves every fit with the same
    ``loss_fn``, optimiser, step count and shapes. A non-finite loss counts as 1e6 with a zero
    gradient (a failed Riccati solve returns NaN under jit), so a bad trial point is rejected
    by the line search instead of poisoning it. Returns the best point seen.
    """
    optimizer = _LBFGS if optimizer is None else optimizer
    theta0 = jnp.asarray(theta0, dtype=float)
    (loss_best, theta_best), (values, gnorms, thetas), last = _fit(
        loss_fn, optimizer, int(steps), theta0, data)
    history = dict(loss=np.append(np.asarray(values), float(last)),
                   grad_norm=np.append(np.asarray(gnorms), np.nan),
                   theta=np.vstack([np.asarray(thetas), np.asarray(theta_best)[None]]))
    return Fit(np.asarray(theta_best), float(loss_best), float(values[0]), history)


@eqx.filter_jit
def _fit(loss_fn, optimizer, steps, theta0, data):
    def safe(theta):
        v = loss_fn(theta, data)
        return jnp.where(jnp.isfinite(v), v, 1e6)

    vg = optax.value_and_grad_from_state(safe)

    def step(carry, _):
        theta, state, best = carry
        value, grad = vg(theta, state=state)
        grad = jnp.where(jnp.isfinite(grad), grad, 0.0)
        updates, state = optimizer.update(grad, state, theta, value=value, grad=grad,
                                          value_fn=safe)
        best = jax.lax.cond(value < best[0], lambda: (value, theta), lambda: best)
        return (optax.apply_updates(theta, updates), state, best), (
            value, optax.tree.norm(grad), theta)

    init = (theta0, optimizer.init(theta0), (jnp.asarray(jnp.inf), theta0))
    (theta, _, best), hist = jax.lax.scan(step, init, None, length=steps)
    last = safe(theta)
    best = jax.lax.cond(last < best[0], lambda: (last, theta), lambda: best)
    return best, hist, last


# --- 1. guide spring from the passive eigenvalues ---------------------------------------------

def body_eigenvalues(vehicle, speed=EIGEN_SPEED, model: str = "full"):
    """The two slowest complex eigenvalue pairs (Im > 0 members), larger Im first [1/s].

    ``model``: ``"full"`` (20-state :func:`jaxtrack.linearize`) or ``"body"`` (condensed
    4-state :func:`jaxtrack.body_model`). Traceable (the selection is by ``argsort``).
    """
    ss = jt.linearize(vehicle, speed) if model == "full" else jt.body_model(vehicle, speed)
    lam = jnp.linalg.eigvals(ss.A)
    key = jnp.where(lam.imag > 1e-6 * jnp.abs(lam), jnp.abs(lam), jnp.inf)
    pair = lam[jnp.argsort(key)[:2]]
    return pair[jnp.argsort(-pair.imag)]


def eigenvalue_mismatch(vehicle, speed=EIGEN_SPEED, model: str = "full",
                        target=PAPER_PASSIVE_EIGENVALUES):
    """Relative RMS distance ``sqrt(mean |lam_i - lam*_i|^2 / |lam*_i|^2)`` to ``target``."""
    t = jnp.asarray(target)
    lam = body_eigenvalues(vehicle, speed, model)
    return jnp.sqrt(jnp.mean(jnp.abs(lam - t) ** 2 / jnp.abs(t) ** 2))


def _eig_loss(theta, data, model):
    fields, vehicle, speed = data  # theta: log of every tunable field, the varied ones masked in
    return eigenvalue_mismatch(fields.vehicle(theta, vehicle), speed, model)


def _eig_loss_full(theta, data):
    return _eig_loss(theta, data, "full")


def _eig_loss_body(theta, data):
    return _eig_loss(theta, data, "body")


_EIG_LOSSES = {"full": _eig_loss_full, "body": _eig_loss_body}


def identify_guide_spring(vehicle=None, *, start=None, speed: float = EIGEN_SPEED,
                          model: str = "full", steps: int = 60, optimizer=None,
                          fields=("K_g", "C_g")) -> dict[str, Any]:
    """Fit ``fields`` (default ``K_g`` [N/m] and ``C_g`` [N s/m]; any physical
    :class:`jaxtrack.VehicleParams` fields by name, :mod:`tuning.fields`) to the printed passive
    body eigenvalues.

    Parameterised by the logarithms of the fields (positive, unbounded); starts at ``start``
    (values in the order of ``fields``; default: the vehicle's). Returns a JSON-friendly report:
    ``values`` by field name (and ``K_g_N_per_m``, ``C_g_N_s_per_m`` when fitted), eigenvalues,
    per-eigenvalue relative errors, the mismatch at the start and at the fit, and the history.
    """
    vehicle = jt.VehicleParams.paper() if vehicle is None else vehicle
    fields = check_fields(fields, what="fields")
    start = tuple(float(getattr(vehicle, n)) for n in fields) if start is None else start
    if len(start) != len(fields) or not all(x > 0 for x in start):
        units = ", ".join(jt.FIELDS[n].unit for n in fields)
        raise ValueError(f"start {tuple(fields)} = {start} ({units}) must be positive, one "
                         "value per field")
    if model not in _EIG_LOSSES:
        raise ValueError(f"model must be one of {tuple(_EIG_LOSSES)}, got {model!r}")
    started = vehicle.replace(**dict(zip(fields, start, strict=True)))
    fmap = FieldMap.create(started, fields, transform="log")
    f = fit(_EIG_LOSSES[model], np.log(values_of(started)),
            (fmap, vehicle, jnp.asarray(speed, dtype=float)), steps=steps, optimizer=optimizer)
    index = [tunable_fields().index(n) for n in fields]
    values = {n: float(np.exp(f.theta[i])) for n, i in zip(fields, index, strict=True)}
    fitted = vehicle.replace(**values)
    lam0 = np.asarray(body_eigenvalues(started, speed, model))
    lam = np.asarray(body_eigenvalues(fitted, speed, model))
    target = np.asarray(PAPER_PASSIVE_EIGENVALUES)
    cplx = lambda z: [[float(x.real), float(x.imag)] for x in z]
    legacy = {"K_g": "K_g_N_per_m", "C_g": "C_g_N_s_per_m"}  # the keys identified.json uses
    return dict(
        **{legacy[n]: values[n] for n in fields if n in legacy},
        fields=list(fields), values=values, units={n: jt.FIELDS[n].unit for n in fields},
        start={legacy.get(n, n): x for n, x in zip(fields, start, strict=True)},
        model=model, speed_m_s=speed, paper_eigenvalues=cplx(target),
        eigenvalues_start=cplx(lam0), eigenvalues=cplx(lam),
        relative_errors=(np.abs(lam - target) / np.abs(target)).tolist(),
        mismatch_start=f.loss_start, mismatch=f.loss,
        history=dict(loss=f.history["loss"].tolist(),
                     **{n: np.exp(f.history["theta"][:, i]).tolist()
                        for n, i in zip(fields, index, strict=True)}))


# --- 2. weights from the printed gain ---------------------------------------------------------

def lqr_gain_of(log_q, log_r, ss):
    """LQR gain of ``ss`` for ``Q = diag(exp(log_q))``, ``R = exp(log_r) I`` (4, n)."""
    m = ss.B.shape[1]
    K, _, _ = jt.lqr(ss.A, ss.B, jnp.diag(jnp.exp(log_q)), jnp.exp(log_r) * jnp.eye(m))
    return K


def gain_mismatch(K, K_target):
    """Relative Frobenius distance ``||K - K*||_F / ||K*||_F``."""
    return jnp.linalg.norm(K - K_target) / jnp.linalg.norm(K_target)


def _gain_loss(theta, data):
    A, B, K_target = data
    K, _, _ = jt.lqr(A, B, jnp.diag(jnp.exp(theta[:4])), jnp.exp(theta[4]) * jnp.eye(B.shape[1]))
    return gain_mismatch(K, K_target)


def identify_weights(vehicle=None, *, columns: str = "positions_first",
                     speed: float = EIGEN_SPEED, body: str = "condensed", steps: int = 150,
                     start=None, optimizer=None) -> dict[str, Any]:
    """Fit ``diag(Q)`` and the scale of ``R`` so that the LQR gain reproduces the printed K.

    Parameterised as ``theta = (log q_1..q_4, log r)``; started from the printed weights
    (``start = (q, r)`` to override). The loss depends on ``q / r`` only (the gradient along
    ``(1, 1, 1, 1, 1)`` is zero), so the fit is reported as ``Q / r`` and rescaled to the
    printed ``R = 1e-10``. Also reports the direct linear-least-squares inverse
    (:func:`jaxtrack.inverse_lqr`) as an independent check, and the closed-loop eigenvalues.

    Args:
        vehicle: the plant (default: the paper's vehicle with its default K_g, C_g).
        columns: reading of the printed columns, ``"positions_first"`` or ``"stated"``.
        speed: design speed [m/s].
        body: ``"condensed"`` or ``"truncated"`` body model (:func:`jaxtrack.body_model`).
    """
    if columns not in COLUMN_ORDERS:
        raise ValueError(f"columns must be one of {COLUMN_ORDERS}, got {columns!r}")
    vehicle = jt.VehicleParams.paper() if vehicle is None else vehicle
    ss = jt.body_model(vehicle, speed, body)
    K_target = jnp.asarray(jt.paper_gain(columns))
    q0, r0 = (PAPER_Q_DIAG, PAPER_R) if start is None else start
    theta0 = np.append(np.log(q0), math.log(r0))

    data = (ss.A, ss.B, K_target)
    f = fit(_gain_loss, theta0, data, steps=steps, optimizer=optimizer)
    q, r = np.exp(f.theta[:4]), float(np.exp(f.theta[4]))
    K = np.asarray(lqr_gain_of(jnp.asarray(f.theta[:4]), f.theta[4], ss))
    g_scale = float(np.sum(np.asarray(jax.grad(_gain_loss)(jnp.asarray(f.theta), data))))
    inv = jt.inverse_lqr(ss, K_target)
    K_inv = None
    if np.all(np.asarray(inv.q_over_r) > 0):
        K_inv = np.asarray(lqr_gain_of(jnp.log(jnp.asarray(inv.q_over_r)), 0.0, ss))
    closed = np.linalg.eigvals(np.asarray(ss.A) - np.asarray(ss.B) @ K)
    return dict(
        columns=columns, body_model=body, speed_m_s=speed,
        state_order=["y_b", "dy_b", "phi_b", "dphi_b"],
        Q_over_R=(q / r).tolist(), Q_diag_at_printed_R=(q / r * PAPER_R).tolist(),
        R_printed=PAPER_R, mismatch_printed_weights=f.loss_start, mismatch=f.loss,
        gradient_along_common_scale=g_scale,
        K_fit=K.tolist(), K_target=np.asarray(K_target).tolist(),
        max_entry_error_relative=float(np.max(np.abs(K - np.asarray(K_target)))
                                       / np.max(np.abs(np.asarray(K_target)))),
        closed_loop_eigenvalues=[[float(x.real), float(x.imag)] for x in closed],
        direct_inverse=dict(
            Q_over_R=np.asarray(inv.q_over_r).tolist(),
            relative_residual=float(inv.relative_residual),
            P_positive_definite=bool(inv.P_positive_definite),
            gain_mismatch=None if K_inv is None else float(
                gain_mismatch(jnp.asarray(K_inv), K_target))),
        history=dict(loss=f.history["loss"].tolist()))


# --- both, and the identified.json they feed --------------------------------------------------

def identify_all(out: str | Path | None = IDENTIFIED_JSON, *, vehicle=None) -> dict[str, Any]:
    """Run both identifications and write the JSON (default ``tuning/identified.json``).

    The weights are identified on the vehicle with the identified K_g, C_g, for both column
    readings, on the condensed body model (the library's LQR design model; the better
    reading is ``best_columns`` and its fit is the one fed back) and, for comparison, on the
    truncated one (the paper's eqs. (5)-(6)).
    """
    vehicle = jt.VehicleParams.paper() if vehicle is None else vehicle
    spring = identify_guide_spring(vehicle)
    spring_body = identify_guide_spring(vehicle, model="body")
    fitted = vehicle.replace(K_g=spring["K_g_N_per_m"], C_g=spring["C_g_N_s_per_m"])
    weights = {c: identify_weights(fitted, columns=c) for c in COLUMN_ORDERS}
    best = min(weights, key=lambda c: weights[c]["mismatch"])
    truncated = {c: identify_weights(fitted, columns=c, body="truncated")
                 for c in COLUMN_ORDERS}
    data = dict(
        generated_by="tuning.identify_all (jaxtrack tune --identify)",
        vehicle=dict(K_g_N_per_m=spring["K_g_N_per_m"], C_g_N_s_per_m=spring["C_g_N_s_per_m"]),
        guide_spring=spring, guide_spring_condensed_body_model=spring_body,
        weights=dict(best_columns=best, Q_over_R=weights[best]["Q_over_R"],
                     Q_diag_at_printed_R=weights[best]["Q_diag_at_printed_R"],
                     R=PAPER_R, mismatch=weights[best]["mismatch"], fits=weights,
                     fits_truncated_body_model=truncated,
                     paper_active_eigenvalues=list(PAPER_ACTIVE_EIGENVALUES)))
    if out is not None:
        jt.write_json(out, data)
    return data


def _load(path=None) -> dict[str, Any]:
    path = Path(path) if path is not None else IDENTIFIED_JSON
    import json

    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{path} not found: run `jaxtrack tune --identify` or "
                         "tuning.identify_all() first") from None


def identified_vehicle(path=None):
    """The paper's vehicle with the identified ``K_g``, ``C_g`` (from ``identified.json``)."""
    v = _load(path)["vehicle"]
    return jt.VehicleParams.paper().replace(K_g=v["K_g_N_per_m"], C_g=v["C_g_N_s_per_m"])


def identified_weights(path=None) -> tuple[np.ndarray, float, str]:
    """``(Q_diag, R, columns)``: the weights whose LQR gain best reproduces the printed K
    (Q on ``[y_b, dy_b, phi_b, dphi_b]`` at the printed R = 1e-10) and the column reading."""
    w = _load(path)["weights"]
    return np.asarray(w["Q_diag_at_printed_R"]), float(w["R"]), w["best_columns"]


__all__ = ["PAPER_PASSIVE_EIGENVALUES", "Fit", "fit", "body_eigenvalues", "eigenvalue_mismatch",
           "identify_guide_spring", "lqr_gain_of", "gain_mismatch", "identify_weights",
           "identify_all", "identified_vehicle", "identified_weights"]
