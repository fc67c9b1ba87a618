"""The one home of the paper's numbers (jaxtrack/model/paper.py) and the one state order."""

import re
from pathlib import Path

import jax
import numpy as np
import pytest

import jaxtrack as jt
from jaxtrack.model import paper

ROOT = Path(__file__).resolve().parents[1]


def _permutation(columns):
    """P with x_columns = P x_plant, built from the names alone."""
    P = np.zeros((4, 4))
    for i, name in enumerate(columns):
        P[i, jt.BODY_STATE_NAMES.index(name)] = 1.0
    return P


def test_plant_order_is_the_models_state_order():
    assert jt.BODY_STATE_NAMES == jt.STATE_NAMES[:4] == ("y_b", "dy_b", "phi_b", "dphi_b")
    ss = jt.body_model(jt.VehicleParams.paper(), 20.0)
    assert ss.state_names == jt.BODY_STATE_NAMES


@pytest.mark.parametrize("reading", sorted(paper.K_COLUMN_READINGS))
def test_printed_gain_conversion_is_a_permutation_with_the_same_closed_loop(reading):
    """The converted K is the printed K with its columns permuted (no value changes), and in
    the plant's order it gives the closed loop that the printed K gives on the model written
    in the printed state order (a similarity transform: same eigenvalues)."""
    cols = paper.K_COLUMN_READINGS[reading]
    P = _permutation(cols)
    assert np.array_equal(P @ P.T, np.eye(4))  # a permutation matrix
    K = paper.printed_gain(reading)
    np.testing.assert_array_equal(K, paper.K_AS_PRINTED @ P)
    np.testing.assert_array_equal(np.sort(K, axis=1), np.sort(paper.K_AS_PRINTED, axis=1))
    ss = jt.body_model(jt.VehicleParams.paper(), 20.0, "truncated")
    A, B = np.asarray(ss.A), np.asarray(ss.B)
    A_printed, B_printed = P @ A @ P.T, P @ B  # the same model, states in printed order
    lam_printed = np.sort_complex(np.linalg.eigvals(A_printed - B_printed @ paper.K_AS_PRINTED))
    lam_plant = np.sort_complex(np.asarray(ss.closed_loop(K).eigenvalues()))
    np.testing.assert_allclose(lam_plant, lam_printed, rtol=1e-9)
    # jaxtrack.paper_gain, the controller and the exported K are this one conversion
    np.testing.assert_array_equal(jt.paper_gain(reading), K)


def test_positions_first_reading_places_the_printed_active_eigenvalues():
    """The reading the project uses (K = paper.K) reproduces the printed closed loop on the
    paper's truncated body model to within 16 % per eigenvalue (docs/reproduction.md); the
    stated reading is unstable."""
    ss = jt.body_model(jt.VehicleParams.paper(), 20.0, "truncated")
    lam = np.sort(np.asarray(ss.closed_loop(paper.K).eigenvalues()).real)
    np.testing.assert_allclose(lam, np.sort(paper.ACTIVE_EIGENVALUES), rtol=0.16)
    stated = np.asarray(ss.closed_loop(paper.printed_gain("stated")).eigenvalues())
    assert stated.real.max() > 0


def test_q_readings():
    assert paper.printed_q_diag("stated") == paper.Q_DIAG == (1.0, 4.0, 5.0, 1.0)
    # positions first: the printed (1, 4, 5, 1) on [y, phi, dy, dphi] -> (1, 5, 4, 1)
    assert paper.printed_q_diag("positions_first") == (1.0, 5.0, 4.0, 1.0)
    with pytest.raises(ValueError, match="reading must be one of"):
        paper.printed_gain("rows_first")
    with pytest.raises(ValueError, match="permutation of"):
        paper.to_plant_order(np.eye(4), ("y_b", "y_b", "phi_b", "dphi_b"))


def test_quasi_static_lateral_acceleration_numpy_jax_and_grad():
    v, kap, th, g = 20.0, 1 / 720.0, 0.052, 9.81
    ref = v * v / 720.0 * np.cos(th) - g * np.sin(th)  # written out here, independently
    f = jt.quasi_static_lateral_acceleration
    assert float(f(v, kap, th, g)) == pytest.approx(ref, rel=1e-15)
    assert isinstance(f(np.array([v]), kap, th, g), np.ndarray)
    jitted = jax.jit(f)(v, kap, th, g)
    assert float(jitted) == pytest.approx(ref, rel=1e-14)
    dv = jax.grad(f)(v, kap, th, g)
    assert float(dv) == pytest.approx(2 * v * kap * np.cos(th), rel=1e-14)
    # the model's frame acceleration uses it with the vehicle's g (a changed g changes it)
    veh = jt.VehicleParams.paper().replace(g=9.0)
    assert float(f(v, kap, th, veh.g)) == pytest.approx(v * v * kap * np.cos(th)
                                                        - 9.0 * np.sin(th), rel=1e-14)


# Printed numbers that must not be typed a second time in the library (each with the pattern
# that finds it as a number, not as part of a longer one).
PRINTED = ["674.81", "131.66", "10.36", "9.35", "2.882", "2.696", "1.108", "0.347", "0.358"]


def test_printed_numbers_are_written_once():
    hits = {}
    for path in sorted((ROOT / "jaxtrack").rglob("*.py")):
        if path.name == "paper.py":
            continue
        text = path.read_text()
        for num in PRINTED:
            if re.search(rf"(?<![\d.]){re.escape(num)}(?!\d)", text):
                hits.setdefault(num, []).append(str(path.relative_to(ROOT)))
    assert not hits, f"printed numbers typed outside jaxtrack/model/paper.py: {hits}"
    for literal in ("9.81", "240e3", "320e3"):  # appendix/assumed defaults: params.py only
        found = [str(p.relative_to(ROOT)) for p in (ROOT / "jaxtrack").rglob("*.py")
                 if p.name != "params.py" and re.search(
                     rf"(?<![\w.]){re.escape(literal)}(?![\w])", p.read_text())]
        assert not found, f"{literal} typed outside model/params.py: {found}"
