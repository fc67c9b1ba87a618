"""The guidance's curving reference (issue 13, item 2): ``u = u_ff(w) - K (x - x_ref(w))``.

Independent reference: the passive quasi-static curving state is found by Newton's method on
the nonlinear vector field itself (``jt.vector_field`` on a constant curve, Jacobian by
forward-mode AD), not from the linear maps the controller uses.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtrack as jt
from jaxtrack.model.control import reference_maps

V = 20.0
VEH = jt.VehicleParams.paper()
KAPPA, CANT = 1 / 720.0, 0.0524  # the paper's arc: R = 720 m, cant ~3 deg [1/m], [rad]


@eqx.filter_jit
def _field(y, m):
    return jt.vector_field(0.0, y, m)


@eqx.filter_jit
def _field_and_loads(y, m):
    return jt.vector_field(0.0, y, m), jt.outputs(0.0, y, m)[0]


def _state(y, controller, track):
    """(max |f| at y, loads at y) under ``controller`` on ``track``."""
    f, loads = _field_and_loads(y, jt.Model(VEH, track, V, 0.0, controller))
    return float(jnp.abs(f).max()), loads


@pytest.fixture(scope="module")
def statics():
    """The passive curving equilibrium by Newton on the nonlinear field (from rest)."""
    arc = jt.ConstantTrack(KAPPA, CANT)
    m = jt.Model(VEH, arc, V, 0.0, None)
    J = jax.jit(jax.jacfwd(lambda y: jt.vector_field(0.0, y, m)))
    y = jnp.zeros(jt.N_STATES)
    for _ in range(6):
        y = y - jnp.linalg.solve(J(y), _field(y, m))
    return arc, np.asarray(y), _state(y, None, arc)


def test_quasi_static_reference_keeps_the_passive_curving_state(statics):
    arc, yp, (rp, Lp) = statics
    assert rp < 1e-9  # the Newton solve converged [SI rates]
    c = jt.Controller(jt.paper_gain()).with_reference(VEH, V, "quasi_static")
    # The passive curving state is an equilibrium of the closed loop too (and the only one:
    # the closed loop is Hurwitz and affine in this regime): same guide forces, no force.
    r, L = _state(yp, c, arc)
    assert r < 1e-9
    np.testing.assert_allclose(np.asarray(L.spring_force), np.asarray(Lp.spring_force),
                               rtol=0, atol=1e-6)  # [N] against ~3000 N
    np.testing.assert_allclose(np.asarray(L.tire_force), np.asarray(Lp.tire_force), rtol=0,
                               atol=1e-6)
    assert np.abs(np.asarray(L.actuator_force)).max() < 1e-6  # [N]
    # And it is a real change: the plain regulator is not at rest there (it pushes the body
    # towards the centreline: measured front inner spring 2590 N against 2794 N passive).
    r0, L0 = _state(yp, jt.Controller(jt.paper_gain()), arc)
    assert r0 > 1.0 and np.abs(np.asarray(L0.actuator_force)).max() > 100.0


def test_spring_relief_holds_the_springs_at_their_preload(statics):
    arc, yp, (_, Lp) = statics
    c = jt.Controller(jt.paper_gain()).with_reference(VEH, V, "spring_relief")
    from jaxtrack.model.control import curving_forcing

    # Newton on the closed-loop nonlinear field from the reference state of the linear maps.
    f0 = curving_forcing(KAPPA, CANT, VEH, V)
    M, _ = reference_maps(VEH, V, "spring_relief")
    m = jt.Model(VEH, arc, V, 0.0, c)
    y = M @ f0
    for _ in range(4):
        y = y - jnp.linalg.solve(jax.jacfwd(lambda z: _field(z, m))(y), _field(y, m))
    r, L = _state(y, c, arc)
    assert r < 1e-9
    print("spring relief: max |x - x_ref| =", float(jnp.abs(y - M @ f0).max()),
          "spring - F_p [N]:", np.asarray(L.spring_force) - float(VEH.F_p))
    # The springs stay at their preload up to the bilinear beam-pivot moment (l_e phi_e
    # times the unit force change), which the linear maps leave out: measured 8e-11 N, with
    # the state 3.3e-7 (a beam state, not fed back) from the linear reference.
    np.testing.assert_allclose(np.asarray(L.spring_force), float(VEH.F_p), rtol=0, atol=1e-6)
    # The tires still carry the curving load: spring + actuator is the passive unit force
    # to within the share the running tires take (body position differs; measured <= 16.3 N).
    unit = np.asarray(L.spring_force + L.actuator_force)
    np.testing.assert_allclose(unit, np.asarray(Lp.spring_force), rtol=0, atol=25.0)
    assert np.abs(np.asarray(L.actuator_force)).max() > 50.0  # measured 200 N


def test_reference_maps_do_not_depend_on_the_design_speed():
    # The static balance has no speed-dependent stiffness, so the maps are the same at any
    # speed (the speed enters only the forcing f0(w), evaluated at the simulated speed).
    # (M itself does: its columns on the kinematic rows, where f0 is zero, carry damping.)
    from jaxtrack.model.control import curving_forcing

    f0 = np.asarray(curving_forcing(KAPPA, CANT, VEH, V))
    for ref in ("quasi_static", "spring_relief"):
        M1, N1 = (np.asarray(x) for x in reference_maps(VEH, 8.0, ref))
        M2, N2 = (np.asarray(x) for x in reference_maps(VEH, 25.0, ref))
        np.testing.assert_allclose(M1 @ f0, M2 @ f0, rtol=1e-10, atol=1e-15)
        np.testing.assert_allclose(N1 @ f0, N2 @ f0, rtol=1e-10, atol=1e-9)


@pytest.mark.slow
def test_simulated_arc_stays_at_the_passive_guide_forces():
    """On the paper's arc, started at the passive quasi-static state, the controller with the
    quasi-static reference keeps the guide forces there through the rollout (the exponential
    integrator's forcing includes the reference), while the plain regulator moves them."""
    track = jt.Track.paper()
    s0 = 150.0  # inside the arc (90..240 m)
    ti = track.inputs(jnp.asarray(s0))
    arc = jt.ConstantTrack(float(ti.curvature), float(ti.cant))
    m = jt.Model(VEH, arc, V, 0.0, None)
    yp = jnp.zeros(jt.N_STATES)
    for _ in range(6):
        yp = yp - jnp.linalg.solve(jax.jacfwd(lambda y: _field(y, m))(yp), _field(yp, m))
    _, Lp = _state(yp, None, arc)
    c = jt.paper_controller(reference="quasi_static", vehicle=VEH)
    traj = jt.simulate(VEH, track, V, controller=c, s0=s0, t1=2.0, dt_save=0.1, y0=yp)
    sf = np.asarray(traj.loads.spring_force)
    np.testing.assert_allclose(sf, np.broadcast_to(np.asarray(Lp.spring_force), sf.shape),
                               rtol=0, atol=1e-3)  # [N]
    assert np.abs(np.asarray(traj.loads.actuator_force)).max() < 1e-3


def test_controller_reference_errors():
    K = jt.paper_gain()
    with pytest.raises(ValueError, match="reference"):
        jt.Controller(K, reference="centreline")
    with pytest.raises(ValueError, match="ref_state"):
        jt.Controller(K, reference="quasi_static")
    with pytest.raises(ValueError, match="reference"):
        jt.Controller(K).with_reference(VEH, V, "bogus")
    c = jt.Controller(K).with_reference(VEH, V, "quasi_static")
    assert "quasi_static" in repr(c)
    assert c.with_reference(VEH, V, "none").reference == "none"
    with pytest.raises(ValueError, match="gain-file schema"):
        jt.gain_to_dict(c)


def test_the_reference_maps_use_the_linearisations_matrices():
    from jaxtrack.model.control import plant_jacobians

    A, B = plant_jacobians(VEH, 17.0)
    ss = jt.linearize(VEH, 17.0)
    np.testing.assert_allclose(A, ss.A, rtol=1e-13, atol=1e-9)
    np.testing.assert_allclose(B, ss.B, rtol=1e-13, atol=1e-12)
