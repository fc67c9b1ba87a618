"""Active guidance: state feedback on the guide-unit actuators.

An actuator acts in parallel with each guide spring, between the guide arm (body) and the
sliding block, with the spring's sign convention: a positive force pushes the beam outward and
the body inward (docs/model.md, "Actuators"). ``u = -K x`` on the four body states or on all 20
plant states (track-relative, as eq. (11)), optionally saturated at ``u_max`` and delayed by a
first-order lag ``tau``.

**Reference** (``reference``, docs/control.md): the plain regulator (``"none"``) drives the
track-relative state to zero, i.e. the body to the track centreline. ``"quasi_static"``
regulates about the quasi-static curving state ``x_ref(w)`` of the passive vehicle at the
curvature and cant ``w`` at the C.G. (no feedforward: that state needs no actuator force), and
``"spring_relief"`` about the curving state in which the guide springs keep their preload,
held by the feedforward force ``u_ff(w)`` (the actuators carry the curving load):
``u = u_ff(w) - K (x - x_ref(w))``. Both come from the static balance of the model in its
in-contact, inside-the-stop branches (exact there, as the balance is affine in the state):
with ``f0(w)`` the plant derivative at ``x = 0``, ``u = 0`` on a constant curve (the exact
nonlinear forcing of curvature and cant at the actual speed),
``x_ref = M f0(w)`` and ``u_ff = N f0(w)`` (:meth:`Controller.with_reference`).
"""

from __future__ import annotations

from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

BODY_STATES = (0, 1, 2, 3)
#: Regulation references: the track centreline (plain regulator), the passive quasi-static
#: curving state, or the curving state with the springs at their preload (feedforward).
REFERENCES = ("none", "quasi_static", "spring_relief")


class Controller(eqx.Module):
    """State-feedback guidance law ``u = -K x`` [N].

    Attributes:
        K: gain, shape (4, 4) on the body states ``[y_b, dy_b, phi_b, dphi_b]`` (the plant's
            order, ``jaxtrack.BODY_STATE_NAMES``: the one order of every gain and weight) or
            (4, 20) on all plant states (``jaxtrack.STATE_NAMES``), in SI units (N/m, N s/m,
            N/rad, N s/rad).
        u_max: actuator force limit [N] (``inf``: none); a hard clip.
        tau: first-order actuator time constant [s]: positive and finite when ``lag`` is
            True, 0 when it is False (any other value is a ValueError, not silently ignored).
        lag: whether the actuator force is a state with ``tau du/dt = u_cmd - u`` (static).
        reference: ``"none"`` (default: regulate to the track centreline, ``u = -K x``),
            ``"quasi_static"`` or ``"spring_relief"`` (module docstring; static). Build a
            controller with a reference by :meth:`with_reference` (or
            ``jaxtrack.lqr_controller(..., reference=...)``), which fills the two maps below.
        ref_state: (n_fb, 20) map ``M`` of the curving forcing ``f0(w)`` to the reference of
            the fed-back states ``x_ref = M f0`` (None without a reference).
        ref_force: (4, 20) map ``N`` of ``f0(w)`` to the feedforward ``u_ff = N f0`` [N]
            (None without a reference).
    """

    K: Any = eqx.field(converter=lambda x: jnp.asarray(x, dtype=float))
    u_max: Any = eqx.field(default=float("inf"), converter=lambda x: jnp.asarray(x, dtype=float))
    tau: Any = eqx.field(default=0.0, converter=lambda x: jnp.asarray(x, dtype=float))
    lag: bool = eqx.field(static=True, default=False)
    reference: str = eqx.field(static=True, default="none")
    ref_state: Any = None
    ref_force: Any = None

    def __check_init__(self) -> None:
        shape = jnp.shape(self.K)
        if len(shape) != 2 or shape[0] != 4 or shape[1] not in (4, 20):
            raise ValueError(f"Controller.K must have shape (4, 4) or (4, 20), got {shape}")
        if self.reference not in REFERENCES:
            raise ValueError(f"Controller.reference = {self.reference!r}: must be one of "
                             f"{REFERENCES}")
        if self.reference == "none":
            if self.ref_state is not None or self.ref_force is not None:
                raise ValueError("Controller.ref_state/ref_force are given with "
                                 "reference='none', where they would be ignored")
        else:
            want = {"ref_state": (shape[1], 20), "ref_force": (4, 20)}
            for name, shp in want.items():
                got = None if getattr(self, name) is None else jnp.shape(getattr(self, name))
                if got != shp:
                    raise ValueError(
                        f"Controller.{name} must have shape {shp} with reference="
                        f"{self.reference!r}, got {got}: build "
                        "the controller with Controller.with_reference(vehicle, speed, "
                        "reference) or jaxtrack.lqr_controller(..., reference=...)")
        if any(isinstance(x, jax.core.Tracer) for x in (self.K, self.u_max, self.tau)):
            return  # no values yet: checked() and valid() carry these rules into jit
        K = np.asarray(self.K, dtype=float)
        u_max, tau = float(self.u_max), float(self.tau)
        if not np.all(np.isfinite(K)):
            raise ValueError("Controller.K has non-finite entries (N/m, N s/m, N/rad, N s/rad)")
        if not u_max > 0:
            raise ValueError(f"Controller.u_max = {u_max} N must be positive (inf: no limit)")
        if self.lag and not (tau > 0 and np.isfinite(tau)):
            raise ValueError(f"Controller.tau = {tau} s: the actuator time constant must be "
                             "positive and finite with lag=True")
        if not self.lag and tau != 0:  # NaN != 0 too
            raise ValueError(f"Controller.tau = {tau} s is given with lag=False, where it "
                             "would be ignored: use lag=True with a positive, finite tau [s], "
                             "or tau = 0 for no lag")

    def _rules(self):
        """(flag of a bad value, message) of each rule, on traced or concrete values."""
        tau_ok = ((self.tau > 0) & jnp.isfinite(self.tau)) if self.lag else (self.tau == 0)
        return [(~jnp.all(jnp.isfinite(self.K)),
                 "Controller.K has non-finite entries (N/m, N s/m, N/rad, N s/rad)"),
                (~(self.u_max > 0), "Controller.u_max must be positive [N] (inf: no limit)"),
                (~tau_ok, "Controller.tau must be positive and finite with lag=True, 0 with "
                          "lag=False [s]")]

    def checked(self) -> Controller:
        """This controller with its rules attached to the gain (``equinox.error_if``): under
        ``jit`` a run that uses the returned controller halts with the rule's message."""
        K = self.K
        for bad, message in self._rules():
            K = eqx.error_if(K, bad, message)
        return eqx.tree_at(lambda c: c.K, self, K)

    def valid(self):
        """Whether the controller's values are valid (one flag per member under ``vmap``)."""
        ok = jnp.asarray(True)
        for bad, _ in self._rules():
            ok = ok & ~bad
        return ok

    def __repr__(self) -> str:
        """Gain shape and states, limit and lag with their units (a traced gain: its type)."""
        try:
            K = np.asarray(self.K)
            gain = f"K={K.dtype.name}{list(K.shape)} max |K| {np.max(np.abs(K)):.4g}"
            limits = f"u_max={float(self.u_max):g} N, tau={float(self.tau):g} s"
        except Exception:  # traced: no values to show (a repr never fails)
            gain, limits = f"K=f64{list(jnp.shape(self.K))} (traced)", "u_max, tau (traced)"
        states = "y_b, dy_b, phi_b, dphi_b" if jnp.shape(self.K)[1] == 4 else "all 20 states"
        ref = "" if self.reference == "none" else f", reference={self.reference!r}"
        return (f"Controller({gain} on [{states}] (N/m, N s/m, N/rad, N s/rad), {limits}, "
                f"lag={self.lag}{ref})")

    __str__ = __repr__

    @property
    def n_states(self) -> int:
        """Number of extra states (the actuator forces when lagged)."""
        return 4 if self.lag else 0

    def with_reference(self, vehicle, speed=20.0, reference: str = "quasi_static"
                       ) -> Controller:
        """This controller regulating about a curving reference (module docstring).

        Args:
            vehicle: :class:`~jaxtrack.VehicleParams` whose static balance gives the maps.
            speed: the speed [m/s] of the linearisation the maps are read from. The maps are
                static (the model's stiffness does not depend on speed; the speed enters
                ``f0(w)``, which is evaluated at the simulated speed), so any positive speed
                gives the same maps.
            reference: ``"quasi_static"``, ``"spring_relief"`` or ``"none"``.
        """
        if reference not in REFERENCES:
            raise ValueError(f"reference = {reference!r}: must be one of {REFERENCES}")
        if reference == "none":
            return Controller(self.K, self.u_max, self.tau, self.lag)
        M, N = reference_maps(vehicle, speed, reference)
        M = M if self.K.shape[1] == 20 else M[:4]
        return Controller(self.K, self.u_max, self.tau, self.lag, reference, M, N)

    def offset(self, inputs, vehicle, speed):
        """The reference part of the command, ``u_ff(w) + K x_ref(w)`` [N], (4,), for the track
        at the C.G. (``inputs``: anything with ``curvature`` [1/m], ``dcurvature_ds``
        [1/m^2], ``cant`` [rad], ``dcant_ds`` [rad/m], e.g. :class:`~jaxtrack.TrackInputs`);
        zeros without a reference.

        ``x_ref`` is the quasi-static trajectory: its positions ``M f0(w)``, its velocities
        their rate ``d/dt (M f0(w)) = M (df0/dw) v dw/ds`` (one forward-mode derivative), so
        that in a transition the feedback does not damp the body's following of the moving
        curving state. On an arc the rates vanish.
        """
        if self.reference == "none":
            return jnp.zeros(4, jnp.result_type(self.K))
        from jaxtrack.model.dynamics import STATE_NAMES

        w = (jnp.asarray(inputs.curvature, float), jnp.asarray(inputs.cant, float))
        dw = (speed * inputs.dcurvature_ds, speed * inputs.dcant_ds)
        f0, df0 = jax.jvp(lambda k, c: curving_forcing(k, c, vehicle, speed), w, dw)
        M20 = self.ref_state
        n = M20.shape[0]
        x_ref = M20 @ f0
        rate = M20 @ df0  # d/dt of the reference positions (its velocity rows are ~0)
        vel = [i for i, s in enumerate(STATE_NAMES[:n]) if s.startswith("d")]
        x_ref = x_ref.at[jnp.array(vel)].add(rate[jnp.array([i - 1 for i in vel])])
        return self.ref_force @ f0 + self.K @ x_ref

    def command(self, x_plant, offset=None):
        """Saturated commanded force ``clip(offset - K x, -u_max, u_max)`` [N], shape (4,);
        ``offset`` is :meth:`offset` (None: 0, the plain regulator)."""
        x_fb = x_plant[:4] if self.K.shape[1] == 4 else x_plant
        u = -(self.K @ x_fb)
        if offset is not None:
            u = u + offset
        return jnp.clip(u, -self.u_max, self.u_max)


def curving_forcing(curvature, cant, vehicle, speed):
    """``f0(w)``: the plant derivative (20,) at rest (``x = 0``, ``u = 0``) on a constant curve
    of ``curvature`` [1/m] and ``cant`` [rad] at ``speed`` [m/s], in the model's in-contact,
    inside-the-stop branches: the rail chord offsets ``kappa x^2 / 2`` at the guiding tires,
    no track rates. The quasi-static state solves ``A x + B u + f0(w) = 0``."""
    from jaxtrack.model import dynamics as dyn
    from jaxtrack.model.track import TrackInputs

    k = jnp.asarray(curvature, dtype=float)
    z = jnp.zeros_like(k)
    x = dyn.tire_stations(vehicle)[::2]
    # A perfect rail (no irregularity): the quasi-static state of the intended alignment.
    sample = dyn.zero_sample()._replace(
        s=z, inputs=TrackInputs(k, z, jnp.asarray(cant, dtype=float), z, z),
        rail=0.5 * k * x**2, rail_ds=jnp.zeros_like(x))
    x0 = jnp.zeros(dyn.N_STATES)
    L = dyn.loads_at(sample, x0, jnp.zeros(4), vehicle, speed, linear=True)
    return dyn.plant_derivative(x0, L, vehicle, speed)


@eqx.filter_jit
def plant_jacobians(vehicle, speed):
    """``(A, B)``: the plant's ``df/dx`` (20, 20) and ``df/du`` (20, 4) at rest on straight
    track, by forward-mode AD of the equations of motion (the same matrices as
    :func:`~jaxtrack.linearize`, which also checks its inputs; tests/test_reference.py
    compares them). Compiled (an eager call would compile each operation of the Jacobian
    alone)."""
    from jaxtrack.model import dynamics as dyn

    def f(xu):
        x, u = xu[:dyn.N_STATES], xu[dyn.N_STATES:]
        L = dyn.loads_at(dyn.zero_sample(), x, u, vehicle, speed)
        return dyn.plant_derivative(x, L, vehicle, speed)

    J = jax.jacfwd(f)(jnp.zeros(dyn.N_STATES + 4))
    return J[:, :dyn.N_STATES], J[:, dyn.N_STATES:]


def reference_maps(vehicle, speed, reference: str):
    """The maps ``(M, N)`` of the curving forcing ``f0`` to the reference state
    ``x_ref = M f0`` (20, 20) and the feedforward force ``u_ff = N f0`` (4, 20).

    ``quasi_static``: ``N = 0``, ``M = -A^{-1}`` (the passive equilibrium). ``spring_relief``:
    the equilibrium ``x = -A^{-1}(B u + f0)`` whose guide-spring deflections ``S x`` are zero:
    ``u = -(S A^{-1} B)^{-1} S A^{-1} f0``, ``M = -A^{-1}(B N + I)``. ``A``, ``B`` of
    :func:`~jaxtrack.linearize` (numerically: NumPy, float64).
    """
    from jaxtrack.model import dynamics as dyn

    A, B = (np.asarray(M, dtype=float) for M in plant_jacobians(vehicle, speed))
    Ainv = np.linalg.inv(A)
    if reference == "quasi_static":
        N = np.zeros((4, dyn.N_STATES))
    elif reference == "spring_relief":
        x_i = np.asarray(dyn.unit_positions(vehicle), dtype=float)
        S = np.zeros((4, dyn.N_STATES))  # spring deflection d_i = SIDE_i (y_ei - y_b - x_i phi_b)
        for i in range(4):
            S[i, 4 + 4 * i] = dyn.SIDE[i]
            S[i, 0] = -dyn.SIDE[i]
            S[i, 2] = -dyn.SIDE[i] * x_i[i]
        N = -np.linalg.solve(S @ Ainv @ B, S @ Ainv)
    else:
        raise ValueError(f"reference = {reference!r}: must be 'quasi_static' or "
                         "'spring_relief' here")
    M = -Ainv @ (B @ N + np.eye(dyn.N_STATES))
    return jnp.asarray(M), jnp.asarray(N)


def actuator_force(controller: Controller | None, y, model=None, inputs=None):
    """Actuator forces [N] and the derivative of the actuator states for the full state ``y``.

    ``model`` (:class:`~jaxtrack.Model`) and ``inputs`` (the :class:`~jaxtrack.TrackInputs`
    at the C.G.) are needed by a controller with a reference (its ``w``)."""
    if controller is None:
        return jnp.zeros(4, y.dtype), jnp.zeros(0, y.dtype)
    offset = None
    if getattr(controller, "reference", "none") != "none":  # (linearize's open loop has none)
        if model is None or inputs is None:
            raise ValueError("a Controller with a reference needs the model and the track "
                             "inputs at the C.G. (actuator_force(controller, y, model, inputs))")
        offset = controller.offset(inputs, model.vehicle, model.speed)
    u_cmd = controller.command(y[:20]) if offset is None else controller.command(y[:20], offset)
    if not controller.lag:
        return u_cmd, jnp.zeros(0, y.dtype)
    u = y[20:24]
    return u, (u_cmd - u) / controller.tau
