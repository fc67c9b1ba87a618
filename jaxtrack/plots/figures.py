"""Figures of the paper (Figures 2 and 3) and passive/active comparisons, as PNG files.

Sits on top of the library and is never imported by it. Uses matplotlib's object API with the
Agg renderer (no pyplot, no global backend switch), so it works headless and in parallel
with whatever backend a notebook has chosen.

Every function takes data (a :class:`~jaxtrack.Track`, or a columns dict as returned by
:meth:`jaxtrack.Trajectory.columns` or :func:`jaxtrack.read_csv`) and a path, writes PNGs and
returns their paths.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.transforms import blended_transform_factory

from jaxtrack.io import save_figure
from jaxtrack.model.dynamics import CURVE_UNIT_NAMES
from jaxtrack.plots.context import (
    LABEL_PAD,
    caption,
    sections,
    shade_sections,
    speed_of,
    titled,
    track_text,
)

Columns = dict[str, np.ndarray]

UNITS = CURVE_UNIT_NAMES
UNIT_LABELS = ("front inner", "front outer", "rear inner", "rear outer")
UNIT_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red")
DPI = 150


def _new_figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: str | Path) -> Path:
    """Write the figure atomically (temporary file renamed into place, jaxtrack.io)."""
    return save_figure(fig, path, dpi=DPI)


def _speed(cols: Columns) -> float:
    return speed_of(cols)


def quasi_static_lat_accel(cols: Columns, g: float | None = None) -> np.ndarray:
    r"""``v^2 kappa cos(theta) - g sin(theta)`` along the run [m/s^2] (at the body C.G.;
    ``g`` [m/s^2] default: the vehicle's default)."""
    from jaxtrack.model.dynamics import quasi_static_lateral_acceleration
    from jaxtrack.model.params import default

    g = default("g") if g is None else g
    return quasi_static_lateral_acceleration(_speed(cols), np.asarray(cols["curvature_1_m"]),
                                             np.asarray(cols["cant_rad"]), float(g))


def _legend_below(ax: Axes, ncol: int, fontsize: float = 7.5) -> None:
    """A legend in head room added below the data, so that it hides no curve."""
    handles, labels = ax.get_legend_handles_labels()
    rows = -(-len(labels) // ncol)
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo - (0.06 + 0.1 * rows) * (hi - lo), hi + 0.08 * (hi - lo))
    ax.legend(handles, labels, fontsize=fontsize, ncol=ncol, loc="lower center",
              handlelength=1.8, columnspacing=1.0)


def _finish(ax: Axes, ylabel: str, xlabel: str = "time t [s]", title: str = "") -> None:
    if title:
        ax.set_title(title, fontsize=10)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.4)
    ax.margins(x=0)


# ------------------------------------------------------------------------------ Figure 2


def plot_track(track, path: str | Path, num: int = 2001) -> Path:
    """Figure 2 of the paper: (a) plan view of the guideway, (b) curvature and (c) cant vs s.

    Args:
        track: a :class:`~jaxtrack.Track`.
        path: PNG file to write.
        num: number of stations evaluated.

    Returns:
        The path written.
    """
    import jax
    import jax.numpy as jnp

    length = float(track.length)
    s = np.linspace(0.0, length, num)
    inputs = jax.vmap(track.inputs)(jnp.asarray(s))
    k, th = np.asarray(inputs.curvature), np.asarray(inputs.cant)
    x, y = (np.asarray(c) for c in track.xy(jnp.asarray(s)))
    bounds = np.asarray(track.segment_boundaries())
    kinds = ["transition" if kd not in ("straight", "arc") else kd for kd in track.kinds]

    fig = _new_figure(8.0, 8.5)
    ax_a, ax_b, ax_c = fig.subplots(3, 1, height_ratios=(1.3, 1.0, 1.0))
    colors = {"straight": "0.3", "transition": "tab:orange", "arc": "tab:blue"}
    for i, kind in enumerate(kinds):
        m = (s >= bounds[i]) & (s <= bounds[i + 1])
        ax_a.plot(x[m], y[m], lw=2.5, color=colors[kind],
                  label=kind if kind not in kinds[:i] else None)
    xb, yb = (np.asarray(c) for c in track.xy(jnp.asarray(bounds)))
    ax_a.plot(xb, yb, "k|", ms=14, mew=1.5, label="segment boundary")
    for j, (sb, xx, yy) in enumerate(zip(bounds, xb, yb, strict=True)):
        last = j == len(bounds) - 1
        ax_a.annotate(f"s = {sb:.0f} m", (xx, yy), textcoords="offset points",
                      xytext=(-8, -2) if last else (4, 6), ha="right" if last else "left",
                      va="top" if last else "bottom", fontsize=7)
    ax_a.legend(loc="best", fontsize=8)
    _finish(ax_a, "lateral position y (+ left) [m]", "position along the initial direction x [m]",
            "(a) Guideway, plan view (lateral scale exaggerated)")
    ax_a.margins(x=0.02, y=0.15)

    ax_b.plot(s, k * 1e3, color="tab:blue", lw=2)
    ax_c.plot(s, np.degrees(th), color="tab:red", lw=2)
    for ax in (ax_b, ax_c):
        for sb in bounds:
            ax.axvline(sb, color="0.5", ls=":", lw=1)
        trans = blended_transform_factory(ax.transData, ax.transAxes)
        for i, kind in enumerate(kinds):
            ax.text(0.5 * (bounds[i] + bounds[i + 1]), 0.5, kind, transform=trans,
                    ha="center", fontsize=8, color="0.35")
    _finish(ax_b, r"curvature $\kappa$ [$10^{-3}$ 1/m]", "distance along the track s [m]",
            "(b) Curvature of the track (dotted: segment boundaries)")
    _finish(ax_c, r"cant angle $\theta$ [deg]", "distance along the track s [m]",
            "(c) Cant of the track")
    fig.suptitle("Figure 2: the track\n" + track_text(track), fontsize=10)
    return _save(fig, path)


# ------------------------------------------------------------------------------ Figure 3


class _Run:
    """One run to draw: its columns, its track sections and its caption line."""

    def __init__(self, cols: Columns, spans, context: str):
        self.cols, self.spans, self.context = cols, spans, context


def _panel_a(ax: Axes, run: _Run, preload: float | None) -> str:
    cols, t = run.cols, run.cols["t_s"]
    shade_sections(ax, run.spans)
    for u, label, c in zip(UNITS, UNIT_LABELS, UNIT_COLORS, strict=True):
        ax.plot(t, cols[f"guide_force_{u}_N"], color=c, lw=1.5, label=label)
    if preload is None:  # the run starts at rest, where every spring carries the preload
        preload = float(np.mean([cols[f"guide_force_{u}_N"][0] for u in UNITS]))
    ax.axhline(preload, color="k", ls="--", lw=1, label=f"preload {preload:.0f} N")
    _legend_below(ax, ncol=5)
    _finish(ax, "guide spring force [N]")
    return "(a) Guiding spring forces"


def _panel_b(ax: Axes, run: _Run) -> str:
    shade_sections(ax, run.spans)
    ax.plot(run.cols["t_s"], run.cols["yaw_rate_body_rad_s"] * 1e3, color="tab:blue", lw=1.5)
    _finish(ax, "yaw rate (+ to the left) [mrad/s]")
    return "(b) Yaw angular velocity of the body relative to the track"


def _panel_c(ax: Axes, run: _Run) -> str:
    shade_sections(ax, run.spans)
    ax.plot(run.cols["t_s"], run.cols["y_body_m"] * 1e3, color="tab:blue", lw=1.5)
    _finish(ax, "y_b (+ left) [mm]")
    return "(c) Lateral displacement of the body relative to the track"


def _panel_d(ax: Axes, run: _Run) -> str:
    shade_sections(ax, run.spans)
    for end, c in (("front", "tab:blue"), ("rear", "tab:green")):
        ax.plot(run.cols["t_s"], run.cols[f"running_tire_force_{end}_N"], color=c, lw=1.5,
                label=f"{end} (one tire)")
    _legend_below(ax, ncol=2)
    _finish(ax, "lateral tire force (+ left) [N]")
    return "(d) Lateral force of the running tires"


def _panel_e(ax: Axes, run: _Run, g: float) -> str:
    cols, t = run.cols, run.cols["t_s"]
    shade_sections(ax, run.spans)
    ax.plot(t, cols["lat_accel_body_m_s2"], color="tab:blue", lw=1.5, label="simulated")
    qs = quasi_static_lat_accel(cols, g)
    ax.plot(t, qs, color="0.3", lw=1.2, ls=":",
            label=r"analytic quasi-static $v^2\kappa\cos\theta - g\sin\theta$")
    arcs = [sp for sp in run.spans if sp[2] == "arc"]
    if arcs:  # the median skips the smoothed entry of the arc
        a, b, _ = arcs[-1]
        steady = float(np.median(qs[(t >= a) & (t <= b)]))
        ax.axhline(steady, color="k", ls="--", lw=1,
                   label=f"steady analytic on the arc: {steady:.4f} m/s$^2$")
    _legend_below(ax, ncol=3, fontsize=7)
    _finish(ax, "lateral acceleration (+ left) [m/s$^2$]")
    return "(e) Lateral acceleration of the body in the track plane"


def plot_figure3(columns: Columns, path_prefix: str | Path, *, preload: float | None = None,
                 g: float | None = None, track=None, vehicle=None, controller: str = "passive"
                 ) -> list[Path]:
    """Figure 3 of the paper, (a)-(e): five PNGs and one multi-panel PNG.

    Writes ``<prefix>a_guide_spring_forces.png``, ``<prefix>b_yaw_rate.png``,
    ``<prefix>c_lateral_displacement.png``, ``<prefix>d_running_tire_forces.png``,
    ``<prefix>e_lateral_acceleration.png`` and ``<prefix>.png`` (all five panels). Each
    carries a caption line with the speed, the controller, the vehicle and the track
    (:func:`jaxtrack.plots.context.caption`); the shaded spans are the track sections at the
    body C.G. (:func:`jaxtrack.plots.context.sections`).

    Args:
        columns: the run's columns (:meth:`jaxtrack.Trajectory.columns` or a read CSV).
        path_prefix: e.g. ``results/simulate/figure3``.
        preload: guide-spring preload F_p [N] drawn dashed in (a); default: the forces at t = 0
            (the run starts at rest).
        g: gravitational acceleration [m/s^2] for the analytic value in (e) (default: the
            vehicle's default ``g``).
        track: the :class:`~jaxtrack.Track` of the run (exact section boundaries, and the
            track named in the caption); default: read from the curvature column.
        vehicle: the :class:`~jaxtrack.VehicleParams` (named in the caption).
        controller: the caption's name of the controller (``passive`` for Figure 3).

    Returns:
        The paths written.
    """
    prefix = Path(path_prefix)
    run = _Run(columns, sections(columns, track),
               caption(columns, track=track, vehicle=vehicle, controller=controller))
    panels: list[tuple[str, Callable[[Axes], str]]] = [
        ("a_guide_spring_forces", lambda ax: _panel_a(ax, run, preload)),
        ("b_yaw_rate", lambda ax: _panel_b(ax, run)),
        ("c_lateral_displacement", lambda ax: _panel_c(ax, run)),
        ("d_running_tire_forces", lambda ax: _panel_d(ax, run)),
        ("e_lateral_acceleration", lambda ax: _panel_e(ax, run, g)),
    ]
    paths = []
    for slug, draw in panels:
        fig = _new_figure(7.5, 4.4)
        ax = fig.subplots()
        titled(ax, draw(ax), run.context)
        paths.append(_save(fig, prefix.with_name(f"{prefix.name}{slug}.png")))
    fig = _new_figure(13.0, 11.0)
    axes = fig.subplots(3, 2).ravel()
    for ax, (_, draw) in zip(axes, panels, strict=False):
        ax.set_title(draw(ax), fontsize=10, pad=LABEL_PAD)
    axes[-1].set_axis_off()
    fig.suptitle("Transient responses (shaded: transition and arc at the body C.G.)\n"
                 + run.context, fontsize=10)
    paths.append(_save(fig, prefix.with_name(f"{prefix.name}.png")))
    return paths


# ------------------------------------------------------------------------------ comparison


def plot_comparison(columns_a: Columns, columns_b: Columns, labels: Sequence[str],
                    path: str | Path, title: str = "", *, track=None, vehicle=None) -> Path:
    """Two runs overlaid (e.g. passive vs active): run A solid, run B dashed.

    Panels: front and rear guide spring forces, body yaw rate, body lateral displacement,
    running tire forces, body lateral acceleration, and actuator forces when either run has
    them. The title carries the caption line (speed, vehicle, track; the labels name the
    controllers).

    Args:
        columns_a, columns_b: the two runs' columns.
        labels: names of the two runs, e.g. ``("passive", "active")``.
        path: PNG file to write.
        title: figure title.
        track, vehicle: the run's :class:`~jaxtrack.Track` and
            :class:`~jaxtrack.VehicleParams` (section boundaries and caption).

    Returns:
        The path written.
    """
    if len(labels) != 2:
        raise ValueError(f"labels must name the two runs, got {labels!r}")
    runs = ((columns_a, labels[0], "-"), (columns_b, labels[1], "--"))
    has_act = any(f"actuator_force_{UNITS[0]}_N" in c for c, _, _ in runs)
    fig = _new_figure(13.0, 14.0 if has_act else 11.0)
    axes = fig.subplots(4 if has_act else 3, 2).ravel()

    def series(ax, names, unit_labels, colors, scale=1.0):
        for cols, lab, ls in runs:
            for n, ul, c in zip(names, unit_labels, colors, strict=True):
                if n in cols:
                    ax.plot(cols["t_s"], cols[n] * scale, color=c, ls=ls, lw=1.3,
                            label=f"{ul}, {lab}" if ul else lab)
        _legend_below(ax, ncol=2, fontsize=7)

    if has_act:
        fig.delaxes(axes[7])
    axes = axes[:7] if has_act else axes
    spans = sections(columns_a, track)
    for ax in axes:
        shade_sections(ax, spans)
    f = [f"guide_force_{u}_N" for u in UNITS]
    panels = [
        (f[:2], UNIT_LABELS[:2], UNIT_COLORS[:2], 1.0, "Front guide spring forces", "force [N]"),
        (f[2:], UNIT_LABELS[2:], UNIT_COLORS[2:], 1.0, "Rear guide spring forces", "force [N]"),
        (["yaw_rate_body_rad_s"], [""], ["tab:blue"], 1e3, "Body yaw angular velocity",
         "yaw rate [mrad/s]"),
        (["y_body_m"], [""], ["tab:blue"], 1e3, "Body lateral displacement relative to the "
         "track", "y_b [mm]"),
        (["running_tire_force_front_N", "running_tire_force_rear_N"], ["front", "rear"],
         ["tab:blue", "tab:green"], 1.0, "Running tire lateral force (one tire)", "force [N]"),
        (["lat_accel_body_m_s2"], [""], ["tab:blue"], 1.0, "Body lateral acceleration in the "
         "track plane", "acceleration [m/s$^2$]"),
    ]
    if has_act:
        panels.append(([f"actuator_force_{u}_N" for u in UNITS], UNIT_LABELS, UNIT_COLORS, 1.0,
                       "Actuator forces (signed as the spring forces)", "force [N]"))
    for ax, (names, ul, colors, scale, panel_title, ylabel) in zip(axes, panels, strict=True):
        series(ax, names, ul, colors, scale)
        ax.set_title(panel_title, fontsize=10, pad=LABEL_PAD)
        _finish(ax, ylabel)
    context = caption(columns_a, track=track, vehicle=vehicle, controller=None)
    fig.suptitle((title or f"{labels[0]} (solid) vs {labels[1]} (dashed)") + "\n" + context
                 + " (shaded: transition and arc at the body C.G.)", fontsize=10)
    return _save(fig, path)
