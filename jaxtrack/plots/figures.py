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

Columns = dict[str, np.ndarray]

UNITS = CURVE_UNIT_NAMES
UNIT_LABELS = ("front inner", "front outer", "rear inner", "rear outer")
UNIT_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red")
SECTION_COLORS = {"straight": "white", "transition": "#fff2cc", "arc": "#dbe9f6"}
DPI = 150


def _new_figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: str | Path) -> Path:
    """Write the figure atomically (temporary file renamed into place, jaxtrack.io)."""
    return save_figure(fig, path, dpi=DPI)


# ------------------------------------------------------------------------------ sections


def sections(t: np.ndarray, curvature: np.ndarray) -> list[tuple[float, float, str]]:
    """Split a run into ``(start, end, kind)`` spans from its curvature column.

    ``kind`` is ``straight`` (zero curvature), ``arc`` (constant non-zero curvature) or
    ``transition`` (curvature changing). Tolerances are relative to the run's largest curvature
    and curvature rate, so the smoothed corners move a boundary by at most the smoothing window.
    """
    t = np.asarray(t, float)
    k = np.asarray(curvature, float)
    k_max = np.max(np.abs(k))
    if len(t) < 2 or k_max == 0.0:
        return [(float(t[0]), float(t[-1]), "straight")]
    dk = np.abs(np.gradient(k, t))
    const = dk <= 1e-3 * max(np.max(dk), 1e-300)
    kind = np.where(~const, "transition", np.where(np.abs(k) <= 1e-3 * k_max, "straight", "arc"))
    spans = []
    start = 0
    for i in range(1, len(t) + 1):
        if i == len(t) or kind[i] != kind[start]:
            spans.append((float(t[start]), float(t[min(i, len(t) - 1)]), str(kind[start])))
            start = i
    return spans


def _shade(ax: Axes, spans: Sequence[tuple[float, float, str]], label: bool = True) -> None:
    """Shade transition and arc spans; name each section above the plot area."""
    trans = blended_transform_factory(ax.transData, ax.transAxes)
    lo, hi = spans[0][0], spans[-1][1]
    for a, b, kind in spans:
        if kind != "straight":
            ax.axvspan(a, b, color=SECTION_COLORS[kind], zorder=0, lw=0)
        if label and (b - a) > 0.08 * (hi - lo):
            ax.text(0.5 * (a + b), 0.98, kind, transform=trans, ha="center", va="top",
                    fontsize=7, color="0.35")


def _spans_of(cols: Columns) -> list[tuple[float, float, str]]:
    return sections(cols["t_s"], cols["curvature_1_m"])


def _speed(cols: Columns) -> float:
    t, s = cols["t_s"], cols["s_m"]
    return float((s[-1] - s[0]) / (t[-1] - t[0]))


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


def _finish(ax: Axes, title: str, ylabel: str, xlabel: str = "time t [s]") -> None:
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
    _finish(ax_a, f"(a) Guideway, plan view (track {track.name!r}; lateral scale exaggerated)",
            "lateral position y (+ left) [m]", "position along the initial direction x [m]")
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
    _finish(ax_b, "(b) Curvature of the track (dotted: segment boundaries)",
            r"curvature $\kappa$ [$10^{-3}$ 1/m]", "distance along the track s [m]")
    _finish(ax_c, "(c) Cant of the track", r"cant angle $\theta$ [deg]",
            "distance along the track s [m]")
    return _save(fig, path)


# ------------------------------------------------------------------------------ Figure 3


def _panel_a(ax: Axes, cols: Columns, preload: float | None) -> None:
    t = cols["t_s"]
    _shade(ax, _spans_of(cols))
    for u, label, c in zip(UNITS, UNIT_LABELS, UNIT_COLORS, strict=True):
        ax.plot(t, cols[f"guide_force_{u}_N"], color=c, lw=1.5, label=label)
    if preload is None:  # the run starts at rest, where every spring carries the preload
        preload = float(np.mean([cols[f"guide_force_{u}_N"][0] for u in UNITS]))
    ax.axhline(preload, color="k", ls="--", lw=1, label=f"preload {preload:.0f} N")
    _legend_below(ax, ncol=5)
    _finish(ax, "(a) Guiding spring forces", "guide spring force [N]")


def _panel_b(ax: Axes, cols: Columns) -> None:
    _shade(ax, _spans_of(cols))
    ax.plot(cols["t_s"], cols["yaw_rate_body_rad_s"] * 1e3, color="tab:blue", lw=1.5)
    _finish(ax, "(b) Yaw angular velocity of the body relative to the track",
            "yaw rate (+ to the left) [mrad/s]")


def _panel_c(ax: Axes, cols: Columns) -> None:
    _shade(ax, _spans_of(cols))
    ax.plot(cols["t_s"], cols["y_body_m"] * 1e3, color="tab:blue", lw=1.5)
    _finish(ax, "(c) Lateral displacement of the body relative to the track",
            "y_b (+ left) [mm]")


def _panel_d(ax: Axes, cols: Columns) -> None:
    _shade(ax, _spans_of(cols))
    for end, c in (("front", "tab:blue"), ("rear", "tab:green")):
        ax.plot(cols["t_s"], cols[f"running_tire_force_{end}_N"], color=c, lw=1.5,
                label=f"{end} (one tire)")
    _legend_below(ax, ncol=2)
    _finish(ax, "(d) Lateral force of the running tires", "lateral tire force (+ left) [N]")


def _panel_e(ax: Axes, cols: Columns, g: float) -> None:
    t = cols["t_s"]
    _shade(ax, _spans_of(cols))
    ax.plot(t, cols["lat_accel_body_m_s2"], color="tab:blue", lw=1.5, label="simulated")
    qs = quasi_static_lat_accel(cols, g)
    ax.plot(t, qs, color="0.3", lw=1.2, ls=":",
            label=r"analytic quasi-static $v^2\kappa\cos\theta - g\sin\theta$")
    arcs = [sp for sp in _spans_of(cols) if sp[2] == "arc"]
    if arcs:
        a, b, _ = arcs[-1]
        steady = float(np.mean(qs[(t >= a) & (t <= b)]))
        ax.axhline(steady, color="k", ls="--", lw=1,
                   label=f"steady analytic on the arc: {steady:.4f} m/s$^2$")
    _legend_below(ax, ncol=3, fontsize=7)
    _finish(ax, "(e) Lateral acceleration of the body in the track plane",
            "lateral acceleration (+ left) [m/s$^2$]")


def plot_figure3(columns: Columns, path_prefix: str | Path, *, preload: float | None = None,
                 g: float | None = None) -> list[Path]:
    """Figure 3 of the paper, (a)-(e): five PNGs and one multi-panel PNG.

    Writes ``<prefix>a_guide_spring_forces.png``, ``<prefix>b_yaw_rate.png``,
    ``<prefix>c_lateral_displacement.png``, ``<prefix>d_running_tire_forces.png``,
    ``<prefix>e_lateral_acceleration.png`` and ``<prefix>.png`` (all five panels). The shaded
    spans are the track sections at the body C.G. (from the curvature column).

    Args:
        columns: the run's columns (:meth:`jaxtrack.Trajectory.columns` or a read CSV).
        path_prefix: e.g. ``results/simulate/figure3``.
        preload: guide-spring preload F_p [N] drawn dashed in (a); default: the forces at t = 0
            (the run starts at rest).
        g: gravitational acceleration [m/s^2] for the analytic value in (e) (default: the
            vehicle's default ``g``).

    Returns:
        The paths written.
    """
    prefix = Path(path_prefix)
    panels: list[tuple[str, Callable[[Axes], None]]] = [
        ("a_guide_spring_forces", lambda ax: _panel_a(ax, columns, preload)),
        ("b_yaw_rate", lambda ax: _panel_b(ax, columns)),
        ("c_lateral_displacement", lambda ax: _panel_c(ax, columns)),
        ("d_running_tire_forces", lambda ax: _panel_d(ax, columns)),
        ("e_lateral_acceleration", lambda ax: _panel_e(ax, columns, g)),
    ]
    paths = []
    for slug, draw in panels:
        fig = _new_figure(7.5, 4.0)
        draw(fig.subplots())
        paths.append(_save(fig, prefix.with_name(f"{prefix.name}{slug}.png")))
    fig = _new_figure(13.0, 11.0)
    axes = fig.subplots(3, 2).ravel()
    for ax, (_, draw) in zip(axes, panels, strict=False):
        draw(ax)
    axes[-1].set_axis_off()
    v = _speed(columns)
    fig.suptitle(f"Transient responses, passive vehicle at {v:.4g} m/s "
                 "(shaded: transition and arc at the body C.G.)")
    paths.append(_save(fig, prefix.with_name(f"{prefix.name}.png")))
    return paths


# ------------------------------------------------------------------------------ comparison


def plot_comparison(columns_a: Columns, columns_b: Columns, labels: Sequence[str],
                    path: str | Path, title: str = "") -> Path:
    """Two runs overlaid (e.g. passive vs active): run A solid, run B dashed.

    Panels: front and rear guide spring forces, body yaw rate, body lateral displacement,
    running tire forces, body lateral acceleration, and actuator forces when either run has
    them.

    Args:
        columns_a, columns_b: the two runs' columns.
        labels: names of the two runs, e.g. ``("passive", "active")``.
        path: PNG file to write.
        title: figure title.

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
    for ax in axes:
        _shade(ax, _spans_of(columns_a))
    f = [f"guide_force_{u}_N" for u in UNITS]
    series(axes[0], f[:2], UNIT_LABELS[:2], UNIT_COLORS[:2])
    _finish(axes[0], "Front guide spring forces", "force [N]")
    series(axes[1], f[2:], UNIT_LABELS[2:], UNIT_COLORS[2:])
    _finish(axes[1], "Rear guide spring forces", "force [N]")
    series(axes[2], ["yaw_rate_body_rad_s"], [""], ["tab:blue"], 1e3)
    _finish(axes[2], "Body yaw angular velocity", "yaw rate [mrad/s]")
    series(axes[3], ["y_body_m"], [""], ["tab:blue"], 1e3)
    _finish(axes[3], "Body lateral displacement relative to the track", "y_b [mm]")
    series(axes[4], ["running_tire_force_front_N", "running_tire_force_rear_N"],
           ["front", "rear"], ["tab:blue", "tab:green"])
    _finish(axes[4], "Running tire lateral force (one tire)", "force [N]")
    series(axes[5], ["lat_accel_body_m_s2"], [""], ["tab:blue"])
    _finish(axes[5], "Body lateral acceleration in the track plane", "acceleration [m/s$^2$]")
    if has_act:
        series(axes[6], [f"actuator_force_{u}_N" for u in UNITS], UNIT_LABELS, UNIT_COLORS)
        _finish(axes[6], "Actuator forces (signed as the spring forces)", "force [N]")
    fig.suptitle(title or f"{labels[0]} (solid) vs {labels[1]} (dashed)")
    return _save(fig, path)
