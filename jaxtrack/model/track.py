"""Design alignment of the guideway: straights, transitions and circular arcs.

Everything that is a function of the distance `s` along the track is pure JAX: differentiable in
`s` and in the numeric leaves, and jit/vmap friendly (the number and kinds of segments are static).

Sign convention: `y` points left of the direction of travel; curvature is positive in a left
curve (centre of curvature on `+y`); the cant angle is positive when the left (`+y`) side is
lowered, so a left curve has positive curvature and positive cant.

One module of ~500 lines on purpose: the segment types with their validity rules, the cubic
parabola's geometry and `Track`'s single vectorised pass over all segments (`_raw` reads every
kind) are one evaluation of the alignment; the file format lives in `track_io.py`.
"""

import math
from pathlib import Path
from typing import NamedTuple, Protocol, runtime_checkable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.typing import ArrayLike

TRANSITION_KINDS = ("cubic_parabola", "clothoid", "bloss")
DIRECTIONS = ("left", "right")
#: Paper appendix: cant 0.090 m and cant angle "about 3 deg" imply a base of 0.090 / sin(3 deg).
PAPER_CANT_BASE = 0.090 / math.sin(math.radians(3.0))
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)  # nodes and weights on [-1, 1]


def _concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


def check_value(field: str, value, unit: str, rule: str = "> 0") -> None:
    """Raise a ValueError naming field, value and unit unless `value` is finite and obeys `rule`."""
    if not _concrete(value):
        return  # traced (e.g. under jax.grad): checked when concrete
    v = float(value)
    if not math.isfinite(v) or (rule == "> 0" and v <= 0) or (rule == ">= 0" and v < 0):
        raise ValueError(
            f"{field} = {value!r} {unit}: must be finite"
            + ("" if rule == "finite" else f" and {rule}")
        )


def _traced_checks(segments, lengths, cant_base, smoothing, k0, k1, is_cp):
    """The checks of :func:`check_value`, the arcs' cant and the cubic parabola's range for
    values that are traced (under ``jax.jit``, ``vmap`` or ``grad``, where a ``ValueError``
    cannot be raised): ``lengths`` comes back through :func:`equinox.error_if`, so a run that
    uses the track halts with a message naming the rule when one of them is broken. Concrete
    values were checked (and refused) already; with none traced, ``lengths`` is returned as is.
    """
    leaves = [lengths, cant_base, smoothing, k0, k1]
    for seg in segments:
        leaves += [getattr(seg, a) for a in ("length", "radius", "cant") if hasattr(seg, a)]
    if all(_concrete(x) for x in leaves):
        return lengths
    ok = jnp.all(jnp.isfinite(lengths) & (lengths > 0))
    ok &= jnp.isfinite(cant_base) & (jnp.asarray(cant_base) > 0)
    ok &= jnp.isfinite(smoothing) & (jnp.asarray(smoothing) >= 0)
    for seg in segments:
        if isinstance(seg, Arc):
            ok &= jnp.isfinite(seg.radius) & (jnp.asarray(seg.radius) > 0)
            ok &= jnp.isfinite(seg.cant) & (jnp.abs(seg.cant) < cant_base)
    R = 1.0 / jnp.maximum(jnp.abs(k1 - k0), 1e-300)
    too_long = jnp.where(is_cp, lengths > CP_MAX_LENGTH_PER_RADIUS * R * (1.0 + 1e-12), False)
    ok &= ~jnp.any(too_long)
    return eqx.error_if(
        lengths, ~ok,
        "Track: a traced segment value breaks its rule (every length [m] > 0 and finite, "
        "Arc.radius [m] > 0, |Arc.cant| [m] < cant_base, cant_base [m] > 0, smoothing [m] >= 0, "
        f"a cubic parabola at most {CP_MAX_LENGTH_PER_RADIUS:.6f} R long)")


class Straight(eqx.Module):
    """Straight segment: zero curvature and zero cant.

    Attributes:
        length: Length along the track, m.
    """

    length: float | Array

    def __check_init__(self):
        check_value("Straight.length", self.length, "m")


class Transition(eqx.Module):
    """Transition from the previous segment's curvature and cant to the next segment's.

    A transition at the start or end of the track has zero curvature and cant on that side.

    Valid lengths. The model reads only curvature and cant along `s`, so a transition is valid
    when its curvature runs monotonically from one end value towards the other:

    * `"clothoid"` and `"bloss"` define the curvature as a function of `s` (linear, and
      `a + (b - a)(3u^2 - 2u^3)`): monotone, with the heading its exact integral, at every
      length.
    * `"cubic_parabola"` is the curve `y = x^3/(6 R X)` over the projected length `X`, with
      `R = 1/|k_b - k_a|` (the arc's radius next to a straight). Its curvature
      `kappa(x) = (x/RX)(1 + a^2)^(-3/2)`, `a = y' = x^2/(2RX)`, has
      `d kappa/dx = (1 - 5 a^2)(1 + a^2)^(-5/2)/(RX)`: it rises only while `a^2 < 1/5`, i.e.
      up to `x = sqrt(2RX/sqrt(5))`, so the whole transition rises iff `X <= 2R/sqrt(5)`. In
      arc length: **the longest valid cubic parabola is
      `L_max = (2R/sqrt(5)) int_0^1 sqrt(1 + eta^4/5) d eta = 0.911850 R`** (656.5 m for
      R = 720 m; :func:`cubic_parabola_max_length`). `Track.from_segments` refuses a longer
      one with a ValueError naming the segment, its length, R and the limit. Up to the limit
      the curvature next to the arc is `(1 + (X/2R)^2)^(-3/2)/R` (0.9969/R for the paper's
      60 m, 0.761/R at the limit): the cubic parabola's own step onto the arc.

    Attributes:
        length: Arc length along the track, m.
        kind: `"cubic_parabola"` (the paper's; cant linear in s), `"clothoid"` (curvature and
            cant linear in s) or `"bloss"` (both `a + (b - a)(3u^2 - 2u^3)`, `u = (s - s0)/L`).
    """

    length: float | Array
    kind: str = eqx.field(static=True, default="cubic_parabola")

    def __check_init__(self):
        check_value("Transition.length", self.length, "m")
        if self.kind not in TRANSITION_KINDS:
            raise ValueError(f"Transition.kind = {self.kind!r}: must be one of {TRANSITION_KINDS}")


def _cp_limit_per_radius() -> float:
    """`L_max / R` of the cubic parabola: `(2/sqrt(5)) int_0^1 sqrt(1 + eta^4/5) d eta`."""
    eta = 0.5 * (_GL_X + 1.0)
    return float(2.0 / math.sqrt(5.0) * 0.5 * np.sum(_GL_W * np.sqrt(1.0 + eta**4 / 5.0)))


#: Longest valid cubic-parabola transition per metre of R = 1/|k_b - k_a| (see `Transition`).
CP_MAX_LENGTH_PER_RADIUS = _cp_limit_per_radius()


def cubic_parabola_max_length(radius: float) -> float:
    """Longest cubic-parabola transition [m] whose curvature still rises over its whole
    length, for the radius `radius` [m] (`1/|k_b - k_a|`): `0.911850 radius` (`Transition`)."""
    return CP_MAX_LENGTH_PER_RADIUS * float(radius)


def _check_cubic_parabola(i: int, length, ka, kb) -> None:
    """Refuse a cubic parabola longer than its valid range (concrete values only)."""
    if not all(_concrete(x) for x in (length, ka, kb)):
        return  # traced: checked when concrete
    L, ka, kb = float(length), float(ka), float(kb)
    if ka == kb:
        return  # no curvature change: a straight line of any length
    R = 1.0 / abs(kb - ka)
    L_max = cubic_parabola_max_length(R)
    if L > L_max * (1.0 + 1e-12):
        if ka == 0.0 or kb == 0.0:
            which = f"the radius R = {R:.6g} m"
        else:
            which = (f"R = 1/|k_b - k_a| = {R:.6g} m (curvature {ka:.6g} -> {kb:.6g} 1/m, "
                     "the radius [m] of the curvature change)")
        raise ValueError(
            f"segment[{i}] Transition (cubic_parabola): length = {L:g} m is longer than the "
            f"longest valid cubic parabola for {which}: L_max = {L_max:.6g} m "
            f"(= {CP_MAX_LENGTH_PER_RADIUS:.6f} R; beyond the projected length 2R/sqrt(5) its "
            "curvature stops rising). Give a transition of at most L_max, or kind "
            "'clothoid' or 'bloss' (valid at every length)"
        )


class Arc(eqx.Module):
    """Circular arc with constant cant.

    Attributes:
        length: Length along the track, m.
        radius: Radius `R`, m.
        cant: Superelevation height, m (cant angle `arcsin(cant / cant_base)`); negative is
            adverse cant.
        direction: `"left"` (centre of curvature on +y) or `"right"`.
    """

    length: float | Array
    radius: float | Array
    cant: float | Array
    direction: str = eqx.field(static=True, default="left")

    def __check_init__(self):
        check_value("Arc.length", self.length, "m")
        check_value("Arc.radius", self.radius, "m")
        check_value("Arc.cant", self.cant, "m", "finite")
        if self.direction not in DIRECTIONS:
            raise ValueError(f"Arc.direction = {self.direction!r}: must be one of {DIRECTIONS}")


class TrackInputs(NamedTuple):
    """Track quantities at one distance, as seen by the vehicle model."""

    curvature: Array  # 1/m
    dcurvature_ds: Array  # 1/m^2
    cant: Array  # rad
    dcant_ds: Array  # rad/m
    d2cant_ds2: Array  # rad/m^2


@runtime_checkable
class TrackLike(Protocol):
    """What the equations of motion read of a track: the five :class:`TrackInputs` at a
    station ``s`` [m] of the body C.G. (``model/dynamics.py``, :func:`track_sample`, reads
    nothing else; the guiding-tire stations come from the same ``inputs``).

    Every track-like class satisfies it: :class:`Track`, ``ConstantTrack``
    (numerics/linear.py, the linearisation's constant inputs) and the NumPy port's track in
    benchmarks/_numpy_model.py (tests/test_track.py checks each). A run (``simulate``,
    ``sweep``) also needs the track's ``length`` [m]; ``breaks()`` (stations where the inputs
    are not smooth) is optional.
    """

    def inputs(self, s: ArrayLike) -> TrackInputs: ...


def _arc_integral(xi, b):
    """`int_0^xi sqrt(1 + b^2 eta^4) d eta`, 16-point Gauss-Legendre (error ~1e-16, |b| < 1)."""
    eta = 0.5 * xi[..., None] * (_GL_X + 1.0)
    return 0.5 * xi * jnp.sum(_GL_W * jnp.sqrt(1.0 + (b[..., None] * eta**2) ** 2), axis=-1)


@jax.jit
def _cp_projected_length(length, dk):
    """X of the cubic parabola `y = x^3/(6 R X)`, `R = 1/|dk|`, whose arc length is `length`.

    Newton on `X * int_0^1 sqrt(1 + b^2 eta^4) d eta = length`, `b = X dk / 2` (`|b| = X/2R`);
    the last step is kept differentiable (implicit-function gradient).
    """
    eta = 0.5 * (_GL_X + 1.0)

    def step(X):
        b2 = (0.5 * X * dk)[..., None] ** 2
        w = jnp.sqrt(1.0 + b2 * eta**4)
        h = X * 0.5 * jnp.sum(_GL_W * w, axis=-1) - length
        return X - h / (0.5 * jnp.sum(_GL_W * (1.0 + 2.0 * b2 * eta**4) / w, axis=-1))

    X = length * (1.0 - (0.5 * length * dk) ** 2 / 10.0)
    return step(jax.lax.stop_gradient(step(step(step(X)))))


def _cp_xi(tau, X, b):
    """Normalised abscissa `xi = x/X` of the cubic parabola at arc length `tau` (m).

    Series inversion of `tau/X = xi + b^2 xi^5/10 - b^4 xi^9/72 + ...` (error O(b^6 xi^13),
    ~1e-11 for the paper's b = 0.042), then two Newton steps (rounding level) and one
    differentiable Newton step so that gradients follow the implicit-function theorem.
    """
    sigma = tau / X
    b2 = b * b
    xi = sigma * (1.0 - b2 * sigma**4 / 10.0 + 23.0 / 360.0 * b2**2 * sigma**8)

    def step(xi):
        return xi - (X * _arc_integral(xi, b) - tau) / (X * jnp.sqrt(1.0 + b2 * xi**4))

    return step(jax.lax.stop_gradient(step(step(xi))))


def _cubic_parabola(t, L, ka, kb, X):
    """Heading increment, curvature and its slope at `t` (m) into a cubic-parabola transition.

    Entry shape (|k_a| <= |k_b|): `kappa = k_a + dk xi (1 + b^2 xi^4)^(-3/2)`, `xi = x/X`,
    `b = X dk / 2`, i.e. `kappa(x) = (x/RX)(1 + (x^2/2RX)^2)^(-3/2)` on top of `k_a`, heading
    `atan(x^2/2RX)`. Leaving a curve the shape is mirrored in s. Either way the curvature next to
    the arc is `(1 + b^2)^(-3/2)/R` (the cubic parabola's own geometry), a small step to the arc.
    """
    dk = kb - ka
    b = 0.5 * X * dk
    entry = jnp.abs(ka) <= jnp.abs(kb)
    xi = _cp_xi(jnp.where(entry, t, L - t), X, b)
    q = (b * xi**2) ** 2
    k_cp = dk * xi * (1.0 + q) ** -1.5
    dk_cp = dk * (1.0 - 5.0 * q) * (1.0 + q) ** -3.0 / X  # d k_cp / d(arc length)
    psi_cp = jnp.arctan(b * xi**2)
    heading = jnp.where(entry, ka * t + psi_cp, kb * t - jnp.arctan(b) + psi_cp)
    return heading, jnp.where(entry, ka + k_cp, kb - k_cp), dk_cp


class Track(eqx.Module):
    """Design alignment made of segments, with optional moving-average smoothing.

    Build it with `Track.from_segments`, `Track.paper`, `Track.from_toml` or `Track.from_dict`.
    The array leaves are derived at construction; to differentiate with respect to a design value
    (radius, cant, a length), build the track inside the differentiated function (construction is
    traceable). Changing one leaf with `eqx.tree_at` does not update the leaves derived from it.

    Attributes:
        s_start: Start distance of each segment, m.
        seg_length: Length of each segment along the track, m.
        curvature_start: Nominal curvature at the start of each segment, 1/m.
        curvature_end: Nominal curvature at the end of each segment, 1/m.
        cant_start: Cant angle at the start of each segment, rad.
        cant_end: Cant angle at the end of each segment, rad.
        cp_x_length: Projected length X of each cubic-parabola transition, m (0 for other kinds).
        smoothing: Length of the central moving-average window, m (0: unsmoothed).
        cant_base: Distance between the two supports that the cant height refers to, m.
        kinds: Kind of each segment (static): straight, arc, cubic_parabola, clothoid or bloss.
        name: Label (static).
    """

    s_start: Array
    seg_length: Array
    curvature_start: Array
    curvature_end: Array
    cant_start: Array
    cant_end: Array
    cp_x_length: Array
    smoothing: Array
    cant_base: Array
    kinds: tuple[str, ...] = eqx.field(static=True)
    name: str = eqx.field(static=True, default="track")

    @classmethod
    def from_segments(
        cls,
        segments,
        *,
        cant_base: float | Array = PAPER_CANT_BASE,
        smoothing: float | Array = 2.0,
        name: str = "track",
    ) -> "Track":
        """Build a track from a sequence of `Straight`, `Transition` and `Arc`.

        Args:
            segments: The segments in the direction of travel (s starts at 0).
            cant_base: Cant base, m (default: the paper's, 0.090 / sin(3 deg) = 1.7197 m).
            smoothing: Moving-average window length, m (default 2.0 m, 0.1 s at 20 m/s).
            name: Label.
        """
        segments = tuple(segments)
        if not segments:
            raise ValueError("segments = (): the segment list is empty")
        check_value("Track.cant_base", cant_base, "m")
        check_value("Track.smoothing", smoothing, "m", ">= 0")
        f = jnp.result_type(float)
        zero = (jnp.zeros((), f), jnp.zeros((), f))
        body = []  # (curvature 1/m, cant angle rad) of each straight and arc; None: transition
        for i, seg in enumerate(segments):
            if isinstance(seg, Transition):
                if i and isinstance(segments[i - 1], Transition):
                    raise ValueError(f"segment[{i}]: a Transition cannot follow a Transition")
                body.append(None)
            elif isinstance(seg, Arc):
                if _concrete(seg.cant) and _concrete(cant_base):
                    if abs(float(seg.cant)) >= float(cant_base):
                        raise ValueError(
                            f"segment[{i}] Arc.cant = {seg.cant!r} m: |cant| must be < "
                            f"cant_base = {float(cant_base)!r} m"
                        )
                sign = 1.0 if seg.direction == "left" else -1.0
                theta = sign * jnp.arcsin(seg.cant / cant_base)
                body.append((jnp.asarray(sign / seg.radius, f), jnp.asarray(theta, f)))
            elif isinstance(seg, Straight):
                body.append(zero)
            else:
                raise ValueError(f"segment[{i}] = {seg!r}: not a Straight, Transition or Arc")
        n = len(body)
        start = [b or (body[i - 1] if i else zero) for i, b in enumerate(body)]
        end = [b or (body[i + 1] if i + 1 < n else zero) for i, b in enumerate(body)]
        (k0, th0), (k1, th1) = ([jnp.stack(c) for c in zip(*e, strict=True)] for e in (start, end))
        lengths = jnp.stack([jnp.asarray(seg.length, f) for seg in segments])
        kinds = tuple(getattr(seg, "kind", type(seg).__name__.lower()) for seg in segments)
        is_cp = np.array([k == "cubic_parabola" for k in kinds])
        for i in np.flatnonzero(is_cp):  # its valid range (see Transition)
            _check_cubic_parabola(int(i), segments[i].length, k0[i], k1[i])
        lengths = _traced_checks(segments, lengths, cant_base, smoothing, k0, k1, is_cp)
        return cls(
            s_start=jnp.concatenate([jnp.zeros(1, f), jnp.cumsum(lengths)[:-1]]),
            seg_length=lengths,
            curvature_start=k0,
            curvature_end=k1,
            cant_start=th0,
            cant_end=th1,
            cp_x_length=jnp.where(is_cp, _cp_projected_length(lengths, k1 - k0), 0.0),
            smoothing=jnp.asarray(smoothing, f),
            cant_base=jnp.asarray(cant_base, f),
            kinds=kinds,
            name=name,
        )

    @classmethod
    def paper(cls, direction: str = "left") -> "Track":
        """The paper's track (section 3): straight, cubic-parabola transition, 720 m arc.

        The figure with the section lengths is missing from the paper, so these are assumptions:
        lead-in straight 30 m; cubic-parabola transition 60 m (cant ramp 0 -> 90 mm over 60 m,
        i.e. 30 mm/s at 20 m/s, a usual design limit); arc R = 720 m (paper), 150 m long, cant
        0.090 m (paper). `cant_base = 0.090 / sin(3 deg) = 1.7197 m` is derived from the two
        printed values (cant 0.090 m, angle "about 3 deg"), so the cant angle is 3.000 deg. The
        smoothing window is 2.0 m (an assumption: 0.1 s at 20 m/s, short against the 60 m ramp).

        Args:
            direction: `"left"` or `"right"` (the exact mirror image).
        """
        segments = [Straight(30.0), Transition(60.0), Arc(150.0, 720.0, 0.090, direction)]
        return cls.from_segments(segments, cant_base=PAPER_CANT_BASE, smoothing=2.0, name="paper")

    def _raw(self, s):
        """Unsmoothed heading and cant-integral increments of each segment (summed by the caller),
        and the pointwise curvature, its slope, cant and its two slopes."""
        n = len(self.kinds)
        L = self.seg_length
        t = s[..., None] - self.s_start
        tc = jnp.clip(t, 0.0, L)
        u = tc / L
        bloss = np.array([k == "bloss" for k in self.kinds])
        p = jnp.where(bloss, 3 * u**2 - 2 * u**3, u)  # ramp shape, its integral and slopes in u
        P = jnp.where(bloss, u**3 - 0.5 * u**4, 0.5 * u**2)
        dp = jnp.where(bloss, 6 * u - 6 * u**2, 1.0)
        d2p = jnp.where(bloss, 6 - 12 * u, 0.0)

        def ramp(a, b):
            d = b - a
            return L * (a * u + d * P), a + d * p, d * dp / L, d * d2p / L**2

        psi, kap, dkap, _ = ramp(self.curvature_start, self.curvature_end)
        cp = np.flatnonzero([k == "cubic_parabola" for k in self.kinds])
        if cp.size:
            args = (self.seg_length, self.curvature_start, self.curvature_end, self.cp_x_length)
            vals = _cubic_parabola(tc[..., cp], *(a[cp] for a in args))
            psi, kap, dkap = (
                q.at[..., cp].set(v) for q, v in zip((psi, kap, dkap), vals, strict=True)
            )
        big, th, dth, d2th = ramp(self.cant_start, self.cant_end)
        # Beyond the ends the first/last values continue unchanged, with zero slopes.
        j = np.arange(n)
        beyond = jnp.where(j == 0, jnp.minimum(t - tc, 0.0), 0.0)
        beyond += jnp.where(j == n - 1, jnp.maximum(t - tc, 0.0), 0.0)
        seg = jnp.clip(jnp.searchsorted(self.s_start, s, side="right") - 1, 0, n - 1)
        onehot = seg[..., None] == j

        def pick(q, slope=False):
            return jnp.sum(jnp.where(onehot & ((t == tc) | (not slope)), q, 0.0), axis=-1)

        return (psi + kap * beyond, pick(kap), pick(dkap, True), big + th * beyond, pick(th),
                pick(dth, True), pick(d2th, True))  # fmt: skip

    def inputs(self, s: ArrayLike) -> TrackInputs:
        """All track inputs at distance `s` (m) in one pass (what the vehicle model calls).

        With `smoothing > 0` every quantity is the central moving average over the window
        `smoothing = 2h`: `f_s(s) = (F(s+h) - F(s-h)) / 2h` with `F` the exact antiderivative
        (heading for curvature), and the derivatives follow as `(f(s+h) - f(s-h)) / 2h`. The
        kinks of the cant ramps thus give a finite `d2cant_ds2 = slope jump / smoothing` over
        the window instead of a Dirac delta, and integrals over the track are unchanged. With
        `smoothing = 0` the unsmoothed functions and their analytic derivatives are returned.
        """
        return self._inputs(jnp.asarray(s))

    @eqx.filter_jit  # s is an array here, so a new value of s does not recompile
    def _inputs(self, s):
        h = 0.5 * self.smoothing
        smooth = h > 0
        hs = jnp.where(smooth, h, 1.0)
        psi, kap, dkap, big, th, dth, d2th = self._raw(jnp.stack([s - hs, s + hs, s]))

        def avg(q, raw):  # per-segment antiderivatives are differenced before the sum (rounding)
            diff = q[1] - q[0] if q.ndim == raw.ndim else jnp.sum(q[1] - q[0], axis=-1)
            return jnp.where(smooth, diff / (2 * hs), raw[2])

        return TrackInputs(
            avg(psi, kap), avg(kap, dkap), avg(big, th), avg(th, dth), avg(dth, d2th)
        )

    def curvature(self, s: ArrayLike) -> Array:
        """Curvature at `s` (m), 1/m; positive in a left curve."""
        return self.inputs(s).curvature

    def dcurvature_ds(self, s: ArrayLike) -> Array:
        """Derivative of the curvature along the track, 1/m^2."""
        return self.inputs(s).dcurvature_ds

    def cant(self, s: ArrayLike) -> Array:
        """Cant angle at `s` (m), rad; positive lowers the left (+y) side."""
        return self.inputs(s).cant

    def dcant_ds(self, s: ArrayLike) -> Array:
        """Derivative of the cant angle along the track, rad/m."""
        return self.inputs(s).dcant_ds

    def d2cant_ds2(self, s: ArrayLike) -> Array:
        """Second derivative of the cant angle along the track, rad/m^2."""
        return self.inputs(s).d2cant_ds2

    def heading(self, s: ArrayLike) -> Array:
        """Heading of the unsmoothed alignment (integral of its curvature from 0), rad."""
        return self._heading(jnp.asarray(s))

    @eqx.filter_jit
    def _heading(self, s):
        return jnp.sum(self._raw(s)[0], axis=-1)

    @property
    def length(self) -> Array:
        """Total length, m."""
        return self.s_start[-1] + self.seg_length[-1]

    def segment_boundaries(self) -> Array:
        """Distances of the segment boundaries, from 0 to `length`, m."""
        return jnp.append(self.s_start, self.length)

    def breaks(self) -> Array:
        """Stations where the inputs at a point are not smooth, m (the track protocol's hook).

        The ends of the smoothing window at every interior segment boundary (the boundaries
        themselves when unsmoothed): there `d2cant_ds2` steps and `dcurvature_ds` kinks. The
        rollout integrates across them exactly. Outside `[0, length]` the inputs continue
        unchanged, so the two ends are no breaks.
        """
        b = self.s_start[1:]
        h = 0.5 * self.smoothing
        return jnp.sort(jnp.concatenate([b - h, b + h]))

    def xy(self, s: ArrayLike, num: int = 4001) -> tuple[Array, Array]:
        """Plan coordinates `(x, y)` in m at distances `s`, for plotting.

        The heading is integrated by the cumulative trapezoid rule on `num` uniform points
        covering `[min(0, s), max(length, s)]` and interpolated linearly; origin at s = 0, x
        along the initial direction, y to its left.
        """
        return self._xy(jnp.asarray(s), num)

    @eqx.filter_jit
    def _xy(self, s, num):
        grid = jnp.linspace(jnp.minimum(0.0, jnp.min(s)), jnp.maximum(self.length, jnp.max(s)), num)
        psi = self._heading(grid)

        def integrate(f):
            c = jnp.cumsum(0.5 * (f[1:] + f[:-1]) * (grid[1] - grid[0]))
            c = jnp.concatenate([jnp.zeros(1), c])
            return jnp.interp(s, grid, c) - jnp.interp(0.0, grid, c)

        return integrate(jnp.cos(psi)), integrate(jnp.sin(psi))

    def to_dict(self) -> dict:
        """Plain-data description in the TOML schema (needs concrete leaves).

        Radius and cant height are recovered from curvature and cant angle, rounded to 15 digits.
        """
        from jaxtrack.model import track_io

        return track_io.to_dict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "Track":
        """Build from the plain-data description of `to_dict` (the TOML schema)."""
        from jaxtrack.model import track_io

        return cls.from_segments(**track_io.parse(d))

    @classmethod
    def from_toml(cls, path: str | Path) -> "Track":
        """Read a track file; schema as `jaxtrack/data/paper_track.toml`.

        Top level: `cant_base_m` (required), `smoothing_m` (default 2.0), `name`, and an array of
        `[[segment]]` tables with `type` = straight (`length_m`), transition (`length_m`, `kind`
        default cubic_parabola) or arc (`length_m`, `radius_m`, `cant_m`, `direction`).
        """
        from jaxtrack.model import track_io

        return cls.from_dict(track_io.read_toml(path))
