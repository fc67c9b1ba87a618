"""Active guidance in the simulator, and the section-4 reproduction report and commands.

The runs share one compiled passive and one compiled active simulation (same track, time grid
and pytree structure), so the whole module costs about three compilations.
"""

import json

import numpy as np
import pytest

import jaxtrack as jt
from jaxtrack.cli import main

V = 20.0
VEH = jt.VehicleParams.paper()


@pytest.fixture(scope="module")
def runs():
    track = jt.Track.paper()
    passive = jt.simulate(VEH, track, V)
    lqr = jt.simulate(VEH, track, V, controller=jt.lqr_controller(VEH, V))
    return passive, lqr


def _peaks(traj):
    y = np.asarray(traj.y)
    return np.abs(y[:, 0]).max(), np.abs(y[:, 2]).max()


def test_lqr_reduces_body_motion(runs):
    passive, active = runs
    (yp, php), (ya, pha) = _peaks(passive), _peaks(active)
    assert ya < 0.85 * yp  # measured: 3.41 -> 2.56 mm
    assert pha < 0.85 * php  # measured: 0.413 -> 0.322 mrad
    u = np.asarray(active.loads.actuator_force)
    assert np.abs(u).max() > 10.0  # the actuators do work
    np.testing.assert_array_equal(np.asarray(passive.loads.actuator_force), 0.0)


def test_printed_gain_reduces_body_motion_more(runs):
    traj = jt.simulate(VEH, jt.Track.paper(), V, controller=jt.paper_controller())
    passive = runs[0]  # the same passive run (it was simulated a second time here)
    (yp, php), (ya, pha) = _peaks(passive), _peaks(traj)
    assert ya < 0.4 * yp and pha < 0.2 * php  # measured: 1.03 mm, 0.062 mrad


def test_saturation_limits_the_force():
    """The applied force is the command clipped at u_max, and the limit is reached. A saturated
    run is outside the linear regime: held to the default 0.01 N it goes to the adaptive
    reference (tests/test_rollout.py's saturation case checks that accuracy against Dopri8; the
    slow test below this run). The clip holds on any grid, so a 400 N tolerance keeps the
    exponential integrator's first rung (estimate 176 N) and the compiled program of the other
    paper-controller runs here."""
    u_max = 150.0
    traj = jt.simulate(VEH, jt.Track.paper(), V, controller=jt.paper_controller(u_max=u_max),
                       settings=jt.SolverSettings(guide_force_tol=400.0))
    assert traj.integration["solver"] == "exponential"
    u = np.asarray(traj.loads.actuator_force)
    assert np.abs(u).max() <= u_max * (1 + 1e-12)
    assert np.isclose(np.abs(u).max(), u_max)  # the limit is reached (unclipped: ~1100 N)


@pytest.mark.slow  # the adaptive reference the saturated run hands over to: its own compile
def test_saturation_limits_the_force_at_the_default_tolerance():
    u_max = 150.0
    traj = jt.simulate(VEH, jt.Track.paper(), V, controller=jt.paper_controller(u_max=u_max))
    assert traj.integration["solver"] == "tsit5"
    u = np.asarray(traj.loads.actuator_force)
    assert np.abs(u).max() <= u_max * (1 + 1e-12)
    assert np.isclose(np.abs(u).max(), u_max)


def _check_lag(ctrl, traj, dt, u_max):
    tau = ctrl.tau
    u = np.asarray(traj.loads.actuator_force)
    y = np.asarray(traj.y)
    assert y.shape[1] == 24
    np.testing.assert_array_equal(u, y[:, 20:24])  # the applied force is the lag state
    assert np.all(u[0] == 0)
    # |du/dt| = |u_cmd - u| / tau: no jumps between saved samples
    cmd = np.clip(-(np.asarray(ctrl.K) @ y[:, :4].T).T, -u_max, u_max)
    rate = np.abs(np.diff(u, axis=0)).max() / dt
    assert rate <= 1.05 * np.abs(cmd - u).max() / tau
    # the lagged force follows the command with the time constant tau
    assert np.abs(u - cmd).max() > 1.0  # it does lag
    assert np.abs(u[-1] - cmd[-1]).max() < 1e-2 * np.abs(cmd).max()  # and settles on the curve
    return u


def test_lag_makes_the_force_a_continuous_state():
    """First-order actuator lag (tau = 20 ms) on the paper gain, unsaturated: the force is a
    state of its own, continuous, lagging the command and settling on it. Linear, so the
    exponential integrator takes it at its first rung (saturated with lag: the slow test
    below)."""
    dt = 0.002
    ctrl = jt.paper_controller(tau=0.02)
    traj = jt.simulate(VEH, jt.Track.paper(), V, controller=ctrl, dt_save=dt, t1=6.0)
    assert traj.integration["solver"] == "exponential"
    _check_lag(ctrl, traj, dt, np.inf)


@pytest.mark.slow  # saturated and lagged: handed to the adaptive reference, its own compile
def test_lag_with_saturation_stays_within_the_limit():
    u_max, tau, dt = 400.0, 0.02, 0.002
    ctrl = jt.paper_controller(u_max=u_max, tau=tau)
    traj = jt.simulate(VEH, jt.Track.paper(), V, controller=ctrl, dt_save=dt, t1=6.0)
    u = _check_lag(ctrl, traj, dt, u_max)
    assert np.abs(u).max() <= u_max * (1 + 1e-9)
    assert np.abs(np.diff(u, axis=0)).max() / dt <= 2 * u_max / tau


def test_side_by_side_columns(runs):
    cols = jt.side_by_side(*runs)
    assert "passive_y_body_m" in cols and "active_y_body_m" in cols
    assert "active_actuator_force_front_inner_N" in cols
    assert "passive_actuator_force_front_inner_N" not in cols
    assert all(len(v) == len(cols["t_s"]) for v in cols.values())


def test_reproduce_command_writes_report(tmp_path, runs, capsys):
    out = tmp_path / "rep"
    assert main(["reproduce", "--out", str(out)]) == 0
    for name in ("reproduction.md", "reproduction.json", "reproduction_timeseries.csv",
                 "figures/reproduction_figure9_lateral_displacement.png",
                 "figures/reproduction_figure10_yaw_angle.png",
                 "figures/reproduction_figure11_front_inner_guide_force.png",
                 "figures/reproduction_actuator_forces.png"):
        assert (out / name).stat().st_size > 0, name
    rep = json.loads((out / "reproduction.json").read_text())
    for key in ("passive", "printed_gain", "lqr_printed_weights", "inverse_lqr", "consistency",
                "orientation", "simulation", "assumptions", "flags"):
        assert key in rep, key
    # the tables carry the printed values and the model's, with relative errors
    row = rep["passive"]["full"]["rows"][0]
    assert {"printed", "model", "rel_error"} <= set(row)
    assert rep["passive"]["full"]["max_rel_error"] < 0.06
    pf, st = rep["printed_gain"]["positions_first"], rep["printed_gain"]["stated"]
    assert all(t["stable"] for t in pf.values()) and not any(t["stable"] for t in st.values())
    assert pf["truncated"]["max_rel_error"] < 0.15
    # the report flags the inconsistencies of the printed numbers
    text = " ".join(rep["flags"])
    assert "stated column order" in text and "do not give the printed K" in text
    assert "Trace test" in text and "Figure 11" in text
    assert {a["name"] for a in rep["assumptions"]} >= {"K_g", "C_g"}
    md = (out / "reproduction.md").read_text()
    assert "## Findings" in md and "figures/reproduction_figure9_lateral_displacement.png" in md
    assert "-674.81" in md and "K_g" in md
    sim = rep["simulation"]
    assert sim["active, printed K"]["reduction_pct_y_body_mm"] > 50
    # --json prints the same report
    capsys.readouterr()
    assert main(["reproduce", "--out", str(out), "--no-sim", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["flags"] and "simulation" not in printed


def test_modes_command(capsys):
    assert main(["modes", "--json", "--gain", "passive", "paper"]) == 0
    res = json.loads(capsys.readouterr().out)
    full = res["models"]["full"]["passive"]
    assert [r["label"] for r in full[:2]] in (["body yaw", "body lateral"],
                                              ["body lateral", "body yaw"])
    assert len(res["models"]["body"]["paper"]) == 4
    assert main(["modes"]) == 0
    assert "body lateral" in capsys.readouterr().out


def test_simulate_with_controller(tmp_path, runs, capsys):
    out = tmp_path / "sim"
    assert main(["simulate", "--controller", "lqr", "--out", str(out), "--no-plots"]) == 0
    cols = jt.read_csv(out / "active_vs_passive.csv")
    np.testing.assert_allclose(cols["active_y_body_m"], np.asarray(runs[1].y)[:, 0],
                               rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(cols["passive_y_body_m"], np.asarray(runs[0].y)[:, 0],
                               rtol=1e-8, atol=1e-12)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["active"]["controller"]["kind"] == "lqr"
    assert "reduction" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["simulate", "--controller", "bogus"])


@pytest.mark.parametrize("build", [
    lambda: jt.paper_controller(tau=-0.1),
    lambda: jt.paper_controller(tau=float("nan")),
    lambda: jt.lqr_controller(VEH, V, tau=-0.1),
    lambda: jt.Controller(np.zeros((4, 4)), tau=0.1),  # a tau that lag=False would ignore
    lambda: jt.Controller(np.zeros((4, 4)), tau=float("nan")),
    lambda: jt.Controller(np.zeros((4, 4)), tau=-0.1, lag=True),
    lambda: jt.Controller(np.zeros((4, 4)), tau=float("inf"), lag=True),
])
def test_bad_tau_is_refused_with_or_without_lag(build):
    """Issue 11 item 3: tau < 0 or NaN no longer silently means "no lag"."""
    with pytest.raises(ValueError, match=r"Controller.tau = .* s"):
        build()
    assert not jt.paper_controller().lag and jt.paper_controller(tau=0.02).lag
