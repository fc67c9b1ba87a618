"""Issue 10 item 5: value checks that survive jit/vmap/grad. A single run halts on an invalid
value with a message (equinox.error_if); a batch path flags the bad member and goes on."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtrack as jt
from jaxtrack.model import checks

VEH = jt.VehicleParams.paper()
V = 20.0
# What a halted jitted run raises: jaxlib's runtime error (a RuntimeError, or a ValueError for
# a host-callback failure, depending on where it surfaces), carrying error_if's message.
HALT = (RuntimeError, ValueError)


@pytest.mark.parametrize("field, value, match", [
    ("K_g", -1.0, r"VehicleParams.K_g must be positive and finite \[N/m\]"),
    ("m_b", math.nan, r"VehicleParams.m_b must be positive and finite \[kg\]"),
    ("l_x", math.inf, r"VehicleParams.l_x must be positive and finite \[m\]"),
])
def test_vehicle_checks_fire_under_jit(field, value, match):
    # (the check is attached to the field's value: a run must use it, as the model does)
    f = jax.jit(lambda x: getattr(VEH.replace(**{field: x}).checked(), field))
    assert float(f(float(getattr(VEH, field)))) == float(getattr(VEH, field))  # valid: passes
    with pytest.raises(HALT, match=match):
        f(value).block_until_ready()


@pytest.mark.parametrize("length, cant, transition", [
    (-1.0, 0.09, 20.0),  # a negative segment length [m]
    (10.0, 5.0, 20.0),  # |cant| above the cant base (1.72 m)
    (10.0, 0.09, 700.0),  # a cubic parabola longer than 0.911850 R (656.5 m at R = 720 m)
])
def test_track_checks_fire_under_jit(length, cant, transition):
    from jaxtrack.model.track import Arc, Straight, Transition

    def curvature(L, c, T):
        track = jt.Track.from_segments([Straight(L), Transition(T), Arc(30.0, 720.0, c)])
        return track.curvature(jnp.asarray(L + T + 5.0))

    f = jax.jit(curvature)
    assert float(f(10.0, 0.09, 20.0)) == pytest.approx(1 / 720.0, rel=1e-9)  # valid: passes
    with pytest.raises(HALT, match="Track: a traced segment value breaks its rule"):
        f(length, cant, transition).block_until_ready()
    with pytest.raises(ValueError):  # the same values, concrete: refused at construction
        curvature(length, cant, transition)


def test_controller_checks_fire_under_jit():
    f = jax.jit(lambda K, u: jt.Controller(K, u_max=u).checked().K)
    K = jt.paper_gain()
    np.testing.assert_array_equal(np.asarray(f(K, 1e4)), K)
    with pytest.raises(HALT, match=r"Controller.u_max must be positive \[N\]"):
        f(K, -1.0).block_until_ready()
    K_nan = np.array(K)
    K_nan[0, 0] = np.nan
    with pytest.raises(HALT, match=r"Controller.K has non-finite entries"):
        f(K_nan, 1e4).block_until_ready()


def test_linearize_checks_fire_under_jit():
    """linearize used to skip its speed and equilibrium checks when traced."""
    f = jax.jit(lambda v: jt.linearize(VEH, v).A)
    np.testing.assert_allclose(np.asarray(f(V)), np.asarray(jt.linearize(VEH, V).A), rtol=1e-12)
    with pytest.raises(HALT, match=r"linearize: speed must be positive and finite "
                                           r"\[m/s\]"):
        f(-1.0).block_until_ready()
    g = jax.jit(lambda k: jt.linearize(VEH.replace(K_g=k), V).A)
    with pytest.raises(HALT, match=r"VehicleParams.K_g must be positive"):
        g(-5.0).block_until_ready()
    with pytest.raises(HALT, match=r"must be positive and finite \[m/s\]"):
        jax.jit(lambda v: checks.finite_positive(v, "speed", "m/s"))(0.0).block_until_ready()


def test_vmapped_batch_path_isolates_its_bad_member():
    """linearize(invalid="nan") under vmap: the bad member's matrices are NaN, the others are
    the eager linearisations; valid() flags the same member."""
    speeds = jnp.array([20.0, -1.0, 15.0])
    A = np.asarray(jax.vmap(lambda v: jt.linearize(VEH, v, invalid="nan").A)(speeds))
    assert np.all(np.isnan(A[1]))
    for i in (0, 2):
        np.testing.assert_allclose(A[i], np.asarray(jt.linearize(VEH, float(speeds[i])).A),
                                   rtol=1e-12, atol=1e-12)
    k = jnp.array([240e3, -1.0, 300e3])
    flags = jax.vmap(lambda x: VEH.replace(K_g=x).valid())(k)
    assert flags.tolist() == [True, False, True]
    A = np.asarray(jax.vmap(lambda x: jt.linearize(VEH.replace(K_g=x), V, invalid="nan").A)(k))
    assert np.all(np.isnan(A[1])) and np.all(np.isfinite(A[[0, 2]]))
    np.testing.assert_allclose(A[2], np.asarray(jt.linearize(VEH.replace(K_g=300e3), V).A),
                               rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="invalid must be one of"):
        jt.linearize(VEH, V, invalid="ignore")
