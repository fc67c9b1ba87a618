"""Issue 12 item 4: the public entry points say what went wrong (TypeError naming the argument
and the expected type), and a speed beyond the quasi-static contact-loss estimate warns."""

import functools
import math
import warnings

import numpy as np
import pytest

import jaxtrack as jt
from jaxtrack.model.dynamics import contact_loss_speed
from jaxtrack.studies.simulate import warn_contact_loss

VEH = jt.VehicleParams.paper()


@functools.cache
def _track():
    """The paper's track, built at the first test that needs it (not at collection, where
    every xdist worker would build it)."""
    return jt.Track.paper()


@pytest.mark.parametrize("call, match", [
    (lambda: jt.simulate(_track(), VEH, 20.0),
     r"simulate: vehicle must be a jaxtrack.VehicleParams, got Track .*it looks like the "
     r"track: the order is simulate\(vehicle, track, speed\)"),
    (lambda: jt.simulate(VEH, VEH, 20.0),
     r"simulate: track must be a jaxtrack.Track .*got VehicleParams .*it looks like the vehicle"),
    (lambda: jt.simulate(VEH, 20.0, _track()), r"simulate: track must be a jaxtrack.Track"),
    (lambda: jt.simulate(VEH, _track(), "20"), r"simulate: speed must be a real number in m/s, "
                                            r"got str '20'"),
    (lambda: jt.simulate(VEH, _track(), 20.0, controller=np.zeros((4, 4))),
     r"simulate: controller must be a jaxtrack.Controller, a jaxtrack.ObserverController or None"),
    (lambda: jt.simulate(VEH, _track(), 20.0, settings="tsit5"),
     r"simulate: settings must be a jaxtrack.SolverSettings or None, got str"),
    (lambda: jt.sweep(_track(), VEH), r"sweep: vehicle must be a jaxtrack.VehicleParams"),
    (lambda: jt.sweep(VEH, _track(), speeds="12:20"), r"sweep: speeds must be a real number or "
                                                   r"a 1-D array of them in m/s, got str"),
    (lambda: jt.linearize(_track(), 20.0), r"linearize: vehicle must be a jaxtrack.VehicleParams"),
    (lambda: jt.linearize(VEH, "20"), r"linearize: speed must be a real number in m/s"),
    (lambda: jt.lqr(jt.body_model(VEH, 20.0), np.eye(4), np.eye(4), np.eye(4)),
     r"lqr: A must be an array .* got StateSpace; for a model use jaxtrack.lqr_gain"),
    (lambda: jt.care(np.eye(2), "B", np.eye(2), np.eye(2)), r"care: B must be an array"),
])
def test_wrong_type_or_order_is_a_type_error_naming_the_argument(call, match):
    with pytest.raises(TypeError, match=match):
        call()


def test_numpy_and_jax_numbers_are_speeds():
    import jax.numpy as jnp

    from jaxtrack.model import checks

    for v in (20, 20.0, np.float64(20.0), np.array(20.0), jnp.asarray(20.0)):
        checks.speed("simulate", v)  # no error
    checks.speed("sweep", [12.0, 20.0], ndim=(0, 1))
    with pytest.raises(TypeError):
        checks.speed("simulate", np.array([12.0, 20.0]))  # one run, one speed


def test_contact_loss_speed_is_where_the_inner_units_unload():
    """The estimate against its own definition, written out here: at v_loss the unbalanced
    lateral force m_b a equals the four preloads 4 F_p; inf on straight track; on a right curve
    with the cant mirrored, the same speed."""
    k, th = 1 / 720.0, math.asin(0.090 / 1.7196590348367657)
    v = float(contact_loss_speed(VEH, k, th))
    a = v * v * k * math.cos(th) - float(VEH.g) * math.sin(th)
    assert float(VEH.m_b) * a == pytest.approx(4 * float(VEH.F_p), rel=1e-12)
    assert float(contact_loss_speed(VEH, -k, -th)) == pytest.approx(v, rel=1e-15)
    assert math.isinf(float(contact_loss_speed(VEH, 0.0, 0.0)))
    # the linear model agrees to within the running tires' share: at v_loss the steady inner
    # guide-spring force has fallen from F_p = 3000 N to under 6 % of it
    ss = jt.linearize(VEH, v)
    x = np.asarray(ss.steady_state(w=np.array([k, th])))
    side, x_i = np.array([1.0, -1.0, 1.0, -1.0]), np.array([1, 1, -1, -1]) * float(VEH.l_x)
    d = side * (x[4::4] - (x[0] + x_i * x[2]))
    spring = float(VEH.F_p) - float(VEH.K_g) * d
    assert np.all(np.abs(spring[[0, 2]]) < 0.06 * float(VEH.F_p)), spring  # inner: left units
    assert np.all(spring[[1, 3]] > 1.9 * float(VEH.F_p)), spring  # outer: about doubled


def test_speed_above_the_contact_loss_estimate_warns_and_below_does_not():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        v_loss = warn_contact_loss("simulate", VEH, _track(), 20.0)  # the paper's case: no warning
    # on the paper track's arc: R = 720 m, the cant 0.090 m over the base 0.090 / sin(3 deg)
    arc = float(contact_loss_speed(VEH, 1 / 720.0, math.radians(3.0)))
    assert v_loss == pytest.approx(arc, rel=1e-3)
    with pytest.warns(UserWarning, match=r"simulate: speed 60 m/s is above .* m/s, the "
                                         r"quasi-static estimate .* \(R = 720 m, cant 3.00 deg"):
        warn_contact_loss("simulate", VEH, _track(), 60.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warn_contact_loss("sweep", VEH, _track(), np.array([12.0, 20.0]))
