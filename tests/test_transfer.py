"""The named input/output linear model (jaxtrack/numerics/transfer.py).

References independent of the code under test: `linearize`'s A, B, G; central finite
differences of the simulator's own `outputs` and `vector_field` (a uniform curve through
`ConstantTrack`, open-loop actuator forces); the steady sinusoidal response of the nonlinear
vector field integrated by scipy (Radau); python-control's own evaluation of the transfer
matrix.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate as si

import jaxtrack as jt
from jaxtrack.model.dynamics import Model
from jaxtrack.numerics import transfer as tr

V = 20.0
VEH = jt.VehicleParams.paper()
ACT = tr.ACTUATOR_INPUTS


class OpenLoop(eqx.Module):
    """Prescribed actuator forces [N] (the simulator's controller interface)."""

    u: jax.Array
    lag: bool = eqx.field(static=True, default=False)
    n_states: int = eqx.field(static=True, default=0)

    def command(self, x):
        return self.u


@pytest.fixture(scope="module")
def lin():
    return tr.linearize_io(VEH, V)


@eqx.filter_jit
def _outputs_and_field(y, m):
    return jt.outputs(0.0, y, m), jt.vector_field(0.0, y, m)


def _reference(y, u, k, th):
    """Named outputs of the nonlinear model at one instant, from the public API."""
    # arrays, not Python floats: a float leaf would be static to the jit, one program per value
    m = Model(VEH, jt.ConstantTrack(jnp.asarray(k, float), jnp.asarray(th, float)),
              jnp.asarray(V), 0.0, OpenLoop(jnp.asarray(u)))
    (L, a), dy = _outputs_and_field(y, m)
    return {
        "lat_accel_body_m_s2": a,
        # specific force at x: a_CG + x (absolute yaw acceleration; the frame's is 0 here)
        "lat_accel_front_arm_m_s2": a + VEH.l_x * dy[3],
        "lat_accel_rear_arm_m_s2": a - VEH.l_x * dy[3],
        "yaw_rate_abs_body_rad_s": y[3] + V * k,
        "guide_force_front_right_N": L.spring_force[1],
        "guide_unit_force_rear_left_N": L.spring_force[2] + L.actuator_force[2],
        "actuator_force_rear_right_N": L.actuator_force[3],
        "guide_tire_force_rear_left_trail_N": L.tire_force[2, 1],
        "guide_tire_deflection_front_left_lead_m": L.tire_deflection[0, 0],
        "spring_deflection_front_left_m": L.spring_deflection[0],
        "slip_angle_front_rad": L.slip_angle[0],
        "running_tire_force_rear_N": L.running_force[1],
        "running_tire_torque_rear_N_m": L.aligning_torque[1],
        "y_beam_rear_right_m": y[16],
        "yaw_rate_beam_front_right_rad_s": y[11],
    }


def test_matches_linearize(lin):
    ss = jt.linearize(VEH, V)
    np.testing.assert_allclose(lin.A, ss.A, rtol=1e-12, atol=0)
    np.testing.assert_allclose(lin.B0[:, [lin.input_index(q) for q in ACT]], ss.B, rtol=1e-12)
    np.testing.assert_allclose(lin.B0[:, [lin.input_index("curvature"),
                                          lin.input_index("cant")]], ss.G, rtol=1e-12)
    assert lin.state_names == jt.STATE_NAMES
    assert lin.units["guide_force_front_left_N"] == "N"
    assert lin.units["lat_accel_front_arm_m_s2"] == "m/s^2"
    assert lin.units["curvature"] == "1/m"


def test_C_D_against_finite_differences(lin):
    names = list(_reference(jnp.zeros(20), jnp.zeros(4), 0.0, 0.0))
    ref = jax.jit(lambda y, u, k, th: jnp.stack(list(_reference(y, u, k, th).values())))
    o = [lin.output_index(q) for q in names]
    z20, z4 = jnp.zeros(20), jnp.zeros(4)
    # state steps: 1e-6 m / rad, 1e-5 m/s / rad/s
    h = np.where(np.arange(20) % 2 == 0, 1e-6, 1e-5)
    C_fd = np.stack([(ref(z20.at[j].set(h[j]), z4, 0.0, 0.0)
                      - ref(z20.at[j].set(-h[j]), z4, 0.0, 0.0)) / (2 * h[j])
                     for j in range(20)], axis=1)
    D_fd = [(ref(z20, z4.at[i].set(1.0), 0.0, 0.0) - ref(z20, z4.at[i].set(-1.0), 0.0, 0.0)) / 2
            for i in range(4)]
    D_fd.append((ref(z20, z4, 1e-6, 0.0) - ref(z20, z4, -1e-6, 0.0)) / 2e-6)
    D_fd.append((ref(z20, z4, 0.0, 1e-5) - ref(z20, z4, 0.0, -1e-5)) / 2e-5)
    D_fd = np.stack(D_fd, axis=1)
    i = [lin.input_index(q) for q in ACT + ("curvature", "cant")]
    C, D = np.asarray(lin.C)[o], np.asarray(lin.D0)[o][:, i]
    for k, name in enumerate(names):
        scale = max(np.max(np.abs(C_fd[k])), 1e-300)
        np.testing.assert_allclose(C[k], C_fd[k], atol=1e-6 * scale, err_msg=name)
        scale = max(np.max(np.abs(D_fd[k])), 1e-300)
        np.testing.assert_allclose(D[k], D_fd[k], atol=1e-6 * scale, err_msg=name)
    # not vacuous: the yaw-rate output feels the curvature (the frame turns at v kappa)
    assert D[names.index("yaw_rate_abs_body_rad_s"), 4] == pytest.approx(V)
    assert np.all(np.asarray(lin.D1) == 0) or tr.HAS_RAILS


def test_closed_loop_is_A_minus_BK(lin):
    K = jt.paper_gain()
    cl = tr.linearize_io(VEH, V, controller=jt.Controller(K))
    iu = [lin.input_index(q) for q in ACT]
    Kf = np.zeros((4, 20))
    Kf[:, :4] = K
    np.testing.assert_allclose(cl.A, lin.A - lin.B0[:, iu] @ Kf, rtol=1e-10,
                               atol=1e-10 * np.max(np.abs(lin.A)))
    np.testing.assert_allclose(cl.C[cl.output_index("actuator_force_front_left_N")],
                               -Kf[0], rtol=1e-12)


@pytest.mark.slow
def test_lagged_closed_loop_states():
    """Lagged actuators: 24 states, and the lag pole -1/tau four times with K = 0."""
    lag = tr.linearize_io(VEH, V, controller=jt.Controller(np.zeros((4, 4)), tau=0.02, lag=True),
                          outputs=("y_body_m",))
    assert lag.state_names[-4:] == tr.LAG_STATE_NAMES
    lam = np.linalg.eigvals(np.asarray(lag.A))
    assert np.sum(np.abs(lam + 50.0) < 1e-6) == 4


@pytest.mark.slow
def test_frequency_response_against_nonlinear_sinusoid(lin):
    """A 100 N, 1.5 Hz actuator force at the front-left unit: the steady response of the
    nonlinear vector field (scipy Radau, tight tolerances) against H(j 2 pi f)."""
    f, amp = 1.5, 100.0
    outs = ("lat_accel_body_m_s2", "guide_force_front_right_N", "lat_accel_front_arm_m_s2")
    w = 2 * np.pi * f

    def u_of(t):
        return jnp.zeros(4).at[0].set(amp * jnp.sin(w * t))

    rhs = jax.jit(lambda t, y: jt.vector_field(
        0.0, y, Model(VEH, jt.ConstantTrack(), jnp.asarray(V), 0.0, OpenLoop(u_of(t)))))
    jac = jax.jit(jax.jacfwd(rhs, argnums=1))
    T = 4.0 / f
    t_end = 8.0  # the slowest mode decays as exp(-2.7 t): e^-21 left of the start
    ts = np.linspace(t_end - T, t_end, 200, endpoint=False)
    sol = si.solve_ivp(lambda t, y: np.asarray(rhs(t, y)), (0.0, t_end), np.zeros(20),
                       method="Radau", jac=lambda t, y: np.asarray(jac(t, y)), t_eval=ts,
                       rtol=1e-10, atol=1e-13)
    assert sol.success
    ref = jax.jit(jax.vmap(lambda t, y: jnp.stack(
        [_reference(y, u_of(t), 0.0, 0.0)[q] for q in outs])))
    Y = np.asarray(ref(jnp.asarray(ts), jnp.asarray(sol.y.T)))
    basis = np.stack([np.sin(w * ts), np.cos(w * ts), np.ones_like(ts)], axis=1)
    for k, q in enumerate(outs):
        c, *_ = np.linalg.lstsq(basis, Y[:, k], rcond=None)
        measured = (c[0] + 1j * c[1]) / amp  # y = Im(H amp e^{jwt}) = amp (ReH sin + ImH cos)
        H = complex(tr.frequency_response(lin, f, "u_front_left", q))
        assert abs(measured - H) < 1e-4 * abs(H), (q, measured, H)


def test_frequency_response_static_and_vmap(lin):
    # at f = 0 the response is the static gain -C A^-1 B0 + D0 (linearize's steady state)
    ss = jt.linearize(VEH, V)
    x = ss.steady_state(w=jnp.array([1 / 720.0, 0.0]))
    o = lin.output_index("guide_force_front_left_N")
    i = lin.input_index("curvature")
    static = float(lin.C[o] @ x + lin.D0[o, i] / 720.0)
    H0 = tr.frequency_response(lin, 0.0, "curvature", "guide_force_front_left_N")
    assert float(H0.real) / 720.0 == pytest.approx(static, rel=1e-10)
    # vmapped over frequency: equal to the solve written out at one frequency
    f = jnp.linspace(0.1, 10.0, 7)
    H = tr.frequency_response(lin, f, "u_rear_right", "y_body_m")
    i, o = lin.input_index("u_rear_right"), lin.output_index("y_body_m")
    s = 2j * np.pi * float(f[3])
    H3 = np.asarray(lin.C)[o] @ np.linalg.solve(s * np.eye(20) - np.asarray(lin.A),
                                                np.asarray(lin.B0)[:, i])
    assert complex(H[3]) == pytest.approx(H3, rel=1e-10)


def test_names_refused_with_the_list():
    with pytest.raises(ValueError, match="unknown input 'u_front'.*u_front_left"):
        tr.linearize_io(VEH, V, inputs=("u_front",))
    with pytest.raises(ValueError, match="unknown output 'guide_force_N'"):
        tr.linearize_io(VEH, V, outputs=("guide_force_N",))
    with pytest.raises(ValueError, match="speed = -1.0 m/s"):
        tr.linearize_io(VEH, -1.0)


def test_selection_and_bode_figure(lin, tmp_path):
    from jaxtrack.plots import linear as pl

    sub = lin.select(("u_front_left",) + (("alignment",) if tr.HAS_RAILS else ()),
                     ("y_body_m", "lat_accel_body_m_s2"))
    assert sub.input_names[0] == "u_front_left"
    if tr.HAS_RAILS:  # a side input keeps its eight tire inputs
        assert sub.input_names[1:] == tr.TIRE_INPUTS and sub.side_inputs == tr.SIDE_INPUTS
    i = [lin.input_index(q) for q in sub.input_names]
    o = [lin.output_index(q) for q in sub.output_names]
    np.testing.assert_array_equal(sub.B1, lin.B1[:, i])
    np.testing.assert_array_equal(sub.D0, np.asarray(lin.D0)[o][:, i])
    # the static test's pair and frequency count: its compiled response is reused
    path = pl.bode({"passive": lin}, "u_rear_right", "y_body_m", tmp_path / "bode.png",
                   f_hz=np.logspace(-1, 1, 7), context="test")
    assert path.stat().st_size > 10_000


def test_python_control_round_trip(lin):
    control = pytest.importorskip("control")
    ins = ACT + ("curvature",)
    outs = ("lat_accel_body_m_s2", "guide_force_front_left_N", "y_body_m")
    sys = tr.to_control(lin, ins, outs)
    assert isinstance(sys, control.StateSpace)
    assert list(sys.input_labels) == list(ins) and list(sys.output_labels) == list(outs)
    back = tr.from_control(sys)
    sub = lin.select(ins, outs)
    for name in ("A", "B0", "C", "D0"):
        np.testing.assert_array_equal(getattr(back, name), getattr(sub, name))
    f = 2.3
    G = sys(2j * np.pi * f)  # python-control's own evaluation
    H = np.asarray(tr.frequency_responses(lin, f, ins, outs))[0]
    np.testing.assert_allclose(H, G, rtol=1e-9, atol=1e-12 * np.max(np.abs(G)))
    # a transfer matrix with these names, at f = 0 the static gains of to_control's D - C A^-1 B
    G0 = np.asarray(sys.C) @ np.linalg.solve(-np.asarray(sys.A), np.asarray(sys.B)) + sys.D
    H0 = np.asarray(tr.frequency_responses(lin, 0.0, ins, outs))[0]
    np.testing.assert_allclose(H0.real, G0, rtol=1e-9, atol=1e-12 * np.max(np.abs(G0)))


@pytest.mark.slow
@pytest.mark.skipif(not tr.HAS_RAILS, reason="needs the rail-irregularity hook")
def test_python_control_rail_inputs(lin):
    """A rail input with its rate term: to_control's state change x' = x - B1 r keeps H."""
    pytest.importorskip("control")
    f = 2.3
    ins, outs = ("rail_front_left_lead", "rail_rear_right_trail"), ("lat_accel_body_m_s2",
                                                                    "guide_force_front_left_N")
    sys = tr.to_control(lin, ins, outs)
    G = sys(2j * np.pi * f)
    H = np.asarray(tr.frequency_responses(lin, f, ins, outs))[0]
    np.testing.assert_allclose(H, G, rtol=1e-9, atol=1e-12 * np.max(np.abs(G)))
    assert np.max(np.abs(np.asarray(lin.select(ins, outs).B1))) > 0  # not vacuous
    # a tire's own force against its rail's rate (its damper) is improper: refused by name
    with pytest.raises(ValueError, match="guide_tire_force_front_left_lead_N.*rate of input "
                                         "'rail_front_left_lead'"):
        tr.to_control(lin, ins[:1], ("guide_tire_force_front_left_lead_N",))


@pytest.mark.skipif(not tr.HAS_RAILS, reason="needs the rail-irregularity hook")
def test_rail_inputs_against_finite_differences(lin):
    """B0, B1, D0, D1 of the tire inputs against central differences of loads_at with the
    rail displacement (and its station derivative) under one tire set by hand."""
    from jaxtrack.model import dynamics as dyn

    base = dyn.zero_sample()

    def xdot_and_out(r, r_ds, t):
        irr = jnp.zeros((4, 2)).at[t // 2, t % 2].set(r)
        irr_ds = jnp.zeros((4, 2)).at[t // 2, t % 2].set(r_ds)
        sample = base._replace(irregularity=irr, irregularity_ds=irr_ds)
        m = Model(VEH, None, jnp.asarray(V), 0.0, OpenLoop(jnp.zeros(4)))
        L, a = dyn.outputs_at(sample, jnp.zeros(20), m)
        return dyn.field_at(sample, jnp.zeros(20), m), jnp.stack([L.tire_force[t // 2, t % 2], a])

    for t in (0, 3, 5):
        i = lin.input_index(tr.TIRE_INPUTS[t])
        tire = tr.TIRE_INPUTS[t].removeprefix("rail_")
        o = [lin.output_index(q) for q in (f"guide_tire_force_{tire}_N", "lat_accel_body_m_s2")]
        h = 1e-6
        f_r = [(a - b) / (2 * h) for a, b in zip(xdot_and_out(h, 0.0, t),
                                                 xdot_and_out(-h, 0.0, t), strict=True)]
        # dr/dt = v dr/ds: a step h in dr/dt is h / v in dr/ds
        f_rd = [(a - b) / (2 * h) for a, b in zip(xdot_and_out(0.0, h / V, t),
                                                  xdot_and_out(0.0, -h / V, t), strict=True)]
        for got, want in ((lin.B0[:, i], f_r[0]), (lin.B1[:, i], f_rd[0]),
                          (lin.D0[o, i], f_r[1]), (lin.D1[o, i], f_rd[1])):
            scale = float(np.max(np.abs(want)))
            assert scale > 0
            np.testing.assert_allclose(got, want, atol=1e-6 * scale)
    o = [lin.output_index("guide_tire_force_front_left_lead_N")]
    # not vacuous: the leading tire's force feels its rail (spring and damper)
    i = lin.input_index("rail_front_left_lead")
    assert float(lin.D0[o[0], i]) == pytest.approx(-float(VEH.K_gw))
    assert float(lin.D1[o[0], i]) == pytest.approx(-float(VEH.C_gw))


def _phasor(t, y, w):
    """Complex amplitude Y of ``y = Im(Y e^{jwt}) + const`` by least squares."""
    basis = np.stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)], axis=1)
    c, *_ = np.linalg.lstsq(basis, y, rcond=None)
    return c[0] + 1j * c[1]


@pytest.mark.slow
@pytest.mark.skipif(not tr.HAS_RAILS, reason="needs the rail-irregularity hook")
def test_frequency_response_against_rollout_on_sinusoidal_rails(lin):
    """Sinusoidal rails of wavelength 10 m (left 1 mm, right 0.4 mm, in phase) passed at
    20 m/s (f = v / lambda = 2 Hz) by the nonlinear rollout (jt.simulate on a Guideway over a
    straight track): the steady amplitude and phase of each output, referred to the left
    rail at the C.G.'s station, against H_rail_left + 0.4 H_rail_right."""
    lam, a_left, a_right = 10.0, 1e-3, 0.4e-3
    rails = jt.RailIrregularity.sinusoid(lam, a_left, a_right, 400.0, 0.05)
    guideway = jt.Guideway(jt.Track.from_segments([jt.Straight(400.0)]), rails)
    traj = jt.simulate(VEH, guideway, V, s0=20.0, t1=12.0, dt_save=0.005)
    f = V / lam
    w = 2 * np.pi * f
    t = np.asarray(traj.t)
    keep = t >= 10.0  # the slowest mode decays as exp(-2.7 t)
    R = _phasor(t[keep], np.asarray(rails.offsets(traj.s)[0])[keep], w)
    L = traj.loads
    series = {"lat_accel_body_m_s2": traj.lat_accel,
              "guide_force_front_left_N": L.spring_force[:, 0],
              "guide_tire_force_front_left_lead_N": L.tire_force[:, 0, 0],
              "guide_tire_force_rear_right_trail_N": L.tire_force[:, 3, 1],
              "y_body_m": traj.y[:, 0]}
    for q, y in series.items():
        measured = _phasor(t[keep], np.asarray(y)[keep], w) / R
        H = complex(tr.frequency_response(lin, f, "rail_left", q)
                    + (a_right / a_left) * tr.frequency_response(lin, f, "rail_right", q))
        assert abs(measured - H) < 2e-3 * abs(H), (q, measured, H)


@pytest.mark.slow
def test_reference_controller_keeps_the_passive_static_gains(lin):
    """A controller regulating about the quasi-static curving state (with its feedforward)
    leaves the static response to curvature and cant at the passive one (issue 13 item 2),
    where the plain regulator does not: the linearisation carries the reference's offset."""
    outs = ("guide_force_front_left_N", "guide_force_rear_right_N", "y_body_m")
    ins = ("curvature", "cant")
    ref = jt.Controller(jt.paper_gain()).with_reference(VEH, V, "quasi_static")
    H_ref = np.asarray(tr.frequency_responses(tr.linearize_io(VEH, V, controller=ref,
                                                              outputs=outs), 0.0, ins, outs))
    H_pas = np.asarray(tr.frequency_responses(lin, 0.0, ins, outs))
    np.testing.assert_allclose(H_ref, H_pas, rtol=1e-8)
    plain = tr.linearize_io(VEH, V, controller=jt.Controller(jt.paper_gain()), outputs=outs)
    H_plain = np.asarray(tr.frequency_responses(plain, 0.0, ins, outs))
    assert abs(H_plain[0, 0, 0] / H_pas[0, 0, 0] - 1) > 0.3
