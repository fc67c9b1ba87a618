"""Physics of the 10-DOF model: equilibria, balances, symmetry and the sign of every term.

Each sign test states the physical fact it checks; flipping the corresponding term in
jaxtrack/_dynamics.py, _tires.py or _guide.py makes it fail.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import fsolve

import jaxtrack as jt
from jaxtrack.model.dynamics import END, SIDE

V = 20.0
VEH = jt.VehicleParams.paper()


def const_track(curvature=0.0, dcurv=0.0, cant=0.0, dcant=0.0, d2cant=0.0):
    """Constant track inputs, to evaluate the vector field at a chosen point."""

    class _T:
        def inputs(self, s):
            z = jnp.zeros_like(jnp.asarray(s, float))
            return jt.TrackInputs(z + curvature, z + dcurv, z + cant, z + dcant, z + d2cant)

    return _T()


def f(y, vehicle=VEH, speed=V, u=None, **track_inputs):
    """(dx/dt, loads) of the plant at state ``y``, forces ``u``, on the constant track."""
    inputs = dict.fromkeys(("curvature", "dcurv", "cant", "dcant", "d2cant"), 0.0)
    inputs.update(track_inputs)  # all five, always: one compiled program for every call
    return _f(jnp.asarray(y, float), vehicle, jnp.asarray(speed, float),
              jnp.zeros(4) if u is None else jnp.asarray(u, float),
              {k: jnp.asarray(x, float) for k, x in inputs.items()})


@eqx.filter_jit  # (op by op, each of its operations would compile alone)
def _f(y, vehicle, speed, u, track_inputs):
    from jaxtrack.model.dynamics import plant_derivative

    L = jt.loads(0.0, y, u, vehicle, const_track(**track_inputs), speed, 0.0)
    return plant_derivative(y, L, vehicle, speed), L


@jax.jit
def _jac(vehicle, speed):
    return jax.jacfwd(lambda y: f(y, vehicle, speed)[0])(jnp.zeros(20))


def jac(vehicle=VEH, speed=V):
    """The straight-track linearisation (compiled once, reused for every parameter set)."""
    return np.asarray(_jac(vehicle, jnp.asarray(speed, float)))


# ---------------------------------------------------------------- equilibrium and symmetry

def test_rest_is_equilibrium_with_preload():
    dy, L = f(np.zeros(20))
    assert np.abs(np.asarray(dy)).max() == 0.0
    np.testing.assert_allclose(L.spring_force, VEH.F_p, rtol=1e-15)
    # each of the two guiding tires of a beam carries half the preload (departure D1)
    np.testing.assert_allclose(L.tire_force, VEH.F_p / 2, rtol=1e-12)


def test_straight_track_from_rest_stays_at_rest():
    track = jt.Track.from_segments([jt.Straight(60.0)])
    traj = jt.simulate(VEH, track, V, dt_save=0.05)
    assert np.abs(np.asarray(traj.y)).max() < 1e-14
    np.testing.assert_allclose(traj.loads.spring_force, VEH.F_p, rtol=1e-13)


def test_linearisation_is_left_right_symmetric():
    """Mirroring y -> -y maps the straight-track linear model onto itself."""
    A = jac()
    # mirror: body y, phi change sign; unit FL <-> FR, RL <-> RR and beam coords change sign
    P = np.zeros((20, 20))
    P[:4, :4] = -np.eye(4)
    for i, j in [(0, 1), (1, 0), (2, 3), (3, 2)]:
        P[4 + 4 * i:8 + 4 * i, 4 + 4 * j:8 + 4 * j] = -np.eye(4)
    np.testing.assert_allclose(P @ A @ P.T, A, rtol=0, atol=1e-9 * np.abs(A).max())


def test_body_modes_stable_and_beams_fast():
    w = np.linalg.eigvals(jac())
    assert np.all(w.real < 0)
    slow = np.sort(np.abs(w))[:4]
    assert np.all(slow < 15.0) and np.sort(np.abs(w))[4] > 25.0


# ---------------------------------------------------------------- signs of each term

def dA_dparam(name, rel=1e-6):
    """Central-difference derivative of the linearised A with respect to one parameter."""
    p0 = float(getattr(VEH, name))
    h = rel * p0
    Ap = jac(VEH.replace(**{name: p0 + h}))
    Am = jac(VEH.replace(**{name: p0 - h}))
    return (Ap - Am) / (2 * h)


def test_cornering_force_sign():
    """A tire heading left of its motion is pushed left; lateral velocity is damped."""
    d = dA_dparam("K_alpha")
    np.testing.assert_allclose(d[1, 2], 4 / VEH.m_b, rtol=1e-6)  # d(ddy_b)/d(phi_b)
    np.testing.assert_allclose(d[1, 1], -4 / (VEH.m_b * V), rtol=1e-6)  # damping
    np.testing.assert_allclose(d[3, 3], -4 * VEH.l_r**2 / (VEH.J_bz * V), rtol=1e-6)


def test_aligning_torque_sign():
    """The aligning torque turns the tire back to its direction of motion: yaw stiffness."""
    d = dA_dparam("K_alpha_p")
    np.testing.assert_allclose(d[3, 2], -4 / VEH.J_bz, rtol=1e-6)
    np.testing.assert_allclose(d[3, 1], 4 / (VEH.J_bz * V), rtol=1e-6)


def test_guide_spring_restores_body_and_couples_arm_yaw():
    d = dA_dparam("K_g")
    np.testing.assert_allclose(d[1, 0], -4 / VEH.m_b, rtol=1e-6)
    np.testing.assert_allclose(d[3, 2], -4 * VEH.l_x**2 / VEH.J_bz, rtol=1e-6)
    # the front-left beam is pulled along by the body's yaw through its arm at +l_x (D3)
    np.testing.assert_allclose(d[5, 2], VEH.l_x / VEH.m_e, rtol=1e-6)
    dc = dA_dparam("C_g")
    np.testing.assert_allclose(dc[1, 1], -4 / VEH.m_b, rtol=1e-6)


def test_guiding_tire_couple_and_pivot_moment():
    d = dA_dparam("K_gw")
    np.testing.assert_allclose(d[7, 6], -2 * VEH.l_g**2 / VEH.J_ez, rtol=1e-6)
    np.testing.assert_allclose(d[5, 4], -2 / VEH.m_e, rtol=1e-6)
    dle = dA_dparam("l_e")  # the whole pivot force F_p acts at l_e (D8)
    np.testing.assert_allclose(dle[7, 6], -VEH.F_p / VEH.J_ez, rtol=1e-6)


def test_curving_slip_of_rigid_axles():
    """On a left curve with the body on the tangent, the front tire's motion points left of
    its heading (force to the right, outward) and the rear's the opposite (D4)."""
    k = 1 / 720
    _, L = f(np.zeros(20), curvature=k)
    np.testing.assert_allclose(L.slip_angle, [-k * VEH.l_r, k * VEH.l_r], rtol=1e-12)
    np.testing.assert_allclose(L.running_force, VEH.K_alpha * np.array([-k, k]) * VEH.l_r)
    # net tire yaw moment -4 K_alpha kappa l_r^2 turns the nose out of the curve
    tire_moment = 2 * VEH.l_r * (L.running_force[0] - L.running_force[1]) + 2 * np.sum(
        L.aligning_torque)
    np.testing.assert_allclose(tire_moment, -4 * VEH.K_alpha * k * VEH.l_r**2, rtol=1e-12)


def test_centrifugal_and_cant_gravity_directions():
    """Below the balance speed the cant pulls the body inward (inner springs compress), above
    it the centrifugal load pushes it outward."""
    k, th = 1 / 720, np.radians(3.0)
    slow, _ = f(np.zeros(20), speed=5.0, curvature=k, cant=th)
    fast, _ = f(np.zeros(20), speed=30.0, curvature=k, cant=th)
    np.testing.assert_allclose(slow[1], -(25 * k * np.cos(th) - VEH.g * np.sin(th)), rtol=1e-12)
    assert slow[1] > 0 and fast[1] < 0  # +y is the inner side of a left curve
    # the beams feel the in-plane load through their own mass too (D7)
    beams, _ = f(np.zeros(20), speed=5.0, cant=th)
    np.testing.assert_allclose(beams[5::4], VEH.g * np.sin(th), rtol=1e-12)


def test_cant_acceleration_and_frame_yaw_acceleration():
    """As the cant starts to rise the C.G. above the roll axis is thrown outward relative to
    the track (D5); as the curvature starts to grow the body lags the turning frame (D10)."""
    d2 = 1e-5
    dy, _ = f(np.zeros(20), d2cant=d2)
    np.testing.assert_allclose(dy[1], -VEH.h_c * V**2 * d2, rtol=1e-12)
    dk = 2e-5
    dy, L = f(np.zeros(20), dcurv=dk)
    np.testing.assert_allclose(dy[3], -(V**2) * dk, rtol=1e-12)
    # beams: what is left after their contact loads is the frame's rotation acting on their
    # own inertia, including the tangential acceleration v^2 kappa' x_i at their station
    np.testing.assert_allclose(dy[7::4] - L.beam_moment / VEH.J_ez, -(V**2) * dk, rtol=1e-9)
    np.testing.assert_allclose(dy[5::4] - L.beam_force / VEH.m_e, -(V**2) * dk * END * VEH.l_x,
                               rtol=1e-9)


def test_chord_offset_moves_rail_toward_centre():
    """On a left curve the rail at the guide stations lies on +y of the C.G. tangent: the
    left (inner) tires are unloaded, the right (outer) ones pressed (D9)."""
    k = 1 / 720
    _, L = f(np.zeros(20), curvature=k)
    c = k * (END[:, None] * VEH.l_x + np.array([1.0, -1.0]) * VEH.l_g) ** 2 / 2
    np.testing.assert_allclose(L.tire_deflection, VEH.F_p / (2 * VEH.K_gw) - SIDE[:, None] * c,
                               rtol=1e-12)


def test_actuator_sign():
    """A positive actuator force pushes its beam outward and the body inward."""
    dy, _ = f(np.zeros(20), u=[100.0, 0, 0, 0])  # front-left unit
    assert dy[1] < 0 and dy[3] < 0  # body pushed right, nose turned right
    np.testing.assert_allclose(dy[5], 100.0 / VEH.m_e, rtol=1e-12)


def test_unilateral_guiding_tire():
    from jaxtrack.model.guide import guiding_tire_force

    F = guiding_tire_force(jnp.array([-1e-3, 0.0, 1e-3]), jnp.array([0.5, 0.0, -0.5]), 320e3,
                           6400.0, 5.0)
    assert float(F[0]) == 0.0  # no contact: no force even when approaching
    assert float(F[2]) == 0.0  # separating fast: never a pull
    np.testing.assert_allclose(float(F[1]), 5.0 / 8)  # corner rounded over the contact width
    # in contact it is exactly the Kelvin-Voigt law of eq. (1)
    np.testing.assert_allclose(guiding_tire_force(2e-3, 0.01, 320e3, 6400.0, 5.0),
                               320e3 * 2e-3 + 6400 * 0.01, rtol=1e-14)


def test_spring_characteristic_stiffens_beyond_stop():
    from jaxtrack.model.guide import spring_force

    p = VEH
    u = jnp.array([0.0, 0.01, 0.02, -0.02])
    F = spring_force(u, 0.0, p.F_p, p.K_g, p.C_g, p.u_stop, p.K_stop, p.stop_width)
    np.testing.assert_allclose(F[:2], p.F_p + p.K_g * u[:2], rtol=1e-15)
    expect = p.F_p + p.K_g * p.u_stop + p.K_stop * (0.02 - p.u_stop)
    np.testing.assert_allclose(F[2], expect, rtol=1e-14)
    np.testing.assert_allclose(F[3], 2 * p.F_p - expect, rtol=1e-14)


# ---------------------------------------------------------------- steady curving balance

def steady_state_reference(vehicle, speed, k, th):
    """Independent NumPy solution of the static equilibrium on a constant curve."""
    p = vehicle
    x = END * p.l_x
    eta = np.array([1.0, -1.0])
    a_f = speed**2 * k * np.cos(th) - p.g * np.sin(th)
    d0 = p.F_p / (2 * p.K_gw)

    def eqs(z):
        yb, pb, ye, pe = z[0], z[1], z[2:6], z[6:10]
        F = p.F_p + p.K_g * SIDE * (yb + x * pb - ye)  # compression grows when beam moves in
        xt = x[:, None] + eta * p.l_g
        Ft = p.K_gw * (d0 + SIDE[:, None] * (ye[:, None] + eta * p.l_g * pe[:, None]
                                             - k * xt**2 / 2))
        af, ar = pb - k * p.l_r, pb + k * p.l_r
        Ff, Fr = p.K_alpha * af, p.K_alpha * ar
        body = -np.sum(SIDE * F) + 2 * (Ff + Fr) - p.m_b * a_f
        yaw = -np.sum(x * SIDE * F) + 2 * p.l_r * (Ff - Fr) - 2 * p.K_alpha_p * (af + ar)
        beam = SIDE * F - SIDE * Ft.sum(1) - p.m_e * a_f
        beamyaw = -SIDE * p.l_g * (Ft[:, 0] - Ft[:, 1]) - p.l_e * pe * F
        return np.concatenate([[body / 1e3, yaw / 1e3], beam / 1e3, beamyaw / 1e3])

    z = fsolve(eqs, np.zeros(10), xtol=1e-13)
    yb, pb, ye = z[0], z[1], z[2:6]
    F = p.F_p + p.K_g * SIDE * (yb + x * pb - ye)
    return dict(y_b=yb, phi_b=pb, spring_force=F, a=a_f)


# Every paper-track run here is saved every 10 ms (simulate's default; 1201 samples at 20 m/s):
# the exponential integrator meets 0.01 N there at one step per sample, so they share one
# compiled rollout with each other and with tests/test_active.py and tests/test_cli.py (a
# coarser save interval climbs the substep ladder: a compilation per rung).
@pytest.fixture(scope="module")
def paper_run():
    return jt.simulate(VEH, jt.Track.paper(), V)


def test_steady_curve_balance(paper_run):
    traj = paper_run
    th = float(jt.Track.paper().cant(200.0))
    k = 1 / 720
    ref = steady_state_reference(VEH, V, k, th)
    a_end = float(traj.lat_accel[-1])
    exact = V**2 * k * np.cos(th) - VEH.g * np.sin(th)
    np.testing.assert_allclose(a_end, exact, rtol=1e-6)
    # the lateral contact forces on the body balance the uncompensated load (the body no
    # longer accelerates relative to the track)
    np.testing.assert_allclose(float(traj.loads.body_force[-1]), VEH.m_b * exact, rtol=1e-6)
    np.testing.assert_allclose(float(traj.loads.body_moment[-1]), 0.0, atol=1e-6)
    # the whole static solution, against the independent NumPy equilibrium
    np.testing.assert_allclose(float(traj.y[-1, 0]), ref["y_b"], rtol=1e-5)
    np.testing.assert_allclose(float(traj.y[-1, 2]), ref["phi_b"], rtol=1e-5)
    np.testing.assert_allclose(np.asarray(traj.loads.spring_force[-1]), ref["spring_force"],
                               rtol=1e-7)


def test_steady_lateral_acceleration_small_angle_formula():
    """v^2/R - g theta (the issue's small-angle check) holds within 1 % where the net is not a
    near-cancellation (25 m/s); at 20 m/s exact trigonometry matters at the 1.4 % level."""
    track = jt.Track.paper()
    th = float(track.cant(200.0))
    # 9.6 s saved every 8 ms: the 1201 samples of the 20 m/s runs (the same compiled rollout)
    traj = jt.simulate(VEH, track, 25.0, dt_save=0.008)
    assert len(traj.t) == 1201
    small = 25.0**2 / 720 - VEH.g * th
    np.testing.assert_allclose(float(traj.lat_accel[-1]), small, rtol=1e-2)


def test_curve_entry_front_before_rear(paper_run):
    c = paper_run.columns()
    t = c["t_s"]

    def onset(name, tol=1.0):
        return t[np.argmax(np.abs(c[name] - VEH.F_p) > tol)]

    assert onset("guide_force_front_inner_N") < onset("guide_force_rear_inner_N")
    assert onset("guide_force_front_outer_N") < onset("guide_force_rear_outer_N")


def test_mirror_symmetry_left_right():
    left = jt.simulate(VEH, jt.Track.paper("left"), V)
    right = jt.simulate(VEH, jt.Track.paper("right"), V)
    cl, cr = left.columns(), right.columns()
    scale = {"N": 1.0}
    for name in cl:
        a, b = cl[name], cr[name]
        signed = name in ("curvature_1_m", "cant_rad", "y_body_m", "yaw_body_rad",
                          "yaw_rate_body_rad_s", "yaw_rate_abs_body_rad_s",
                          "lat_accel_body_m_s2", "lat_vel_body_m_s",
                          "running_tire_force_front_N", "running_tire_force_rear_N",
                          "running_tire_torque_front_N_m", "running_tire_torque_rear_N_m",
                          "slip_angle_front_rad", "slip_angle_rear_rad") or name.startswith(
                              ("y_beam", "yaw_beam"))
        expect = -b if signed else b
        # equal to the solver tolerance (rtol 1e-8): the step sequences differ by round-off
        tol = 1e-6 * max(np.abs(a).max(), scale.get(name.rsplit("_", 1)[-1], 1e-12))
        np.testing.assert_allclose(a, expect, atol=tol, err_msg=name)
    # and inner/outer really are different on a canted curve
    assert abs(cl["guide_force_front_inner_N"][-1] - cl["guide_force_front_outer_N"][-1]) > 10


def test_contact_loss_is_reported():
    """A weak preload on a short curve entry: the inner guiding tires lift, and the summary
    says so (the contact is nonlinear: how accurately such a run is integrated is
    tests/test_rollout.py's contact-loss case, against Dopri8). A 200 N force tolerance keeps
    the exponential integrator's first rung (estimate 79 N) instead of handing the run to the
    adaptive reference, which costs a compilation of its own; the lift is 0.9 mm either way.
    The paper run keeping contact is test_cli's default-run check."""
    short = jt.Track.from_segments([jt.Straight(10.0), jt.Transition(30.0),
                                    jt.Arc(20.0, 720.0, 0.09)], name="short")
    weak = VEH.replace(F_p=300.0)
    traj = jt.simulate(weak, short, V, settings=jt.SolverSettings(guide_force_tol=200.0))
    assert len(traj.t) == 301 and traj.integration["solver"] == "exponential"
    s = traj.summary()
    assert s["contact"]["contact_lost"] and s["contact"]["min_guide_tire_deflection_m"] < -5e-4
    assert 0.3 < s["contact"]["first_loss_t_s"] < 1.0  # in the cant ramp (0.5 s to 2 s)
