"""The measured-run format: loaders, their errors, the station mapping and the channels."""

import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtrack as jt
from jaxtrack.studies import measured as M


def _track_file(d):
    p = d / "track.toml"
    p.write_text('name = "t"\ncant_base_m = 1.7196590348367657\nsmoothing_m = 2.0\n\n'
                 '[[segment]]\ntype = "straight"\nlength_m = 20.0\n\n'
                 '[[segment]]\ntype = "transition"\nkind = "cubic_parabola"\nlength_m = 40.0\n\n'
                 '[[segment]]\ntype = "arc"\nlength_m = 60.0\nradius_m = 300.0\n'
                 'cant_m = 0.09\ndirection = "left"\n')
    return p


def _write(d, header, rows, toml='track = "track.toml"\nspeed_m_s = 15.0\n', stem="run"):
    _track_file(d)
    (d / f"{stem}.csv").write_text(",".join(header) + "\n" + "\n".join(
        ",".join(str(v) for v in r) for r in rows) + "\n")
    (d / f"{stem}.toml").write_text(toml)
    return d / f"{stem}.csv"


def test_round_trip_time_axis(tmp_path):
    t = np.linspace(0.0, 2.0, 41)
    cols = {"time_s": t, "guide_force_front_inner_N": 3000 + 10 * t,
            "lat_accel_body_m_s2": 0.1 * t}
    _track_file(tmp_path)
    M.write_run(tmp_path / "a.csv", cols, {"track": "track.toml", "speed_m_s": 12.5,
                                           "start": {"station_m": 5.0},
                                           "noise": {"lat_accel_body_m_s2": 0.02}})
    run = M.load_run(tmp_path / "a.csv")
    assert run.axis == "time"
    np.testing.assert_allclose(run.station, 5.0 + 12.5 * t)
    np.testing.assert_allclose(run.channels["guide_force_front_inner_N"], 3000 + 10 * t)
    assert run.speed == 12.5 and run.s0 == 5.0
    assert run.sigma()["lat_accel_body_m_s2"] == 0.02
    assert math.isclose(run.duration, (5.0 + 12.5 * 2.0 - 5.0) / 12.5)


def test_station_of_a_linear_speed_history():
    # v = 10 + 2 t  ->  s = 10 t + t^2 (exact for the trapezoid rule on a linear history)
    hist = (np.array([0.0, 1.0, 3.0]), np.array([10.0, 12.0, 16.0]))
    t = np.array([0.0, 0.5, 1.0, 2.2, 3.0])
    np.testing.assert_allclose(M.station_of_time(t, 13.0, hist), 10 * t + t**2, rtol=0,
                               atol=1e-12)


def test_speed_history_mean_and_station_axis(tmp_path):
    s = np.linspace(1.0, 100.0, 50)
    csv = _write(tmp_path, ["time_s", "station_m", "y_body_m"],
                 [(i * 0.1, si, 0.0) for i, si in enumerate(s)],
                 toml='track = "track.toml"\n[speed_history]\ntime_s = [0.0, 2.0]\n'
                      'speed_m_s = [10.0, 14.0]\n')
    run = M.load_run(csv)
    assert run.axis == "station" and run.speed == pytest.approx(12.0)
    np.testing.assert_allclose(run.station, s)


@pytest.mark.parametrize("header,rows,match", [
    (["time_s", "guide_force_front_inner"], [(0, 1), (1, 2), (2, 3)],
     r"'guide_force_front_inner' has no unit in its name: write it as "
     r"'guide_force_front_inner_N'"),
    (["time", "y_body_m"], [(0, 1), (1, 2), (2, 3)], r"'time' has no unit.*'time_s'"),
    (["time_s", "wheel_load_N"], [(0, 1), (1, 2), (2, 3)], r"unknown column 'wheel_load_N'"),
    (["time_s", "y_body_m"], [(0, 1), (1, 2), (1, 3)],
     r"row 4, column 'time_s': value 1.0 s: not after the previous row's 1.0 s"),
    (["time_s", "y_body_m"], [(0, 1), (1, "nan"), (2, 3)],
     r"row 3, column 'y_body_m': value 'nan' m: not finite"),
    (["time_s", "lat_accel_body_m_s2"], [(0, 1), (1, "x"), (2, 3)],
     r"row 3, column 'lat_accel_body_m_s2': value 'x' m/s\^2: not a number"),
    (["y_body_m"], [(1,), (2,), (3,)], r"no axis column"),
    (["time_s"], [(0,), (1,), (2,)], r"no measured column"),
])
def test_bad_csv(tmp_path, header, rows, match):
    csv = _write(tmp_path, header, rows)
    with pytest.raises(ValueError, match=match) as e:
        M.load_run(csv)
    assert str(csv) in str(e.value)


@pytest.mark.parametrize("toml,match", [
    ('track = "track.toml"\n', r"missing speed_m_s"),
    ('track = "track.toml"\nspeed_m_s = -3.0\n', r"speed_m_s = -3.0 m/s must be a positive"),
    ('speed_m_s = 10.0\n', r"missing key 'track'"),
    ('track = "track.toml"\nspeed_m_s = 10.0\nspeeed = 3\n', r"unknown key 'speeed'"),
    ('track = "track.toml"\nspeed_m_s = 10.0\n[noise]\ny_body_m = 0.0\n',
     r"noise.y_body_m = 0.0 m must be positive"),
    ('track = "track.toml"\n[speed_history]\ntime_s = [0.0, 0.0]\nspeed_m_s = [1.0, 2.0]\n',
     r"speed_history.time_s\[1\] = 0.0 s does not increase"),
    ('track = "track.toml"\nspeed_m_s = 10.0\nsurvey_noise_m = 2e-5\n',
     r"survey_noise_m = 2e-05 m is given but no rails"),
    ('track = "track.toml"\nspeed_m_s = 10.0\n[sensor_x_m]\nyaw_rate_body_rad_s = 1.0\n',
     r"sensor_x_m.yaw_rate_body_rad_s: only lat_accel_body_m_s2 is read where its sensor sits"),
    ('track = "track.toml"\nspeed_m_s = 10.0\n[sensor_x_m]\nlat_accel_body_m_s2 = 1.0\n',
     r"sensor_x_m.lat_accel_body_m_s2: not a measured column of run.csv"),
    ('track = "track.toml"\nspeed_m_s = 10.0\nsensor_x_m = 2.0\n',
     r"sensor_x_m must be a table of channel = position \[m\]"),
])
def test_bad_conditions(tmp_path, toml, match):
    csv = _write(tmp_path, ["time_s", "y_body_m"], [(0, 0), (1, 0), (2, 0)], toml=toml)
    with pytest.raises(ValueError, match=match):
        M.load_run(csv)


def test_sensor_position_is_read(tmp_path):
    rows = [(0, 0, 0), (1, 0, 0.1), (2, 0, 0.2)]
    csv = _write(tmp_path, ["time_s", "y_body_m", "lat_accel_body_m_s2"], rows,
                 toml='track = "track.toml"\nspeed_m_s = 10.0\n[sensor_x_m]\n'
                      'lat_accel_body_m_s2 = -2.5\n')
    assert M.load_run(csv).sensor_x == {"lat_accel_body_m_s2": -2.5}
    csv = _write(tmp_path, ["time_s", "y_body_m", "lat_accel_body_m_s2"], rows,
                 toml='track = "track.toml"\nspeed_m_s = 10.0\n[sensor_x_m]\n'
                      'lat_accel_body_m_s2 = "front"\n')
    with pytest.raises(ValueError, match=r"sensor_x_m.lat_accel_body_m_s2 = 'front' m must be a "
                                         r"number"):
        M.load_run(csv)


def _rails_file(d, n=200):
    st = 0.25 * np.arange(n) - 5.0
    rng = np.random.default_rng(0)
    left = 2e-4 * np.sin(2 * np.pi * st / 15.0) + rng.normal(size=n) * 2e-5
    right = left - 1e-4 * np.cos(2 * np.pi * st / 9.0)
    (d / "rails.csv").write_text("station_m,left_m,right_m\n" + "\n".join(
        f"{a!r},{b!r},{c!r}" for a, b, c in zip(st.tolist(), left.tolist(), right.tolist(),
                                                strict=True)) + "\n")
    return st, left, right


def test_stated_survey_error_smooths_the_rails(tmp_path):
    """survey_noise_m in the conditions: the run's rails are jaxtrack.denoise_survey of the
    survey with that error; without it the survey as it is."""
    st, left, right = _rails_file(tmp_path)
    base = 'track = "track.toml"\nspeed_m_s = 10.0\nrails = "rails.csv"\n'
    csv = _write(tmp_path, ["time_s", "y_body_m"], [(0, 0), (1, 0), (2, 0)], toml=base)
    raw = M.load_run(csv)
    assert raw.survey_noise_m is None
    np.testing.assert_array_equal(np.asarray(raw.rails.left), left)
    csv = _write(tmp_path, ["time_s", "y_body_m"], [(0, 0), (1, 0), (2, 0)],
                 toml=base + "survey_noise_m = 2e-5\n")
    run = M.load_run(csv)
    assert run.survey_noise_m == 2e-5
    ref = jt.denoise_survey(jt.RailIrregularity.from_arrays(st, left, right), 2e-5)
    np.testing.assert_array_equal(np.asarray(run.rails.left), np.asarray(ref.left))
    np.testing.assert_array_equal(np.asarray(run.rails.right), np.asarray(ref.right))
    assert np.abs(np.asarray(run.rails.left) - left).max() > 1e-5  # smoothed, not copied
    for bad in ("-1e-5", "0.0", '"0.02 mm"'):
        csv = _write(tmp_path, ["time_s", "y_body_m"], [(0, 0), (1, 0), (2, 0)],
                     toml=base + f"survey_noise_m = {bad}\n")
        with pytest.raises(ValueError, match=r"survey_noise_m = .* m must be a positive"):
            M.load_run(csv)


def test_missing_conditions_and_beyond_track(tmp_path):
    csv = _write(tmp_path, ["time_s", "y_body_m"], [(0, 0), (1, 0), (2, 0)])
    (tmp_path / "run.toml").unlink()
    with pytest.raises(ValueError, match=r"conditions file .*run.toml is missing"):
        M.load_run(csv)
    csv = _write(tmp_path, ["station_m", "y_body_m"], [(0, 0), (100, 0), (130, 0)])
    with pytest.raises(ValueError, match=r"outside the track's 0..120.000 m"):
        M.load_run(csv)


def test_channel_values_match_simulate_columns():
    """channel_values (jnp, one instant) names and computes what trajectory_columns writes."""
    v = jt.VehicleParams.paper()
    track = jt.Track.paper()
    speed = 17.0
    model = jt.Model(v, track, jnp.asarray(speed), jnp.asarray(0.0))
    rng = np.random.default_rng(0)
    y = jnp.asarray(rng.normal(size=20) * 1e-3)
    t = jnp.asarray(5.0)  # on the transition: curvature and cant nonzero
    L, a = eqx.filter_jit(jt.outputs)(t, y, model)
    traj = jt.Trajectory(jnp.asarray([t]), y[None], type(L)(*[jnp.asarray(x)[None] for x in L]),
                         jnp.asarray(a)[None], speed)
    cols = traj.columns()
    got = M.channel_values(L, a, y, speed, 1)
    for name in M.CHANNELS:
        assert name in cols, name
        np.testing.assert_allclose(float(got[name]), cols[name][0], rtol=1e-12, atol=1e-15,
                                   err_msg=name)
    assert set(cols) - set(M.CHANNELS) == set(M.CONDITION_COLUMNS)
