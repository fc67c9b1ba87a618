"""Tests of jaxtrack.sweep: equality with single runs, sharding, chunking, compile count,
bad input, failed members, the tabulated track, the result's I/O and the NumPy port.

Runs on a shortened track (10 m straight, 20 m transition, 30 m arc) with 61 samples, so each
compiled configuration costs a few seconds; the grid fixtures are shared by module scope.
"""

import importlib.util
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtrack as jt
from jaxtrack.model.dynamics import Model, vector_field
from jaxtrack.studies import sweep as _sweep

ROOT = Path(__file__).resolve().parents[1]
# 0.125 m of track per save interval (the paper run's default: 0.2 m): every member meets the
# default 0.01 N on the ladder's first rung, one compiled program (at 0.25 m the short track's
# 20 m cant ramp took 2 substeps, so simulate and each sweep compiled the first rung and the
# second; the ladder's climb is tested in test_rollout.py and by the stiff members below)
N_SAVE = 481
SPEEDS = [15.0, 20.0]
K_G = [200e3, 240e3]


def short_track():
    return jt.Track.from_segments([jt.Straight(10.0), jt.Transition(20.0),
                                   jt.Arc(30.0, 720.0, 0.09)], name="short")


@pytest.fixture(scope="module")
def track():
    return short_track()


@pytest.fixture(scope="module")
def expo(track):
    return jt.sweep(track=track, speeds=SPEEDS, K_g=K_G, n_save=N_SAVE, progress=False)


@pytest.fixture(scope="module")
def adaptive(track):
    return jt.sweep(track=track, speeds=SPEEDS, K_g=K_G, n_save=N_SAVE, method="adaptive",
                    progress=False)


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))


# ----------------------------------------------------------------------- bad input

@pytest.mark.parametrize("kwargs, match", [
    ({"K_gg": [1.0]}, "unknown field 'K_gg'"),
    ({"K_g": []}, r"K_g is empty; give at least one value in N/m"),
    # a grid with no member that can be run (one bad member is flagged instead: item 9)
    ({"K_g": [float("nan")]}, r"no member can be run: K_g = nan N/m is not finite"),
    ({"l_x": [[1.0, 2.0]]}, r"l_x must be a 1-D array of values in m, got shape \(1, 2\)"),
    ({"F_p": [-1.0]}, r"F_p = -1.0 N must be positive"),
    ({"kinds": [1.0]}, "'kinds' is static configuration"),
    ({"rtol": [1e-6]}, "static solver setting"),
    ({"cant_base": [1.7]}, "'cant_base' is only read when a Track is built"),
    ({"seg_length": [1.0]}, "per-segment array"),
    ({"speeds": [0.0, -12.0]}, r"speed = 0.0 m/s must be positive"),
    ({"speeds": [np.inf]}, r"speed = inf m/s is not finite"),
    ({"smoothing": [-1.0]}, r"smoothing = -1.0 m must be >= 0"),
])
def test_bad_grid_input_is_a_clear_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        jt.sweep(**kwargs)


def test_speeds_of_the_wrong_type_are_a_type_error():
    with pytest.raises(TypeError, match=r"sweep: speeds must be a real number or a 1-D array "
                                        r"of them in m/s, got str 'fast'"):
        jt.sweep(speeds="fast")


@pytest.mark.slow
def test_ties_move_a_field_with_an_axis(track):
    """ties={"l_r": "l_x"}: each run's l_r is its l_x (the same as setting it by hand)."""
    res = jt.sweep(track=track, speeds=20.0, l_x=[1.6, 2.025], ties={"l_r": "l_x"},
                   n_save=N_SAVE, progress=False)
    one = jt.sweep(jt.VehicleParams.paper().replace(l_r=1.6), track, speeds=20.0, l_x=[1.6],
                   n_save=N_SAVE, progress=False)
    assert res.info["n_groups"] == 2 and res.info["ties"] == {"l_r": "l_x"}
    for key in ("peak_yaw_rate_body_rad_s", "peak_guide_force_rear_inner_N"):
        np.testing.assert_allclose(res.summary[key][0, 0], one.summary[key][0, 0], rtol=1e-12)
    with pytest.raises(ValueError, match=r"l_r \[m\] cannot take the values of F_p \[N\]"):
        jt.sweep(F_p=[3000.0], ties={"l_r": "F_p"})
    with pytest.raises(ValueError, match="the source must be a swept VehicleParams field"):
        jt.sweep(F_p=[3000.0], ties={"l_r": "l_x"})


def test_bad_arguments():
    with pytest.raises(ValueError, match="method = 'euler'"):
        jt.sweep(method="euler")
    with pytest.raises(ValueError, match="n_save = 1"):
        jt.sweep(n_save=1)
    with pytest.raises(ValueError, match="s0 = 500.0 m must lie on the track"):
        jt.sweep(s0=500.0)


# -------------------------------------------------------------- equality with simulate

def test_sweep_equals_single_simulate_runs(expo, track):
    """The default (exponential) sweep gives the peaks and steady values of jaxtrack.simulate
    (the same rollout, tabulated once for the batch instead of per run), to 1e-6."""
    adaptive = expo
    for i, v in enumerate(SPEEDS):
        for j, k in enumerate(K_G):
            t1 = float(track.length) / v
            traj = jt.simulate(jt.VehicleParams.paper().replace(K_g=k), track, v,
                               dt_save=t1 / (N_SAVE - 1))
            assert len(traj.t) == N_SAVE
            q = traj.summary()["quantities"]
            for name in _sweep.QUANTITIES[:-1]:
                a = adaptive.summary[f"peak_{name}"][i, j]
                assert a == pytest.approx(q[name]["peak"], rel=1e-6, abs=1e-12), name
                a = adaptive.summary[f"steady_{name}"][i, j]
                assert a == pytest.approx(q[name]["steady"], rel=1e-6, abs=1e-12), name
            assert adaptive.summary["num_steps"][i, j] == int(traj.num_steps)
            assert adaptive.summary["duration_s"][i, j] == pytest.approx(t1, rel=1e-14)
    assert not adaptive.failed.any()


def test_exponential_matches_adaptive(expo, adaptive):
    """The default exponential integrator agrees with diffrax's adaptive Tsit5 (rtol 1e-8)."""
    # the exponential ladder meets the default 0.01 N for every member (on its first rung at
    # 0.125 m per save interval); none needs the reference
    assert expo.info["solver"] == "exponential"
    assert sum(expo.info["members_per_level"][:-1]) == 4
    for key, a in adaptive.summary.items():
        if key.startswith(("peak_", "steady_")) and "yaw_rate" not in key:
            scale = np.max(np.abs(a))  # relative to the quantity's size over the grid
            assert np.max(np.abs(expo.summary[key] - a)) <= 1e-6 * scale, key
    # the yaw rate's steady value is ~0 on the arc: compare to its peak
    for key in ("peak_yaw_rate_body_rad_s", "steady_yaw_rate_body_rad_s"):
        scale = np.max(np.abs(adaptive.summary["peak_yaw_rate_body_rad_s"]))
        assert np.max(np.abs(expo.summary[key] - adaptive.summary[key])) <= 1e-6 * scale


# ------------------------------------------------------------- compile, chunk, shard

def test_new_values_of_the_same_shape_do_not_recompile(expo, track):
    before = dict(_sweep.TRACES)
    res = jt.sweep(track=track, speeds=[16.0, 19.0], K_g=[210e3, 230e3], n_save=N_SAVE,
                   progress=False)
    assert dict(_sweep.TRACES) == before
    assert res.info["compile_s"] == 0.0
    assert not res.failed.any()


def test_chunked_equals_unchunked_and_histories(expo, track):
    res = jt.sweep(track=track, speeds=SPEEDS, K_g=K_G, n_save=N_SAVE,
                   chunk_size=3, histories=True, progress=False)
    assert res.info["levels"][0]["chunks"] == 2 and expo.info["levels"][0]["chunks"] == 1
    for key in expo.summary:
        # the error estimate's last digits follow the batch's rounding (see the sharded test)
        rtol = 1e-6 if key == "error_estimate_N" else 1e-12
        np.testing.assert_allclose(res.summary[key], expo.summary[key], rtol=rtol, atol=0)
    h = res.histories["lat_accel_body_m_s2"]
    assert h.shape == (2, 2, N_SAVE)
    i = np.argmax(np.abs(h), axis=-1)
    np.testing.assert_allclose(np.take_along_axis(h, i[..., None], -1)[..., 0],
                               expo.summary["peak_lat_accel_body_m_s2"], rtol=1e-12)
    np.testing.assert_allclose(res.times()[..., -1], res.summary["duration_s"])


@pytest.mark.slow  # a subprocess with four CPU devices compiles its own sweep: 15 s
def test_sharded_over_four_cpu_devices_equals_one_device(expo, tmp_path):
    script = textwrap.dedent(f"""
        import json, sys
        import numpy as np
        import jax
        import jaxtrack as jt
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from test_sweep import short_track
        assert len(jax.devices()) == 4, jax.devices()
        res = jt.sweep(track=short_track(), speeds={SPEEDS}, K_g={K_G}, n_save={N_SAVE},
                       progress=False)
        json.dump({{"devices": res.info["devices"], "chunk": res.info["chunk_size"],
                   "summary": {{k: np.asarray(v, float).tolist()
                               for k, v in res.summary.items()}}}},
                  open(sys.argv[1], "w"))
    """)
    out = tmp_path / "sharded.json"
    # the parent's XLA flags kept (tests/conftest.py): the same compilation on both sides
    flags = os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=4"
    env = {**os.environ, "XLA_FLAGS": flags.strip(), "JAX_PLATFORMS": "cpu"}
    subprocess.run([sys.executable, "-c", script, str(out)], check=True, env=env, cwd=ROOT,
                   timeout=300)
    data = json.loads(out.read_text())
    assert len(data["devices"]) == 4 and data["chunk"] == 4
    for key, v in data["summary"].items():
        # the error estimate is a maximum of small differences (cancellation): its last
        # digits follow the batch's rounding; every physical result agrees to 1e-12
        rtol = 1e-6 if key == "error_estimate_N" else 1e-12
        np.testing.assert_allclose(np.asarray(v, float), np.asarray(expo.summary[key], float),
                                   rtol=rtol, atol=1e-300, err_msg=key)


# ----------------------------------------------------------------- failed members

# Slow (measured in the default run under load: 213 s, the most of any sweep test: the failed
# member goes on to the adaptive reference, compiled for it alone). The default tier keeps the
# claim at a smaller size: tests/test_rollout.py flags this same run (h_c = 1e300 m) failed, and
# test_a_member_that_cannot_be_run_is_flagged_and_the_rest_is_exact below checks the flagging,
# NaN, warning and intact other members of a sweep.
@pytest.mark.slow
def test_failed_member_is_nan_flagged_and_warned(track):
    """A C.G. height of 1e300 m overflows the cant-rate inertia term in the transition: that
    run becomes non-finite; the sweep goes on, the run is NaN and flagged, the other intact."""
    with pytest.warns(RuntimeWarning, match=r"1 of 2 runs failed.*h_c=1e\+300 m"):
        res = jt.sweep(track=track, speeds=20.0, h_c=[0.83, 1e300], n_save=N_SAVE, progress=False)
    assert res.failed.tolist() == [[False, True]]
    for key, v in res.summary.items():
        if key.startswith(("peak_", "steady_")):
            assert np.isfinite(v[0, 0]) and np.isnan(v[0, 1]), key
    assert not res.summary["contact_lost"][0, 1]


def test_a_member_that_cannot_be_run_is_flagged_and_the_rest_is_exact(expo, track):
    """Issue 11 item 9: a NaN or a negative stiffness (and a zero speed) in the grid flags
    those members failed, unrun, named with value and unit; the others equal the sweep
    without them (chunk_size 4: the four valid members fill the compiled chunk of ``expo``)."""
    with pytest.warns(RuntimeWarning, match=r"8 of 12 runs not run.*K_g = nan N/m is not "
                      r"finite.*K_g = -5000.0 N/m must be positive.*speed = 0.0 m/s must be"):
        res = jt.sweep(track=track, speeds=[15.0, 0.0, 20.0], K_g=[200e3, np.nan, -5e3, 240e3],
                       n_save=N_SAVE, chunk_size=4, progress=False)
    assert res.info["invalid"] == 8 and res.info["n_chunks"] == expo.info["n_chunks"]
    rows, cols = np.array([True, False, True]), np.array([True, False, False, True])
    assert (res.failed == ~(rows[:, None] & cols)).all()
    for key, v in expo.summary.items():
        rtol = 1e-6 if key == "error_estimate_N" else 1e-12
        np.testing.assert_allclose(res.summary[key][rows][:, cols], v, rtol=rtol, atol=0,
                                   err_msg=key)
        if key.startswith(("peak_", "steady_")):
            assert np.isnan(res.summary[key][~rows]).all(), key
            assert np.isnan(res.summary[key][:, ~cols]).all(), key


@pytest.mark.slow  # three compilations of their own (m_e members, a capped reference)
def test_stiff_and_crawling_members_are_flagged_not_a_crash(track):
    """Issue 11 item 8: a stiff member (m_e = 1e-6 kg) and a crawling speed (0.001 m/s: a
    60 000 s run) once ended the sweep with numpy's MemoryError or XLA's RESOURCE_EXHAUSTED;
    now they fail on every integrator (the reference capped at 2000 steps here), are flagged
    and named, and the good member equals its sweep alone."""
    settings = jt.SolverSettings(max_steps=2000)
    kw = dict(track=track, n_save=61, settings=settings, chunk_size=2, progress=False)
    with pytest.warns(RuntimeWarning, match=r"3 of 4 runs failed.*speed=0.001 m/s, m_e=25 kg; "
                      r"speed=0.001 m/s, m_e=1e-06 kg; speed=20 m/s, m_e=1e-06 kg"):
        res = jt.sweep(speeds=[0.001, 20.0], m_e=[25.0, 1e-6], **kw)
    assert res.failed.tolist() == [[True, True], [False, True]]
    alone = jt.sweep(speeds=20.0, m_e=[25.0], **kw)
    assert not alone.failed.any()
    for key, v in alone.summary.items():
        rtol = 1e-6 if key == "error_estimate_N" else 1e-12
        np.testing.assert_allclose(res.summary[key][1, 0], v[0, 0], rtol=rtol, err_msg=key)


def test_interrupt_returns_the_finished_chunks(expo, track, monkeypatch):
    """Ctrl-C (issue 11 item 4) after the first chunk of the rung that accepts the members:
    its 3 members are returned as computed (equal to the uninterrupted sweep), the 4th is
    failed, and info says interrupted."""
    per_level = expo.info["members_per_level"]
    rung = per_level.index(4)  # every member of expo is accepted on this rung
    stop_at = 2 * rung + 1  # chunk completions: 2 per earlier rung (4 members, chunks of 3)
    real, seen = _sweep._progress, []

    def interrupt(done, total, chunk, *a, **k):
        real(done, total, chunk, *a, **k)
        if chunk:
            seen.append(chunk)
            if len(seen) == stop_at:
                raise KeyboardInterrupt

    monkeypatch.setattr(_sweep, "_progress", interrupt)
    with pytest.warns(RuntimeWarning, match="sweep interrupted: 3 of 4 runs finished"):
        # chunk 3 with histories: the chunk shape that test_chunked_equals_unchunked compiles
        res = jt.sweep(track=track, speeds=SPEEDS, K_g=K_G, n_save=N_SAVE, chunk_size=3,
                       histories=True, progress=False)
    assert res.info["interrupted"] and res.info["n_chunks"] == stop_at
    assert res.failed.ravel().tolist() == [False, False, False, True]
    done = ~res.failed
    for key, v in expo.summary.items():
        rtol = 1e-6 if key == "error_estimate_N" else 1e-12
        np.testing.assert_allclose(res.summary[key][done], v[done], rtol=rtol, err_msg=key)
    assert np.isnan(res.summary["peak_y_body_m"][1, 1])
    assert np.isnan(res.histories["y_body_m"][1, 1]).all()
    assert np.isfinite(res.histories["y_body_m"][done]).all()


@pytest.mark.slow
def test_adaptive_solver_failure_is_per_member(track):
    """max_steps reached by the slow run only: it alone is flagged (diffrax result code)."""
    # measured steps (accepted + rejected, batched): 40 m/s 2640, 15 m/s 3173, 10 m/s more
    settings = jt.SolverSettings("tsit5", rtol=1e-8, atol=1e-11, max_steps=3000)
    with pytest.warns(RuntimeWarning, match=r"1 of 2 runs failed.*speed=10 m/s"):
        res = jt.sweep(track=track, speeds=[10.0, 40.0], n_save=N_SAVE,
                       settings=settings, progress=False)
    assert res.failed.tolist() == [True, False]
    assert np.isnan(res.summary["peak_y_body_m"][0])
    assert np.isfinite(res.summary["peak_y_body_m"][1])


@pytest.mark.slow
def test_implicit_solver_sweep_runs_and_agrees(expo, track):
    """Kvaerno5 (lineax Newton solves: partitioned by XLA, not shard_map) agrees with the
    exponential integrator."""
    res = jt.sweep(track=track, speeds=SPEEDS, K_g=K_G, n_save=N_SAVE,
                   settings=jt.SolverSettings("kvaerno5", rtol=1e-7, atol=1e-9), progress=False)
    assert not res.failed.any()
    for q in ("peak_guide_force_front_inner_N", "peak_lat_accel_body_m_s2", "peak_y_body_m"):
        np.testing.assert_allclose(res.summary[q], expo.summary[q], rtol=1e-4)


# ------------------------------------------------------------------ the result

def test_result_save_sel_and_columns(expo, tmp_path):
    paths = expo.save(tmp_path)
    assert [p.name for p in paths] == ["sweep.csv", "axes.json", "summary.json"]
    cols = jt.read_csv(tmp_path / "sweep.csv")
    assert list(cols)[:3] == ["speed_m_s", "K_g_N_per_m", "failed"]
    assert len(cols["speed_m_s"]) == 4
    np.testing.assert_allclose(cols["peak_lat_accel_body_m_s2"],
                               expo.summary["peak_lat_accel_body_m_s2"].ravel(), rtol=1e-9)
    np.testing.assert_array_equal(cols["K_g_N_per_m"], np.tile(K_G, 2))
    axes = json.loads((tmp_path / "axes.json").read_text())
    assert axes["order"] == ["speed", "K_g"] and axes["shape"] == [2, 2]
    assert axes["axes"]["K_g"]["unit"] == "N/m" and axes["axes"]["speed"]["unit"] == "m/s"
    sub = expo.sel(speed=20.0)
    assert list(sub.axes) == ["K_g"] and sub.summary["peak_y_body_m"].shape == (2,)
    assert sub.summary["peak_y_body_m"][1] == expo.summary["peak_y_body_m"][1, 1]
    with pytest.raises(ValueError, match=r"speed = 13.0 m/s is not on the axis"):
        expo.sel(speed=13.0)
    with pytest.raises(ValueError, match="no axis 'K_gw'"):
        expo.sel(K_gw=1.0)


def test_cli_value_parsing():
    from jaxtrack.cli.sweep import parse_param, parse_values

    np.testing.assert_allclose(parse_values("150e3:300e3:7", "--speeds"),
                               np.linspace(150e3, 300e3, 7))
    np.testing.assert_allclose(parse_values("12, 16,20", "--speeds"), [12, 16, 20])
    name, vals = parse_param("F_p=3000")
    assert name == "F_p" and vals.tolist() == [3000.0]
    for bad in ("1:2", "1:2:3.5", "a,b", "1:2:0"):
        with pytest.raises(ValueError, match="start:stop:num"):
            parse_values(bad, "--speeds")
    with pytest.raises(ValueError, match="NAME="):
        parse_param("K_g")




@pytest.mark.slow
def test_cli_sweep_writes_results_and_figures(tmp_path, capsys, short_track_file):
    from jaxtrack.cli import main

    out = tmp_path / "out"
    rc = main(["sweep", "--param", "K_g=200e3:240e3:2", "--speeds", "15,20", "--track",
               str(short_track_file), "--n-save", str(N_SAVE), "--out", str(out),
               "--no-progress"])
    assert rc == 0
    for name in ("sweep.csv", "axes.json", "summary.json", "effect_speed.png",
                 "effect_K_g.png"):
        assert (out / name).stat().st_size > 0, name
    assert "4 runs, solver exponential" in capsys.readouterr().out
    assert main(["sweep", "--param", "K_gg=1", "--out", str(out)]) == 2
    assert "unknown field 'K_gg'" in capsys.readouterr().err


def test_numpy_port_matches_the_vector_field(track):
    """benchmarks/_numpy_model.py (the scipy baseline) is the same model, to 1e-10."""
    spec = importlib.util.spec_from_file_location(
        "_numpy_model", ROOT / "benchmarks" / "_numpy_model.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    veh = jt.VehicleParams.paper().replace(K_g=210e3, l_x=1.9)
    tr = jt.Track.paper()
    f = jax.jit(vector_field)
    rng = np.random.default_rng(2)
    for v in (12.0, 20.0):
        nm = mod.NumpyModel(veh, tr, v)
        m = Model(veh, tr, v, 0.0)
        for _ in range(25):
            t = rng.uniform(-0.5, float(tr.length) / v + 0.5)
            y = rng.normal(size=20) * np.tile([1e-3, 1e-2, 1e-3, 1e-2], 5)
            ref = np.asarray(f(t, jnp.asarray(y), m))
            np.testing.assert_allclose(nm(t, y), ref, rtol=1e-10, atol=1e-10 * np.abs(ref).max())
