"""What every figure needs to stand on its own: the track sections it shades, the caption line
that names the run (speed, track, vehicle, controller) and a legend that hides no data.

One rule for the shaded sections, used by every figure of :mod:`jaxtrack.plots`: a section
starts when the body C.G. reaches its first station, ``t = (s_boundary - s(0)) / v`` (the
``s_m`` column is the C.G.'s station). With the track given, the boundaries are the designed
ones (``Track.segment_boundaries``). From the columns alone they are read from the curvature
column: each boundary of a linear-ramp transition (cubic parabola, clothoid) is a kink of the
designed curvature, which the track's central moving average spreads symmetrically over the
smoothing window, so the centre of the region where the curvature's slope changes is the
boundary (exact up to the sample spacing). For other transition shapes pass the track.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.transforms import blended_transform_factory

Columns = Mapping[str, np.ndarray]
Span = tuple[float, float, str]
SECTION_COLORS = {"straight": "white", "transition": "#fff2cc", "arc": "#dbe9f6"}


# --------------------------------------------------------------------------- the sections


def _kind(kind: str) -> str:
    return kind if kind in ("straight", "arc") else "transition"


def _from_track(t: np.ndarray, s: np.ndarray, track) -> list[Span]:
    bounds = np.asarray(track.segment_boundaries(), float)
    tb = np.interp(bounds, s, t, left=-np.inf, right=np.inf)  # the C.G. at each boundary
    spans = []
    for a, b, kind in zip(tb[:-1], tb[1:], track.kinds, strict=True):
        a, b = max(a, t[0]), min(b, t[-1])
        if b > a:
            spans.append((float(a), float(b), _kind(kind)))
    return spans


def _from_curvature(t: np.ndarray, s: np.ndarray, k: np.ndarray) -> list[Span]:
    k_max = np.max(np.abs(k))
    if len(t) < 3 or k_max == 0.0:
        return [(float(t[0]), float(t[-1]), "straight")]
    slope = np.gradient(k, s)
    bend = np.abs(np.gradient(slope, s))
    kinked = bend > 2e-2 * np.max(bend)  # above the ~0.2 % curvature bend of a cubic parabola
    edges = np.flatnonzero(np.diff(kinked.astype(int)))  # starts and ends of kinked regions
    starts = ([0] if kinked[0] else []) + [int(i) + 1 for i in edges if kinked[i + 1]]
    ends = [int(i) for i in edges if kinked[i]] + ([len(t) - 1] if kinked[-1] else [])
    cuts = [float(0.5 * (t[a] + t[b])) for a, b in zip(starts, ends, strict=True)]
    times = [float(t[0])] + [c for c in cuts if t[0] < c < t[-1]] + [float(t[-1])]
    ramp = 1e-3 * np.max(np.abs(slope))
    spans: list[Span] = []
    for a, b in zip(times[:-1], times[1:], strict=True):
        i = int(np.argmin(np.abs(t - 0.5 * (a + b))))
        kind = ("transition" if abs(slope[i]) > ramp
                else "straight" if abs(k[i]) <= 1e-3 * k_max else "arc")
        if spans and spans[-1][2] == kind:
            spans[-1] = (spans[-1][0], b, kind)
        else:
            spans.append((a, b, kind))
    return spans


def sections(columns: Columns, track=None) -> list[Span]:
    """The run's track sections as ``(t_start, t_end, kind)`` [s], ``kind`` one of
    ``straight``, ``transition``, ``arc``: the times the body C.G. enters and leaves each
    section (the module's rule). ``track``: the :class:`~jaxtrack.Track` the run was on (the
    designed boundaries); without it they are read from the ``curvature_1_m`` column."""
    t = np.asarray(columns["t_s"], float)
    s = np.asarray(columns["s_m"], float)
    if track is not None:
        return _from_track(t, s, track)
    return _from_curvature(t, s, np.asarray(columns["curvature_1_m"], float))


LABEL_PAD = 13  # points above the axes taken by the section names: titles sit above them


def shade_sections(ax: Axes, spans: Sequence[Span], label: bool = True) -> None:
    """Shade the transition and arc spans behind the data; name each wide section just above
    the plot area, off the data (a title over these axes needs ``pad=LABEL_PAD``, as
    :func:`titled` gives it)."""
    trans = blended_transform_factory(ax.transData, ax.transAxes)
    lo, hi = spans[0][0], spans[-1][1]
    for a, b, kind in spans:
        if kind != "straight":
            ax.axvspan(a, b, color=SECTION_COLORS[kind], zorder=0, lw=0)
        if label and (b - a) > 0.08 * (hi - lo):
            ax.annotate(kind, (0.5 * (a + b), 1.0), xycoords=trans, xytext=(0, 2),
                        textcoords="offset points", ha="center", va="bottom", fontsize=7,
                        color="0.35", annotation_clip=False)


# --------------------------------------------------------------------------- the caption


def speed_of(columns: Columns) -> float:
    """The run's (constant) forward speed [m/s], from its station and time columns."""
    t, s = columns["t_s"], columns["s_m"]
    return float((s[-1] - s[0]) / (t[-1] - t[0]))


def track_text(track=None, columns: Columns | None = None) -> str:
    """``track 'paper': 30 m straight, 60 m cubic parabola, 150 m arc R = 720 m with 90 mm
    cant (left)``; from the columns alone, the arc's radius and cant angle."""
    if track is not None:
        parts = []
        for seg in track.to_dict()["segment"]:
            n = f"{seg['length_m']:.4g} m"
            if seg["type"] == "straight":
                parts.append(f"{n} straight")
            elif seg["type"] == "arc":
                parts.append(f"{n} arc R = {seg['radius_m']:.4g} m with "
                             f"{1e3 * abs(seg['cant_m']):.3g} mm cant ({seg['direction']})")
            else:
                parts.append(f"{n} {seg['kind'].replace('_', ' ')}")
        return f"track {track.name!r}: " + ", ".join(parts)
    if columns is None:
        return ""
    k = np.asarray(columns["curvature_1_m"], float)
    i = int(np.argmax(np.abs(k)))
    if k[i] == 0:
        return "straight track"
    cant = math.degrees(float(columns["cant_rad"][i]))
    return f"curve R = {1 / abs(k[i]):.4g} m, cant {abs(cant):.3g} deg"


def vehicle_text(vehicle=None, columns: Columns | None = None) -> str:
    """``paper vehicle`` or ``paper vehicle except K_g = 300e3 N/m``; without the vehicle, its
    preload as read at the start of the run (at rest, every spring carries it)."""
    if vehicle is not None:
        from jaxtrack.model.params import FIELDS, VehicleParams

        mine, paper = vehicle.as_floats(), VehicleParams.paper().as_floats()
        diff = [n for n in mine if not math.isclose(mine[n], paper[n], rel_tol=1e-12)]
        if not diff:
            return "paper vehicle"
        shown = ", ".join(f"{n} = {mine[n]:.4g} {FIELDS[n].unit}" for n in diff[:3])
        return "paper vehicle except " + shown + (" ..." if len(diff) > 3 else "")
    if columns is not None and "guide_force_front_inner_N" in columns:
        return f"preload {float(columns['guide_force_front_inner_N'][0]):.0f} N"
    return ""


def caption(columns: Columns | None = None, *, track=None, vehicle=None,
            controller: str | None = "passive", speed: float | None = None,
            extra: str = "") -> str:
    """The line that names a run: ``v = 20 m/s, passive, paper vehicle; track 'paper': ...``.

    Args:
        columns: the run's columns (the speed, and what ``track``/``vehicle`` leave out).
        track, vehicle: the :class:`~jaxtrack.Track` and :class:`~jaxtrack.VehicleParams`.
        controller: ``passive``, the controller's name, or None to leave it out (the figure's
            legend names the runs).
        speed: the speed [m/s] when there are no columns (None: from the columns, or left out
            for a sweep over speed).
        extra: appended after a semicolon (e.g. a sweep's fixed values).
    """
    if speed is None and columns is not None:
        speed = speed_of(columns)
    run = [f"v = {speed:.4g} m/s" if speed is not None else "", controller or "",
           vehicle_text(vehicle, columns)]
    text = ", ".join(p for p in run if p)
    where = track_text(track, columns)
    return "; ".join(p for p in (text, where, extra) if p)


def wrap(context: str, width: int) -> list[str]:
    """The caption as lines: one line, or one per ``; ``-separated part (each wrapped at
    ``width`` characters) when it is longer than ``width``."""
    import textwrap

    if not context:
        return []
    if len(context) <= width:
        return [context]
    return [line for part in context.split("; ") for line in textwrap.wrap(part, width)]


def titled(ax: Axes, title: str, context: str, width: int = 110) -> None:
    """The axes title and, below it in smaller grey type, the caption (:func:`wrap`), both
    above the section names of :func:`shade_sections`."""
    lines = wrap(context, width)
    ax.set_title(title, fontsize=10, pad=LABEL_PAD + 4 + 9.5 * len(lines))
    if lines:
        ax.annotate("\n".join(lines), (0.5, 1.0), xycoords="axes fraction",
                    xytext=(0, LABEL_PAD + 2), textcoords="offset points", ha="center",
                    va="bottom", fontsize=7.5, color="0.3", annotation_clip=False)


def legend_outside(fig: Figure, ax: Axes, ncol: int, fontsize: float = 7.5, **kw: Any) -> None:
    """The axes' legend below the plot, outside the data (constrained layout makes room)."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncol=ncol, fontsize=fontsize,
                   handlelength=1.8, columnspacing=1.0, frameon=False, **kw)
