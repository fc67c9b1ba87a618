r"""Rail irregularities: where the two guide rails are, as built, against the design alignment.

The guiding tires of unit i run on their own side's guide rail (units 0 and 2 on the left rail,
1 and 3 on the right). A :class:`RailIrregularity` gives the lateral displacement of the left
and the right rail from the design alignment as functions of the station, positive to the left
(the model's y axis): alignment ``(left + right) / 2``, gauge widening ``left - right``. Each
guiding tire reads its rail at its own station (``model/dynamics.py``, :func:`track_sample`),
so the filtering of the wheelbase and of the beam length comes out of the model, not a formula.

A :class:`Guideway` pairs any track-like design or measured alignment with the rails; it is
what ``simulate``, ``sweep`` and the rollout take in place of a plain track. :func:`realise`
makes a reproducible random pair of rails from one-sided spatial PSDs of alignment and gauge
(a pure function of a ``jax.random`` key: vmap it over keys for a Monte Carlo).

Interpolation (docs/model.md, "Rail irregularities"): the samples on the uniform grid are
interpolated by a cubic B-spline (C2; the interpolation conditions solved once, at
construction, by a tridiagonal solve that is differentiable in the samples). Beyond the grid
the rails are zero: the samples are padded with zeros, so the spline returns to zero within
two grid steps of each end; make a realisation or a survey longer than the run plus the
vehicle's length.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

#: Samples padded at each end of the grid: zeros (the spline's support is 4 steps wide), or,
#: for periodic rails, the wrapped samples (the end conditions' influence decays by
#: 2 - sqrt(3) = 0.27 per sample: 0.27^12 = 1.4e-7 at the grid's ends).
_PAD = 3
_PAD_PERIODIC = 12


@functools.partial(jax.jit, static_argnames="periodic")
def _bspline_coefficients(f, periodic=False):
    """Coefficients ``c`` of the uniform cubic B-spline through the samples ``f`` (padded with
    ``_PAD`` zeros each side, or ``_PAD_PERIODIC`` wrapped samples):
    ``(c[k-1] + 4 c[k] + c[k+1]) / 6 = f[k]``, zero beyond."""
    f = jnp.pad(f, _PAD_PERIODIC, mode="wrap") if periodic else jnp.pad(f, (_PAD, _PAD))
    n = f.shape[0]
    lower = jnp.full((n,), 1.0 / 6.0).at[0].set(0.0)
    diag = jnp.full((n,), 4.0 / 6.0)
    upper = jnp.full((n,), 1.0 / 6.0).at[-1].set(0.0)
    return jax.lax.linalg.tridiagonal_solve(lower, diag, upper, f[:, None])[:, 0]


def _bspline_eval(c, u):
    """Value of the uniform cubic B-spline with coefficients ``c`` (node k at u = k) at ``u``;
    zero where every basis function that would be needed lies beyond ``c``."""
    i = jnp.floor(u)
    t = u - i
    i = i.astype(int)
    w = jnp.stack([(1 - t) ** 3, 3 * t**3 - 6 * t**2 + 4, -3 * t**3 + 3 * t**2 + 3 * t + 1,
                   t**3], axis=-1) / 6.0
    idx = i[..., None] + jnp.arange(-1, 3)
    inside = (idx >= 0) & (idx < c.shape[0])
    coef = jnp.where(inside, c[jnp.clip(idx, 0, c.shape[0] - 1)], 0.0)
    return jnp.sum(w * coef, axis=-1)


@functools.partial(jax.jit, static_argnames="periodic")
def _offsets(left_coef, right_coef, s_start, ds, s, periodic):
    """``(left, right)`` at stations ``s`` of the splines with these coefficients (one compiled
    program per shape: an eager call would otherwise compile each of its operations alone)."""
    u = (s - s_start) / ds
    if periodic:
        u = jnp.mod(u, left_coef.shape[0] - 2 * _PAD_PERIODIC) + _PAD_PERIODIC
    else:
        u = u + _PAD
    return _bspline_eval(left_coef, u), _bspline_eval(right_coef, u)


class RailIrregularity(eqx.Module):
    """Lateral displacement of the left and the right guide rail from the design alignment.

    Samples on a uniform station grid ``s_start + k ds``, k = 0 .. N-1, interpolated by a C2
    cubic B-spline (differentiable in the samples and the station), zero beyond the grid; or,
    with ``periodic=True`` (what :func:`realise` makes), repeated with the period ``N ds``.

    Rails that end inside a run are a problem: the spline falls to zero within two grid steps,
    faster than the integrator's grid resolves (its error estimate misses it).
    :func:`jaxtrack.simulate` and :func:`jaxtrack.sweep` refuse a non-periodic
    :class:`Guideway` whose rails do not cover every station the guiding tires read.

    Attributes:
        s_start: station of the first sample [m].
        ds: grid step [m].
        left: displacement of the left rail at the samples, + to the left [m], (N,).
        right: displacement of the right rail at the samples, + to the left [m], (N,).
        left_coef, right_coef: their spline coefficients (derived at construction) [m].
        periodic: the samples repeat with the period ``N ds`` (static).
    """

    s_start: Any
    ds: Any
    left: Any
    right: Any
    left_coef: Any
    right_coef: Any
    periodic: bool = eqx.field(static=True, default=False)

    def __init__(self, s_start, ds, left, right, periodic: bool = False):
        self.s_start = jnp.asarray(s_start, float)
        self.ds = jnp.asarray(ds, float)
        self.left = jnp.asarray(left, float)
        self.right = jnp.asarray(right, float)
        if self.left.ndim != 1 or self.left.shape != self.right.shape:
            raise ValueError(f"RailIrregularity: left and right must be 1-D arrays of the same "
                             f"length, got shapes {self.left.shape} and {self.right.shape}")
        if self.left.shape[0] < 2:
            raise ValueError(f"RailIrregularity: at least 2 samples are needed, got "
                             f"{self.left.shape[0]}")
        concrete = not any(isinstance(x, jax.core.Tracer) for x in (self.ds, self.s_start))
        if concrete and not (float(self.ds) > 0 and math.isfinite(float(self.ds))):
            raise ValueError(f"RailIrregularity: ds = {float(self.ds)} m must be positive and "
                             "finite")
        self.periodic = bool(periodic)
        self.left_coef = _bspline_coefficients(self.left, self.periodic)
        self.right_coef = _bspline_coefficients(self.right, self.periodic)

    @property
    def n(self) -> int:
        """Number of samples."""
        return self.left.shape[0]

    @property
    def stations(self):
        """Stations of the samples [m], (N,)."""
        return self.s_start + self.ds * jnp.arange(self.n)

    @property
    def s_end(self):
        """Station of the last sample [m]."""
        return self.s_start + self.ds * (self.n - 1)

    @property
    def period(self):
        """The period ``N ds`` of periodic rails [m]."""
        return self.ds * self.n

    def covers(self, s_min: float, s_max: float) -> bool:
        """Whether the rails are defined on ``[s_min, s_max]`` [m] (always, when periodic)."""
        return self.periodic or (float(self.s_start) <= s_min and s_max <= float(self.s_end))

    def offsets(self, s):
        """``(left, right)`` rail displacements [m] at stations ``s`` [m] (any shape)."""
        return _offsets(self.left_coef, self.right_coef, self.s_start, self.ds,
                        jnp.asarray(s, float), self.periodic)

    def alignment(self, s):
        """Mean lateral displacement of the two rails ``(left + right) / 2`` [m]."""
        left, right = self.offsets(s)
        return 0.5 * (left + right)

    def gauge(self, s):
        """Gauge widening ``left - right`` [m] (positive: the rails further apart)."""
        left, right = self.offsets(s)
        return left - right

    @classmethod
    def zero(cls, length_m: float = 1.0, ds_m: float = 1.0) -> RailIrregularity:
        """Rails exactly on the design alignment (the model's results are those of the plain
        track to rounding)."""
        n = max(2, int(round(length_m / ds_m)) + 1)
        return cls(0.0, ds_m, jnp.zeros(n), jnp.zeros(n))

    @classmethod
    def from_arrays(cls, stations_m, left_m, right_m) -> RailIrregularity:
        """Rails from samples at uniformly spaced, increasing stations [m] and the left and
        right displacements there [m] (+ left)."""
        s = np.asarray(stations_m, float)
        left, right = np.asarray(left_m, float), np.asarray(right_m, float)
        for name, a, unit in (("stations_m", s, "m"), ("left_m", left, "m"),
                              ("right_m", right, "m")):
            if a.ndim != 1:
                raise ValueError(f"RailIrregularity.from_arrays: {name} must be 1-D, got shape "
                                 f"{a.shape}")
            bad = np.flatnonzero(~np.isfinite(a))
            if bad.size:
                raise ValueError(f"RailIrregularity.from_arrays: {name}[{bad[0]}] = "
                                 f"{a[bad[0]]} {unit} is not finite")
        if not (s.shape == left.shape == right.shape):
            raise ValueError(f"RailIrregularity.from_arrays: stations_m, left_m and right_m "
                             f"must have the same length, got {s.size}, {left.size}, "
                             f"{right.size}")
        if s.size < 2:
            raise ValueError(f"RailIrregularity.from_arrays: at least 2 stations are needed, "
                             f"got {s.size}")
        steps = np.diff(s)
        k = int(np.argmin(steps))
        if steps[k] <= 0:
            raise ValueError(f"RailIrregularity.from_arrays: stations_m must increase; "
                             f"stations_m[{k + 1}] = {s[k + 1]} m follows {s[k]} m")
        ds = (s[-1] - s[0]) / (s.size - 1)
        j = int(np.argmax(np.abs(steps - ds)))
        if abs(steps[j] - ds) > 1e-6 * ds:
            raise ValueError(f"RailIrregularity.from_arrays: stations_m must be uniformly "
                             f"spaced (step {ds} m); stations_m[{j + 1}] - stations_m[{j}] = "
                             f"{steps[j]} m (resample a survey first)")
        return cls(s[0], ds, left, right)

    @classmethod
    def sinusoid(cls, wavelength_m: float, left_amplitude_m: float, right_amplitude_m: float,
                 length_m: float, ds_m: float, phase_rad: float = 0.0) -> RailIrregularity:
        """Rails ``a sin(2 pi s / lambda + phase)`` on ``[0, length_m]`` (a sinusoidal
        alignment when the two amplitudes are equal, a pure gauge variation when opposite)."""
        for name, v in (("wavelength_m", wavelength_m), ("length_m", length_m),
                        ("ds_m", ds_m)):
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"RailIrregularity.sinusoid: {name} = {v} m must be positive "
                                 "and finite")
        if wavelength_m < 4 * ds_m:
            raise ValueError(f"RailIrregularity.sinusoid: wavelength_m = {wavelength_m} m is "
                             f"under 4 grid steps (ds_m = {ds_m} m): not resolved")
        n = int(round(length_m / ds_m)) + 1
        s = np.arange(n) * ds_m
        shape = np.sin(2 * np.pi * s / wavelength_m + phase_rad)
        return cls(0.0, ds_m, left_amplitude_m * shape, right_amplitude_m * shape)


def _even_spectrum(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(rfft, trend)``: the samples' linear trend, and the rfft of the rest evenly extended
    (no jump where the FFT wraps)."""
    k = np.arange(x.size)
    trend = np.polyval(np.polyfit(k, x, 1), k)
    r = x - trend
    return np.fft.rfft(np.concatenate([r, r[::-1]])), trend


def _smooth(x: np.ndarray, gain: np.ndarray) -> np.ndarray:
    """The linear smoother of :func:`denoise_survey` with its gains fixed: the linear trend
    kept, the rest filtered by ``gain`` over the evenly extended record's rfft bins."""
    X, trend = _even_spectrum(x)
    return np.fft.irfft(gain * X, n=2 * x.size)[:x.size] + trend


def _wiener_gain(x: np.ndarray, noise_m: float, half_width: int) -> np.ndarray:
    """One rail's Wiener gains (over the evenly extended record's rfft bins)."""
    P = np.abs(_even_spectrum(x)[0]) ** 2
    # the periodogram averaged over 2 half_width + 1 neighbouring bins (Daniell), its ends
    # reflected; white error of variance sigma^2 has E|X_k|^2 = 2 n sigma^2 here
    pad = np.concatenate([P[half_width:0:-1], P, P[-2:-half_width - 2:-1]])
    Ps = np.convolve(pad, np.ones(2 * half_width + 1) / (2 * half_width + 1), mode="valid")
    gain = np.clip(1.0 - 2 * x.size * noise_m**2 / np.maximum(Ps, 1e-300), 0.0, 1.0)
    gain[0] = 1.0  # the mean (zero after the detrend) is kept
    return gain


def _survey_gains(rails, noise_m, half_width):
    if not (isinstance(noise_m, int | float) and not isinstance(noise_m, bool)
            and math.isfinite(noise_m) and noise_m > 0):
        raise ValueError(f"denoise_survey: noise_m = {noise_m!r} m must be a positive number "
                         "(the survey error's standard deviation per sample)")
    if rails.periodic:
        raise ValueError("denoise_survey: the rails are periodic (a realisation), not a survey")
    n = rails.n
    if n < 16:
        raise ValueError(f"denoise_survey: {n} samples are too few to estimate the survey's "
                         "spectrum (at least 16)")
    hw = max(2, n // 100) if half_width is None else int(half_width)
    if hw < 1:
        raise ValueError(f"denoise_survey: half_width = {half_width} bins must be >= 1")
    return tuple(_wiener_gain(np.asarray(x, float), float(noise_m), hw)
                 for x in (rails.left, rails.right))


def denoise_survey(rails: RailIrregularity, noise_m: float, *,
                   half_width: int | None = None) -> RailIrregularity:
    r"""A surveyed pair of rails with the survey's white error filtered out (a Wiener smoother).

    A survey is the rails plus the instrument's error, here white of the stated standard
    deviation ``noise_m`` at each sample. Fed to the model as it is, that error is an input
    the real vehicle never saw, at every wavelength down to two samples, where the rails
    themselves have almost nothing; the output-error fit then explains its response with
    wrong parameters (errors in variables: the guide damping is biased low,
    docs/identification.md, section 7). The smoother returns the conditional mean of the rails
    given the survey for a Gaussian stationary rail: in the frequency domain
    ``H = S_r / (S_r + S_n)``, with the survey's spectrum ``S_r + S_n`` estimated from the
    survey itself (its periodogram, linear trend removed, evenly extended, averaged over
    ``2 half_width + 1`` bins) and the error's flat ``S_n`` from ``noise_m``:
    ``H = max(0, 1 - S_n / S_survey)``, zero phase. What it leaves of the rails' error is
    uncorrelated with what it returns (the orthogonality of the conditional mean), so for a
    response linear in the rails, the model's output on the smoothed rails is the expected
    output given the survey: the residual left is the response to the smoother's error, which
    is coloured but does not bias the fit (the HAC errors account for its colour). Within
    about 2 m of the survey's ends the even extension's kink costs accuracy (there the smoothed
    rails are about as far from the true ones as the survey): survey beyond the run.

    Args:
        rails: the survey (not periodic).
        noise_m: the survey error's standard deviation per sample [m] (> 0).
        half_width: periodogram bins averaged on each side (default: 1 % of the samples,
            at least 2).

    Returns:
        The smoothed rails on the same grid.
    """
    gl, gr = _survey_gains(rails, noise_m, half_width)
    return RailIrregularity(rails.s_start, rails.ds, _smooth(np.asarray(rails.left, float), gl),
                            _smooth(np.asarray(rails.right, float), gr))


def survey_error_draws(rails: RailIrregularity, noise_m: float, n_draws: int, seed: int = 0,
                       *, half_width: int | None = None) -> np.ndarray:
    """Draws of what the survey's error leaves in :func:`denoise_survey`'s rails: white error
    of ``noise_m`` [m] per sample through the same (linear, its gains fixed by ``rails``)
    smoother. The smoothed rails' error is this plus the part of the rails the smoother
    removes, small where the survey is well above its error. For propagating the survey's
    error to what is computed from the rails (``tuning.fit``'s input-error covariance).

    Returns:
        (n_draws, 2, N) [m]: left and right rail of each draw.
    """
    gl, gr = _survey_gains(rails, noise_m, half_width)
    rng = np.random.default_rng(seed)
    e = rng.normal(size=(int(n_draws), 2, rails.n)) * float(noise_m)
    return np.stack([np.stack([_smooth(d[0], gl), _smooth(d[1], gr)]) for d in e])


def realise(spectra, key, length_m: float, ds_m: float, band) -> RailIrregularity:
    r"""A random pair of rails from one-sided spatial PSDs of alignment and gauge.

    ``spectra`` has ``alignment(Omega)`` and ``gauge(Omega)``: one-sided PSDs in the spatial
    angular frequency ``Omega`` [rad/m], in [m^2/(rad/m)] (variance ``= int_0^inf S dOmega``);
    either may be None (zero). Each is realised as a sum of harmonics on the grid
    ``Omega_k = 2 pi k / L`` (``L = N ds``) inside the wavelength band
    ``band = (lambda_min, lambda_max)`` [m], amplitudes ``sqrt(2 S(Omega_k) dOmega)`` and
    phases uniform from ``key`` (one FFT); the rails are periodic with period ``L`` (a
    ``periodic`` :class:`RailIrregularity`: every station of a run reads them).
    ``left = alignment + gauge / 2``, ``right = alignment - gauge / 2``, with alignment and gauge
    independent. Pure and jittable in ``key`` (vmap over keys for a Monte Carlo);
    ``length_m``, ``ds_m`` and ``band`` are static (they fix the grid).
    """
    lam_min, lam_max = (float(b) for b in band)
    if not (ds_m > 0 and math.isfinite(ds_m)):
        raise ValueError(f"realise: ds_m = {ds_m} m must be positive and finite")
    if not (length_m > 0 and math.isfinite(length_m)):
        raise ValueError(f"realise: length_m = {length_m} m must be positive and finite")
    if not 0 < lam_min < lam_max:
        raise ValueError(f"realise: band = ({lam_min}, {lam_max}) m must satisfy "
                         "0 < lambda_min < lambda_max")
    if lam_min < 2 * ds_m:
        raise ValueError(f"realise: band lambda_min = {lam_min} m is shorter than twice the "
                         f"station step ds_m = {ds_m} m (the grid's Nyquist wavelength)")
    if lam_max > length_m:
        raise ValueError(f"realise: band lambda_max = {lam_max} m exceeds length_m = "
                         f"{length_m} m (the longest wavelength the realisation holds)")
    n = int(round(length_m / ds_m))
    n += n % 2
    # A RailSpectrum (an equinox Module: its arrays traced, the rest static) is compiled once
    # per spectrum type and grid; any other object with the two methods runs op by op (as a
    # static argument it would compile again for every new instance, keyed on its identity).
    samples = _realised_samples if isinstance(spectra, eqx.Module) else _realised_samples_eager
    left, right = samples(spectra, key, n, float(ds_m), lam_min, lam_max)
    return RailIrregularity(0.0, ds_m, left, right, periodic=True)


def _realised_samples_eager(spectra, key, n, ds_m, lam_min, lam_max):
    """The left and right samples of :func:`realise` (its grid: n, ds_m and the band)."""
    L = n * ds_m
    k = np.arange(n // 2 + 1)
    omega = 2 * np.pi * k / L
    in_band = (omega >= 2 * np.pi / lam_max) & (omega <= 2 * np.pi / lam_min) & (k < n // 2)
    d_omega = 2 * np.pi / L

    def one(psd, key):
        if psd is None:
            return jnp.zeros(n)
        S = jnp.where(in_band, psd(jnp.where(in_band, omega, 1.0)), 0.0)
        amp = jnp.sqrt(2 * S * d_omega)
        theta = jax.random.uniform(key, (k.size,), maxval=2 * np.pi)
        return jnp.fft.irfft(0.5 * n * amp * jnp.exp(1j * theta), n)

    ka, kg = jax.random.split(key)
    a = one(getattr(spectra, "alignment", None), ka)
    g = one(getattr(spectra, "gauge", None), kg)
    return a + 0.5 * g, a - 0.5 * g


_realised_samples = eqx.filter_jit(_realised_samples_eager)


class Guideway(eqx.Module):
    """A track (design or measured alignment: anything with ``inputs(s)`` and ``length``) with
    its two rails as built (:class:`RailIrregularity`).

    Satisfies :class:`~jaxtrack.TrackLike`; the model reads ``rail_irregularity`` at every
    guiding tire's own station (``model/dynamics.py``, :func:`track_sample`).
    """

    track: Any
    rails: RailIrregularity

    def __init__(self, track, rails: RailIrregularity):
        if not hasattr(track, "inputs"):
            raise TypeError(f"Guideway: track must be track-like (inputs(s)), got "
                            f"{type(track).__name__}")
        if not isinstance(rails, RailIrregularity):
            raise TypeError(f"Guideway: rails must be a jaxtrack.RailIrregularity, got "
                            f"{type(rails).__name__}")
        self.track = track
        self.rails = rails

    def inputs(self, s):
        return self.track.inputs(s)

    @property
    def length(self):
        return self.track.length

    @property
    def name(self) -> str:
        return getattr(self.track, "name", "track") + " (irregular rails)"

    def breaks(self):
        if hasattr(self.track, "breaks"):
            return self.track.breaks()
        return jnp.zeros((0,), float)

    def rail_irregularity(self, s):
        """``(left, right)`` rail displacements [m] (+ left) at stations ``s`` [m]."""
        return self.rails.offsets(s)

    def check_covers(self, func: str, s_min: float, s_max: float) -> None:
        """Raise ``ValueError`` unless the rails cover the stations ``[s_min, s_max]`` [m] that
        a run's guiding tires read."""
        if not self.rails.covers(s_min, s_max):
            raise ValueError(
                f"{func}: the rails cover stations {float(self.rails.s_start):.6g} m to "
                f"{float(self.rails.s_end):.6g} m, but the guiding tires read {s_min:.6g} m to "
                f"{s_max:.6g} m (C.G. range +- l_x + l_g); beyond their grid the rails fall to "
                "zero faster than the integrator resolves: give rails over the whole run")


#: The public name of :func:`realise` (``jt.realise_rails``).
realise_rails = realise

__all__ = ["RailIrregularity", "Guideway", "realise", "realise_rails", "denoise_survey",
           "survey_error_draws"]
