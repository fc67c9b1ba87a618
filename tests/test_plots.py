"""The figures' shared context (jaxtrack/plots/context.py): the section-shading rule and the
caption line.

The rule is geometric: a section starts when the body C.G. reaches its first station, at
``t = (s_boundary - s0) / v``. The reference here is the test track's design (10 m straight,
20 m transition, 30 m arc: boundaries at s = 10 m and 30 m, tests/conftest.py), driven at a
constant speed from an offset start; the columns are built from the track's own smoothed
curvature, as the simulation saves it, without a rollout.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtrack as jt
from jaxtrack.plots.context import caption, sections

V, S0 = 12.5, 4.0  # m/s, m
# The test track's sections (tests/conftest.py) and a longer one with the paper's geometry,
# whose 60 m cubic parabola bends its curvature by ~0.2 % (which no boundary may come from).
SHORT = [(0.0, 10.0, "straight"), (10.0, 30.0, "transition"), (30.0, 60.0, "arc")]  # s [m]
LONG = [(0.0, 30.0, "straight"), (30.0, 90.0, "transition"), (90.0, 240.0, "arc")]


def _long_track():
    segments = [jt.Straight(30.0), jt.Transition(60.0), jt.Arc(150.0, 720.0, 0.090, "left")]
    return jt.Track.from_segments(segments, cant_base=1.7196590348367657, smoothing=2.0)


def _columns(track, dt):
    t = np.arange(0.0, (float(track.length) - S0) / V + 1e-9, dt)
    s = S0 + V * t
    inputs = jax.vmap(track.inputs)(jnp.asarray(s))
    return {"t_s": t, "s_m": s, "curvature_1_m": np.asarray(inputs.curvature),
            "cant_rad": np.asarray(inputs.cant)}


def _expected(design):
    return [(max(0.0, (a - S0) / V), (b - S0) / V, kind) for a, b, kind in design]


@pytest.mark.parametrize("dt", [0.01, 0.04])
@pytest.mark.parametrize("which", ["short", "long"])
def test_sections_start_when_the_cg_reaches_the_boundary(short_track_file, dt, which):
    track, design = ((jt.Track.from_toml(short_track_file), SHORT) if which == "short"
                     else (_long_track(), LONG))
    cols = _columns(track, dt)
    expected = _expected(design)
    got = sections(cols, track)
    assert [k for *_, k in got] == [k for *_, k in expected]
    np.testing.assert_allclose([x for a, b, _ in got for x in (a, b)],
                               [x for a, b, _ in expected for x in (a, b)], rtol=0, atol=1e-9)
    # From the curvature column alone: the centre of each smoothed kink, within a sample
    # (the smoothing window, 2 m = 0.16 s here, would shift a threshold rule by half of it).
    inferred = sections(cols)
    assert [k for *_, k in inferred] == [k for *_, k in expected]
    np.testing.assert_allclose([x for a, b, _ in inferred for x in (a, b)],
                               [x for a, b, _ in expected for x in (a, b)], rtol=0, atol=dt)


def test_caption_names_speed_controller_vehicle_and_track(short_track_file):
    track = jt.Track.from_toml(short_track_file)
    cols = _columns(track, 0.01)
    text = caption(cols, track=track, vehicle=jt.VehicleParams.paper())
    assert text == ("v = 12.5 m/s, passive, paper vehicle; track 'short': 10 m straight, 20 m "
                    "cubic parabola, 30 m arc R = 720 m with 90 mm cant (left)")
    stiff = jt.VehicleParams.paper().replace(F_p=2500.0)
    assert "paper vehicle except F_p = 2500 N" in caption(cols, vehicle=stiff)
    # without the track: the arc read from the columns
    assert caption(cols, controller="lqr").endswith("lqr; curve R = 720 m, cant 3 deg")
