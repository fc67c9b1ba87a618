"""The 10-DOF equations of motion of the guided vehicle and their outputs.

One function, :func:`loads`, evaluates every force of the model from the state; the vector
field (:func:`vector_field`) and the reported quantities (:func:`outputs`) are both built from
it, so what is plotted is exactly what is integrated. The derivation, the sign conventions and
every departure from the printed eqs. (5)-(8) are in docs/model.md (departures D1-D12 are cited
by number in the comments).

Frame: moving with the body C.G.'s station s = s0 + v t along the track centreline, x forward
along the track tangent, y to the left, in the (canted) track plane. Units 0..3 are front-left,
front-right, rear-left, rear-right (the paper's F1..F4). Positive curvature is a left curve.

State (the paper's order, eq. (9)):
``[y_b, dy_b, phi_b, dphi_b, y_e1, dy_e1, phi_e1, dphi_e1, ..., y_e4, dy_e4, phi_e4, dphi_e4]``
with y_ei the lateral displacement of beam i from its preloaded rest position.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxtrack.model.control import actuator_force
from jaxtrack.model.guide import guiding_tire_force, spring_force
from jaxtrack.model.tires import running_tire_loads
from jaxtrack.model.track import TrackInputs

N_UNITS = 4
N_STATES = 4 + 4 * N_UNITS
UNIT_NAMES = ("front_left", "front_right", "rear_left", "rear_right")
#: The units named by the main curve (inner: the side the curve turns to), in the order of
#: every output column, table and figure that names them so.
CURVE_UNIT_NAMES = ("front_inner", "front_outer", "rear_inner", "rear_outer")
SIDE = np.array([1.0, -1.0, 1.0, -1.0])  # sigma_i: +1 left, -1 right
END = np.array([1.0, 1.0, -1.0, -1.0])  # +1 front, -1 rear
TIRE_END = np.array([1.0, -1.0])  # leading, trailing guiding tire of a beam
TIRE_NAMES = ("lead", "trail")
#: The body states in plant order: the one order of every gain and weight on the body states
#: that the API, the CLI, the files and the printouts use (the paper's printed gain is
#: converted to it once, in model/paper.py).
BODY_STATE_NAMES = ("y_b", "dy_b", "phi_b", "dphi_b")
STATE_NAMES = BODY_STATE_NAMES + tuple(
    f"{q}_e{i + 1}" for i in range(N_UNITS) for q in ("y", "dy", "phi", "dphi"))


class Loads(NamedTuple):
    """Every force of the model at one instant (SI units, see docs/model.md)."""

    s: Any  # station of the body C.G. [m]
    curvature: Any  # [1/m]
    dcurvature_ds: Any  # [1/m^2]
    cant: Any  # [rad]
    dcant_ds: Any  # [rad/m]
    d2cant_ds2: Any  # [rad/m^2]
    spring_deflection: Any  # (4,) outward displacement of the beam from its arm point [m]
    spring_force: Any  # (4,) guide-spring force, compressive positive [N]
    actuator_force: Any  # (4,) actuator force in parallel with the spring [N]
    tire_deflection: Any  # (4, 2) guiding-tire deflection, < 0 means no contact [m]
    tire_force: Any  # (4, 2) guiding-tire radial force [N]
    slip_angle: Any  # (2,) running tires, front and rear [rad]
    running_force: Any  # (2,) lateral force of one running tire, front and rear [N]
    aligning_torque: Any  # (2,) aligning torque of one running tire [N m]
    body_force: Any  # total lateral contact force on the body [N]
    body_moment: Any  # total yaw moment on the body [N m]
    beam_force: Any  # (4,) lateral contact force on each beam [N]
    beam_moment: Any  # (4,) yaw moment on each beam [N m]


def unit_positions(vehicle) -> Any:
    """Longitudinal positions of the guide arms, ``x_i = +-l_x`` [m], shape (4,)."""
    return END * vehicle.l_x


# 4-point Gauss-Legendre rule on [0, 1].
_GL_X = (1 + np.array([-0.8611363115940526, -0.3399810435848563, 0.3399810435848563,
                       0.8611363115940526])) / 2
_GL_W = np.array([0.3478548451374538, 0.6521451548625461, 0.6521451548625461,
                  0.3478548451374538]) / 2


def rail_offset(track, s, x, speed):
    r"""Lateral offset of the guide rail at ``x`` ahead of the C.G. from the C.G. tangent [m].

    The chord offset the printed equations leave out (docs/model.md, D9):
    :math:`c(x) = \int_0^x (x-\tau)\,\kappa(s+\tau)\,d\tau` (small angles), by 4-point
    Gauss-Legendre quadrature of the track's own curvature between the C.G. and the tire, so a
    front tire feels a curve as soon as the curvature begins between it and the C.G. Returns
    ``(c, dc/dt)`` with ``dc/dt = v \int (x-\tau) \kappa'(s+\tau) d\tau`` [m/s]. ``x`` may be
    any shape.
    """
    c, dc_ds = _rail_offset_ds(track, s, jnp.asarray(x))
    return c, speed * dc_ds


def _rail_offset_ds(track, s, x):
    """``(c, dc/ds)`` of :func:`rail_offset` (the station derivative: speed-free) [m], [-]."""
    tau = x[..., None] * _GL_X
    ti = jax.vmap(track.inputs)(jnp.ravel(s + tau))
    k = ti.curvature.reshape(tau.shape)
    dk = ti.dcurvature_ds.reshape(tau.shape)
    w = _GL_W * (1 - _GL_X)
    return x**2 * jnp.sum(w * k, -1), x**2 * jnp.sum(w * dk, -1)


class TrackSample(NamedTuple):
    """What the model reads of the track at one instant: the protocol between the two.

    Everything is a function of the C.G. station and the vehicle's geometry only (no speed, no
    time), so a table of samples at given stations serves every speed (the rollout tabulates
    it once per run or once per batch).

    Attributes:
        s: station of the body C.G. [m].
        inputs: :class:`~jaxtrack.TrackInputs` at the C.G. (curvature and cant with their
            station derivatives).
        rail: (2, 2) chord offset of the guide rail at the front and rear guiding-tire stations
            (lead, trail) from the C.G. tangent [m] (:func:`rail_offset`, D9).
        rail_ds: (2, 2) its derivative along the track [-] (times v: the rate the tires see).
        irregularity: (4, 2) lateral displacement [m] (+ left) of the rail each guiding tire
            runs on (unit i's own side: units 0, 2 the left rail, 1, 3 the right rail) from
            the design alignment, at that tire's own station (:func:`tire_stations`; zero on
            a track without ``rail_irregularity``, docs/model.md "Rail irregularities").
        irregularity_ds: (4, 2) its derivative along the track [-].
    """

    s: Any
    inputs: Any
    rail: Any
    rail_ds: Any
    irregularity: Any
    irregularity_ds: Any


def tire_stations(vehicle) -> Any:
    """Positions of the guiding tires ahead of the C.G. [m], (4, 2): unit, lead/trail."""
    return unit_positions(vehicle)[:, None] + TIRE_END[None, :] * vehicle.l_g


#: The :class:`~jaxtrack.VehicleParams` fields that decide where :func:`track_sample` reads the
#: track (the arm positions and the guiding tires' offset): a table of samples made for one
#: vehicle serves every vehicle that differs from it in other fields only.
READING_FIELDS = ("l_x", "l_g")


def reading_offsets(vehicle) -> Any:
    """Offsets from the C.G. [m] of every station at which :func:`track_sample` reads the track:
    the C.G. and the Gauss-Legendre nodes of the four rail-offset integrals, (17,)."""
    nodes = tire_stations(vehicle)[::2][..., None] * _GL_X
    return jnp.concatenate([jnp.zeros(1), jnp.ravel(nodes)])


def track_sample(track, s, vehicle) -> TrackSample:
    """Read ``track`` (anything with ``inputs(s) -> TrackInputs``) for the C.G. at ``s`` [m].

    The left and right tires of a unit are at the same station and share the offset, so the
    rail is read at the 2 x 2 stations of units 0 (front) and 2 (rear).
    """
    c, dc_ds = _rail_offset_ds(track, s, tire_stations(vehicle)[::2])
    r, dr_ds = rail_irregularity_at(track, s, vehicle)
    return TrackSample(s, track.inputs(s), c, dc_ds, r, dr_ds)


def rail_irregularity_at(track, s, vehicle):
    """``(r, dr/ds)``, (4, 2) each: the displacement [m] (+ left) of the rail that each guiding
    tire runs on, at the tire's own station ``s + x_i +- l_g``, and its station derivative [-].

    Read from ``track.rail_irregularity(stations) -> (left, right)`` (a
    :class:`~jaxtrack.Guideway`); zeros for a track without it. Units 0, 2 read the left rail,
    1, 3 the right one.
    """
    s = jnp.asarray(s, float)
    stations = s + tire_stations(vehicle)
    if not hasattr(track, "rail_irregularity"):
        z = jnp.zeros_like(stations)
        return z, z

    def own_rail(st):
        left, right = track.rail_irregularity(st)
        return jnp.where((SIDE > 0)[:, None], left, right)

    return jax.jvp(own_rail, (stations,), (jnp.ones_like(stations),))


def zero_sample(dtype=float) -> TrackSample:
    """The straight, level track's sample (the linearisation point)."""
    z = jnp.zeros((), dtype)
    zz = jnp.zeros((2, 2), dtype)
    z4 = jnp.zeros((N_UNITS, 2), dtype)
    return TrackSample(z, TrackInputs(z, z, z, z, z), zz, zz, z4, z4)


def loads(t, x, u, vehicle, track, speed, s0) -> Loads:
    """All forces at time ``t`` [s] for plant state ``x`` (20,) and actuator forces ``u`` (4,)."""
    return loads_at(track_sample(track, s0 + speed * t, vehicle), x, u, vehicle, speed)


def loads_at(sample: TrackSample, x, u, vehicle, speed, linear: bool = False) -> Loads:
    """All forces for plant state ``x`` (20,) and actuator forces ``u`` (4,) [N], given what the
    model reads of the track (:class:`TrackSample`).

    ``linear=True`` (static) replaces the two piecewise laws by their in-contact, inside-the-stop
    branches (tire ``K delta + C d(delta)/dt``, spring ``F_p + K_g u + C_g du/dt``): the model
    whose linear part the exponential integrator takes exactly, so that its track forcing is
    the forcing of an all-in-contact vehicle whatever the rest state (numerics/exponential.py).
    """
    p, v = vehicle, speed
    ti = sample.inputs
    kap, dkap = ti.curvature, ti.dcurvature_ds
    y_b, dy_b, phi_b, dphi_b = x[0], x[1], x[2], x[3]
    beams = x[4:].reshape(N_UNITS, 4)
    y_e, dy_e, phi_e, dphi_e = beams[:, 0], beams[:, 1], beams[:, 2], beams[:, 3]
    x_i = unit_positions(p)

    # Guide spring between the arm point on the (yawing) body and the sliding block (D3).
    d = SIDE * (y_e - (y_b + x_i * phi_b))
    dd = SIDE * (dy_e - (dy_b + x_i * dphi_b))
    if linear:
        F_s = p.F_p + p.K_g * (-d) + p.C_g * (-dd)
    else:
        F_s = spring_force(-d, -dd, p.F_p, p.K_g, p.C_g, p.u_stop, p.K_stop, p.stop_width)
    F_unit = F_s + u

    # Guiding tires at x_i +- l_g against the curved rail (D1, D9); left and right tires at
    # the same station share the centreline offset (front: units 0, 1; rear: 2, 3); each
    # tire adds its own rail's displacement as built at its own station (D14): a rail moved
    # towards a tire's own side takes the rail away from the tire and unloads it.
    c = jnp.repeat(sample.rail, 2, axis=0) + sample.irregularity
    dc = v * (jnp.repeat(sample.rail_ds, 2, axis=0) + sample.irregularity_ds)
    delta0 = p.F_p / (2 * p.K_gw)  # each of the two tires carries F_p / 2 at rest (D1)
    delta = delta0 + SIDE[:, None] * (y_e[:, None] + TIRE_END * p.l_g * phi_e[:, None] - c)
    ddelta = SIDE[:, None] * (dy_e[:, None] + TIRE_END * p.l_g * dphi_e[:, None] - dc)
    if linear:
        F_t = p.K_gw * delta + p.C_gw * ddelta
    else:
        F_t = guiding_tire_force(delta, ddelta, p.K_gw, p.C_gw, p.contact_width)

    # Running tires, two per axle at +-l_r (D4-D6).
    alpha, F_y, M_z = running_tire_loads(phi_b, dy_b, dphi_b, v, kap, p.K_alpha, p.K_alpha_p,
                                         p.l_r)
    x_r = jnp.stack([p.l_r, -p.l_r])

    body_force = -jnp.sum(SIDE * F_unit) + 2 * jnp.sum(F_y)
    body_moment = -jnp.sum(x_i * SIDE * F_unit) + 2 * jnp.sum(x_r * F_y) + 2 * jnp.sum(M_z)
    beam_force = SIDE * F_unit - SIDE * (F_t[:, 0] + F_t[:, 1])
    # Tire couple, and the pivot force acting l_e off the beam C.G. (D8: whole force, F_p in).
    beam_moment = -SIDE * p.l_g * (F_t[:, 0] - F_t[:, 1]) - p.l_e * phi_e * F_unit
    return Loads(sample.s, kap, dkap, ti.cant, ti.dcant_ds, ti.d2cant_ds2, d, F_s, u, delta,
                 F_t, alpha, F_y, M_z, body_force, body_moment, beam_force, beam_moment)


def quasi_static_lateral_acceleration(speed, curvature, cant, g):
    r"""Quasi-static in-plane lateral acceleration ``v^2 kappa cos(theta) - g sin(theta)``.

    The unbalanced lateral acceleration of steady curving at speed ``v`` [m/s] on a curve of
    curvature ``kappa = 1/R`` [1/m] and cant angle ``theta`` [rad], with gravity ``g``
    [m/s^2] (pass the vehicle's ``g``): what the guide springs and running tires supply in
    steady curving (D2, D7). The one place the formula is written: on floats and NumPy arrays
    it computes with NumPy (a NumPy result), on JAX arrays and tracers with ``jax.numpy``.
    """
    xp = jnp if any(isinstance(a, jax.Array) for a in (speed, curvature, cant, g)) else np
    return speed**2 * curvature * xp.cos(cant) - g * xp.sin(cant)


def contact_loss_speed(vehicle, curvature, cant):
    r"""Quasi-static estimate of the speed [m/s] above which the inner guiding tires unload on
    a curve of curvature ``kappa`` [1/m] (signed, positive left) and cant ``theta`` [rad].

    In steady curving the four guide units share the unbalanced lateral force ``m_b a``
    (``a`` from :func:`quasi_static_lateral_acceleration`), so each inner unit carries
    ``F_p - m_b a / 4`` and its tires unload at ``a = 4 F_p / m_b``:
    ``v^2 = (4 F_p / m_b + g sin(theta')) / (|kappa| cos(theta'))`` with ``theta'`` the cant
    towards the inside of the curve. The running tires' share of the force (which raises the
    limit) and the transition's transient (which lowers it) are left out: an estimate, not a
    bound. ``inf`` on straight track. Floats and NumPy arrays in, NumPy out.
    """
    k = np.asarray(curvature, dtype=float)
    th = np.sign(k) * np.asarray(cant, dtype=float)
    p = vehicle
    limit = 4.0 * float(p.F_p) / float(p.m_b)
    num = limit + float(p.g) * np.sin(th)
    den = np.abs(k) * np.cos(th)
    with np.errstate(divide="ignore", invalid="ignore"):
        v2 = np.where(den > 0, num / np.where(den > 0, den, 1.0), np.inf)
    return np.sqrt(np.where(v2 > 0, v2, np.inf))


def inertial_terms(L: Loads, vehicle, speed):
    """Track-induced accelerations: returns ``(a_frame, a_cant, alpha_frame)``.

    ``a_frame = v^2 kappa cos(theta) - g sin(theta)`` [m/s^2] is the in-plane lateral
    acceleration of the moving frame less gravity's in-plane component (D2, D7);
    ``a_cant = h_c v^2 theta''`` [m/s^2] the lateral acceleration of the C.G. from the cant
    rate of change (D5); ``alpha_frame = v^2 kappa'`` [rad/s^2] the frame's yaw acceleration,
    which acts on every body through its own inertia (D10).
    """
    v2 = speed**2
    a_frame = quasi_static_lateral_acceleration(speed, L.curvature, L.cant, vehicle.g)
    return a_frame, vehicle.h_c * v2 * L.d2cant_ds2, v2 * L.dcurvature_ds


def accelerations(L: Loads, vehicle, speed):
    """Body and beam accelerations from the loads: ``(ddy_b, ddphi_b, ddy_e, ddphi_e)``."""
    p = vehicle
    a_frame, a_cant, alpha_frame = inertial_terms(L, p, speed)
    ddy_b = L.body_force / p.m_b - a_frame - a_cant
    ddphi_b = L.body_moment / p.J_bz - alpha_frame
    ddy_e = L.beam_force / p.m_e - a_frame - alpha_frame * unit_positions(p)
    ddphi_e = L.beam_moment / p.J_ez - alpha_frame
    return ddy_b, ddphi_b, ddy_e, ddphi_e


def plant_derivative(x, L: Loads, vehicle, speed):
    """d/dt of the 20 plant states from the loads."""
    ddy_b, ddphi_b, ddy_e, ddphi_e = accelerations(L, vehicle, speed)
    beams = x[4:].reshape(N_UNITS, 4)
    dbeams = jnp.stack([beams[:, 1], ddy_e, beams[:, 3], ddphi_e], axis=1)
    return jnp.concatenate([jnp.stack([x[1], ddy_b, x[3], ddphi_b]), dbeams.reshape(-1)])


def lateral_acceleration(L: Loads, vehicle):
    """Body lateral acceleration in the track plane felt at the C.G. [m/s^2], +y positive.

    The specific force of an accelerometer fixed to the body: contact forces over mass, equal
    to ``ddy_b + v^2 kappa cos(theta) + h_c theta_tt - g sin(theta)`` (uncompensated).
    """
    return L.body_force / vehicle.m_b


class Model(eqx.Module):
    """Everything the vector field needs, as one pytree (diffrax's ``args``).

    Attributes:
        vehicle: :class:`~jaxtrack.VehicleParams`.
        track: :class:`~jaxtrack.Track`.
        speed: constant forward speed v [m/s].
        s0: station of the body C.G. at t = 0 [m].
        controller: :class:`~jaxtrack.Controller` or None (passive).
    """

    vehicle: Any
    track: Any
    speed: Any
    s0: Any = 0.0
    controller: Any = None

    @property
    def n_states(self) -> int:
        return N_STATES + (0 if self.controller is None else self.controller.n_states)


def _loads_of(t, y, m: Model) -> Loads:
    return outputs_at(track_sample(m.track, m.s0 + m.speed * t, m.vehicle), y, m)[0]


def controller_force(controller, y, model=None, inputs=None):
    """Actuator forces [N] and the controller-state rates known before the loads: a
    measurement-driven controller (``jaxtrack.ObserverController``, which has ``rates``)
    gives its rates only from the loads (:func:`controller_rates`). ``model`` and ``inputs``
    (the track at the C.G.) serve a controller with a reference."""
    if hasattr(controller, "rates"):
        return controller.force(y), None
    return actuator_force(controller, y, model, inputs)


def controller_rates(controller, y, L: Loads, du, vehicle, speed):
    """The controller-state rates: ``du`` of :func:`controller_force`, or those of a
    measurement-driven controller from the loads ``L`` of the same instant."""
    return controller.rates(y, L, vehicle, speed) if du is None else du


def field_at(sample: TrackSample, y, m: Model):
    """The right-hand side for a given track sample (the rollout's tabulated form)."""
    u, du = controller_force(m.controller, y, m, sample.inputs)
    L = loads_at(sample, y[:N_STATES], u, m.vehicle, m.speed)
    du = controller_rates(m.controller, y, L, du, m.vehicle, m.speed)
    return jnp.concatenate([plant_derivative(y[:N_STATES], L, m.vehicle, m.speed), du])


def outputs_at(sample: TrackSample, y, m: Model) -> tuple[Loads, Any]:
    """The loads and the felt lateral acceleration for a given track sample."""
    u, _ = controller_force(m.controller, y, m, sample.inputs)
    L = loads_at(sample, y[:N_STATES], u, m.vehicle, m.speed)
    return L, lateral_acceleration(L, m.vehicle)


def vector_field(t, y, m: Model):
    """The model's ODE right-hand side ``dy/dt = f(t, y, m)`` (diffrax convention)."""
    return field_at(track_sample(m.track, m.s0 + m.speed * t, m.vehicle), y, m)


def outputs(t, y, m: Model) -> tuple[Loads, Any]:
    """The loads and the felt lateral acceleration at one instant (vmap over time)."""
    return outputs_at(track_sample(m.track, m.s0 + m.speed * t, m.vehicle), y, m)
