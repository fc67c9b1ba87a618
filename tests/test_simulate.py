"""Integration: convergence study, independent reference solver, failures, bad input."""

import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import jaxtrack as jt

VEH = jt.VehicleParams.paper()


@functools.cache
def _track():
    """The paper's track, built at the first test that needs it (not at collection, where
    every xdist worker would build it)."""
    return jt.Track.paper()


V = 20.0
T1 = 8.0  # straight, the whole transition and 3.5 s of the arc
# Saved every 10 ms (simulate's default dt_save): the default exponential integrator meets
# 0.01 N there at one step per sample, one compile; at 50 ms it climbed to 4 substeps, three
# compiles (measured under load: 57 s against 201 s).
N_SAVE = 801


# jitted: run op by op, the vmapped outputs compile each of their operations alone
_outputs = eqx.filter_jit(jax.vmap(jt.outputs, in_axes=(0, 0, None)))


def run(settings):
    model = jt.Model(VEH, _track(), jnp.asarray(V), jnp.asarray(0.0))
    if settings.adaptive:
        sol = jt.rollout(model, jnp.asarray(T1), N_SAVE, settings)
    else:  # the exponential integrator held to its tolerance, as simulate does
        sol, _ = jt.rollout_to_tolerance(model, jnp.asarray(T1), N_SAVE, settings)
    assert bool(sol.ok) and int(sol.result) == 0
    L, _ = _outputs(sol.ts, sol.ys, model)
    return np.asarray(sol.ys), np.asarray(L.spring_force), int(sol.num_steps)


@pytest.fixture(scope="module")
def reference():
    return run(jt.SolverSettings(solver="dopri8", rtol=1e-12, atol=1e-14, dtmax=0.002))


# Slow (measured in the default run under load: 134 s, and 60 s for the Dopri8 reference it
# alone needs): four adaptive compilations at 801 samples. The default tier keeps its claims at a
# smaller size: tests/test_rollout.py checks the default exponential integrator's guide forces
# against Dopri8 (rtol 1e-12) at 1, 0.1 and 0.01 N and its error falling with the step, and the
# adaptive reference meeting 0.01 N on the nonlinear runs; scipy's Radau check below is slow
# too (scipy's 64 000 calls of the vector field: 22 s), and tests/test_transfer.py keeps a scipy
# solve_ivp reference in the default tier.
@pytest.mark.slow
def test_convergence_as_tolerances_tighten(reference):
    """Guide-force error against a Dopri8 rtol 1e-12 reference falls with the tolerance; the
    default settings are converged to well below a newton."""
    _, F_ref, _ = reference
    errors = []
    for rtol in (1e-6, 1e-10):
        _, F, _ = run(jt.SolverSettings("tsit5", rtol=rtol, atol=rtol * 1e-2))
        errors.append(np.abs(F - F_ref).max())
    assert errors[0] > 10 * errors[1]
    assert errors[1] < 1e-6
    # the adaptive reference at its default (0.01 N: rtol 1e-8, atol 1e-11)
    _, F, _ = run(jt.SolverSettings("tsit5"))
    assert np.abs(F - F_ref).max() < 1e-4  # N, on forces of ~3000 N
    # the default exponential integrator, held to its default 0.01 N
    _, F, _ = run(jt.SolverSettings())
    assert np.abs(F - F_ref).max() < 0.01


@pytest.mark.slow  # see above
def test_default_solver_agrees_with_scipy_radau():
    """scipy's Radau at rtol 1e-10 on the same vector field agrees to 1e-6 relative."""
    model = jt.Model(VEH, _track(), jnp.asarray(V), jnp.asarray(0.0))
    f = jax.jit(lambda t, y: jt.vector_field(t, y, model))
    J = jax.jit(jax.jacfwd(lambda t, y: jt.vector_field(t, y, model), argnums=1))
    # compared every 50 ms (161 times), as before the runs saved every 10 ms: between steps
    # both solvers interpolate, which rtol does not hold (at 10 ms samples: 4e-6 relative)
    ts = np.linspace(0.0, T1, N_SAVE)[::5]
    sol = solve_ivp(lambda t, y: np.asarray(f(t, y)), (0.0, T1), np.zeros(20), method="Radau",
                    t_eval=ts, rtol=1e-10, atol=1e-13, jac=lambda t, y: np.asarray(J(t, y)))
    assert sol.success
    y, F, _ = run(jt.SolverSettings("tsit5"))
    y, F = y[::5], F[::5]
    scale = np.abs(sol.y.T).max(axis=0)
    rel = np.abs(y - sol.y.T).max(axis=0) / scale
    assert rel.max() < 1e-6, dict(zip(jt.STATE_NAMES, rel, strict=True))
    F_scipy = np.asarray(jax.vmap(jt.outputs, in_axes=(0, 0, None))(
        jnp.asarray(ts), jnp.asarray(sol.y.T), model)[0].spring_force)
    dF = F_scipy - VEH.F_p  # relative to the force change the curve produces
    assert np.abs(F - F_scipy).max() / np.abs(dF).max() < 1e-6


def test_max_steps_failure_names_the_time():
    msg = r"t = .* s \(s = .* m\): The maximum number of solver steps"
    with pytest.raises(jt.SimulationError, match=msg):
        jt.simulate(VEH, _track(), V, settings=jt.SolverSettings("tsit5", max_steps=100))


def test_non_finite_initial_state_is_an_error():
    y0 = np.zeros(20)
    y0[0] = np.nan
    with pytest.raises(ValueError, match=r"y0 has non-finite entries \['y_b'\]"):
        jt.simulate(VEH, _track(), V, y0=y0, t1=0.5)


class PoisonedTrack(jt.Track):
    """The paper track whose inputs turn NaN beyond 10 m (a broken user-supplied track)."""

    def inputs(self, s):
        ti = super().inputs(s)
        return jt.TrackInputs(*[jnp.where(s > 10.0, jnp.nan, q) for q in ti])


def test_failure_mid_run_reports_time_and_station():
    track = PoisonedTrack(**{k: getattr(_track(), k) for k in _track().__dataclass_fields__})
    with pytest.raises(jt.SimulationError) as err:
        # a small step budget: a NaN right-hand side is retried with ever smaller steps
        jt.simulate(VEH, track, V, t1=1.0, dt_save=0.05,
                    settings=jt.SolverSettings("tsit5", max_steps=2000))
    msg = str(err.value)
    # the front tires meet the NaN first, at s = 10 - l_x - l_g; last good save just before
    t_good = float(msg.split("t = ")[1].split(" s")[0])
    assert 0.3 <= t_good <= (10.0 - 2.0) / V, msg
    assert "s = " in msg


@pytest.mark.parametrize("speed", [0.0, -3.0, math.nan, math.inf])
def test_bad_speed(speed):
    with pytest.raises(ValueError, match=r"speed.*m/s"):
        jt.simulate(VEH, _track(), speed)


@pytest.mark.parametrize("speed", ["fast", "20", True, 20j, None])
def test_speed_of_the_wrong_type(speed):
    with pytest.raises(TypeError, match=r"simulate: speed must be a real number in m/s, got"):
        jt.simulate(VEH, _track(), speed)


def test_bad_settings_and_shapes():
    with pytest.raises(ValueError, match="solver = 'euler': must be one of"):
        jt.SolverSettings(solver="euler")
    with pytest.raises(ValueError, match="rtol"):
        jt.SolverSettings(rtol=-1.0)
    with pytest.raises(ValueError, match=r"y0 must have shape \(20,\)"):
        jt.simulate(VEH, _track(), V, y0=np.zeros(3))
    with pytest.raises(ValueError, match="dt_save"):
        jt.simulate(VEH, _track(), V, dt_save=0.0)


def test_no_recompile_for_new_parameter_values(monkeypatch):
    from jaxtrack.numerics import exponential

    traces = []
    real = exponential.integrate

    def counting(*a, **k):  # runs only while the rollout is being traced
        traces.append(1)
        return real(*a, **k)

    monkeypatch.setattr(exponential, "integrate", counting)
    track = jt.Track.from_segments([jt.Straight(20.0)])
    jt.simulate(VEH, track, V, dt_save=0.0437)  # a sample count no other test compiles
    n = len(traces)
    assert n >= 1
    jt.simulate(VEH.replace(K_g=300e3, m_b=7000.0), track, V, dt_save=0.0437)
    assert len(traces) == n  # same shapes, new values: the compiled run is reused
    # another force tolerance or ladder top: the same rung, the same compiled run
    run = jt.simulate(VEH, track, V, dt_save=0.0437,
                      settings=jt.SolverSettings(guide_force_tol=0.5, max_substeps=4))
    assert run.integration["substeps"] == 1 and len(traces) == n
