"""Linearisation, body model, modal analysis, LQR design and the conventions of the printed K.

References are independent of the code under test: central finite differences of the
simulator's own vector field (public API: a straight track, a lagged controller whose actuator
states are the inputs, constant arcs for the curvature and cant), the nonlinear simulation,
scipy's CARE solver, and closed-form single-DOF modes.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg as sl

import jaxtrack as jt
from jaxtrack.model.dynamics import Model
from jaxtrack.model.paper import ACTIVE_EIGENVALUES as PAPER_ACTIVE_EIGENVALUES
from jaxtrack.numerics.linear import plant_derivative_at
from jaxtrack.studies.guidance import PAPER_Q_DIAG, PAPER_R

V = 20.0
VEH = jt.VehicleParams.paper()


@pytest.fixture(scope="module")
def full():
    return jt.linearize(VEH, V)


@pytest.fixture(scope="module")
def body():
    return jt.body_model(VEH, V)


def _rhs(track, controller=None):
    """The simulator's vector field at t = 0 with the C.G. at station s0, compiled."""

    @jax.jit
    def f(y, s0):
        return jt.vector_field(0.0, y, Model(VEH, track, jnp.asarray(V), s0, controller))

    return f


def _central(fun, n, h):
    cols = []
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        cols.append((np.asarray(fun(e)) - np.asarray(fun(-e))) / (2 * h))
    return np.stack(cols, axis=1)


def _assert_rows_close(X, Y, rtol):
    """Entry-wise agreement relative to the largest entry of each row."""
    X, Y = np.asarray(X), np.asarray(Y)
    scale = np.maximum(np.abs(Y).max(axis=1, keepdims=True), 1e-300)
    err = np.abs(X - Y) / scale
    assert err.max() < rtol, f"max row-relative error {err.max():.3g}"


# ----------------------------------------------------------------- linearisation vs references

def test_A_and_B_match_central_differences_of_the_simulated_vector_field(full):
    track = jt.Track.from_segments([jt.Straight(200.0)])
    # A: the passive vector field on straight track, away from the ends.
    f = _rhs(track)
    A_fd = _central(lambda dx: f(jnp.asarray(dx), 100.0), 20, 1e-6)
    _assert_rows_close(A_fd, full.A, 1e-6)
    # B: a lagged controller with K = 0 makes the actuator forces states y[20:24].
    ctrl = jt.Controller(np.zeros((4, 4)), tau=1.0, lag=True)
    g = _rhs(track, ctrl)
    B_fd = _central(lambda du: g(jnp.concatenate([jnp.zeros(20), jnp.asarray(du)]), 100.0)[:20],
                    4, 1e-2)
    _assert_rows_close(B_fd[np.abs(np.asarray(full.B)).max(axis=1) > 0],
                       np.asarray(full.B)[np.abs(np.asarray(full.B)).max(axis=1) > 0], 1e-6)
    assert np.all(B_fd[np.abs(np.asarray(full.B)).max(axis=1) == 0] == 0)


def test_G_matches_central_differences_over_constant_arcs(full):
    h = 1e-4  # curvature [1/m] and cant angle [rad]
    base = float(jt.Track.paper().cant_base)

    def f_at(kappa_sign, theta_sign):
        # An arc turning left with cant +c, or with adverse cant -c, or their mirror images.
        direction = "left" if kappa_sign > 0 else "right"
        cant = base * np.sin(h) * theta_sign * kappa_sign
        track = jt.Track.from_segments([jt.Arc(400.0, 1.0 / h, cant, direction)])
        return np.asarray(_rhs(track)(jnp.zeros(20), 200.0))

    fpp, fmm, fpm, fmp = f_at(1, 1), f_at(-1, -1), f_at(1, -1), f_at(-1, 1)
    G_fd = np.stack([(fpp - fmm + fpm - fmp) / (4 * h), (fpp - fmm - fpm + fmp) / (4 * h)], 1)
    G = np.asarray(full.G)
    rows = np.abs(G).max(axis=1) > 0
    _assert_rows_close(G_fd[rows], G[rows], 1e-6)
    assert np.abs(G_fd[~rows]).max() < 1e-9
    # The running-tire slip carries the absolute yaw rate: a constant curve yaws the body.
    assert G[3, 0] != 0
    # The chord offsets of the curved rail push every beam toward the inside of a left
    # curve (+y), far more than the frame acceleration -v^2 kappa takes away.
    assert np.all(G[[5, 9, 13, 17], 0] > 100 * V**2)


def test_linearisation_uses_the_simulator_vector_field():
    """plant_derivative_at(x, u) equals vector_field under a real Controller giving that u."""
    rng = np.random.default_rng(0)
    x = jnp.asarray(rng.normal(size=20) * 1e-3)
    K = rng.normal(size=(4, 20)) * 1e5
    ctrl = jt.Controller(K)
    m = Model(VEH, jt.ConstantTrack(1 / 720, 0.05), jnp.asarray(V), jnp.asarray(0.0), ctrl)
    ref = jt.vector_field(0.0, x, m)
    got = plant_derivative_at(x, -(jnp.asarray(K) @ x), jnp.array([1 / 720, 0.05]), VEH, V)
    np.testing.assert_allclose(got, ref, rtol=1e-13, atol=1e-12)


def test_small_perturbation_nonlinear_matches_linear(full):
    track = jt.Track.from_segments([jt.Straight(200.0)])
    y0 = np.zeros(20)
    y0[0] = 1e-3  # 1 mm body offset
    traj = jt.simulate(VEH, track, V, y0=y0, t1=2.0, dt_save=0.02, s0=50.0)
    A = np.asarray(full.A)
    lin = np.stack([sl.expm(A * t) @ y0 for t in np.asarray(traj.t)])
    y = np.asarray(traj.y)
    for i in range(20):
        scale = np.abs(lin[:, i]).max()
        if scale > 1e-9:
            assert np.abs(y[:, i] - lin[:, i]).max() < 1e-3 * scale, jt.STATE_NAMES[i]
    assert np.abs(lin[:, 0]).max() == pytest.approx(1e-3)
    assert np.abs(y[-1, 0]) < 0.05e-3  # decays


def test_linearize_under_jit_and_grad(full):
    A = jax.jit(lambda v: jt.linearize(v, V).A)(VEH)
    np.testing.assert_allclose(A, full.A, rtol=1e-14, atol=1e-12)
    # d A[1, 0] / d K_g: body lateral stiffness -4 K_g / m_b with the beams fixed
    g = jax.jit(jax.grad(lambda k: jt.linearize(VEH.replace(K_g=k), V).A[1, 0]))(VEH.K_g)
    assert float(g) == pytest.approx(-4 / float(VEH.m_b), rel=1e-12)


def test_bad_arguments():
    with pytest.raises(ValueError, match="speed"):
        jt.linearize(VEH, 0.0)
    with pytest.raises(ValueError, match="method"):
        jt.body_model(VEH, V, "modal")
    ss = jt.linearize(VEH, V)
    with pytest.raises(ValueError, match="shape"):
        ss.closed_loop(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="shape"):
        jt.StateSpace(np.zeros((3, 3)), np.zeros((3, 4)), np.zeros((3, 2)))


# ----------------------------------------------------------------------------- body model

def test_body_model_eigenvalues_near_the_full_model_body_modes(full, body):
    m_full, m_body = jt.modes(full), jt.modes(body)
    for kind in ("body lateral", "body yaw"):
        lf = m_full.eigenvalues[list(m_full.labels).index(kind)]
        lb = m_body.eigenvalues[list(m_body.labels).index(kind)]
        assert abs(lb - lf) / abs(lf) < 0.07, kind  # measured 5.8 % and 5.6 %
        assert abs(abs(lb) / abs(lf) - 1) < 0.04, kind  # natural frequency: 1.6 %, 3.3 %
    assert set(m_body.labels) == {"body lateral", "body yaw"}


def test_body_model_static_response_equals_full_model(full, body):
    u = np.array([300.0, -120.0, 50.0, 80.0])
    w = np.array([1 / 720, 0.05])
    xf = np.asarray(full.steady_state(u, w))[list(full.body_indices)]
    np.testing.assert_allclose(body.steady_state(u, w), xf, rtol=1e-10, atol=1e-15)
    np.testing.assert_allclose(body.steady_state(u=u), np.asarray(full.steady_state(u=u))[:4],
                               rtol=1e-10, atol=1e-15)


def test_truncated_body_model_is_the_body_block(full):
    tr = jt.body_model(VEH, V, "truncated")
    np.testing.assert_array_equal(tr.A, np.asarray(full.A)[:4, :4])
    np.testing.assert_array_equal(tr.B, np.asarray(full.B)[:4])
    assert tr.state_names == ("y_b", "dy_b", "phi_b", "dphi_b")


# ----------------------------------------------------------------------------------- modes

def test_mode_labels_full_model(full):
    m = jt.modes(full)
    assert set(m.labels[:2]) == {"body lateral", "body yaw"}  # the slowest are the body
    assert all(lab.startswith("beam") for lab in m.labels[2:])
    assert m.labels[-1].startswith("beam")  # the fastest
    assert np.all(np.abs(m.eigenvalues[:2].imag) > 0)
    assert list(m.labels).count("beam yaw") == 8  # two real roots per beam, 4 beams
    assert list(m.labels).count("beam lateral") == 8
    assert len(m.eigenvalues) == 18  # pairs listed once
    assert len(jt.modes(full, one_per_pair=False).eigenvalues) == 20


def test_damping_ratio_and_frequency_on_known_oscillators():
    # Decoupled: m y'' + c y' + k y = 0 and J phi'' + d phi' + s phi = 0.
    m, c, k = 2.0, 3.0, 200.0
    J, d, s = 5.0, 1.0, 80.0
    A = np.zeros((4, 4))
    A[0, 1] = A[2, 3] = 1
    A[1, :2] = [-k / m, -c / m]
    A[3, 2:] = [-s / J, -d / J]
    ss = jt.StateSpace(A, np.zeros((4, 4)), np.zeros((4, 2)), ("y_b", "dy_b", "phi_b", "dphi_b"))
    md = jt.modes(ss)
    got = dict(zip(md.labels, zip(md.damping_ratio, md.omega_n_rad_s, md.f_n_Hz, strict=True),
                   strict=True))
    for label, (mm, cc, kk) in (("body lateral", (m, c, k)), ("body yaw", (J, d, s))):
        zeta, wn, fn = got[label]
        assert zeta == pytest.approx(cc / (2 * np.sqrt(kk * mm)), rel=1e-12)
        assert wn == pytest.approx(np.sqrt(kk / mm), rel=1e-12)
        assert fn == pytest.approx(np.sqrt(kk / mm) / (2 * np.pi), rel=1e-12)
    # an overdamped (real) mode has zeta = 1 in this convention
    ss2 = jt.StateSpace(np.array([[0, 1, 0, 0], [-1, -10, 0, 0], [0, 0, 0, 1], [0, 0, -1, -1.]]),
                        np.zeros((4, 4)), np.zeros((4, 2)), ("y_b", "dy_b", "phi_b", "dphi_b"))
    md2 = jt.modes(ss2)
    assert np.all(md2.damping_ratio[np.array(md2.labels) == "body lateral"] == pytest.approx(1))


# ------------------------------------------------------------------------------------ LQR

def _scipy_gain(A, B, Q, R):
    """scipy's CARE solution, refined by one Newton-Kleinman step (scipy's Lyapunov solver).

    Raw ``solve_continuous_are`` leaves a relative residual of 4.8e-8 on the full model
    (R = 1e-10 I against B entries of 1e-4..4e-2), so its gain is only good to ~1e-7; one
    Newton step brings the residual to ~1e-15, well below the 1e-8 the comparison asks.
    """
    P = sl.solve_continuous_are(A, B, Q, R)
    Ac = A - B @ np.linalg.solve(R, B.T @ P)
    res = A.T @ P + P @ A - P @ B @ np.linalg.solve(R, B.T @ P) + Q
    P = P + sl.solve_continuous_lyapunov(Ac.T, -res)
    return np.linalg.solve(R, B.T @ (0.5 * (P + P.T)))


@pytest.mark.parametrize("model", ["body", "full"])
def test_lqr_matches_scipy(model, full, body):
    ss = body if model == "body" else full
    K, P, E = jt.lqr_gain(ss, PAPER_Q_DIAG, PAPER_R)
    n = ss.n_states
    Q = np.zeros((n, n))
    Q[:4, :4] = np.diag(PAPER_Q_DIAG)
    R = PAPER_R * np.eye(4)
    K_ref = _scipy_gain(np.asarray(ss.A), np.asarray(ss.B), Q, R)
    assert np.linalg.norm(np.asarray(K) - K_ref) / np.linalg.norm(K_ref) < 1e-8
    assert np.all(np.asarray(E).real < 0)
    diag = jt.care_diagnostics(ss.A, ss.B, Q, R, P)
    assert float(diag.relative_residual) < 1e-10
    assert float(diag.spectral_abscissa) < 0


def test_lqr_controller_shapes_and_options():
    c = jt.lqr_controller(VEH, V)
    assert c.K.shape == (4, 4) and not c.lag
    c = jt.lqr_controller(VEH, V, model="full", u_max=500.0, tau=0.02)
    assert c.K.shape == (4, 20) and c.lag and float(c.u_max) == 500.0
    with pytest.raises(ValueError, match="model"):
        jt.lqr_controller(VEH, V, model="bogus")


def test_inverse_lqr_recovers_known_weights(body):
    q = np.array([2.0, 3.0, 7.0, 0.5])
    K, _, _ = jt.lqr_gain(body, q * 1e-12, 1e-12)
    inv = jt.inverse_lqr(body, K)
    np.testing.assert_allclose(inv.q_over_r, q, rtol=1e-9)
    assert inv.relative_residual < 1e-12 and inv.P_positive_definite


# ------------------------------------------------------------- signs and the printed gain

def test_actuator_sign_convention(full):
    B = np.asarray(full.B)
    # a positive front-left force pushes the body to the right (-y) and yaws it clockwise
    assert B[1, 0] < 0 and B[3, 0] < 0
    # ... and pushes beam 1 outward (+y on the left)
    assert B[5, 0] > 0
    # left and right units of one end act on the body with opposite signs
    np.testing.assert_allclose(B[[1, 3], 1], -B[[1, 3], 0], rtol=1e-14)


@pytest.mark.parametrize("model", ["body", "full", "truncated"])
def test_flipping_the_gain_sign_destabilises(model, full, body):
    ss = {"body": body, "full": full, "truncated": jt.body_model(VEH, V, "truncated")}[model]
    for K in (jt.paper_gain(), jt.lqr_gain(ss)[0]):
        assert np.asarray(ss.closed_loop(K).eigenvalues()).real.max() < 0
        assert np.asarray(ss.closed_loop(-np.asarray(K)).eigenvalues()).real.max() > 0


def test_printed_gain_column_readings(full, body):
    tr = jt.body_model(VEH, V, "truncated")
    for ss in (full, body, tr):
        assert np.asarray(ss.closed_loop(jt.paper_gain("stated")).eigenvalues()).real.max() > 0
    # read positions first, on the truncated model it gives the printed eigenvalues
    lam = np.sort(np.asarray(tr.closed_loop(jt.paper_gain()).eigenvalues()).real)
    printed = np.sort(PAPER_ACTIVE_EIGENVALUES)
    np.testing.assert_allclose(lam[:3], printed[:3], rtol=0.03)  # -674.81, -131.66, -6.42
    assert lam[3] == pytest.approx(printed[3], rel=0.15)  # -0.47 vs -0.528
    assert np.all(np.abs(np.asarray(tr.closed_loop(jt.paper_gain()).eigenvalues()).imag) == 0)
    with pytest.raises(ValueError, match="columns"):
        jt.paper_gain("rows")
