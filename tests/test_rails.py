"""Rail irregularities (jaxtrack/model/rails.py) and how the model reads them (D14).

References: the interpolated rails against the exact sinusoid; the tire forces against the
deflection law by hand (K_gw times the rail's displacement, sign per side); the realisation's
variance against the sum of the PSD over its harmonics (orthogonality over the period); a
Guideway with zero rails against the plain track, exactly.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtrack as jt
from jaxtrack.model.dynamics import SIDE, loads_at, tire_stations, track_sample

VEH = jt.VehicleParams.paper()


def test_spline_reproduces_a_sinusoid_and_its_slope():
    lam, a = 7.0, 2e-3
    rails = jt.RailIrregularity.sinusoid(lam, a, -a, length_m=60.0, ds_m=0.25)
    s = jnp.linspace(5.0, 50.0, 377)  # off the grid
    left, right = rails.offsets(s)
    exact = a * np.sin(2 * np.pi * np.asarray(s) / lam)
    # cubic spline error ~ (2 pi ds / lam)^4 / 384 of the amplitude
    np.testing.assert_allclose(left, exact, atol=2e-3 * a)
    np.testing.assert_allclose(right, -exact, atol=2e-3 * a)
    slope = jax.vmap(jax.grad(lambda x: rails.offsets(x)[0]))(s)
    np.testing.assert_allclose(slope, a * 2 * np.pi / lam * np.cos(2 * np.pi * np.asarray(s) / lam),
                               atol=1e-2 * a * 2 * np.pi / lam)
    np.testing.assert_allclose(rails.alignment(s), 0.0, atol=1e-15)
    np.testing.assert_allclose(rails.gauge(s), 2 * exact, atol=4e-3 * a)


def test_rails_are_zero_beyond_the_grid():
    rails = jt.RailIrregularity.from_arrays(np.arange(11.0), np.ones(11) * 1e-3, np.zeros(11))
    left, _ = rails.offsets(jnp.array([-3.0, 13.0, 5.0]))
    np.testing.assert_allclose(left[:2], 0.0, atol=1e-18)
    np.testing.assert_allclose(left[2], 1e-3, rtol=1e-12)


def _constant_rails(left_m, right_m):
    s = np.arange(-20.0, 21.0)
    return jt.RailIrregularity.from_arrays(s, np.full(s.size, left_m), np.full(s.size, right_m))


@pytest.mark.parametrize("side", ["left", "right"])
def test_a_rail_moved_to_its_tires_side_unloads_them(side):
    """Rail moved 1 mm left: the left tires lose K_gw x 1 mm, the right ones gain it (D14)."""
    dr = 1e-3
    rails = _constant_rails(dr, 0.0) if side == "left" else _constant_rails(0.0, dr)
    guideway = jt.Guideway(jt.Track.paper(), rails)
    x, u = jnp.zeros(jt.N_STATES), jnp.zeros(4)
    plain = loads_at(track_sample(jt.Track.paper(), 0.0, VEH), x, u, VEH, 20.0)
    moved = loads_at(track_sample(guideway, 0.0, VEH), x, u, VEH, 20.0)
    on_side = (SIDE > 0) if side == "left" else (SIDE < 0)
    # a displacement to the left (+y): -K_gw dr on a left tire (SIDE +1), +K_gw dr on a right one
    expected = np.broadcast_to(-SIDE[:, None] * float(VEH.K_gw) * dr * on_side[:, None], (4, 2))
    np.testing.assert_allclose(moved.tire_force - plain.tire_force, expected,
                               atol=1e-9 * float(VEH.K_gw))


def test_each_tire_reads_its_own_rail_at_its_own_station():
    rails = jt.RailIrregularity.sinusoid(9.0, 1e-3, 0.5e-3, length_m=80.0, ds_m=0.2)
    guideway = jt.Guideway(jt.Track.paper(), rails)
    s = 31.3
    sample = track_sample(guideway, s, VEH)
    st = s + np.asarray(tire_stations(VEH))
    left, right = rails.offsets(jnp.asarray(st))
    want = np.where((SIDE > 0)[:, None], left, right)
    np.testing.assert_allclose(sample.irregularity, want, rtol=1e-12)
    # the front-left lead tire reads the left rail l_x + l_g ahead of the C.G.
    np.testing.assert_allclose(sample.irregularity[0, 0],
                               rails.offsets(s + float(VEH.l_x + VEH.l_g))[0], rtol=1e-12)
    flat = jnp.ravel(jnp.asarray(st))
    d_left = jax.vmap(jax.grad(lambda x: rails.offsets(x)[0]))(flat).reshape(st.shape)
    d_right = jax.vmap(jax.grad(lambda x: rails.offsets(x)[1]))(flat).reshape(st.shape)
    np.testing.assert_allclose(sample.irregularity_ds,
                               np.where((SIDE > 0)[:, None], d_left, d_right), rtol=1e-10)


def test_plain_track_sample_has_zero_irregularity():
    sample = track_sample(jt.Track.paper(), 100.0, VEH)
    assert sample.irregularity.shape == (4, 2)
    np.testing.assert_array_equal(sample.irregularity, 0.0)
    np.testing.assert_array_equal(sample.irregularity_ds, 0.0)


class _Spectra:
    """A test PSD: S = A / (Omega^2 + Omega_c^2) [m^2/(rad/m)]."""

    def alignment(self, omega):
        return 4e-7 / (omega**2 + 0.5**2)

    def gauge(self, omega):
        return 1e-7 / (omega**2 + 0.5**2)


def test_realisation_variance_is_the_psd_summed_over_its_harmonics():
    length, ds, band = 400.0, 0.25, (2.0, 100.0)
    rails = jt.realise_rails(_Spectra(), jax.random.key(3), length, ds, band)
    n = int(round(length / ds))
    k = np.arange(1, n // 2)
    omega = 2 * np.pi * k / (n * ds)
    inb = (omega >= 2 * np.pi / band[1]) & (omega <= 2 * np.pi / band[0])
    d_omega = 2 * np.pi / (n * ds)
    sp = _Spectra()
    var_a = np.sum(sp.alignment(omega[inb])) * d_omega
    var_g = np.sum(sp.gauge(omega[inb])) * d_omega
    a = 0.5 * (np.asarray(rails.left) + np.asarray(rails.right))
    g = np.asarray(rails.left) - np.asarray(rails.right)
    np.testing.assert_allclose(np.mean(a**2), var_a, rtol=1e-10)  # exact: one whole period
    np.testing.assert_allclose(np.mean(g**2), var_g, rtol=1e-10)
    assert abs(np.mean(a * g)) < 0.2 * np.sqrt(var_a * var_g)  # independent draws


def test_compiled_realisation_is_the_op_by_op_one():
    """realise compiles a RailSpectrum's realisation (one program per spectrum type and grid)
    and runs any other object with the two PSD methods op by op: the same samples."""
    from jaxtrack.model import rails as R

    sp = jt.rail_spectrum("german_low")
    args = (jax.random.key(5), 800, 0.25, 1.0, 100.0)
    compiled, eager = R._realised_samples(sp, *args), R._realised_samples_eager(sp, *args)
    for c, e in zip(compiled, eager, strict=True):
        assert float(jnp.max(jnp.abs(e))) > 1e-4  # over 0.1 mm somewhere: not zeros
        np.testing.assert_allclose(c, e, rtol=0, atol=1e-13 * float(jnp.max(jnp.abs(e))))
    rails = jt.realise_rails(sp, jax.random.key(5), 200.0, 0.25, (1.0, 100.0))  # 800 samples
    np.testing.assert_array_equal(rails.left, compiled[0])
    np.testing.assert_array_equal(rails.right, compiled[1])


def test_realisation_is_reproducible_and_vmaps_over_keys():
    band = (1.0, 50.0)
    f = jax.jit(jax.vmap(lambda k: jt.realise_rails(_Spectra(), k, 100.0, 0.25, band).left))
    keys = jax.random.split(jax.random.key(0), 3)
    a, b = f(keys), f(keys)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a[0], a[1])


def test_bad_rails_are_refused_with_field_value_unit():
    with pytest.raises(ValueError, match=r"stations_m must increase; stations_m\[2\] = 1.0 m"):
        jt.RailIrregularity.from_arrays([0.0, 1.0, 1.0], [0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match=r"left_m\[1\] = nan m is not finite"):
        jt.RailIrregularity.from_arrays([0.0, 1.0, 2.0], [0, np.nan, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="uniformly spaced"):
        jt.RailIrregularity.from_arrays([0.0, 1.0, 3.0], [0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="lambda_min = 0.3 m is shorter than twice"):
        jt.realise_rails(_Spectra(), jax.random.key(0), 100.0, 0.25, (0.3, 50.0))
    with pytest.raises(ValueError, match="wavelength_m = 0.5 m is under 4 grid steps"):
        jt.RailIrregularity.sinusoid(0.5, 1e-3, 1e-3, 10.0, 0.25)
    with pytest.raises(TypeError, match="rails must be a jaxtrack.RailIrregularity"):
        jt.Guideway(jt.Track.paper(), np.zeros(3))


def test_guideway_with_zero_rails_gives_the_plain_tracks_run():
    track = jt.Track.paper()
    rails = jt.RailIrregularity.zero(length_m=float(track.length), ds_m=1.0)
    # the same substeps for both (on irregular rails the ladder also checks a second rung)
    kw = dict(t1=2.0, s0=40.0, dt_save=0.02, settings=jt.SolverSettings(substeps=1))
    plain = jt.simulate(VEH, track, 20.0, **kw)
    irregular = jt.simulate(VEH, jt.Guideway(track, rails), 20.0, **kw)
    # the same equations with an added zero: equal to rounding (a different compiled program)
    np.testing.assert_allclose(irregular.y, plain.y, rtol=1e-11, atol=1e-17)
    np.testing.assert_allclose(irregular.loads.tire_force, plain.loads.tire_force, rtol=1e-12,
                               atol=1e-9)


def test_realised_rails_are_periodic_and_smooth_across_the_period():
    rails = jt.realise_rails(_Spectra(), jax.random.key(5), 100.0, 0.25, (1.0, 50.0))
    assert rails.periodic and rails.covers(-1e6, 1e6)
    s = jnp.linspace(-3.0, 3.0, 41)
    np.testing.assert_allclose(rails.offsets(s)[0], rails.offsets(s + rails.period)[0],
                               rtol=0, atol=1e-12 * float(np.max(np.abs(rails.left))))
    # the samples are interpolated (to the periodic end conditions' 1e-7)
    np.testing.assert_allclose(rails.offsets(rails.stations)[0], rails.left,
                               atol=1e-6 * float(np.max(np.abs(rails.left))))


def test_a_run_beyond_the_rails_is_refused_and_a_track_without_breaks_runs_adaptively():
    track = jt.Track.from_segments([jt.Straight(200.0)])
    rails = jt.RailIrregularity.sinusoid(20.0, 1e-3, 1e-3, length_m=100.0, ds_m=0.5)
    with pytest.raises(ValueError, match=r"simulate: the rails cover stations 0 m to 100 m, but "
                                         r"the guiding tires read -2.425 m to 42.425 m"):
        jt.simulate(VEH, jt.Guideway(track, rails), 20.0, t1=2.0)
    covered = jt.RailIrregularity.sinusoid(20.0, 1e-3, 1e-3, length_m=140.0, ds_m=0.5)
    shifted = jt.RailIrregularity(-20.0, covered.ds, covered.left, covered.right)
    run = jt.simulate(VEH, jt.Guideway(track, shifted), 20.0, t1=1.0, s0=10.0,
                      settings=jt.SolverSettings("tsit5", guide_force_tol=1.0))
    assert np.all(np.isfinite(run.y)) and run.integration["solver"] == "tsit5"


@pytest.mark.slow
def test_simulate_on_broadband_rails_meets_its_force_tolerance():
    """The ladder's accepted run on ORE B176 high-disturbance rails (2-100 m) against Dopri8 at
    rtol 1e-10: within the requested guide-force tolerance, with the rung-to-rung difference
    recorded beside the estimate."""
    from jaxtrack.numerics.rollout import rollout

    track = jt.Track.from_segments([jt.Straight(300.0)])
    band = (2.0, 100.0)
    rails = jt.realise_rails(jt.rail_spectrum("german_high", band=band), jax.random.key(1),
                             400.0, 0.25, band)
    guideway = jt.Guideway(track, rails)
    tol = 1.0
    run = jt.simulate(VEH, guideway, 20.0, t1=3.0, s0=5.0, dt_save=0.0125,
                      settings=jt.SolverSettings(guide_force_tol=tol))
    attempts = run.integration["attempts"]
    assert run.integration["solver"] == "exponential" and len(attempts) >= 2
    assert all("difference_to_previous_rung_N" in a for a in attempts)
    ref = jax.jit(lambda: rollout(jt.Model(VEH, guideway, 20.0, 5.0), 3.0, run.t.shape[0],
                                  jt.SolverSettings("dopri8", rtol=1e-10, atol=1e-13,
                                                    dtmax=5e-4)))()
    err = np.max(np.abs(np.asarray(run.loads.spring_force)
                        - np.asarray(ref.observed[0].spring_force)))
    assert err <= tol, err
    # the rails move the guide forces by far more than the tolerance: the check has teeth
    assert np.ptp(np.asarray(run.loads.spring_force)[:, 0]) > 50 * tol
