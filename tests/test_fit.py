"""Identification by least squares through the rollout (tuning/fit.py): the uncertainty
machinery against independent references, and the fit on the synthetic field test."""

import math
import os

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtrack as jt
from tuning import fit as F

# --- the uncertainty machinery (numpy: fast) ---------------------------------------------------


def _ar1(rng, T, rho):
    e = rng.normal(size=T)
    x = np.empty(T)
    x[0] = e[0] / math.sqrt(1 - rho**2)
    for t in range(1, T):
        x[t] = rho * x[t - 1] + e[t]
    return x


def test_newey_west_matches_its_definition():
    rng = np.random.default_rng(1)
    g = rng.normal(size=(50, 3))
    L = 4
    S = np.zeros((3, 3))
    for i in range(50):
        for j in range(50):
            lag = abs(i - j)
            if lag <= L:
                S += (1 - lag / (L + 1)) * np.outer(g[i], g[j])
    np.testing.assert_allclose(F.newey_west(g, L), S, rtol=1e-12)


def test_andrews_bandwidth_single_component():
    rng = np.random.default_rng(2)
    x = _ar1(rng, 4000, 0.9)
    rho = float(np.dot(x[:-1], x[1:]) / np.dot(x[:-1], x[:-1]))
    alpha = 4 * rho**2 / ((1 - rho) ** 2 * (1 + rho) ** 2)
    assert F.andrews_bandwidth(x[:, None]) == pytest.approx(1.1447 * (alpha * 4000) ** (1 / 3))
    assert F.andrews_bandwidth(rng.normal(size=(4000, 1))) < 4.0  # white: a few lags at most


def test_fixed_b_critical_value():
    assert F.fixed_b_critical_value(0.0) == 1.96
    assert F.fixed_b_critical_value(0.1) == pytest.approx(1.96 + 0.29694 + 0.00416 - 0.0005324)


def test_hac_covers_and_iid_undercovers_with_coloured_errors():
    """Regression on a persistent regressor with AR(1) errors (rho 0.8), 300 seeds: the HAC
    interval (Andrews bandwidth, fixed-b critical value) covers the true slope in about 95 %
    of the fits (finite-sample HAC is known to run a little under), the i.i.d. one far less."""
    T, S, b_true = 1000, 300, 0.5
    hac = iid = 0
    for seed in range(S):
        rng = np.random.default_rng(seed)
        x = _ar1(rng, T, 0.9)
        X = np.column_stack([np.ones(T), x])
        y = 1.0 + b_true * x + _ar1(rng, T, 0.8)
        b = np.linalg.lstsq(X, y, rcond=None)[0]
        u = F.uncertainty(-X, y - X @ b, [(1, T, 1)], ["a", "b"], 2)
        hac += abs(b[1] - b_true) <= u["critical_value"] * u["se_hac"][1]
        iid += abs(b[1] - b_true) <= 1.96 * u["se_iid"][1]
    sd = math.sqrt(S * 0.95 * 0.05)  # 3.8 fits
    # measured: HAC 290 / 300, i.i.d. 178 / 300 (expected 285 +- 3.8)
    assert hac >= 0.95 * S - 3 * sd, (hac, iid)
    assert iid < 0.75 * S, (hac, iid)


def test_a_parameter_without_information_is_unidentified():
    """A zero Jacobian column (K_stop on a run that never reaches the stop) gives an infinite
    standard error and the statement, never a tiny error bar; so does an exact collinearity."""
    rng = np.random.default_rng(3)
    J = rng.normal(size=(200, 3))
    J[:, 2] = 0.0
    u = F.uncertainty(J, rng.normal(size=200), [(1, 200, 1)], ["K_g", "C_g", "K_stop"], 3)
    assert np.isinf(u["se_hac"][2]) and np.isinf(u["se_iid"][2])
    assert not u["identified"][2] and u["identified"][0] and u["identified"][1]
    text = F.statement(u["combinations"], ["K_g", "C_g", "K_stop"], 3)
    assert any("K_stop is not identified" in t and "infinite" in t for t in text), text
    J[:, 2] = 2.0 * J[:, 1]
    u = F.uncertainty(J, rng.normal(size=200), [(1, 200, 1)], ["K_g", "C_g", "K_stop"], 3)
    text = F.statement(u["combinations"], ["K_g", "C_g", "K_stop"], 3)
    assert not u["identified"][1] and not u["identified"][2]
    assert any("cannot separate" in t and "C_g" in t and "K_stop" in t for t in text), text


def test_bad_input_through_the_command_line(tmp_path, capsys):
    from pathlib import Path

    from jaxtrack.cli import main

    (tmp_path / "track.toml").write_text(
        (Path(jt.__file__).parent / "data" / "paper_track.toml").read_text())
    (tmp_path / "r.csv").write_text("time_s,guide_force_front_inner_N\n0,3000\n0.1,nan\n"
                                    "0.2,3001\n")
    (tmp_path / "r.toml").write_text('track = "track.toml"\nspeed_m_s = 15.0\n')
    assert main(["identify", "--run", str(tmp_path / "r.csv"), "--fit", "K_g",
                 "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "row 3, column 'guide_force_front_inner_N': value 'nan' N: not finite" in err
    assert main(["identify", "--run", str(tmp_path / "r.csv"), "--fit", "K_g,contact_width",
                 "--out", str(tmp_path / "o")]) == 2
    assert "'contact_width'" in capsys.readouterr().err
    assert main(["identify", "--run", str(tmp_path / "r.csv"), "--fit", "K_g",
                 "--survey-draws", "-1", "--out", str(tmp_path / "o")]) == 2
    assert "--survey-draws -1: must be 0 (none) or more" in capsys.readouterr().err
    assert not (tmp_path / "o" / "vehicle.toml").exists()


def test_speed_pieces_follow_the_history():
    """The model's constant-speed pieces: one for a constant speed (or a constant history, or
    follow_speed False); at a step given as two knots one sample apart, the pieces before and
    after it at the history's speeds, their start stations where the odometer read them, and
    a short piece over the step at its mean speed."""
    import types

    st = np.linspace(0.0, 30.0, 301)
    const = types.SimpleNamespace(s0=0.0, station=st, time=st / 10.0, speed=10.0,
                                  speed_history=(np.array([0.0, 1.0, 2.0]), np.full(3, 10.0)))
    for run in (const, types.SimpleNamespace(**{**vars(const), "speed_history": None})):
        s0, v, t = F.speed_pieces(run)
        assert s0.tolist() == [0.0] and v.tolist() == [10.0] and t == pytest.approx([3.0])
    t = np.linspace(0.0, 2.0, 401)
    s = np.where(t < 1.0, 10.0 * t, 10.0 + 12.0 * (t - 1.0))
    step = types.SimpleNamespace(s0=0.0, station=s, time=t, speed=11.0, speed_history=(
        np.array([0.0, 0.995, 1.0, 2.0]), np.array([10.0, 10.0, 12.0, 12.0])))
    s0, v, dur = F.speed_pieces(step)
    np.testing.assert_allclose(s0, [0.0, 9.95, 10.0], rtol=1e-12)
    np.testing.assert_allclose(v, [10.0, 11.0, 12.0], rtol=1e-12)
    np.testing.assert_allclose(dur, [0.995, 0.05 / 11.0, 1.0], rtol=1e-12)
    s0, v, dur = F.speed_pieces(step, follow_speed=False)
    assert v.tolist() == [11.0] and dur == pytest.approx([22.0 / 11.0])
    # a dense history is merged to at most max_pieces pieces, covering the run
    dense = types.SimpleNamespace(**{**vars(step), "speed_history": (
        t[::2], 11.0 + np.sin(t[::2]))})
    s0, v, dur = F.speed_pieces(dense, max_pieces=16)
    assert len(s0) <= 16 and s0[0] == 0.0
    assert float(np.sum(v * dur)) == pytest.approx(s[-1], rel=1e-12)


# --- through the rollout (slow: XLA compiles of the Jacobian and the solver) -------------------


@pytest.fixture(scope="module")
def clean_run():
    """A noise-free field run at 15 m/s on the design track with the paper's vehicle (the fit
    starts at the truth), rails regular, constant speed."""
    from jaxtrack.studies import fieldtest

    return fieldtest.field_run(None, 0, v0=15.0, hidden={}, rails=False, bias_sigmas=0.0,
                               true_smoothing_m=2.0, speed_variation=0.0,
                               sample_rate_hz=100.0)["run"]


@pytest.mark.slow
def test_an_accelerometer_ahead_of_the_cg_reads_the_yaw_acceleration(clean_run):
    """[sensor_x_m] lat_accel_body_m_s2 = 3: the fit's model of that channel is what
    jaxtrack.point_lateral_acceleration gives 3 m ahead on jaxtrack.simulate's run (an
    independent path: the comfort module's formula on simulate's loads), to 0.5 % RMS and 5 %
    at worst of the lever term (the worst: at the transition's start, where the fit's 10 ms
    save grid interpolates across the cant acceleration's step, as at the C.G.), which the
    C.G. reading misses by its whole size."""
    import dataclasses

    from jaxtrack.studies import fieldtest

    x = 3.0
    v = 15.0
    veh = jt.VehicleParams.paper()
    track = fieldtest.field_track(2.0)
    t1 = float(clean_run.station[-1]) / v
    traj = jt.simulate(veh, track, v, t1=t1, dt_save=0.01)
    a_x = np.asarray(jt.point_lateral_acceleration(traj.loads, veh, x))
    a_0 = np.asarray(jt.point_lateral_acceleration(traj.loads, veh, 0.0))
    st = v * np.asarray(traj.t)
    run = dataclasses.replace(
        clean_run, station=st, time=np.asarray(traj.t),
        channels={"lat_accel_body_m_s2": a_x}, speed=v, speed_history=None,
        sensor_x={"lat_accel_body_m_s2": x})
    pb, z0, _ = F.build_problem([run], "K_g")
    pred = np.asarray(F.predictions(jnp.asarray(z0), pb)[0][0])[0, :st.size, 0]
    lever = np.abs(a_x - a_0).max()
    assert lever > 0.05  # m/s^2: the curve entry's yaw acceleration times 3 m
    for got, want in ((pred, a_x), (None, a_0)):
        if got is None:
            pb0, _, _ = F.build_problem([dataclasses.replace(run, sensor_x={})], "K_g")
            got = np.asarray(F.predictions(jnp.asarray(z0), pb0)[0][0])[0, :st.size, 0]
        assert np.sqrt(np.mean((got - want) ** 2)) < 0.005 * lever
        assert np.abs(got - want).max() < 0.05 * lever
    assert np.abs(got - a_x).max() > 0.9 * lever


@pytest.mark.slow
def test_jacobian_matches_finite_differences_and_k_stop_unidentified(clean_run):
    pb, z0, info = F.build_problem([clean_run], "K_g,C_g,K_alpha,K_stop", fit_offset=True,
                                   dt_model=0.02)
    J = np.asarray(F.jacobian(jnp.asarray(z0), pb))
    h = 1e-4
    for j in range(len(z0)):
        e = np.zeros(len(z0))
        e[j] = h
        fd = (np.asarray(F.residuals_jit(jnp.asarray(z0 + e), pb))
              - np.asarray(F.residuals_jit(jnp.asarray(z0 - e), pb))) / (2 * h)
        scale = max(np.linalg.norm(J[:, j]), np.linalg.norm(fd), 1e-300)
        if info["labels"][j] == "K_stop":
            assert np.linalg.norm(J[:, j]) < 1e-8 * np.linalg.norm(J[:, 0])
            continue
        assert np.linalg.norm(J[:, j] - fd) <= 1e-5 * scale, info["labels"][j]
    # K_stop: the spring never reaches its stop on this run
    rng = np.random.default_rng(0)
    res = rng.normal(size=J.shape[0])
    u = F.uncertainty(J, res, [tuple(g.values.shape) for g in pb.groups], info["labels"], 4)
    k = info["labels"].index("K_stop")
    assert not u["identified"][k] and np.isinf(u["se_hac"][k])
    assert all(u["identified"][info["labels"].index(n)] for n in ("K_g", "C_g", "K_alpha"))
    assert any("K_stop" in t for t in F.statement(u["combinations"], info["labels"], 4))


@pytest.mark.slow
def test_tables_made_once_give_the_same_residuals_and_jacobian(clean_run):
    """A fit whose quantities leave the track readings unmoved makes its pieces' track tables
    once (build_problem); the residuals and their Jacobian equal those of rollouts that
    tabulate their own (the tables removed from the problem)."""
    pb, z0, _ = F.build_problem([clean_run], "K_g,C_g,K_alpha", fit_offset=True,
                                dt_model=0.02)
    assert all(g.tables is not None for g in pb.groups)
    bare = eqx.tree_at(lambda p: [g.tables for g in p.groups], pb,
                       [None] * len(pb.groups), is_leaf=lambda x: x is None)
    z = jnp.asarray(z0) + 0.05
    for f, rtol in ((F.residuals_jit, 1e-12), (F.jacobian, 1e-10)):
        a, b = np.asarray(f(z, pb)), np.asarray(f(z, bare))
        np.testing.assert_allclose(a, b, rtol=rtol, atol=rtol * np.max(np.abs(b)))
    # a fitted reading field (l_g) or the fitted smoothing: no tables made
    for kw in (dict(fit="K_g,l_g"), dict(fit="K_g", fit_smoothing=True)):
        pb2, _, _ = F.build_problem([clean_run], kw.pop("fit"), dt_model=0.02, **kw)
        assert all(g.tables is None for g in pb2.groups)


@pytest.mark.slow
def test_two_speeds_separate_clock_lag_from_odometer_zero():
    """At one speed a sensor clock lag dt and an odometer zero error ds shift the samples by
    the same ``v dt + ds``: exactly not separable, whatever the noise. Two runs at different
    speeds (one clock, one odometer) separate them (and K_g stays identified in both)."""
    from jaxtrack.studies import fieldtest

    runs = [fieldtest.field_run(None, 1, v0=v, hidden={}, rails=False, bias_sigmas=0.0,
                                true_smoothing_m=2.0, speed_variation=0.0,
                                sample_rate_hz=100.0)["run"] for v in (10.0, 20.0)]
    rng = np.random.default_rng(1)
    out = {}
    for label, rs in (("one", runs[:1]), ("two", runs)):
        pb, z0, info = F.build_problem(rs, "K_g", fit_offset=True, fit_station_offset=True,
                                       dt_model=0.02)
        J = np.asarray(F.jacobian(jnp.asarray(z0), pb))
        u = F.uncertainty(J, rng.normal(size=J.shape[0]),
                          [tuple(g.values.shape) for g in pb.groups], info["labels"], 1)
        out[label] = dict(zip(info["labels"], u["identified"], strict=True)), u
    one, u1 = out["one"]
    assert not one["time_offset"] and not one["station_offset"] and one["K_g"]
    assert np.isinf(u1["se_hac"][1]) and np.isinf(u1["se_hac"][2])
    assert u1["singular_values"][-1] < 1e-10 * u1["singular_values"][0]
    two, u2 = out["two"]
    assert two["time_offset"] and two["station_offset"] and two["K_g"], u2["se_hac"]
    assert np.all(np.isfinite(u2["se_hac"]))


N_COVERAGE = int(os.environ.get("JAXTRACK_COVERAGE_SEEDS", "12"))


@pytest.mark.slow
def test_jacobian_in_the_track_smoothing_matches_finite_differences(clean_run):
    """The track smoothing's column (the window moves the track's breaks): forward mode through
    the rollout against central differences. The residual's curvature in the window is large
    (central differences with h = 1e-3, 1e-4, 1e-5 were off by 7.5e-5, 2.6e-5, 1.8e-8: the
    truncation error, converging to the Jacobian), hence h = 1e-5."""
    pb, z0, info = F.build_problem([clean_run], "K_g", fit_smoothing=True, dt_model=0.02)
    k = info["labels"].index("track_smoothing")
    J = np.asarray(F.jacobian(jnp.asarray(z0), pb))[:, k]
    h = 1e-5
    e = np.zeros(len(z0))
    e[k] = h
    fd = (np.asarray(F.residuals_jit(jnp.asarray(z0 + e), pb))
          - np.asarray(F.residuals_jit(jnp.asarray(z0 - e), pb))) / (2 * h)
    assert np.linalg.norm(J) > 0
    assert np.linalg.norm(J - fd) <= 1e-5 * max(np.linalg.norm(J), np.linalg.norm(fd))


@pytest.mark.slow
def test_survey_error_step_is_a_refit():
    """The survey covariance maps each draw of the survey's error to a change of the estimate
    by one Gauss-Newton step on the moved rails, ``-J_b^+ r_b``: a full refit on rails moved
    by a draw (once and three times the stated error) lands on that step to 10 % of its
    largest component; and the draws' covariance is what identify adds to the HAC one."""
    import dataclasses

    from jaxtrack.studies import fieldtest

    run = fieldtest.field_run(None, 3, v0=15.0)["run"]
    fit = ("K_g", "C_g", "K_alpha")
    kw = dict(fit_bias=True, fit_smoothing=True)
    rep = F.identify([run], fit, survey_draws=4, **kw)
    pb, _, info = F.build_problem([run], fit, **kw)
    z = jnp.asarray(rep["z"])
    cov, mean = F.survey_covariance(rep["z"], pb, [run], info["order"], 4)
    np.testing.assert_allclose(rep["cov_z_survey"], cov, rtol=1e-9, atol=0)
    np.testing.assert_allclose(rep["shift_z_survey"], mean, rtol=1e-9, atol=0)
    np.testing.assert_allclose(rep["cov_z"], rep["cov_z_hac"] + cov, rtol=1e-12, atol=0)
    assert np.all(np.diag(cov)[:3] > 0)
    for scale in (1.0, 3.0):
        d = scale * jt.survey_error_draws(run.survey, run.survey_noise_m, 1, seed=11)[0]
        moved = jt.RailIrregularity(run.rails.s_start, run.rails.ds,
                                    np.asarray(run.rails.left) + d[0],
                                    np.asarray(run.rails.right) + d[1])
        pb_m = F._with_rails(pb, [run], info["order"], [moved])
        step = -np.linalg.lstsq(np.asarray(F.jacobian(z, pb_m)),
                                np.asarray(F.residuals_jit(z, pb_m)), rcond=F.RCOND)[0]
        refit = F.identify([dataclasses.replace(run, rails=moved)], fit, survey_draws=0, **kw)
        actual = np.asarray(refit["z"]) - np.asarray(rep["z"])
        # the change: well above the solver's tolerance (1e-5) and a standard error's size
        assert np.abs(step[:2]).max() > 1e-3
        np.testing.assert_allclose(actual[:3], step[:3], rtol=0,
                                   atol=0.1 * np.abs(step[:3]).max())


@pytest.fixture(scope="module")
def coverage():
    """The coverage study over N_COVERAGE seeds (JAXTRACK_COVERAGE_SEEDS, default 12), the
    model following the run's speed history, the track's smoothing window fitted, the rail
    survey Wiener-smoothed for its stated error and that error propagated to the estimates."""
    return F.coverage_study(range(N_COVERAGE), fit_smoothing=True)


@pytest.mark.slow
@pytest.mark.parametrize("field", ["K_g", "C_g", "K_alpha"])
def test_coverage_over_seeds_of_the_field_test(coverage, field):
    """The field test with every mismatch (irregular rails known through a noisy survey, track
    smoothing 3 m against the file's 2 m (fitted), +-5 % speed variation (followed), noise,
    biases, 200 Hz): the reported 95 % intervals (HAC plus the survey's error) contain the
    hidden value in about 95 % of the fits (binomial spread sqrt(n 0.95 0.05)). K_alpha is
    covered because the model follows the speed history (one rollout at the mean speed covered
    it 2 of 6 times), C_g because the survey is smoothed and its error propagated
    (docs/identification.md, section 6)."""
    c = coverage
    assert c["hac"][field] >= c["expected"] - 3 * c["binomial_sd"] - 1, c["hac"]


@pytest.mark.slow
def test_a_survey_read_as_it_is_biases_the_damping_low(coverage):
    """Errors in variables: the same field tests, the survey's error not stated (so the fit
    reads the survey as it is, white error and all) and not propagated: C_g comes out low on
    nearly every seed and its intervals under-cover, while the smoothed fit (the fixture) has
    no such bias."""
    raw = F.coverage_study(range(N_COVERAGE), fit_smoothing=True, state_survey_noise=False,
                           survey_draws=0)
    z_raw = np.array([r["z_error"]["C_g"] for r in raw["records"]])
    z = np.array([r["z_error"]["C_g"] for r in coverage["records"]])
    assert z_raw.mean() < -1.5 and raw["hac"]["C_g"] <= raw["expected"] - 3 * raw["binomial_sd"]
    assert abs(z.mean()) < 3 / math.sqrt(len(z)), z


@pytest.mark.slow
def test_command_line_end_to_end(tmp_path, capsys):
    """`jaxtrack identify` on a field-test run: progress lines, the table, every output file,
    and a vehicle.toml that simulate's loader reads back with the fitted values."""
    from jaxtrack.cli import main
    from jaxtrack.studies import fieldtest

    # the coverage study's configuration: the same compiled fit
    made = fieldtest.field_run(tmp_path / "data", 5, v0=15.0)
    out = tmp_path / "out"
    assert main(["identify", "--run", str(made["csv"]), "--fit", "K_g,C_g,K_alpha",
                 "--bias", "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert "LM step" in cap.err and "K_alpha" in cap.out
    # the run's TOML states the survey's error: smoothed, and propagated by 32 draws
    assert "the survey's error, draw 32 of 32" in cap.err and "HAC+survey" in cap.out
    for f in ("vehicle.toml", "result.json", "parameters.csv", "correlation.csv", "history.csv",
              f"residuals_{made['conditions']['name']}.csv", "fit_time_histories.png",
              "residual_diagnostics.png", "iterations.png", "correlation.png"):
        assert (out / f).is_file(), f
    import json

    res = json.loads((out / "result.json").read_text())
    v = jt.VehicleParams.from_toml(out / "vehicle.toml")
    for k in ("K_g", "C_g", "K_alpha"):
        assert float(getattr(v, k)) == pytest.approx(res["values"][k], rel=1e-12)
        assert res["ci95"][k][0] < res["values"][k] < res["ci95"][k][1]
        assert res["se"][k] == pytest.approx(math.hypot(res["se_hac"][k], res["se_survey"][k]),
                                             rel=1e-9)
        assert res["se_survey"][k] > 0
    header = (out / "parameters.csv").read_text().splitlines()[0]
    assert header == "name,value,se,se_hac,se_survey,se_iid,ci95_low,ci95_high,identified"
