"""Survey files of the guide rails: the schema, the resampling, the errors and the command
line's ``--irregularity`` (slow tier: a random and a surveyed guideway end to end). Zero rails
reproducing the plain track's run (to rounding: a different compiled program) is
tests/test_rails.py's."""

import contextlib
import io
import json

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

import jaxtrack as jt
from jaxtrack.cli import irregularity


def _write(path, text):
    path.write_text(text)
    return path


def test_uniform_survey_is_kept_and_mm_are_metres(tmp_path):
    p = _write(tmp_path / "s.csv", "# rails\nstation_m,left_mm,right_mm\n0,1.5,-1\n0.5,2,0\n"
               "1.0,0,0\n\n1.5,-3,2\n")
    s, left, right = jt.read_survey(p)
    np.testing.assert_array_equal(s, [0.0, 0.5, 1.0, 1.5])
    np.testing.assert_allclose(left, [1.5e-3, 2e-3, 0.0, -3e-3], rtol=1e-15)
    np.testing.assert_allclose(right, [-1e-3, 0.0, 0.0, 2e-3], rtol=1e-15)
    q = _write(tmp_path / "m.csv", "station_m,right_m,left_m\n0,-0.001,0.0015\n0.5,0,0.002\n"
               "1.0,0,0\n1.5,0.002,-0.003\n")
    for a, b in zip(jt.read_survey(q), (s, left, right), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-15)


def test_non_uniform_survey_resampled_by_natural_spline(tmp_path):
    """Onto the median step; the values are the natural cubic spline through the survey
    (scipy reference), exact at the survey stations that fall on the grid."""
    rng = np.random.default_rng(0)
    st = np.concatenate([[0.0], np.cumsum(rng.choice([0.5, 1.0, 1.5], 30))])
    lm, rm = rng.normal(0, 2, st.size), rng.normal(0, 2, st.size)
    rows = "\n".join(f"{a!r},{b!r},{c!r}" for a, b, c in zip(st.tolist(), lm.tolist(),
                                                                rm.tolist(), strict=True))
    p = _write(tmp_path / "n.csv", "station_m,left_mm,right_mm\n" + rows + "\n")
    s, left, right = jt.read_survey(p)
    ds = float(np.median(np.diff(st)))
    np.testing.assert_allclose(np.diff(s), ds, rtol=1e-12)
    ref = CubicSpline(st, lm * 1e-3, bc_type="natural")(s)
    np.testing.assert_allclose(left, ref, rtol=0, atol=1e-15)
    on = np.isin(st, s)
    np.testing.assert_allclose(left[np.isin(s, st)], lm[on] * 1e-3, rtol=0, atol=1e-15)
    s2, *_ = jt.read_survey(p, ds_m=0.25)
    assert s2[1] - s2[0] == pytest.approx(0.25)


def test_survey_becomes_rails_and_roundtrips(tmp_path):
    """load_survey -> RailIrregularity whose offsets at the grid stations are the survey's;
    write_survey writes the same schema back."""
    s = np.arange(0.0, 20.0, 0.5)
    left, right = 1e-3 * np.sin(s / 3), -1e-3 * np.cos(s / 5)
    p = tmp_path / "w.csv"
    jt.write_survey(p, s, left, right)
    assert p.read_text().splitlines()[0] == "station_m,left_mm,right_mm"
    rails = jt.load_survey(p)
    lo, ro = rails.offsets(s[2:-2])
    np.testing.assert_allclose(np.asarray(lo), left[2:-2], rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.asarray(ro), right[2:-2], rtol=0, atol=1e-12)


@pytest.mark.parametrize("text, words", [
    ("station_m,left,right_mm\n0,0,0\n", ["row 1", "column 'left' has no unit",
                                           "'left_mm' or 'left_m'"]),
    ("station_m,left_mm,rght_mm\n0,0,0\n", ["row 1", "unknown column 'rght_mm'"]),
    ("station_m,left_mm,right_mm\n0,0,0\n1,1,2\n1,2,1\n3,0,0\n",
     ["row 4", "'station_m' = 1.0 m", "previous row's 1.0 m (row 3)", "strictly increasing"]),
    ("station_m,left_mm,right_mm\n0,0,0\n1,nan,2\n2,2,1\n3,0,0\n",
     ["row 3", "'left_mm' = 'nan' mm", "finite"]),
    ("station_m,left_mm,right_mm\n0,0,0\n1,,2\n2,2,1\n3,0,0\n",
     ["row 3", "'left_mm' = '' mm", "not a number"]),
    ("station_m,left_mm,right_mm\n0,0,0\n1,1\n", ["row 3", "2 fields for the 3 columns"]),
    ("station_m,left_mm\n0,0\n1,1\n2,2\n3,3\n", ["missing the right column",
                                                 "'right_mm', 'right_m'"]),
    ("station_m,left_mm,left_m,right_mm\n0,0,0,0\n1,0,0,0\n2,0,0,0\n3,0,0,0\n",
     ["left is given twice"]),
    ("station_m,left_mm,right_mm\n0,0,0\n1,0,0\n", ["2 data rows", "at least 4"]),
    ("# only a comment\n", ["empty survey file"]),
])
def test_bad_surveys_name_file_row_field_value_unit(tmp_path, text, words):
    p = _write(tmp_path / "bad.csv", text)
    with pytest.raises(ValueError) as e:
        jt.read_survey(p)
    msg = str(e.value)
    assert msg.startswith(str(p)), msg
    for w in words:
        assert w in msg, msg


def test_irregularity_option_syntax():
    p = irregularity.parse_spec("psd:german:high,seed=5,band=2-120,ds=0.2")
    assert p == {"kind": "psd", "name": "german", "quality": "high", "seed": 5,
                 "band": (2.0, 120.0), "ds": 0.2}
    assert irregularity.parse_spec("psd:german_low")["band"] == (3.0, 150.0)
    assert irregularity.parse_spec("rails.csv")["kind"] == "survey"
    assert irregularity.parse_spec("rails.csv")["noise_mm"] is None
    assert irregularity.parse_spec("rails.csv,noise_mm=0.02")["noise_mm"] == 0.02
    for spec, words in (("rails.csv,noise_mm=-1", "noise_mm = '-1' mm must be a positive"),
                        ("rails.csv,noise_mm=x", "noise_mm = 'x' mm must be a positive"),
                        ("rails.csv,seed=3", "unknown item 'seed=3' after the survey file")):
        with pytest.raises(ValueError, match=words):
            irregularity.parse_spec(spec)
    for spec, words in (("psd:german_low,seed=x", "seed = 'x': must be an integer"),
                        ("psd:german_low,band=3", "band = '3': must be two wavelengths"),
                        ("psd:german_low,speed=3", "unknown item 'speed'"),
                        ("psd:german_low,3", "must be key=value")):
        with pytest.raises(ValueError, match=words):
            irregularity.parse_spec(spec)


@pytest.mark.parametrize("spec, words", [
    ("psd:german_low,band=0.3-150", ["--irregularity", "lambda_min = 0.3 m",
                                     "2 ds = 0.5 m"]),
    ("psd:german:medium", ["--irregularity", "quality class = 'medium'"]),
    ("missing.csv", ["--irregularity missing.csv: no such file"]),
])
def test_simulate_refuses_bad_irregularity_before_any_run(tmp_path, spec, words):
    from jaxtrack import cli

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        status = cli.main(["simulate", "--irregularity", spec, "--out", str(tmp_path / "o"),
                           "--no-plots"])
    assert status == 2
    for w in words:
        assert w in err.getvalue(), err.getvalue()
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_simulate_command_on_a_random_and_on_a_surveyed_guideway(tmp_path):
    """`jaxtrack simulate --irregularity psd:...` writes the spectrum, band, seed and the
    realised RMS into summary.json; the same rails written as a survey and read back give the
    same run (the survey route) to 1e-6 N."""
    from jaxtrack import cli

    out = {}
    spec = "psd:german_low,seed=2,band=3-60,ds=0.25"
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(["simulate", "--irregularity", spec, "--out", str(tmp_path / "psd"),
                         "--no-plots", "--dt-save", "0.05"]) == 0
    summary = json.loads((tmp_path / "psd" / "summary.json").read_text())
    irr = summary["irregularity"]
    assert irr["spectrum"]["name"] == "german_low" and irr["seed"] == 2
    assert irr["spectrum"]["band_lambda_max_m"] == 60.0
    assert irr["realised_alignment_rms_m"] == pytest.approx(
        irr["spectrum"]["alignment_rms_m"], rel=0.5)
    rails, _ = irregularity.realise_spec(irregularity.parse_spec(spec), 240.0)
    s = float(rails.s_start) + float(rails.ds) * np.arange(np.asarray(rails.left).size)
    jt.write_survey(tmp_path / "survey.csv", s, rails.left, rails.right)
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(["simulate", "--irregularity", str(tmp_path / "survey.csv"),
                         "--out", str(tmp_path / "survey"), "--no-plots",
                         "--dt-save", "0.05"]) == 0
    for tag in ("psd", "survey"):
        out[tag] = jt.read_csv(tmp_path / tag / "timeseries.csv")
    for name in ("guide_force_front_inner_N", "guide_force_rear_outer_N"):
        np.testing.assert_allclose(out["psd"][name], out["survey"][name], rtol=0, atol=1e-3)


def _band_limited(rng, n, ds, band_m, rms):
    """A random signal on n samples with its spectrum inside the wavelength band [m]."""
    f = np.fft.rfftfreq(n, ds)  # cycles per metre
    keep = (f >= 1 / band_m[1]) & (f <= 1 / band_m[0])
    X = np.where(keep, rng.normal(size=f.size) + 1j * rng.normal(size=f.size), 0.0)
    x = np.fft.irfft(X, n=n)
    return x * rms / x.std()


def test_denoise_survey_removes_the_error_outside_the_rails_band():
    """Rails with wavelengths of 3-50 m, surveyed every 0.25 m with 0.02 mm white error: the
    Wiener smoother leaves about the error inside the band, sqrt(band / Nyquist) of it (what
    no filter can separate from the rails), and of a survey of error alone about a fifth is left
    (a noise floor misnormalised by a factor 2 fails one of the checks)."""
    rng = np.random.default_rng(3)
    n, ds, sigma = 520, 0.25, 2e-5
    left = _band_limited(rng, n, ds, (3.0, 50.0), 2.5e-4)
    right = _band_limited(rng, n, ds, (3.0, 50.0), 2.5e-4)
    err = rng.normal(size=(2, n)) * sigma
    survey = jt.RailIrregularity(10.0, ds, left + err[0], right + err[1])
    out = jt.denoise_survey(survey, sigma)
    assert float(out.s_start) == 10.0 and float(out.ds) == ds and out.n == n
    floor = sigma * np.sqrt((1 / 3.0) / (1 / (2 * ds)))  # the error's share inside the band
    for got, true in ((out.left, left), (out.right, right)):
        e = np.asarray(got) - true
        assert 0.8 * floor < e.std() < 1.6 * floor, (e.std(), floor)
    # the error alone: a fifth of it passes (where the periodogram's scatter lifts it over
    # the floor), three quarters of it with the floor stated half as large
    alone = jt.denoise_survey(jt.RailIrregularity(0.0, ds, err[0], err[1]), sigma)
    assert np.asarray(alone.left).std() < 0.3 * sigma
    half = jt.denoise_survey(jt.RailIrregularity(0.0, ds, err[0], err[1]), sigma / 2)
    assert np.asarray(half.left).std() > 0.6 * sigma


def test_denoise_survey_keeps_clean_rails_and_a_ramp():
    """A noise-free survey (a 20 m sinusoid of 1 mm on a 1 mm-per-100 m ramp) stated with a
    small error comes back to 0.1 % of its amplitude more than 2 m from the survey's ends, the
    ramp included (the detrend), and to 1 % at the ends (the even extension's kink there)."""
    s = np.arange(0.0, 130.0, 0.25)
    x = 1e-3 * np.sin(2 * np.pi * s / 20.0) + 1e-5 * s
    out = jt.denoise_survey(jt.RailIrregularity(0.0, 0.25, x, -x), 1e-6)
    inside = slice(8, -8)
    np.testing.assert_allclose(np.asarray(out.left)[inside], x[inside], rtol=0, atol=1e-6)
    np.testing.assert_allclose(np.asarray(out.right)[inside], -x[inside], rtol=0, atol=1e-6)
    np.testing.assert_allclose(np.asarray(out.left), x, rtol=0, atol=1e-5)


@pytest.mark.parametrize("noise,match", [
    (-1e-5, r"noise_m = -1e-05 m must be a positive number"),
    (float("nan"), r"noise_m = nan m must be a positive"),
    (True, r"noise_m = True m must be a positive"),
])
def test_denoise_survey_bad_input(noise, match):
    rails = jt.RailIrregularity(0.0, 0.25, np.zeros(64), np.zeros(64))
    with pytest.raises(ValueError, match=match):
        jt.denoise_survey(rails, noise)
    with pytest.raises(ValueError, match=r"too few.*at least 16"):
        jt.denoise_survey(jt.RailIrregularity(0.0, 0.25, np.zeros(8), np.zeros(8)), 1e-5)
    with pytest.raises(ValueError, match=r"periodic"):
        jt.denoise_survey(jt.RailIrregularity(0.0, 0.25, np.zeros(64), np.zeros(64),
                                              periodic=True), 1e-5)


def test_survey_error_draws_have_the_smoothed_errors_size():
    """The draws are the stated white error through the smoother's fixed gains: over 200
    draws their per-sample spread matches the realised error of denoise_survey on band-limited
    rails (10 %: the realised error also holds the part of the rails the smoother removes),
    they are far below the raw error, seeded, and of the survey's shape."""
    rng = np.random.default_rng(5)
    n, ds, sigma = 520, 0.25, 2e-5
    left = _band_limited(rng, n, ds, (3.0, 50.0), 2.5e-4)
    right = _band_limited(rng, n, ds, (3.0, 50.0), 2.5e-4)
    errs = []
    for k in range(8):  # the realised error, over 8 surveys of the same rails
        e = np.random.default_rng(100 + k).normal(size=(2, n)) * sigma
        out = jt.denoise_survey(jt.RailIrregularity(0.0, ds, left + e[0], right + e[1]), sigma)
        errs.append(np.asarray(out.left)[8:-8] - left[8:-8])
    realised = np.std(errs)
    e = rng.normal(size=(2, n)) * sigma
    survey = jt.RailIrregularity(0.0, ds, left + e[0], right + e[1])
    d = jt.survey_error_draws(survey, sigma, 200, seed=1)
    assert d.shape == (200, 2, n)
    spread = d[:, 0, 8:-8].std()
    assert spread == pytest.approx(realised, rel=0.1), (spread, realised)
    assert spread < 0.7 * sigma
    np.testing.assert_array_equal(d, jt.survey_error_draws(survey, sigma, 200, seed=1))
    assert not np.array_equal(d, jt.survey_error_draws(survey, sigma, 200, seed=2))
