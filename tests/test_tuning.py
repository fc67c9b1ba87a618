"""tuning: rollout objectives, their gradients, tuning runs and the two identifications.

Compile time dominates on 2 cores, so the tests share compiled functions: every default test
that tunes or evaluates a design uses the same objective shape (the short track below, two
speeds, 101 saved points, ``TUNING_SETTINGS``), whose weights, limits, speeds and track lengths
are array leaves, and so is the choice of the mean or the soft maximum over speeds. The
gradient checks' objective (its own weights, scales, speeds, track lengths and the mean) thus
shares the compiled value_and_grad with the default exponential integrator; their adaptive
variant (Tsit5 at a tight tolerance) compiles its own and is ``slow``. Long runs (five speeds,
the 80 m track, many steps) are ``slow``.
"""

import contextlib
import io
import json
import math
import subprocess
import sys

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

import jaxtrack as jt
import tuning
from jaxtrack import cli
from tuning import identify
from tuning import metrics as mt
from tuning import objectives as ob
from tuning import optimize as tu
from tuning.fields import values_of

SPEEDS = (12.0, 20.0)
N_SAVE = 101
VEH = jt.VehicleParams.paper()
TRACK_TOML = """
name = "track"
cant_base_m = 1.7196590348367657
smoothing_m = 2.0

[[segment]]
type = "straight"
length_m = 5.0

[[segment]]
type = "transition"
kind = "cubic_parabola"
length_m = 20.0

[[segment]]
type = "arc"
length_m = 25.0
radius_m = 720.0
cant_m = 0.090
direction = "{direction}"
"""


def short_track(direction="left", lengths=(5.0, 20.0, 25.0)):
    """A 50 m curve entry: straight, cubic parabola, R = 720 m arc with 90 mm cant."""
    return jt.Track.from_segments([jt.Straight(lengths[0]),
                                   jt.Transition(lengths[1], "cubic_parabola"),
                                   jt.Arc(lengths[2], 720.0, 0.090, direction)])


def objective(weights, **kw):
    kw.setdefault("n_save", N_SAVE)
    return tuning.Objective.create(weights, kw.pop("track", short_track()),
                                   kw.pop("speeds", SPEEDS), **kw)


@pytest.fixture(scope="module")
def lqr_gain():
    return np.asarray(jt.lqr_controller(VEH, 20.0).K)


def evaluate_z(obj, z_K=None, K0=None, vehicle=VEH, vary=("K", "K_g")):
    """value, gradient and per-speed costs of the shared compiled step function."""
    problem, z = tu.make_problem(obj, vehicle, vary=vary, K0=K0)
    if z_K is not None:
        z = dict(z, K=z_K)
    return tu.value_and_grad(z, problem), problem, z


@eqx.filter_jit
def _primal_scores(z, problem):
    """Per-speed SpeedCost of value_and_grad's members, without the gradient."""
    return jax.vmap(lambda v: tu._member(z, v, None, problem)[1])(problem.objective.speeds)


def _rms(x, dt, t1):
    return math.sqrt(np.trapezoid(x**2, dx=dt) / t1)


def _shift(z, dz, s):
    return jax.tree_util.tree_map(lambda a, b: a + s * b, z, dz)


# --- objectives -------------------------------------------------------------------------------

def test_metrics_are_the_trajectory_columns(lqr_gain):
    """The exact metrics equal what jaxtrack.simulate's columns give on the same time grid
    (an independent code path: its own rollout call, its own columns and NumPy sums)."""
    obj = objective("guide_force_front_inner_peak=1", u_limit=5e3)
    (_, _, sc), _, _ = evaluate_z(obj, K0=lqr_gain)
    ctrl = jt.Controller(lqr_gain)
    for i, v in enumerate(SPEEDS):
        t1 = float(obj.track.length) / v
        traj = jt.simulate(VEH, obj.track, v, controller=ctrl, settings=ob.TUNING_SETTINGS,
                           dt_save=t1 / (N_SAVE - 1))
        c = traj.columns()
        assert c["t_s"].shape == (N_SAVE,)
        m = dict(zip(ob.METRICS, np.asarray(sc.rollout.exact[i]), strict=True))
        dt = c["t_s"][1] - c["t_s"][0]
        expect = {
            "y_peak_m": np.abs(c["y_body_m"]).max(),
            "yaw_rate_peak_rad_s": np.abs(c["yaw_rate_body_rad_s"]).max(),
            "yaw_rms_rad": _rms(c["yaw_body_rad"], dt, t1),
            "guide_force_front_inner_peak_N": c["guide_force_front_inner_N"].max(),
            "guide_force_rear_inner_peak_N": c["guide_force_rear_inner_N"].max(),
            "guide_force_front_inner_rms_N": _rms(c["guide_force_front_inner_N"] - 3000.0, dt, t1),
            "lat_accel_peak_m_s2": np.abs(c["lat_accel_body_m_s2"]).max(),
            "actuator_force_peak_N": max(np.abs(c[f"actuator_force_{u}_N"]).max() for u in (
                "front_inner", "front_outer", "rear_inner", "rear_outer")),
            "guide_force_peak_N": max(c[f"guide_force_{u}_N"].max() for u in (
                "front_inner", "front_outer", "rear_inner", "rear_outer")),
        }
        for name, val in expect.items():
            # the same model, integrated once batched over the speeds (under grad) and once
            # alone by jaxtrack.simulate, which holds its run to TUNING_SETTINGS'
            # guide_force_tol (here on the same grid, one step per sample): they agree to the
            # solution's accuracy or better (the lateral acceleration, a difference of guide
            # forces, is the most sensitive)
            assert m[name] == pytest.approx(val, rel=5e-5), (name, v)
        # the LQR cost: trapezoid of x'Qx + u'Ru with the printed weights
        x = np.column_stack([c["y_body_m"], c["lat_vel_body_m_s"], c["yaw_body_rad"],
                             c["yaw_rate_body_rad_s"]])
        u = np.column_stack([c[f"actuator_force_{n}_N"] for n in ("front_inner", "front_outer",
                                                                  "rear_inner", "rear_outer")])
        power = x**2 @ np.array([1.0, 4.0, 5.0, 1.0]) + 1e-10 * (u**2).sum(axis=1)
        assert m["lqr_cost"] == pytest.approx(np.trapezoid(power, dx=dt), rel=5e-5)
        # the abscissa (from the integrator's linear part) is the linearisation's A - B K
        alpha = np.linalg.eigvals(np.asarray(mt.closed_loop_matrix(VEH, ctrl, v))).real.max()
        assert float(sc.abscissa[i]) == pytest.approx(alpha, rel=1e-9)
        # soft maxima bound the exact peaks from above by at most T log(2n)
        for name in ob.PEAKS:
            j = ob.INDEX[name]
            T = float(obj.temperatures[j])
            assert m[name] <= float(sc.rollout.smooth[i, j]) <= m[name] + T * math.log(8 * N_SAVE)


@pytest.mark.slow  # the mirrored track is a program of its own (its arc's direction is static)
def test_metrics_are_mirror_symmetric(lqr_gain):
    """On the mirror-image curve, with the mirrored gain, the metrics are the same, the inner
    units now named on the right."""
    obj = objective("guide_force_front_inner_peak=1", u_limit=5e3)
    (_, _, sc), _, _ = evaluate_z(obj, K0=lqr_gain)
    # the mirror image: a right curve, with the inner units on the right (1 and 3)
    obj_r = eqx.tree_at(lambda o: (o.track, o.direction), obj,
                        (short_track("right"), jnp.asarray(-1.0)))
    mirror = np.diag([1.0, 1.0, 1.0, 1.0])[[1, 0, 3, 2]]  # swap left and right units
    K_r = mirror @ lqr_gain @ np.diag([-1.0, -1.0, -1.0, -1.0])
    # the primal rollout alone (the mirrored track's static direction is a new program: its
    # reverse-mode compilation, which value_and_grad would add, checks nothing here)
    problem_r, z_r = tu.make_problem(obj_r, VEH, vary=("K", "K_g"), K0=K_r)
    sc_r = _primal_scores(z_r, problem_r)
    # mirror images to the solution accuracy (round-off in the sums differs)
    np.testing.assert_allclose(sc_r.rollout.exact, sc.rollout.exact, rtol=5e-5, atol=1e-14)
    assert ob.main_curve_direction(short_track("right")) == -1


def test_weights_and_names_are_checked():
    assert ob.parse_weights("guide_force_front_inner_peak=2, yaw_rate_rms") == {
        "guide_force_front_inner_peak_N": 2.0, "yaw_rate_rms_rad_s": 1.0}
    with pytest.raises(ValueError, match="unknown metric 'yaw_peakk'"):
        ob.parse_weights("yaw_peakk=1")
    with pytest.raises(ValueError, match="not a number"):
        ob.parse_weights("yaw_peak=x")
    with pytest.raises(ValueError, match="aggregate"):
        objective("yaw_peak", aggregate="median")
    with pytest.raises(ValueError, match="u_limit"):
        objective("yaw_peak", u_limit=-1.0)
    with pytest.raises(ValueError, match="'k_g' is not a VehicleParams field.*K, m_b"):
        tu.make_problem(objective("yaw_peak"), VEH, vary=("K", "k_g"))
    with pytest.raises(ValueError, match="outside its bounds"):
        tu.make_problem(objective("yaw_peak"), VEH, vary=("K_g",), bounds={"K_g": (1e3, 1e4)})
    with pytest.raises(ValueError, match="shape"):
        tu.initial_gain(VEH, np.zeros((4, 3)))
    with pytest.raises(ValueError, match="not a tuning result"):
        tuning.load_result("/nonexistent/tune")


# --- gradients --------------------------------------------------------------------------------

# The gradient checks run twice: with the default exponential integrator of tuning runs (a fixed
# grid, a lax.scan: reverse and forward mode differentiate its discrete solution exactly, so
# central differences agree to their own truncation error), and with the adaptive Tsit5 at a
# tight tolerance, in forward mode through SolverSettings.adjoint = "forward". The adaptive
# adjoint differentiates the discrete solution with the accepted step sizes held fixed (diffrax
# stops gradients through the step size controller), so reverse mode and central differences
# differ by an O(rtol) term (measured on this objective: 4e-4 at rtol 1e-6, 1e-5 at 1e-8, 4e-7
# at 1e-10).
GRAD_SETTINGS = {
    "exponential": None,  # tuning's default: TUNING_SETTINGS, substeps by tuning_settings
    "tsit5": jt.SolverSettings(solver="tsit5", rtol=1e-10, atol=1e-13, max_steps=8_000),
}  # Tsit5 runs need < 3,000 steps
GRAD_TRACK = (3.0, 12.0, 15.0)  # 30 m: 1.5 s at 20 m/s


# the adaptive case compiles a diffrax solve twice (reverse and forward mode): slow
@pytest.fixture(scope="module", params=["exponential",
                                        pytest.param("tsit5", marks=pytest.mark.slow)])
def grad_problem(request, lqr_gain):
    # explicit scales (each term of order 1) rather than a normalising rollout
    obj = objective("guide_force_front_inner_peak=1,yaw_rate_rms=1,lqr_cost=1,"
                    "actuator_force_peak=0.3", track=short_track(lengths=GRAD_TRACK),
                    speeds=(16.0, 20.0), settings=GRAD_SETTINGS[request.param], u_limit=900.0,
                    aggregate="mean",
                    scales={"guide_force_front_inner_peak": 3500.0, "yaw_rate_rms": 3e-4,
                            "lqr_cost": 2e-4, "actuator_force_peak": 900.0})
    return tu.make_problem(obj, VEH, vary=("K", "K_g"), K0=lqr_gain)


def _gradient_directions(grad_problem):
    problem, z = grad_problem
    value, grad, sc = tu.value_and_grad(z, problem)
    assert bool(np.all(sc.rollout.ok))
    assert float(sc.penalty_actuator.max()) > 0  # the actuator penalty is active
    dK = np.random.default_rng(0).normal(size=(4, 4))
    n_phys = len(tuning.tunable_fields())
    e_Kg = jnp.zeros(n_phys).at[tuning.tunable_fields().index("K_g")].set(1.0)
    dirs = {"K": dict(K=jnp.asarray(dK / np.linalg.norm(dK)), phys=jnp.zeros(n_phys)),
            "K_g": dict(K=jnp.zeros((4, 4)), phys=e_Kg)}
    rev = {name: float(sum(jnp.vdot(a, b) for a, b in zip(jax.tree_util.tree_leaves(grad),
                                                           jax.tree_util.tree_leaves(dz),
                                                           strict=True)))
           for name, dz in dirs.items()}
    return problem, z, value, grad, dirs, rev, e_Kg


def test_gradients_match_central_differences(grad_problem):
    """Reverse mode (vmapped over speeds, mean over them, every kind of term and an active
    penalty) against central differences, along a random gain direction and along K_g."""
    problem, z, value, grad, dirs, rev, e_Kg = _gradient_directions(grad_problem)
    h = 1e-4
    for name, dz in dirs.items():
        fd = float(tu.value_and_grad(_shift(z, dz, h), problem)[0]
                   - tu.value_and_grad(_shift(z, dz, -h), problem)[0]) / (2 * h)
        assert abs(rev[name]) > 1e-3
        assert fd == pytest.approx(rev[name], rel=1e-5), name
    # the chain rule through K_g's sigmoid bounds: d/dK_g = d/dz / (dK_g/dz)
    lo, hi = jt.FIELDS["K_g"].bounds
    s = (float(VEH.K_g) - lo) / (hi - lo)
    dJ_dKg = float(jnp.vdot(grad["phys"], e_Kg)) / ((hi - lo) * s * (1 - s))
    assert math.isfinite(dJ_dKg) and dJ_dKg != 0


@pytest.mark.slow  # forward mode compiles a program of its own (the jvp of the rollout): 15 s
def test_gradients_match_forward_mode(grad_problem):
    """Forward mode (jax.jvp of the plain objective) against reverse mode, along the same
    directions: the same primal, the same directional derivative."""
    problem, z, value, grad, dirs, rev, _ = _gradient_directions(grad_problem)
    fwd = jax.jit(lambda z, dz: jax.jvp(
        lambda x: tu.objective_value(x, problem, "forward"), (z,), (dz,)))
    for name, dz in dirs.items():
        primal, tangent = fwd(z, dz)
        # forward mode runs the same rollout (the adaptive one with adjoint="forward")
        assert float(primal) == pytest.approx(float(value), rel=1e-9)
        assert float(tangent) == pytest.approx(rev[name], rel=1e-6), name


def test_a_failed_solve_is_a_penalty_with_a_finite_gradient(grad_problem):
    """A speed whose rollout fails costs FAIL_COST and contributes no gradient; the other
    speed's gradient comes through intact. Here 1 m/s fails: Tsit5 needs more than the 8,000
    allowed steps; the exponential integrator's step (0.3 s on the grid fixed for 16 m/s) is
    stiffer than its phi-functions' squaring budget."""
    problem, z = grad_problem
    at = lambda speeds: eqx.tree_at(lambda p: p.objective.speeds, problem, jnp.asarray(speeds))
    v_fail, g_fail, sc_fail = tu.value_and_grad(z, at((1.0, 20.0)))
    v_ok, g_ok, sc_ok = tu.value_and_grad(z, at((20.0, 20.0)))
    assert np.asarray(sc_fail.rollout.ok).tolist() == [False, True]
    assert float(sc_fail.cost[0]) == ob.FAIL_COST
    assert float(v_fail) == pytest.approx(0.5 * (ob.FAIL_COST + float(sc_ok.cost[1])), rel=1e-12)
    for a, b in zip(jax.tree_util.tree_leaves(g_fail), jax.tree_util.tree_leaves(g_ok),
                    strict=True):
        assert np.all(np.isfinite(a))
        np.testing.assert_allclose(a, 0.5 * np.asarray(b), rtol=1e-10, atol=1e-300)


def test_aggregation_weights_are_its_gradient():
    """The per-speed gradients are combined with aggregate_costs' weights: check that they are
    the derivative of its value (soft max over speeds, and the mean)."""
    costs = jnp.array([1.0, 1.02, 0.97, 1.01])
    for agg in ("max", "mean"):
        obj = objective("yaw_peak", aggregate=agg)
        value, w = ob.aggregate_costs(obj, costs)
        np.testing.assert_allclose(w, jax.grad(lambda c, o=obj: ob.aggregate_costs(o, c)[0])(costs),
                                   rtol=1e-12)
        assert float(jnp.sum(w)) == pytest.approx(1.0)
        assert obj.aggregate == agg
        if agg == "max":
            assert 1.02 <= float(value) <= 1.02 + 0.01 * math.log(4)
        else:
            assert float(value) == pytest.approx(float(jnp.mean(costs)), rel=1e-15)
    # the choice is an array leaf: both objectives are one pytree structure, one program
    assert (jax.tree_util.tree_structure(objective("yaw_peak", aggregate="max"))
            == jax.tree_util.tree_structure(objective("yaw_peak", aggregate="mean")))
    assert float(ob.smooth_max(jnp.array([0.0, 1.0]), 1e-3)) == pytest.approx(1.0, abs=1e-12)


# --- tuning -----------------------------------------------------------------------------------

def test_tuning_from_lqr_lowers_the_peak_front_inner_guide_force(tmp_path):
    """Adam from the LQR gain lowers the worst-speed peak front-inner guide force at a bounded
    actuator force, stays stable, and its history reloads."""
    u_limit = 1500.0
    obj = objective("guide_force_front_inner_peak=1", u_limit=u_limit)
    log = io.StringIO()
    res = tuning.tune(obj, vary="K", steps=5, optimizer="adam", learning_rate=0.2, log_every=2,
                      log=log, out=tmp_path)
    gf = "guide_force_front_inner_peak_N"
    before, after = res.initial["worst_over_speeds"], res.final["worst_over_speeds"]
    assert after[gf] < before[gf] - 50.0  # N (measured: 3474 -> 3388 N in 5 steps)
    assert res.final["objective_exact"] < 0.9 * res.initial["objective_exact"]
    assert after["actuator_force_peak_N"] <= u_limit
    assert res.final["stable"] and res.final["max_abscissa_1_s"] < -0.5
    # the stability check is redone eagerly on the result (NumPy eigvals of A - B K)
    ss = jt.linearize(VEH, 12.0)
    lam = np.linalg.eigvals(np.asarray(ss.A) - np.asarray(ss.B) @ np.asarray(
        ss.full_gain(res.controller.K)))
    assert lam.real.max() == pytest.approx(res.final["per_speed"][0]["abscissa_1_s"], abs=1e-9)
    assert log.getvalue().count("tune step") == 4  # steps 0, 2, 4 and the last
    # saved and reloaded
    for f in ("history.csv", "history.json", "result.json", "vehicle.toml"):
        assert (tmp_path / f).is_file()
    back = tuning.load_result(tmp_path)
    np.testing.assert_array_equal(back.controller.K, res.controller.K)
    assert len(back.history) == 6
    assert back.final["objective_exact"] == res.final["objective_exact"]
    assert back.final["worst_over_speeds"] == res.final["worst_over_speeds"]
    csv = jt.read_csv(tmp_path / "history.csv")
    assert {"objective", "objective_exact", "grad_norm", "K_0_0", "K_3_3"} <= set(csv)


def test_tuning_K_g_alone_reproduces_figure4_and_finds_an_interior_optimum():
    """Passive vehicle, K_g alone (sigmoid between 50 kN/m and 1 MN/m), objective = mean over
    12 and 20 m/s of yaw-rate RMS plus the dynamic part of the peak front-inner guide force
    (each normalised at the paper default K_g = 240 kN/m). Stiffer springs give less yaw and
    more guide force (Figure 4's direction); the optimum is interior: both neighbours (+-10 %)
    cost more."""
    obj = objective("yaw_rate_rms=1,guide_force_front_inner_peak=1", aggregate="mean")
    # any optax optimiser: Adam with less momentum settles a 1-D problem in few steps
    adam = optax.adam(optax.cosine_decay_schedule(0.3, 10, alpha=0.1), b1=0.5)
    res = tuning.tune(obj, vary="K_g", K0="zero", steps=10, optimizer=adam, log_every=0)
    K_g = res.design.value("K_g")
    assert 300e3 < K_g < 600e3  # moved from 240 kN/m (measured: ~405 kN/m)
    assert float(res.vehicle.K_g) == K_g
    assert float(res.vehicle.C_g) == float(VEH.C_g)  # not varied: exactly unchanged
    problem, _ = tu.make_problem(res.objective, VEH, vary=("K_g",))
    i = tuning.tunable_fields().index("K_g")
    at = lambda k: tu.value_and_grad(problem.param.encode(
        tu.Design(jnp.zeros((4, 4)), values_of(VEH.replace(K_g=k)))), problem)
    J = {f: at(f * K_g) for f in (0.9, 1.0, 1.1)}
    assert float(J[0.9][0]) > float(J[1.0][0]) < float(J[1.1][0])
    assert abs(float(J[1.0][1]["phys"][i])) < 0.3 * abs(float(J[0.9][1]["phys"][i]))
    # trade-off at 20 m/s (the paper's speed): stiffer -> less yaw rate, more guide force
    m = lambda f, name: float(J[f][2].rollout.exact[1, ob.INDEX[name]])
    for name in ("yaw_rate_peak_rad_s", "yaw_rate_rms_rad_s", "yaw_peak_rad"):
        assert m(1.1, name) < m(1.0, name) < m(0.9, name)
    assert m(1.1, "guide_force_front_inner_peak_N") > m(0.9, "guide_force_front_inner_peak_N")


def test_cli_tune_writes_a_reloadable_result(tmp_path):
    (tmp_path / "track.toml").write_text(TRACK_TOML.format(direction="left"))
    out = tmp_path / "run"
    buf, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(err):
        status = cli.main(["tune", "--objective", "guide_force_front_inner_peak=1,yaw_peak=0.5",
                           "--vary", "K,K_g", "--steps", "1", "--out", str(out), "--track",
                           str(tmp_path / "track.toml"), "--speeds", "12,20", "--n-save",
                           str(N_SAVE), "--u-limit", "2000", "--log-every", "1",
                           "--optimizer", "adam"])
    assert status == 0, err.getvalue()
    assert "guide_force_front_inner_peak_N" in buf.getvalue()
    assert err.getvalue().count("tune step") == 2
    res = tuning.load_result(out)
    assert res.config["vary"] == ["K", "K_g"] and len(res.history) == 2
    assert {"K_g", "K_0_0"} <= set(res.history[0])
    with contextlib.redirect_stderr(io.StringIO()) as e:
        assert cli.main(["tune", "--vary", "stiffness", "--out", str(out)]) == 2
    assert "vary" in e.getvalue()


# --- decision variables by name ---------------------------------------------------------------

def test_tunable_fields_come_from_FIELDS_and_others_are_refused():
    """Every physical field of jaxtrack.FIELDS is tunable with default bounds around its paper
    value; numerical ones and unknown names are refused with the allowed names listed."""
    names = tuning.tunable_fields()
    assert set(names) == {n for n, f in jt.FIELDS.items() if f.tunable}
    assert {"contact_width", "stop_width", "g"}.isdisjoint(names)
    assert {"K_g", "C_g", "F_p", "m_e", "K_alpha"} <= set(names)
    for n in names:
        lo, hi = jt.FIELDS[n].bounds
        assert 0 < lo < float(getattr(VEH, n)) < hi, n  # the paper's value is inside
    assert tu.check_vary("K,m_e") == ("K", "m_e")
    for bad, why in (("contact_width", "not a design parameter"), ("g", "never varied"),
                     ("stiffness", "not a VehicleParams field")):
        with pytest.raises(ValueError, match=why) as e:
            tu.make_problem(objective("yaw_peak"), VEH, vary=("K", bad))
        assert f"'{bad}'" in str(e.value) and "K, m_b, J_bz" in str(e.value)
    with pytest.raises(ValueError, match="stop_width"):
        tu.make_problem(objective("yaw_peak"), VEH, vary=("K",), bounds={"stop_width": (1, 2)})
    with pytest.raises(ValueError, match="'g'.*never varied"):
        identify.identify_guide_spring(fields=("K_g", "g"))
    with pytest.raises(ValueError, match="repeated"):
        tu.check_vary("K,K_g,K_g")


def test_jaxtrack_and_its_cli_do_not_import_tuning():
    """The tune command imports tuning inside the command: no package-level cycle."""
    code = ("import sys, jaxtrack, jaxtrack.cli, jaxtrack.cli.tune; "
            "sys.exit(int('tuning' in sys.modules))")
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


def test_gradient_wrt_a_named_field_is_a_central_difference(grad_problem):
    """The gradient w.r.t. m_e (chosen by name; the same compiled step as K and K_g, only the
    mask differs) against a central difference of the objective in kg, through the bounds."""
    problem0, _ = grad_problem
    problem, z = tu.make_problem(problem0.objective, VEH, vary=("K", "m_e"),
                                 K0=problem0.param.K_start)
    _, grad, sc = tu.value_and_grad(z, problem)
    assert bool(np.all(sc.rollout.ok))
    i = tuning.tunable_fields().index("m_e")
    assert np.count_nonzero(np.asarray(grad["phys"])) == 1  # the others are masked
    lo, hi = jt.FIELDS["m_e"].bounds
    s = (float(VEH.m_e) - lo) / (hi - lo)
    dJ_dme = float(grad["phys"][i]) / ((hi - lo) * s * (1 - s))  # [1/kg]
    h = 0.05  # kg (m_e = 25 kg)
    J = lambda m: float(tu.value_and_grad(
        dict(z, phys=problem.param.fields.encode(values_of(VEH.replace(m_e=m)))), problem)[0])
    fd = (J(25.0 + h) - J(25.0 - h)) / (2 * h)
    assert abs(dJ_dme) > 1e-6
    assert fd == pytest.approx(dJ_dme, rel=1e-5)


def test_the_track_table_depends_on_the_reading_fields_only():
    """The tuning gradient takes the rollouts' track tables from outside the differentiated
    function unless a varied field moves where the model reads the track: the table of a
    vehicle differing in every other tunable field is the same, bit for bit; one with another
    arm position (l_x) or guiding-tire offset (l_g) is not."""
    from jaxtrack.numerics.rollout import READING_FIELDS

    assert set(READING_FIELDS) <= set(tuning.tunable_fields())
    obj = objective("guide_force_front_inner_peak=1")
    table = eqx.filter_jit(lambda veh: ob.speed_table(obj, veh, jnp.asarray(16.0)))
    base = table(VEH)
    others = {n: 1.2 * float(getattr(VEH, n)) for n in tuning.tunable_fields()
              if n not in READING_FIELDS}
    same = table(VEH.replace(**others))
    for a, b in zip(jax.tree.leaves(base), jax.tree.leaves(same), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    for n in READING_FIELDS:
        moved = table(VEH.replace(**{n: 1.2 * float(getattr(VEH, n))}))
        assert not all(np.array_equal(a, b) for a, b in zip(
            jax.tree.leaves(base), jax.tree.leaves(moved), strict=True)), n
    fm = lambda vary: tuning.fields.FieldMap.create(VEH, vary)
    assert not fm(("K_g", "C_g", "m_e")).moves_readings
    assert fm(("K_g", "l_x")).moves_readings and fm(("l_g",)).moves_readings


@pytest.mark.slow  # a reading field varied: a value_and_grad program of its own (table inside)
def test_gradient_wrt_a_reading_field_and_the_table_outside_the_gradient(grad_problem):
    """With l_g varied the table is made inside the differentiated function and the breaks
    the tires' stations cross move with l_g: the gradient (through the breaks' times) is a
    central difference of the objective (before the break times were differentiable it was
    3.6e-4 off, measured). With K_g varied, the gradient with the table made outside equals
    the one with the table inside (the same static flag forced on)."""
    import dataclasses

    problem0, z0 = grad_problem
    if problem0.objective.settings.adaptive:
        # diffrax steps onto the breaks at stop-gradient times: its l_g derivative misses the
        # breaks' motion (measured 1.7e-5 relative at this tolerance); the reference is for
        # values, the exponential integrator (the default) for gradients
        pytest.skip("the break-placement derivative is the exponential integrator's")
    problem, z = tu.make_problem(problem0.objective, VEH, vary=("K", "l_g"),
                                 K0=problem0.param.K_start)
    assert problem.param.fields.moves_readings
    _, grad, sc = tu.value_and_grad(z, problem)
    assert bool(np.all(sc.rollout.ok))
    i = tuning.tunable_fields().index("l_g")
    lo, hi = jt.FIELDS["l_g"].bounds
    s = (float(VEH.l_g) - lo) / (hi - lo)
    dJ = float(grad["phys"][i]) / ((hi - lo) * s * (1 - s))  # [1/m]
    h = 1e-4  # m
    J = lambda x: float(tu.value_and_grad(
        dict(z, phys=problem.param.fields.encode(values_of(VEH.replace(l_g=x)))), problem)[0])
    fd = (J(float(VEH.l_g) + h) - J(float(VEH.l_g) - h)) / (2 * h)
    assert abs(dJ) > 1e-6
    assert fd == pytest.approx(dJ, rel=1e-7)
    inside = eqx.tree_at(lambda p: p.param.fields, problem0, dataclasses.replace(
        problem0.param.fields, moves_readings=True))
    g_out = tu.value_and_grad(z0, problem0)[1]
    g_in = tu.value_and_grad(z0, inside)[1]
    for a, b in zip(jax.tree.leaves(g_out), jax.tree.leaves(g_in), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=1e-300)


def test_a_field_tuned_by_name_lowers_the_objective_inside_its_bounds():
    """K_alpha alone (passive K from LQR kept fixed), in tight bounds and with large steps that
    push it onto a bound: the objective falls, K_alpha stays inside, nothing else moves."""
    obj = objective("guide_force_front_inner_peak=1", u_limit=1500.0)
    lo, hi = 44e3, 48e3  # N/rad, around the paper's 46e3
    res = tuning.tune(obj, vary="K_alpha", steps=4, optimizer=optax.sgd(3.0), log_every=0,
                      bounds={"K_alpha": (lo, hi)})
    K_alpha = float(res.vehicle.K_alpha)
    assert lo < K_alpha < hi and K_alpha != 46e3
    assert res.config["bounds"] == {"K_alpha": [lo, hi]}
    assert res.config["units"] == {"K_alpha": "N/rad"}
    # (measured: 1.06003 -> 1.05962: a 4 % range of K_alpha moves the peak a little)
    assert res.final["objective"] < res.initial["objective"] - 2e-4
    np.testing.assert_array_equal(res.controller.K, res.start_controller.K)
    changed = [n for n, x in res.vehicle.as_floats().items() if x != VEH.as_floats()[n]]
    assert changed == ["K_alpha"]
    assert [r["K_alpha"] for r in res.history][0] == pytest.approx(46e3, rel=1e-12)


# --- gain files -------------------------------------------------------------------------------

def test_gain_files_name_their_columns(tmp_path, lqr_gain):
    """A gain file's columns and rows are matched by name: a permuted file gives the same
    controller; missing names, unknown names and a wrong shape are refused."""
    c = jt.Controller(lqr_gain, u_max=1500.0)
    path = tmp_path / "gain.toml"
    path.write_text(jt.gain_to_toml(c))
    back = jt.read_gain(path)
    np.testing.assert_array_equal(back.K, c.K)
    assert float(back.u_max) == 1500.0 and not back.lag
    d = jt.gain_to_dict(c)
    perm = [2, 0, 3, 1]
    shuffled = dict(d, states=[d["states"][j] for j in perm], actuators=d["actuators"][::-1],
                    K=np.asarray(d["K"])[::-1][:, perm].tolist(), tau_s=0.02)
    (tmp_path / "shuffled.json").write_text(json.dumps(shuffled))
    s = jt.read_gain(tmp_path / "shuffled.json")
    np.testing.assert_array_equal(s.K, c.K)
    assert s.lag and float(s.tau) == 0.02
    for change, msg in ((dict(states=None), "'states' is missing"),
                        (dict(states=d["states"][:3] + ["y_x"]), "unknown name 'y_x'"),
                        (dict(K=d["K"][:3]), "shape"),
                        (dict(gain=1), "unknown key 'gain'")):
        bad = {k: v for k, v in dict(d, **change).items() if v is not None}
        with pytest.raises(ValueError, match=msg):
            jt.gain_from_dict(bad)


def test_tune_result_as_gain_for_simulate_and_modes(tmp_path, short_track_file):
    """A tune result reloaded by simulate --gain gives the same closed loop as the in-memory
    gain (the same rollout), and modes --gain shows the eigenvalues of A - B K."""
    obj = objective("guide_force_front_inner_peak=1", u_limit=1500.0)
    res = tuning.tune(obj, vary="K", steps=1, optimizer="adam", log_every=0,
                      out=tmp_path / "tuned")
    sim = tmp_path / "sim"
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(["simulate", "--gain", str(tmp_path / "tuned"), "--track",
                         str(short_track_file), "--speed", "20", "--no-plots",
                         "--out", str(sim)]) == 0
    got = jt.read_csv(sim / "active_vs_passive.csv")
    summary = json.loads((sim / "summary.json").read_text())
    assert summary["active"]["controller"]["kind"] == "gain"
    ref = jt.simulate(VEH, jt.Track.from_toml(short_track_file), 20.0,
                      controller=res.controller, dt_save=0.01,
                      settings=jt.SolverSettings(guide_force_tol=0.01)).columns()
    key = "guide_force_front_inner_N"
    np.testing.assert_allclose(got[f"active_{key}"], ref[key], rtol=1e-9)  # CSV: 10 digits
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert cli.main(["modes", "--gain", str(tmp_path / "tuned" / "gain.toml"),
                         "--json"]) == 0
    rows = json.loads(buf.getvalue())["models"]["full"][str(tmp_path / "tuned" / "gain.toml")]
    ss = jt.linearize(VEH, 20.0)
    lam = np.linalg.eigvals(np.asarray(ss.A) - np.asarray(ss.B)
                            @ np.asarray(ss.full_gain(res.controller.K)))
    assert max(r["eigenvalue_real_1_s"] for r in rows) == pytest.approx(lam.real.max(),
                                                                        rel=1e-9)


# --- identification ---------------------------------------------------------------------------

@pytest.mark.slow  # the whole identification study (two fits, the weights' fits): 18 s
def test_identification_lowers_the_mismatch(tmp_path):
    """K_g, C_g from the printed eigenvalues and Q, R from the printed gain, by the CLI; the fits
    lower their mismatch, agree with the prior SciPy least-squares fit and the direct linear
    inverse LQR, and the committed tuning/identified.json is up to date."""
    out = tmp_path / "identified.json"
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(["tune", "--identify", "--identified-out", str(out)]) == 0
    data = json.loads(out.read_text())
    s = data["guide_spring"]
    assert s["mismatch"] < s["mismatch_start"]
    assert s["mismatch"] == pytest.approx(0.0360, abs=5e-4)  # what two parameters can reach
    assert s["K_g_N_per_m"] == pytest.approx(240.9e3, rel=1e-3)  # prior fit: 240.9 kN/m
    assert s["C_g_N_s_per_m"] == pytest.approx(14.15e3, rel=1e-3)  # prior fit: 14.15 kN s/m
    # from a distant start the same optimum (a well-posed fit)
    far = identify.identify_guide_spring(start=(120e3, 5e3))
    assert far["K_g_N_per_m"] == pytest.approx(s["K_g_N_per_m"], rel=1e-5)
    assert far["mismatch_start"] > 5 * far["mismatch"]
    # the eigenvalue gradient against central differences
    loss = lambda th: identify.eigenvalue_mismatch(VEH.replace(K_g=jnp.exp(th[0]),
                                                               C_g=jnp.exp(th[1])))
    th = jnp.log(jnp.array([200e3, 10e3]))
    g = np.asarray(jax.grad(loss)(th))
    for i in range(2):
        e = 1e-5 * np.eye(2)[i]
        assert (float(loss(th + e)) - float(loss(th - e))) / 2e-5 == pytest.approx(g[i],
                                                                                  rel=1e-6)
    # weights: the positions-first reading fits, the stated one cannot
    w = data["weights"]
    assert w["best_columns"] == "positions_first"
    pf, st = w["fits"]["positions_first"], w["fits"]["stated"]
    assert pf["mismatch"] < 0.015 < 0.9 < pf["mismatch_printed_weights"]
    assert st["mismatch"] > 0.5
    assert abs(pf["gradient_along_common_scale"]) < 1e-8  # R's scale is not identifiable
    np.testing.assert_allclose(pf["Q_over_R"], pf["direct_inverse"]["Q_over_R"], rtol=2e-3)
    # closed loop of the fitted weights on the paper's own body model against the printed
    # closed-loop eigenvalues (-674.81, -131.66, -0.47, -6.42)
    lam = sorted(x[0] for x in w["fits_truncated_body_model"]["positions_first"]
                 ["closed_loop_eigenvalues"])
    np.testing.assert_allclose(lam, sorted(identify.PAPER_ACTIVE_EIGENVALUES), rtol=0.13)
    # fed back: the committed file is this result, and identified_vehicle() reads it
    committed = json.loads(identify.IDENTIFIED_JSON.read_text())
    # to the fit's own convergence (its last digits follow XLA's compilation of the solve:
    # 1.7e-8 apart between optimised and compile-light XLA)
    assert committed["vehicle"]["K_g_N_per_m"] == pytest.approx(s["K_g_N_per_m"], rel=1e-6)
    assert committed["weights"]["Q_over_R"] == pytest.approx(w["Q_over_R"], rel=1e-6)
    veh = identify.identified_vehicle(out)
    assert float(veh.K_g) == s["K_g_N_per_m"] and float(veh.C_g) == s["C_g_N_s_per_m"]
    Q, R, cols = identify.identified_weights(out)
    assert cols == "positions_first" and R == 1e-10 and Q.shape == (4,)


# --- slow demonstrations ----------------------------------------------------------------------

@pytest.mark.slow
def test_tuning_demo_five_speeds_bounded_actuator():
    """The demonstration of the final report: 12-20 m/s (5 speeds), the 80 m curve entry,
    actuator force <= 1500 N, 40 Adam steps from the LQR gain."""
    from jaxtrack.cli.tune import short_track as cli_track

    obj = tuning.Objective.create("guide_force_front_inner_peak=1", cli_track(),
                                  (12.0, 14.0, 16.0, 18.0, 20.0), u_limit=1500.0)
    res = tuning.tune(obj, vary="K", steps=40, optimizer="adam", learning_rate=0.1,
                      log_every=10)
    gf = "guide_force_front_inner_peak_N"
    assert res.final["worst_over_speeds"][gf] < res.initial["worst_over_speeds"][gf] - 50.0
    assert res.final["worst_over_speeds"]["actuator_force_peak_N"] <= 1500.0
    assert res.final["stable"]


@pytest.mark.slow
def test_gradients_at_the_tuning_tolerance_agree_with_forward_mode(lqr_gain):
    """At the tuning settings (TUNING_SETTINGS) forward and reverse mode still agree to 1e-6."""
    obj = objective("guide_force_front_inner_peak=1,yaw_rate_rms=1", u_limit=900.0)
    problem, z = tu.make_problem(obj, VEH, vary=("K", "K_g"), K0=lqr_gain)
    _, grad, _ = tu.value_and_grad(z, problem)
    dz = dict(K=jnp.ones((4, 4)) / 4.0,
              phys=jnp.zeros(len(tuning.tunable_fields())).at[
                  tuning.tunable_fields().index("K_g")].set(1.0))
    _, tangent = jax.jvp(lambda x: tu.objective_value(x, problem, "forward"), (z,), (dz,))
    rev = sum(jnp.vdot(a, b) for a, b in zip(jax.tree_util.tree_leaves(grad),
                                             jax.tree_util.tree_leaves(dz), strict=True))
    assert float(tangent) == pytest.approx(float(rev), rel=1e-6)


@pytest.mark.slow
def test_lbfgs_and_full_state_feedback_tune():
    """optax L-BFGS (its line search differentiates tuning.optimize.loss), and a (4, 20) gain on
    all plant states together with K_g."""
    obj = objective("guide_force_front_inner_peak=1", u_limit=1500.0)
    res = tuning.tune(obj, vary="K", steps=3, optimizer="lbfgs", log_every=0)
    assert res.final["objective"] < res.initial["objective"]
    assert res.config["optimizer"].startswith("lbfgs")
    res = tuning.tune(obj, vary="K,K_g", feedback="full", steps=3, optimizer="adam",
                      log_every=0)
    assert np.shape(res.design.K) == (4, 20)
    assert res.final["objective"] < res.initial["objective"] and res.final["stable"]
    assert res.design.value("K_g") != float(VEH.K_g)


@pytest.mark.slow  # four forcing-stage programs (the observer's 40 states): 10 s; the default
# run checks the plain controller's abscissa in test_metrics_are_the_trajectory_columns
def test_the_integrators_linear_part_is_the_closed_loop_linearisation(lqr_gain):
    """The closed-loop abscissa the tuning objective penalises comes from the linear part the
    exponential integrator takes exactly (jaxtrack.Rollout.linear_part): it equals the
    independent closed-loop matrix (jaxtrack.linearize's A - B K; with the actuator lag the
    24-state block model; for an observer-based controller jaxtrack.observer_closed_loop), for
    each kind of controller, and a changed gain moves it."""
    from jaxtrack.numerics import exponential
    from jaxtrack.numerics.rollout import table_for

    track = short_track()
    speed, n_save = 16.0, 5
    t1 = float(track.length) / speed
    table = eqx.filter_jit(lambda: table_for(jt.Model(VEH, track, jnp.asarray(speed),
                                                      jnp.zeros(()), None), t1, n_save, 1))()
    part = eqx.filter_jit(lambda ctrl: exponential.forcing(
        jt.Model(VEH, track, jnp.asarray(speed), jnp.zeros(()), ctrl), t1, n_save, 1,
        table).A)
    lqg = jt.lqg_controller(VEH, speed)
    for ctrl in (jt.Controller(lqr_gain), jt.Controller(0.5 * lqr_gain),
                 jt.Controller(lqr_gain, tau=0.02, lag=True), lqg):
        A = np.asarray(part(ctrl))
        ref = np.asarray(mt.closed_loop_matrix(VEH, ctrl, speed))
        assert A.shape == ref.shape
        np.testing.assert_allclose(A, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
        alpha = float(mt.closed_loop_abscissa(VEH, ctrl, speed))
        assert float(np.linalg.eigvals(A).real.max()) == pytest.approx(alpha, rel=1e-9)
    assert not np.allclose(np.asarray(part(jt.Controller(lqr_gain))),
                           np.asarray(part(jt.Controller(0.5 * lqr_gain))))
