"""Active guidance: state feedback on the guide-unit actuators.

An actuator acts in parallel with each guide spring, between the guide arm (body) and the
sliding block, with the spring's sign convention: a positive force pushes the beam outward and
the body inward (docs/model.md, "Actuators"). ``u = -K x`` on the four body states or on all 20
plant states (track-relative, as eq. (11)), optionally saturated at ``u_max`` and delayed by a
first-order lag ``tau``.
"""

from __future__ import annotations

from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

BODY_STATES = (0, 1, 2, 3)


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
    """

    K: Any = eqx.field(converter=lambda x: jnp.asarray(x, dtype=float))
    u_max: Any = eqx.field(default=float("inf"), converter=lambda x: jnp.asarray(x, dtype=float))
    tau: Any = eqx.field(default=0.0, converter=lambda x: jnp.asarray(x, dtype=float))
    lag: bool = eqx.field(static=True, default=False)

    def __check_init__(self) -> None:
        shape = jnp.shape(self.K)
        if len(shape) != 2 or shape[0] != 4 or shape[1] not in (4, 20):
            raise ValueError(f"Controller.K must have shape (4, 4) or (4, 20), got {shape}")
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
        return (f"Controller({gain} on [{states}] (N/m, N s/m, N/rad, N s/rad), {limits}, "
                f"lag={self.lag})")

    __str__ = __repr__

    @property
    def n_states(self) -> int:
        """Number of extra states (the actuator forces when lagged)."""
        return 4 if self.lag else 0

    def command(self, x_plant):
        """Saturated commanded force ``clip(-K x, -u_max, u_max)`` [N], shape (4,)."""
        x_fb = x_plant[:4] if self.K.shape[1] == 4 else x_plant
        u = -(self.K @ x_fb)
        return jnp.clip(u, -self.u_max, self.u_max)


def actuator_force(controller: Controller | None, y):
    """Actuator forces [N] and the derivative of the actuator states for the full state ``y``."""
    if controller is None:
        return jnp.zeros(4, y.dtype), jnp.zeros(0, y.dtype)
    u_cmd = controller.command(y[:20])
    if not controller.lag:
        return u_cmd, jnp.zeros(0, y.dtype)
    u = y[20:24]
    return u, (u_cmd - u) / controller.tau
