"""Tests of the track alignment against hand formulas, quadrature and finite differences."""

import math
from functools import partial
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax import Array
from scipy.integrate import quad
from scipy.optimize import brentq

import jaxtrack as jt
from jaxtrack.model.track import (
    PAPER_CANT_BASE,
    Arc,
    Straight,
    Track,
    TrackInputs,
    Transition,
    _cp_xi,
)

PAPER_TOML = Path(__file__).resolve().parents[1] / "jaxtrack" / "data" / "paper_track.toml"
THETA3 = math.radians(3.0)

# Track methods compile once per track structure and array shape (eqx.filter_jit inside).


def ev(track: Track, s: float) -> TrackInputs:
    """Track inputs at one distance, as Python floats."""
    return TrackInputs(*(float(x) for x in track.inputs(s)))


def vinputs(track: Track, s: Array) -> TrackInputs:
    return jax.vmap(track.inputs)(s)


def heading(track: Track, s: float) -> float:
    return float(track.heading(s))


def cp_x_of_s(t: float, R: float, X: float) -> float:
    """Abscissa x of the cubic parabola at arc length t, by quadrature and root finding."""

    def arc_length(x):
        return quad(lambda z: math.hypot(1, z * z / (2 * R * X)), 0, x, epsabs=1e-14)[0]

    return brentq(lambda x: arc_length(x) - t, 0, X, xtol=1e-14)


@partial(jax.jit, static_argnames="name")
def _grad(track, s, name):
    return jax.grad(lambda s: getattr(track.inputs(s), name))(s)


def unsmoothed(track: Track) -> Track:
    return eqx.tree_at(lambda t: t.smoothing, track, jnp.zeros_like(track.smoothing))


def mixed(smoothing: float = 2.0) -> Track:
    """Entry clothoid, arc-to-arc reverse Bloss transition, exit cubic parabola."""
    segments = [
        Straight(20.0),
        Transition(40.0, "clothoid"),
        Arc(50.0, 500.0, 0.060, "left"),
        Transition(30.0, "bloss"),
        Arc(50.0, 300.0, 0.030, "right"),
        Transition(40.0, "cubic_parabola"),
        Straight(20.0),
    ]
    return Track.from_segments(segments, cant_base=1.5, smoothing=smoothing, name="mixed")


def cp_reference(L: float, R: float) -> float:
    """Projected length X of a cubic parabola of arc length L, by quadrature and root finding."""

    def arc_length(X):
        return quad(lambda x: math.sqrt(1 + (x * x / (2 * R * X)) ** 2), 0, X, epsabs=1e-14)[0]

    return brentq(lambda X: arc_length(X) - L, 0.5 * L, L, xtol=1e-14, rtol=1e-15)


# ------------------------------------------------------------------------------ hand values


def test_paper_values():
    track = Track.paper()
    assert float(track.length) == 240.0
    np.testing.assert_array_equal(track.segment_boundaries(), [0.0, 30.0, 90.0, 240.0])
    assert track.kinds == ("straight", "cubic_parabola", "arc")
    assert math.isclose(PAPER_CANT_BASE, 1.7197, rel_tol=1e-4)
    for s in (-3.0, 0.0, 10.0, 28.0):  # straight, outside the smoothing window of the transition
        assert ev(track, s) == TrackInputs(0.0, 0.0, 0.0, 0.0, 0.0)
    for s in (100.0, 165.0, 240.0, 260.0):  # arc, and extended past the end
        inp = ev(track, s)
        assert abs(inp.curvature - 1 / 720) < 1e-12
        assert abs(inp.cant - math.asin(0.090 / PAPER_CANT_BASE)) < 1e-12
        assert abs(inp.cant - THETA3) < 1e-12
        assert abs(inp.dcurvature_ds) < 1e-12
        assert abs(inp.dcant_ds) < 1e-12 and abs(inp.d2cant_ds2) < 1e-12


def test_methods_agree_with_inputs():
    track = Track.paper()
    inp = track.inputs(60.0)
    for name in TrackInputs._fields:
        assert float(getattr(track, name)(60.0)) == float(getattr(inp, name))
    assert float(track.heading(60.0)) == heading(track, 60.0)


def test_paper_cubic_parabola_hand_formula():
    track = unsmoothed(Track.paper())
    R, L = 720.0, 60.0
    X = cp_reference(L, R)
    assert abs(float(track.cp_x_length[1]) - X) < 1e-10
    for t in (5.0, 20.0, 41.0, 59.0):
        x = cp_x_of_s(t, R, X)
        kappa = x / (R * X) * (1 + (x * x / (2 * R * X)) ** 2) ** -1.5
        inp = ev(track, 30.0 + t)
        assert abs(inp.curvature - kappa) < 1e-12 * kappa
        assert abs(heading(track, 30.0 + t) - math.atan(x * x / (2 * R * X))) < 1e-12
        assert abs(inp.cant - THETA3 * t / L) < 1e-14  # linear cant ramp
        assert abs(inp.dcant_ds - THETA3 / L) < 1e-15
        assert inp.d2cant_ds2 == 0.0


def test_clothoid_and_bloss_hand_values():
    track = unsmoothed(mixed())
    k1, k2 = 1 / 500, -1 / 300
    th1, th2 = math.asin(0.06 / 1.5), -math.asin(0.03 / 1.5)
    for u in (0.1, 0.5, 0.77):
        inp = ev(track, 20.0 + 40.0 * u)  # clothoid: curvature and cant linear in s
        assert abs(inp.curvature - k1 * u) < 1e-15
        assert abs(inp.dcurvature_ds - k1 / 40) < 1e-16
        assert abs(inp.cant - th1 * u) < 1e-15
        assert abs(heading(track, 20.0 + 40.0 * u) - k1 * 40 * u**2 / 2) < 1e-14
        inp = ev(track, 110.0 + 30.0 * u)  # Bloss between the two arcs
        p, dp, d2p = 3 * u**2 - 2 * u**3, 6 * u - 6 * u**2, 6 - 12 * u
        assert abs(inp.curvature - (k1 + (k2 - k1) * p)) < 1e-15
        assert abs(inp.dcurvature_ds - (k2 - k1) * dp / 30) < 1e-16
        assert abs(inp.cant - (th1 + (th2 - th1) * p)) < 1e-15
        assert abs(inp.dcant_ds - (th2 - th1) * dp / 30) < 1e-15
        assert abs(inp.d2cant_ds2 - (th2 - th1) * d2p / 900) < 1e-15
    # The exit cubic parabola (mirrored shape) ends exactly on the straight.
    assert abs(ev(track, 230.0 - 1e-9).curvature) < 1e-12
    assert ev(track, 235.0).curvature == 0.0 and ev(track, 260.0).cant == 0.0


# ---------------------------------------------------------------------------------- cubic parabola


@pytest.mark.parametrize("L, R", [(60.0, 720.0), (60.0, 100.0)])
def test_cubic_parabola_inversion_and_end_curvature(L, R):
    X = cp_reference(L, R)
    taus = np.linspace(0.0, L, 13)
    xs = (
        np.asarray(jax.jit(_cp_xi)(jnp.asarray(taus), jnp.asarray(X), jnp.asarray(X / (2 * R)))) * X
    )
    for tau, x in zip(taus, xs, strict=True):
        s_of_x = quad(lambda z: math.hypot(1, z * z / (2 * R * X)), 0, x, epsabs=1e-14)[0]
        assert abs(s_of_x - tau) < 1e-10
    track = unsmoothed(Track.from_segments([Straight(30.0), Transition(L), Arc(100.0, R, 0.0)]))
    end = 30.0 + L
    deficit = ev(track, end - 1e-9).curvature * R
    assert abs(deficit - (1 + (X / (2 * R)) ** 2) ** -1.5) < 1e-9
    assert abs(heading(track, end) - math.atan(X / (2 * R))) < 1e-13
    if R == 720.0:  # the paper's case: about 0.26 % less than 1/R, ~1.5 (X/2R)^2
        assert 0.0025 < 1 - deficit < 0.0027
        assert abs((1 - deficit) / (1.5 * (X / (2 * R)) ** 2) - 1) < 0.01


# ------------------------------------------------------------------------------------- derivatives


@pytest.mark.parametrize("smoothing", [0.0, 2.0])
def test_derivatives_against_autodiff_and_finite_differences(smoothing):
    track = mixed(smoothing)
    kinks = np.asarray(track.segment_boundaries())
    points = [p for p in np.linspace(5.0, 245.0, 61) if np.min(np.abs(p - kinks)) > 1.5]
    pairs = (("curvature", "dcurvature_ds"), ("cant", "dcant_ds"), ("dcant_ds", "d2cant_ds2"))
    for s in points:
        inp = ev(track, s)
        lo, hi = ev(track, s - 1e-3), ev(track, s + 1e-3)
        for f, df in pairs:
            analytic = getattr(inp, df)
            ad = float(_grad(track, s, f))
            assert abs(ad - analytic) <= 1e-8 * abs(analytic) + 1e-18
            fd = (getattr(hi, f) - getattr(lo, f)) / 2e-3
            assert abs(fd - analytic) <= 1e-5 * abs(analytic) + 1e-11


# --------------------------------------------------------------------------------------- smoothing


def test_smoothing_preserves_integrals_and_bounds_second_derivative():
    track, raw = Track.paper(), unsmoothed(Track.paper())
    pts = [29.0, 31.0, 89.0, 91.0]
    total = quad(lambda s: ev(track, s).curvature, 0.0, 240.0, points=pts, epsabs=1e-14)[0]
    assert abs(total - heading(raw, 240.0)) < 1e-10
    exact = math.atan(float(track.cp_x_length[1]) / 1440) + 150 / 720
    assert abs(heading(track, 240.0) - exact) < 1e-14
    cant_area = quad(lambda s: ev(track, s).cant, 0.0, 240.0, points=pts, epsabs=1e-14)[0]
    assert abs(cant_area - THETA3 * (30.0 + 150.0)) < 1e-10
    slope = THETA3 / 60.0
    for s in (29.5, 30.0, 30.7):  # the window straddles the ramp start: slope jump / smoothing
        assert abs(ev(track, s).d2cant_ds2 - slope / 2.0) < 1e-14
    assert abs(ev(track, 90.0).d2cant_ds2 + slope / 2.0) < 1e-14
    assert ev(track, 28.9).d2cant_ds2 == 0.0 and ev(track, 31.1).d2cant_ds2 == 0.0
    assert ev(raw, 30.5).d2cant_ds2 == 0.0  # unsmoothed: zero inside the linear ramp


def test_mirror_left_right():
    left, right = Track.paper("left"), Track.paper("right")
    s = jnp.linspace(-10.0, 260.0, 541)
    for a, b in zip(vinputs(left, s), vinputs(right, s), strict=True):
        np.testing.assert_allclose(b, -a, rtol=0, atol=1e-18)
    np.testing.assert_allclose(right.heading(s), -left.heading(s), rtol=0, atol=1e-18)
    xl, yl = left.xy(s)
    xr, yr = right.xy(s)
    np.testing.assert_allclose(xr, xl, atol=1e-12)
    np.testing.assert_allclose(yr, -yl, atol=1e-12)


def test_symmetric_exit_is_mirror_in_s():
    segments = [
        Straight(30.0),
        Transition(60.0),
        Arc(150.0, 720.0, 0.09),
        Transition(60.0),
        Straight(30.0),
    ]
    for smoothing in (0.0, 2.0):
        track = Track.from_segments(segments, smoothing=smoothing)
        s = jnp.linspace(0.3, 329.7, 300)
        fwd, back = vinputs(track, s), vinputs(track, 330.0 - s)
        np.testing.assert_allclose(back.curvature, fwd.curvature, rtol=0, atol=1e-16)
        np.testing.assert_allclose(back.cant, fwd.cant, rtol=0, atol=2e-15)
        np.testing.assert_allclose(back.dcant_ds, -fwd.dcant_ds, rtol=0, atol=2e-15)
        assert abs(heading(track, 330.0) - 2 * heading(track, 165.0)) < 1e-13


def test_continuity_across_boundaries():
    track = mixed(2.0)
    eps = 1e-7
    pairs = (("curvature", "dcurvature_ds"), ("cant", "dcant_ds"), ("dcant_ds", "d2cant_ds2"))
    for b in np.asarray(track.segment_boundaries()):
        for c in (b - 1.0, b, b + 1.0):  # boundaries and the window edges around them
            lo, hi = ev(track, c - eps), ev(track, c + eps)
            for f, df in pairs:  # |jump| bounded by the slope: Lipschitz, no step
                bound = 2 * eps * max(abs(getattr(lo, df)), abs(getattr(hi, df)))
                assert abs(getattr(hi, f) - getattr(lo, f)) <= 1.01 * bound + 1e-15
    raw = unsmoothed(track)  # the unsmoothed exit cubic parabola has its small step at the arc
    step = ev(raw, 190.0 + 1e-9).curvature - ev(raw, 190.0 - 1e-9).curvature
    a = float(track.cp_x_length[5]) / (2 * 300.0)
    assert abs(step - (1 - (1 + a * a) ** -1.5) / 300.0) < 1e-12  # from -0.99 / 300 to -1 / 300


# ----------------------------------------------------------------------------- transforms and grads


def test_vmap_jit_match_eager_and_no_recompile():
    track = mixed()
    s = jnp.linspace(-5.0, 255.0, 27)
    batched = vinputs(track, s)
    traces = []

    @jax.jit
    def f(tr, s):
        traces.append(1)
        return tr.inputs(s)

    for i in (0, 3, 9, 14, 20, 26):
        eager, jitted = track.inputs(s[i]), f(track, s[i])
        for a, b, c in zip(eager, jitted, batched, strict=True):
            assert abs(float(a) - float(b)) <= 1e-15 and abs(float(a) - float(c[i])) <= 1e-15
    np.testing.assert_allclose(track.inputs(s).curvature, batched.curvature, rtol=0, atol=1e-16)
    other = [
        Straight(20.0),
        Transition(40.0, "clothoid"),
        Arc(50.0, 400.0, 0.05),
        Transition(30.0, "bloss"),
        Arc(50.0, 300.0, 0.03, "right"),
        Transition(41.0),
        Straight(20.0),
    ]
    f(Track.from_segments(other, cant_base=1.5, name="mixed"), s[3])
    assert len(traces) == 1  # new values, same structure: no recompilation


def test_grad_wrt_design_values():
    def outputs(p):
        R, cant, L = p
        track = Track.from_segments([Straight(30.0), Transition(L), Arc(150.0, R, cant)])
        inp = track.inputs(jnp.array([70.0, 120.0, 30.0, 60.0]))
        return jnp.stack(
            [
                inp.curvature[0],
                inp.curvature[1],
                track.heading(200.0),
                inp.cant[3],
                inp.d2cant_ds2[2],
            ]
        )

    p = jnp.array([720.0, 0.09, 60.0])
    jac = np.asarray(jax.jit(jax.jacfwd(outputs))(p))
    f = outputs  # eager: the track methods are compiled inside
    for k in range(3):
        h = 1e-4 * float(p[k])
        fd = (np.asarray(f(p.at[k].add(h))) - np.asarray(f(p.at[k].add(-h)))) / (2 * h)
        np.testing.assert_allclose(jac[:, k], fd, rtol=1e-6, atol=1e-14 * np.abs(jac).max())
    assert abs(jac[1, 0] + 1 / 720**2) < 1e-18  # mid-arc curvature 1/R
    assert jac[0, 0] < 0 and jac[0, 2] < 0 and jac[3, 1] > 0 and jac[4, 2] < 0


def test_xy_geometry():
    track = Track.paper()
    x, y = track.xy(jnp.asarray([0.0, 30.0, 100.0, 240.0]))
    assert abs(float(x[1]) - 30.0) < 1e-12 and abs(float(y[1])) < 1e-12
    chord = math.hypot(float(x[3] - x[2]), float(y[3] - y[2]))
    assert abs(chord - 2 * 720 * math.sin(140 / 1440)) < 1e-6
    assert float(y[3]) > 0  # a left curve turns to +y


# -------------------------------------------------------------------------- TOML and errors


def test_toml_round_trip_and_shipped_file():
    shipped = Track.from_toml(PAPER_TOML)
    assert shipped.to_dict() == Track.paper().to_dict()
    for a, b in zip(jax.tree.leaves(shipped), jax.tree.leaves(Track.paper()), strict=True):
        np.testing.assert_array_equal(a, b)
    assert shipped.kinds == Track.paper().kinds and shipped.name == "paper"
    for track in (mixed(), Track.paper("right")):
        again = Track.from_dict(track.to_dict())
        assert again.to_dict() == track.to_dict()
        for a, b in zip(jax.tree.leaves(again), jax.tree.leaves(track), strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-15, atol=0)


def _paper_dict():
    return Track.paper().to_dict()


def _with(mod):
    d = _paper_dict()
    mod(d)
    return d


@pytest.mark.parametrize(
    "mod, match",
    [
        (
            lambda d: d["segment"][2].pop("radius_m"),
            r"segment\[2\] \(arc\): missing required key 'radius_m' \(in m\)",
        ),
        (
            lambda d: d["segment"][0].update(lenght_m=3.0),
            r"segment\[0\] \(straight\): unknown key 'lenght_m'",
        ),
        (lambda d: d.update(radius=1.0), r"track: unknown key 'radius'"),
        (lambda d: d.pop("cant_base_m"), r"missing required key 'cant_base_m' \(in m\)"),
        (
            lambda d: d["segment"][2].update(radius_m="720"),
            r"segment\[2\] \(arc\): 'radius_m' = '720' must be a number in m",
        ),
        (
            lambda d: d["segment"][1].update(length_m=True),
            r"segment\[1\] \(transition\): 'length_m' = True must be a number in m",
        ),
        (
            lambda d: d["segment"][2].update(radius_m=float("nan")),
            r"segment\[2\] \(arc\): 'radius_m' = nan m: must be finite and > 0",
        ),
        (
            lambda d: d["segment"][2].update(radius_m=-720.0),
            r"segment\[2\] \(arc\): 'radius_m' = -720.0 m: must be finite and > 0",
        ),
        (
            lambda d: d["segment"][0].update(length_m=0),
            r"segment\[0\] \(straight\): 'length_m' = 0 m: must be finite and > 0",
        ),
        (
            lambda d: d.update(smoothing_m=-1.0),
            r"track: 'smoothing_m' = -1.0 m: must be finite and >= 0",
        ),
        (
            lambda d: d.update(cant_base_m=0.0),
            r"track: 'cant_base_m' = 0.0 m: must be finite and > 0",
        ),
        (
            lambda d: d["segment"][1].update(kind="spiral"),
            r"segment\[1\]: Transition.kind = 'spiral'",
        ),
        (lambda d: d["segment"][2].update(direction="up"), r"segment\[2\]: Arc.direction = 'up'"),
        (lambda d: d["segment"][1].update(type="spiral"), r"segment\[1\]: 'type' = 'spiral'"),
        (
            lambda d: d["segment"][2].update(cant_m=2.0),
            r"segment\[2\] Arc.cant = 2.0 m: \|cant\| must be < cant_base",
        ),
        (lambda d: d.update(segment=[]), r"'segment' = \[\] must be a non-empty array"),
    ],
)
def test_toml_errors(mod, match):
    with pytest.raises(ValueError, match=match):
        Track.from_dict(_with(mod))


def test_toml_file_errors(tmp_path):
    text = PAPER_TOML.read_text().replace("radius_m = 720.0", "radius_m = nan")
    (tmp_path / "bad.toml").write_text(text)
    with pytest.raises(
        ValueError, match=r"segment\[2\] \(arc\): 'radius_m' = nan m: must be finite and > 0"
    ):
        Track.from_toml(tmp_path / "bad.toml")


@pytest.mark.parametrize(
    "build, match",
    [
        (lambda: Straight(-1.0), r"Straight.length = -1.0 m: must be finite and > 0"),
        (lambda: Transition(float("inf")), r"Transition.length = inf m"),
        (lambda: Transition(10.0, "spiral"), r"Transition.kind = 'spiral'"),
        (lambda: Arc(10.0, 0.0, 0.05), r"Arc.radius = 0.0 m: must be finite and > 0"),
        (lambda: Arc(10.0, 500.0, float("nan")), r"Arc.cant = nan m: must be finite$"),
        (lambda: Arc(10.0, 500.0, 0.05, "up"), r"Arc.direction = 'up'"),
        (lambda: Track.from_segments([]), r"segment list is empty"),
        (lambda: Track.from_segments([Straight(1.0)], cant_base=-1.5), r"Track.cant_base = -1.5 m"),
        (
            lambda: Track.from_segments([Straight(1.0)], smoothing=-2.0),
            r"Track.smoothing = -2.0 m: must be finite and >= 0",
        ),
        (
            lambda: Track.from_segments([Arc(1.0, 100.0, 1.6)], cant_base=1.5),
            r"Arc.cant = 1.6 m: \|cant\| must be < cant_base = 1.5 m",
        ),
        (
            lambda: Track.from_segments([Transition(1.0), Transition(1.0, "bloss")]),
            r"segment\[1\]: a Transition cannot follow",
        ),
    ],
)
def test_construction_errors(build, match):
    with pytest.raises(ValueError, match=match):
        build()


# ------------------------------------------------------- valid transition lengths (issue 11)


def test_cubic_parabola_limit_constant():
    """L_max = (2R/sqrt(5)) int_0^1 sqrt(1 + eta^4/5) d eta: where d kappa/dx = 0 at the end."""
    from jaxtrack.model.track import CP_MAX_LENGTH_PER_RADIUS, cubic_parabola_max_length

    ref = 2 / math.sqrt(5) * quad(lambda e: math.sqrt(1 + e**4 / 5), 0, 1, epsabs=1e-15)[0]
    assert abs(CP_MAX_LENGTH_PER_RADIUS - ref) < 1e-14
    R = 720.0
    L = cubic_parabola_max_length(R)
    X = cp_reference(L, R)
    assert abs(X - 2 * R / math.sqrt(5)) < 1e-8  # the projected length where kappa peaks
    kappa = lambda x: x / (R * X) * (1 + (x * x / (2 * R * X)) ** 2) ** -1.5  # noqa: E731
    assert kappa(X) > kappa(X * (1 - 1e-4)) and kappa(X) > kappa(X * (1 + 1e-4))


@pytest.mark.parametrize("L", [657.0, 2000.0, 5000.0])
def test_too_long_cubic_parabola_is_refused(L):
    """Item 2: beyond L_max the cubic parabola's curvature falls again; refuse, naming the
    segment, its length, the radius and the limit."""
    with pytest.raises(ValueError, match=(
            rf"segment\[1\] Transition \(cubic_parabola\): length = {L:g} m is longer than .*"
            r"R = 720 m: L_max = 656.532 m")):
        Track.from_segments([Straight(30.0), Transition(L), Arc(150.0, 720.0, 0.09)])
    d = Track.paper().to_dict()
    d["segment"][1]["length_m"] = L
    with pytest.raises(ValueError, match=r"segment\[1\].*656.532 m"):
        Track.from_dict(d)
    # between two arcs the radius is that of the curvature change, 1/|k_b - k_a|
    with pytest.raises(ValueError, match=r"R = 1/\|k_b - k_a\| = 187.5 m.*L_max = 170.97"):
        Track.from_segments([Arc(50.0, 500.0, 0.0), Transition(171.0),
                             Arc(50.0, 300.0, 0.0, "right")])


@pytest.mark.parametrize("kind, L", [("cubic_parabola", 0.999 * 656.532), ("clothoid", 5000.0),
                                     ("bloss", 5000.0)])
def test_every_accepted_transition_is_valid(kind, L):
    """Curvature rises monotonically to the arc's, and the heading is its integral."""
    R = 720.0
    track = unsmoothed(Track.from_segments([Straight(30.0), Transition(L, kind),
                                            Arc(100.0, R, 0.09)]))
    s = np.linspace(30.0, 30.0 + L, 4001)
    k = np.asarray(vinputs(track, jnp.asarray(s)).curvature)
    assert np.all(np.diff(k) >= -1e-15 / R)
    assert k[-2] * R > (0.76 if kind == "cubic_parabola" else 0.999)
    h = np.asarray(track.heading(jnp.asarray(s)))
    dh = np.gradient(h, s)
    assert np.max(np.abs(dh - k)[1:-1]) * R < 1e-6


def _numpy_track_class():
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "_numpy_model", Path(__file__).resolve().parents[1] / "benchmarks" / "_numpy_model.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.NumpyTrack


def test_every_track_like_class_satisfies_the_track_protocol():
    """Issue 10 item 3: Track, ConstantTrack and the NumPy port's track are jt.TrackLike, and
    their inputs(s) are the five TrackInputs (the members the model reads), equal where the
    classes describe the same track."""
    track = jt.Track.paper()
    numpy_track = _numpy_track_class()(track)
    const = jt.ConstantTrack(1 / 720.0, 0.05)
    for obj in (track, const, numpy_track):
        assert isinstance(obj, jt.TrackLike), type(obj).__name__
        ti = jt.TrackInputs(*obj.inputs(200.0))  # exactly five fields, in this order
        assert all(np.ndim(q) == 0 and np.isfinite(float(q)) for q in ti)
    assert not isinstance(jt.VehicleParams.paper(), jt.TrackLike)
    for s in (10.0, 55.0, 200.0):  # the port and the original agree (1e-10 1/m, rad)
        np.testing.assert_allclose(np.array(numpy_track.inputs(s), float),
                                   np.array(track.inputs(s), float), rtol=1e-9, atol=1e-12)
    ti = const.inputs(123.0)
    assert (float(ti.curvature), float(ti.cant)) == (1 / 720.0, 0.05)
    assert float(ti.dcurvature_ds) == float(ti.dcant_ds) == float(ti.d2cant_ds2) == 0.0
