"""The one rollout: the exponential integrator against a tight adaptive reference.

Accuracy is asked for in newtons (``guide_force_tol``) and checked against Dopri8 at rtol 1e-10
on the guide-spring forces, passive at 12 and 20 m/s and active (the paper's printed gain).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtrack as jt
from jaxtrack.numerics.phi import phi_functions
from jaxtrack.numerics.rollout import default_observe

SHORT = jt.Track.from_segments([jt.Straight(10.0), jt.Transition(30.0),
                                jt.Arc(20.0, 720.0, 0.09)], name="short")
# rtol 1e-10: its guide forces are within 7e-8 N of rtol 1e-12's on the 12 m/s passive run
# (measured), five orders below the finest tolerance checked, at 2/3 of the steps
REF = jt.SolverSettings("dopri8", rtol=1e-10, atol=1e-12, max_steps=10**6)
# Compilation dominates: every run here has the same n_save and a traced duration, so the
# compiled rollouts are shared by the speeds and the tests (a Python float t1, or another
# n_save, would compile each again). The same jit as rollout_to_tolerance's (equinox keys
# its cache on the function), called the way it calls it:
N_SAVE = 301
run = eqx.filter_jit(jt.rollout)


def _run(m, t1, settings, sub):
    return run(m, t1, N_SAVE, settings, substeps=sub, observe=default_observe, y0=None)


def _model(speed, controller=None):
    return jt.Model(jt.VehicleParams.paper(), SHORT, jnp.asarray(speed), jnp.asarray(0.0),
                    controller)


def _forces(r):
    return np.asarray(r.observed[0].spring_force)


class _References(dict):
    """(model, t1, n_save, reference guide forces) per (speed, controller), computed when a
    test first asks (a case deselected with the slow tier costs nothing)."""

    def __missing__(self, key):
        speed, ctrl = key
        m = _model(speed, jt.paper_controller() if ctrl else None)
        t1 = jnp.asarray(float(SHORT.length) / speed)  # the whole track: 3 s and 5 s
        self[key] = (m, t1, N_SAVE, _forces(_run(m, t1, REF, None)))
        return self[key]


@pytest.fixture(scope="module")
def references():
    return _References()


@pytest.mark.parametrize("case", [
    (20.0, None), pytest.param((12.0, None), marks=pytest.mark.slow), (20.0, "paper")])
@pytest.mark.parametrize("tol", [1.0, 0.1, 0.01])
def test_achieved_error_within_the_requested_tolerance(references, case, tol):
    m, t1, n_save, F_ref = references[case]
    r, how = jt.rollout_to_tolerance(m, t1, n_save, jt.SolverSettings(guide_force_tol=tol))
    err = np.max(np.abs(_forces(r) - F_ref))
    assert bool(r.ok)
    assert err <= tol, (err, how)


def test_error_falls_with_the_step_and_the_estimate_follows(references):
    m, t1, n_save, F_ref = references[20.0, None]
    errs, ests = [], []
    assert n_save == N_SAVE
    for sub in (1, 4):
        r = _run(m, t1, jt.SolverSettings(), sub)
        errs.append(np.max(np.abs(_forces(r) - F_ref)))
        ests.append(float(r.error_estimate))
    assert errs[1] < errs[0] / 2  # observed order above 0.5 between h and h/4
    for e, est in zip(errs, ests, strict=True):
        assert e <= 2.0 * est  # the accept rule uses est <= tol / 2


def test_phi_functions_against_the_block_exponential():
    import scipy.linalg as sl

    A = np.asarray(jt.linearize(jt.VehicleParams.paper(), 20.0).A)
    n = A.shape[0]
    X = 0.01 * A
    M = np.zeros((4 * n, 4 * n))
    M[:n, :n] = X
    for k in range(3):
        M[k * n:(k + 1) * n, (k + 1) * n:(k + 2) * n] = np.eye(n)
    E = sl.expm(M)
    phis, ok = jax.jit(phi_functions, static_argnums=1)(jnp.asarray(X), 3)
    assert bool(ok)
    for k in range(4):
        ref = E[:n, k * n:(k + 1) * n]
        assert np.max(np.abs(np.asarray(phis[k]) - ref)) <= 1e-12 * np.max(np.abs(ref))


def test_a_failed_run_is_flagged_not_passed_on():
    m = jt.Model(jt.VehicleParams.paper().replace(h_c=1e300), SHORT, jnp.asarray(20.0),
                 jnp.asarray(0.0), None)
    r = _run(m, jnp.asarray(3.0), jt.SolverSettings(), 1)
    assert not bool(r.ok)


def _nonlinear_cases():
    P = jt.VehicleParams.paper()
    K = jt.paper_controller().K
    return {  # each leaves the linear regime (checked in the test against the reference)
        "stop contact": (P.replace(u_stop=0.0005), None),
        "contact loss": (P.replace(F_p=300.0), None),
        "saturation": (P, jt.Controller(K, u_max=200.0)),
    }


@pytest.mark.parametrize("name", [
    # stop contact and saturation each compile an adaptive reference of their own (a Dopri8
    # run that crawls along the stop, ~10 s): slow; contact loss shares the passive programs
    pytest.param("stop contact", marks=pytest.mark.slow), "contact loss",
    pytest.param("saturation", marks=pytest.mark.slow)])
def test_nonlinear_runs_meet_the_tolerance(name):
    """Stop contact, contact loss and saturation: the remainder is no longer smooth and the
    exponential ladder converges at first order; the run is handed to the adaptive reference
    and still meets 0.01 N against Dopri8."""
    veh, ctrl = _nonlinear_cases()[name]
    m = jt.Model(veh, SHORT, jnp.asarray(20.0), jnp.asarray(0.0), ctrl)
    t1, n_save = jnp.asarray(3.0), N_SAVE
    ref = _run(m, t1, REF, None)
    L = ref.observed[0]
    if name == "stop contact":
        assert np.max(np.abs(L.spring_deflection)) > veh.u_stop
    elif name == "contact loss":
        assert np.min(L.tire_deflection) < 0
    else:
        assert np.max(np.abs(L.actuator_force)) == pytest.approx(200.0)
    r, how = jt.rollout_to_tolerance(m, t1, n_save, jt.SolverSettings(guide_force_tol=0.01))
    assert how["attempts"][0]["nonlinear_steps"] > 0
    err = np.max(np.abs(_forces(r) - _forces(ref)))
    assert err <= 0.01, (err, how)
