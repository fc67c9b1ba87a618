"""Linearisation of the vehicle model, the reduced body model, and modal analysis.

The state-space model of eq. (9) of the paper, :math:`\\dot X = A X + B u + G w`, is not written
by hand: :func:`linearize` differentiates (``jax.jacfwd``) the very vector field that the
simulator integrates, :func:`jaxtrack.vector_field`, at the straight-track equilibrium (rest
state, zero actuator forces). Whatever the nonlinear model contains, the linear one contains
too: the curvature in the running-tire slip (absolute yaw rate, docs/model.md D4) and the chord
offsets of the curved rail at the guiding tires (D9) both show up in ``G``.

The paper's 4x4 gain acts on the body states only. :func:`body_model` derives that 4-state
model from the 20-state one by static condensation of the balance beams (singular-perturbation
reduction, :func:`condense`); :func:`truncate` instead locks the beams at rest, which is the
paper's eqs. (5)-(6) (guide springs anchored to the rail, actuators acting on the body).

Measured at 20 m/s on the paper's vehicle (tests/test_linear.py, docs/reproduction.md): the
full model's body modes are -3.50 +- 10.11i and -2.68 +- 9.51i; the condensed body model gives
-4.00 +- 9.75i and -3.14 +- 9.20i: natural frequencies within 1.6 % and 3.3 %, damping ratios
0.38 and 0.32 against 0.33 and 0.27 (eigenvalue distance 5.8 % and 5.6 % of |lambda|). The
error is first order in the time-scale ratio: the slowest beam modes (-33 1/s, the beam mass
on its spring-damper) are only three times faster than the body modes.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxtrack.model import checks
from jaxtrack.model.dynamics import (
    BODY_STATE_NAMES,
    N_STATES,
    STATE_NAMES,
    UNIT_NAMES,
    Model,
    vector_field,
)
from jaxtrack.model.track import TrackInputs

INPUT_NAMES = tuple(f"u_{n}_N" for n in UNIT_NAMES)
DISTURBANCE_NAMES = ("curvature_1_m", "cant_rad")
MODE_KINDS = ("body lateral", "body yaw", "beam lateral", "beam yaw")
#: |Im lambda| <= REAL_TOL |lambda| counts as a real eigenvalue (rounding of a repeated root).
REAL_TOL = 1e-9


class ConstantTrack(eqx.Module):
    """A track with constant curvature and cant everywhere (no rates): the input ``w``.

    Exposes the one method the model uses, ``inputs(s)``, so the vector field can be evaluated
    (and differentiated) at given constant track inputs.

    Attributes:
        curvature: constant curvature ``1/R`` [1/m], positive in a left curve.
        cant: constant cant angle ``theta`` [rad], positive lowering the left side.
    """

    curvature: Any = 0.0
    cant: Any = 0.0

    def inputs(self, s) -> TrackInputs:
        zero = jnp.zeros_like(jnp.asarray(s, dtype=float))
        return TrackInputs(self.curvature + zero, zero, self.cant + zero, zero, zero)


class _OpenLoop(eqx.Module):
    """Prescribed constant actuator forces, in the place of a feedback controller."""

    u: Any
    lag: bool = eqx.field(static=True, default=False)
    n_states: int = eqx.field(static=True, default=0)

    def command(self, x_plant):
        return self.u


def plant_derivative_at(x, u, w, vehicle, speed):
    """``dX/dt`` of the 20 plant states for actuator forces ``u`` [N] and constant track inputs
    ``w = [1/R, theta]`` ([1/m], [rad]): :func:`jaxtrack.vector_field` itself, at ``t = 0``."""
    model = Model(vehicle, ConstantTrack(w[0], w[1]), speed, 0.0, _OpenLoop(u))
    return vector_field(0.0, x, model)


class StateSpace(eqx.Module):
    """Linear model ``dx/dt = A x + B u + G w`` (eq. (9) of the paper).

    Attributes:
        A: system matrix, shape (n, n) [1/s, or per the units of the states].
        B: input matrix, shape (n, 4): response to the actuator forces ``u`` [N] (compressive
            positive: pushes the beam outward and the body inward), units 0..3 = front-left,
            front-right, rear-left, rear-right.
        G: disturbance matrix, shape (n, 2): response to ``w = [1/R, theta]`` ([1/m], [rad]).
        state_names: names of the states (static); the body states are ``y_b, dy_b, phi_b,
            dphi_b`` [m, m/s, rad, rad/s].
        input_names: names of the inputs (static).
        disturbance_names: names of the disturbances (static).
    """

    A: Any
    B: Any
    G: Any
    state_names: tuple[str, ...] = eqx.field(static=True, default=STATE_NAMES)
    input_names: tuple[str, ...] = eqx.field(static=True, default=INPUT_NAMES)
    disturbance_names: tuple[str, ...] = eqx.field(static=True, default=DISTURBANCE_NAMES)

    def __check_init__(self) -> None:
        n, m, q = len(self.state_names), len(self.input_names), len(self.disturbance_names)
        for name, value, shape in (("A", self.A, (n, n)), ("B", self.B, (n, m)),
                                   ("G", self.G, (n, q))):
            if jnp.shape(value) != shape:
                raise ValueError(f"StateSpace.{name} must have shape {shape} (from the names), "
                                 f"got {jnp.shape(value)}")

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    @property
    def body_indices(self) -> tuple[int, ...]:
        """Indices of ``y_b, dy_b, phi_b, dphi_b`` in the state."""
        missing = [s for s in BODY_STATE_NAMES if s not in self.state_names]
        if missing:
            raise ValueError(f"this StateSpace has no body state {missing[0]!r}")
        return tuple(self.state_names.index(s) for s in BODY_STATE_NAMES)

    def full_gain(self, K):
        """A gain on the body states (4, 4) or on all states (4, n) as a (4, n) matrix."""
        K = jnp.asarray(K, dtype=float)
        m, n = len(self.input_names), self.n_states
        if K.shape == (m, n):
            return K
        if K.shape == (m, 4):
            return jnp.zeros((m, n), K.dtype).at[:, jnp.array(self.body_indices)].set(K)
        raise ValueError(f"gain K must have shape ({m}, 4) on the body states or ({m}, {n}), "
                         f"got {K.shape}")

    def closed_loop(self, K) -> StateSpace:
        """The model under ``u = -K x + v``: ``A - B K``, with ``v`` the new input."""
        return StateSpace(self.A - self.B @ self.full_gain(K), self.B, self.G,
                          self.state_names, self.input_names, self.disturbance_names)

    def eigenvalues(self):
        """Eigenvalues of ``A`` [1/s] (complex)."""
        return jnp.linalg.eigvals(self.A)

    def steady_state(self, u=None, w=None):
        """Equilibrium ``x = -A^{-1}(B u + G w)`` under constant ``u`` [N] and ``w``."""
        rhs = jnp.zeros(self.n_states)
        if u is not None:
            rhs = rhs + self.B @ jnp.asarray(u, dtype=float)
        if w is not None:
            rhs = rhs + self.G @ jnp.asarray(w, dtype=float)
        return -jnp.linalg.solve(self.A, rhs)


@eqx.filter_jit
def _jacobians(vehicle, speed):
    # One forward-mode pass through the vector field for all of x, u and w (one copy of the
    # model in the compiled program, not four), its value as the auxiliary output.
    def f(xuw):
        out = plant_derivative_at(xuw[:N_STATES], xuw[N_STATES:N_STATES + 4],
                                  xuw[N_STATES + 4:], vehicle, speed)
        return out, out

    J, f0 = jax.jacfwd(f, has_aux=True)(jnp.zeros(N_STATES + 6))
    return (J[:, :N_STATES], J[:, N_STATES:N_STATES + 4], J[:, N_STATES + 4:]), f0


INVALID = ("raise", "nan")
_EQUILIBRIUM_TOL = 1e-9  # max |dx/dt| at rest on straight track [SI rates]


def linearize(vehicle, speed, *, invalid: str = "raise") -> StateSpace:
    """The 20-state linear model at the straight-track equilibrium, by forward-mode AD.

    ``A = df/dx``, ``B = df/du`` and ``G = df/dw`` of :func:`jaxtrack.vector_field` at rest
    (``x = 0``, ``u = 0``, ``w = 0``); ``w = [1/R, theta]`` is a constant curvature and cant,
    evaluated through :class:`ConstantTrack`. The track rates (``d kappa/ds``, ``d theta/ds``,
    ``d^2 theta/ds^2``), which the nonlinear model also feels, are not part of ``w`` (eq. (9)).
    Works under ``jit``, ``vmap`` and ``grad`` (every physical number is a leaf).

    Args:
        vehicle: :class:`~jaxtrack.VehicleParams`.
        speed: forward speed v [m/s].
        invalid: what an invalid input (a speed or vehicle value that is not finite and
            positive, or a rest state that is not an equilibrium) does: ``"raise"`` (default;
            ``ValueError`` in an eager call, and under ``jit`` the run halts with the same
            message, ``equinox.error_if``) or ``"nan"`` (the matrices are NaN: a batch path
            under ``vmap`` flags that member and goes on, as :func:`jaxtrack.care` does).

    Returns:
        A :class:`StateSpace` with the paper's state order.

    Raises:
        TypeError: ``vehicle`` is not a VehicleParams or ``speed`` not a real number.
        ValueError: (``invalid="raise"``, eager) a speed that is not positive and finite, or a
            rest state that is not an equilibrium of the model.
    """
    checks.vehicle("linearize", vehicle)
    checks.speed("linearize", speed, ndim=(0,))
    if invalid not in INVALID:
        raise ValueError(f"linearize: invalid must be one of {INVALID}, got {invalid!r}")
    speed = jnp.asarray(speed, dtype=float)
    # Concrete values are checked here, with the value in the message (the vehicle's were on
    # construction); traced ones carry the same checks into the compiled run.
    concrete = not any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves((vehicle, speed)))
    if invalid == "raise" and concrete:
        if not (float(speed) > 0 and np.isfinite(float(speed))):
            raise ValueError(f"linearize: speed = {float(speed)} m/s must be positive and finite")
    elif invalid == "raise":
        speed = checks.finite_positive(speed, "linearize: speed", "m/s")
        vehicle = vehicle.checked()
    (A, B, G), f0 = _jacobians(vehicle, speed)
    residual = jnp.max(jnp.abs(f0))
    message = ("linearize: the rest state is not an equilibrium of the model on straight track "
               "(max |dx/dt| above 1e-9); cannot linearise there")
    if invalid == "nan":
        ok = checks.finite_positive_mask(speed) & vehicle.valid() & (residual < _EQUILIBRIUM_TOL)
        A, B, G = (jnp.where(ok, M, jnp.nan) for M in (A, B, G))
    elif concrete and not float(residual) < _EQUILIBRIUM_TOL:
        raise ValueError(message.replace("above 1e-9", f"= {float(residual):.3g}"))
    else:
        A = eqx.error_if(A, ~(residual < _EQUILIBRIUM_TOL), message)
    return StateSpace(A, B, G)


def _split(ss: StateSpace, keep):
    keep = tuple(int(i) for i in keep)
    drop = tuple(i for i in range(ss.n_states) if i not in keep)
    k, d = jnp.array(keep), jnp.array(drop)
    return keep, k, d


@eqx.filter_jit
def condense(ss: StateSpace, keep) -> StateSpace:
    """Singular-perturbation (static) reduction onto the states ``keep``.

    The eliminated states are taken as quasi-static (their derivatives set to zero): with the
    slow/fast partition ``s``/``f``, ``A_r = A_ss - A_sf A_ff^{-1} A_fs``,
    ``B_r = B_s - A_sf A_ff^{-1} B_f``, ``G_r = G_s - A_sf A_ff^{-1} G_f``. For the beams this
    sets their velocities and accelerations to zero and solves their positions from the body
    states and inputs. The static response to constant ``u`` and ``w`` is preserved exactly.
    """
    keep, k, d = _split(ss, keep)
    A, B, G = ss.A, ss.B, ss.G
    Asf = A[k][:, d]
    X = jnp.linalg.solve(A[d][:, d], jnp.concatenate([A[d][:, k], B[d], G[d]], axis=1))
    n, m = len(keep), B.shape[1]
    return StateSpace(A[k][:, k] - Asf @ X[:, :n], B[k] - Asf @ X[:, n:n + m],
                      G[k] - Asf @ X[:, n + m:], tuple(ss.state_names[i] for i in keep),
                      ss.input_names, ss.disturbance_names)


@eqx.filter_jit
def truncate(ss: StateSpace, keep) -> StateSpace:
    """Restriction to the states ``keep`` with the others held at zero.

    For the body states this locks the balance beams at rest on the rail: the guide springs
    then act between body and rail and the actuators on the body alone, the model of the
    paper's eqs. (5)-(6).
    """
    keep, k, _ = _split(ss, keep)
    return StateSpace(ss.A[k][:, k], ss.B[k], ss.G[k], tuple(ss.state_names[i] for i in keep),
                      ss.input_names, ss.disturbance_names)


BODY_METHODS = ("condensed", "truncated")


def body_model(vehicle, speed, method: str = "condensed") -> StateSpace:
    """The 4-state body model ``[y_b, dy_b, phi_b, dphi_b]`` with the same 4 inputs.

    Args:
        vehicle: :class:`~jaxtrack.VehicleParams`.
        speed: forward speed v [m/s].
        method: ``"condensed"`` (default): the beams eliminated as quasi-static
            (:func:`condense`; the actuator force reaches the body through the guide spring
            and tire compliances, ``B`` scaled by ~``2K_gw/(2K_gw + K_g)`` = 0.73);
            ``"truncated"``: beams locked on the rail (:func:`truncate`, the paper's
            eqs. (5)-(6)).
    """
    ss = linearize(vehicle, speed)
    if method == "condensed":
        return condense(ss, ss.body_indices)
    if method == "truncated":
        return truncate(ss, ss.body_indices)
    raise ValueError(f"method must be one of {BODY_METHODS}, got {method!r}")


class Modes(NamedTuple):
    """Modal data, one entry per mode (sorted by natural frequency, slowest first).

    Attributes:
        eigenvalues: complex eigenvalues [1/s].
        omega_n_rad_s: natural frequencies ``|lambda|`` [rad/s].
        f_n_Hz: natural frequencies ``|lambda| / 2 pi`` [Hz].
        f_d_Hz: damped frequencies ``|Im lambda| / 2 pi`` [Hz] (0 for a real mode).
        damping_ratio: ``zeta = -Re(lambda) / |lambda|`` (1 for a stable real mode; < 0 for
            an unstable mode).
        labels: ``"body lateral"``, ``"body yaw"``, ``"beam lateral"`` or ``"beam yaw"``.
        participation: (n_modes, 4) shares of the modal displacement in those four groups
            (see :func:`modes`; each row sums to 1).
        dominant_state: the position state with the largest weighted share.
        names: distinct names: the label, numbered ``"beam yaw 3/8"`` where several modes
            share it (in order of natural frequency).
    """

    eigenvalues: np.ndarray
    omega_n_rad_s: np.ndarray
    f_n_Hz: np.ndarray
    f_d_Hz: np.ndarray
    damping_ratio: np.ndarray
    labels: tuple[str, ...]
    participation: np.ndarray
    dominant_state: tuple[str, ...]
    names: tuple[str, ...] = ()

    def as_rows(self) -> list[dict[str, Any]]:
        """The modes as JSON-friendly rows."""
        names = self.names or self.labels
        return [dict(eigenvalue_real_1_s=float(lam.real), eigenvalue_imag_1_s=float(lam.imag),
                     real=bool(lam.imag == 0), omega_n_rad_s=float(w), f_n_Hz=float(f),
                     f_d_Hz=float(fd), damping_ratio=float(z), label=lab, name=name,
                     dominant_state=dom,
                     participation={k: float(p) for k, p in zip(MODE_KINDS, part, strict=True)})
                for lam, w, f, fd, z, lab, part, dom, name in zip(*self[:-1], names,
                                                                   strict=True)]


def _position_groups(state_names, l_x: float, l_g: float):
    """(index, group, weight) of each position state: yaw weighted by a lever arm [m]."""
    out = []
    for i, name in enumerate(state_names):
        if name == "y_b":
            out.append((i, 0, 1.0))
        elif name == "phi_b":
            out.append((i, 1, l_x))  # lateral displacement at the guide arms
        elif name.startswith("y_e"):
            out.append((i, 2, 1.0))
        elif name.startswith("phi_e"):
            out.append((i, 3, l_g))  # lateral displacement at the guiding tires
    return out


def modes(ss: StateSpace, vehicle=None, *, one_per_pair: bool = True) -> Modes:
    """Eigenvalues, natural frequencies, damping ratios and labels of the modes of ``ss``.

    Labels come from the eigenvector's participation in the position states: ``y_b`` (body
    lateral), ``l_x phi_b`` (body yaw), ``y_ei`` (beam lateral) and ``l_g phi_ei`` (beam yaw);
    each yaw angle is weighted by the lever arm that turns it into a lateral displacement
    where the body or beam meets the guidance (the guide arm at ``l_x``, the guiding tire at
    ``l_g``), so that the groups compare in metres. ``participation`` holds each group's share
    of the squared modal displacement ``sum |v_i w_i|^2`` (eigenvector ``v``, lever arm
    ``w``), not of the modal energy.

    Args:
        ss: a :class:`StateSpace` (full or body model, passive or :meth:`~StateSpace.
            closed_loop`).
        vehicle: source of ``l_x`` and ``l_g`` (default: the paper's vehicle).
        one_per_pair: list a complex-conjugate pair once (the member with ``Im > 0``).
    """
    from jaxtrack.model.params import VehicleParams

    vehicle = vehicle or VehicleParams.paper()
    groups = _position_groups(ss.state_names, float(vehicle.l_x), float(vehicle.l_g))
    if not groups:
        raise ValueError("the StateSpace has no position states to label the modes by")
    lam, vec = np.linalg.eig(np.asarray(ss.A, dtype=float))
    # A real eigenvalue that rounding left with an imaginary part of a few ulps (a repeated
    # root splits so) is real: printed as such, and both members of such a "pair" are kept.
    lam = np.where(np.abs(lam.imag) <= REAL_TOL * np.abs(lam), lam.real + 0j, lam)
    keep = lam.imag >= 0 if one_per_pair else np.ones(lam.shape, bool)
    # Sort by natural frequency, ties by the imaginary part.
    order = np.lexsort((lam.imag, np.abs(lam)))
    order = order[keep[order]]
    lam, vec = lam[order], vec[:, order]
    part = np.zeros((len(lam), 4))
    dominant = []
    for j in range(len(lam)):
        share = {i: (w * abs(vec[i, j])) ** 2 for i, _, w in groups}
        for i, g, _ in groups:
            part[j, g] += share[i]
        dominant.append(ss.state_names[max(share, key=share.get)])
    part /= np.maximum(part.sum(axis=1, keepdims=True), np.finfo(float).tiny)
    omega = np.abs(lam)
    zeta = np.where(omega > 0, -lam.real / np.where(omega > 0, omega, 1.0), np.nan)
    labels = tuple(MODE_KINDS[g] for g in np.argmax(part, axis=1))
    count = {lab: labels.count(lab) for lab in labels}
    seen: dict[str, int] = {}
    names = []
    for lab in labels:
        seen[lab] = seen.get(lab, 0) + 1
        names.append(lab if count[lab] == 1 else f"{lab} {seen[lab]}/{count[lab]}")
    return Modes(lam, omega, omega / (2 * np.pi), np.abs(lam.imag) / (2 * np.pi), zeta, labels,
                 part, tuple(dominant), tuple(names))


def body_eigenvalues(ss: StateSpace, vehicle=None):
    """Eigenvalues of the modes labelled body lateral or body yaw (``Im >= 0`` members)."""
    m = modes(ss, vehicle)
    return np.array([lam for lam, lab in zip(m.eigenvalues, m.labels, strict=True)
                     if lab.startswith("body")])


__all__ = ["StateSpace", "ConstantTrack", "linearize", "condense", "truncate", "body_model",
           "Modes", "modes", "body_eigenvalues", "plant_derivative_at"]
