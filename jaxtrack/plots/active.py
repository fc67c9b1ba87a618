"""Passive versus active guidance: the paper's Figures 9-11 and the actuator forces, as PNG.

Sits on top of the library and is never imported by it. matplotlib's object API with the Agg
canvas (no pyplot, no global backend switch). Every function takes ``{label: columns}`` with
the columns of :meth:`jaxtrack.Trajectory.columns` (the first entry is the reference, usually
the passive run) and a path, writes PNGs and returns their paths.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from jaxtrack.io import save_figure
from jaxtrack.model.dynamics import CURVE_UNIT_NAMES
from jaxtrack.plots.context import (
    LABEL_PAD,
    caption,
    legend_outside,
    sections,
    shade_sections,
    titled,
    wrap,
)

Columns = dict[str, np.ndarray]
UNITS = CURVE_UNIT_NAMES
STYLES = ({"color": "0.25", "lw": 1.6}, {"color": "tab:red", "lw": 1.4},
          {"color": "tab:blue", "lw": 1.4}, {"color": "tab:green", "lw": 1.4})
DPI = 150


def _figure(width: float = 6.4, height: float = 3.6) -> Figure:
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: Path) -> Path:
    """Write the figure atomically (temporary file renamed into place, jaxtrack.io)."""
    return save_figure(fig, path)


def _context(runs: Mapping[str, Columns], track, vehicle) -> tuple[list, str]:
    """The shaded sections and the caption line of the runs (one track, speed, vehicle; the
    legend names the controllers)."""
    first = next(iter(runs.values()))
    return sections(first, track), caption(first, track=track, vehicle=vehicle,
                                           controller=None)


def _time_plot(runs: Mapping[str, Columns], key: str, scale: float, ylabel: str, title: str,
               path: Path, track=None, vehicle=None) -> Path:
    fig = _figure(6.8, 4.6)
    ax = fig.add_subplot()
    spans, context = _context(runs, track, vehicle)
    shade_sections(ax, spans)
    for (label, c), style in zip(runs.items(), STYLES, strict=False):
        ax.plot(c["t_s"], c[key] * scale, label=label, **style)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
    titled(ax, title, context)
    ax.grid(alpha=0.3)
    ax.margins(x=0)
    legend_outside(fig, ax, ncol=min(len(runs), 3), fontsize=8)
    return _save(fig, path)


def plot_figure9(runs: Mapping[str, Columns], path: str | Path, *, track=None,
                 vehicle=None) -> Path:
    """Figure 9: body lateral displacement y_b [mm], passive and active."""
    return _time_plot(runs, "y_body_m", 1e3, "body lateral displacement y_b [mm]",
                      "Figure 9: lateral displacement of the vehicle body", Path(path),
                      track, vehicle)


def plot_figure10(runs: Mapping[str, Columns], path: str | Path, *, track=None,
                  vehicle=None) -> Path:
    """Figure 10: body yaw angle phi_b [mrad], passive and active."""
    return _time_plot(runs, "yaw_body_rad", 1e3, "body yaw angle phi_b [mrad]",
                      "Figure 10: yaw angle of the vehicle body", Path(path), track, vehicle)


def plot_figure11(runs: Mapping[str, Columns], path: str | Path, *, track=None,
                  vehicle=None) -> Path:
    """Figure 11: front inner guide force [N]: spring (solid) and spring + actuator (dashed)."""
    fig = _figure(6.8, 4.9)
    ax = fig.add_subplot()
    spans, context = _context(runs, track, vehicle)
    shade_sections(ax, spans)
    for (label, c), style in zip(runs.items(), STYLES, strict=False):
        ax.plot(c["t_s"], c["guide_force_front_inner_N"], label=f"{label}: spring", **style)
        if "actuator_force_front_inner_N" in c:
            total = c["guide_force_front_inner_N"] + c["actuator_force_front_inner_N"]
            ax.plot(c["t_s"], total, ls="--", label=f"{label}: spring + actuator", **style)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("front inner guide force [N]")
    titled(ax, "Figure 11: front inner guiding force", context)
    ax.grid(alpha=0.3)
    ax.margins(x=0)
    legend_outside(fig, ax, ncol=2, fontsize=7.5)
    return _save(fig, Path(path))


def plot_actuators(runs: Mapping[str, Columns], path: str | Path, *, track=None,
                   vehicle=None) -> Path:
    """Actuator forces [N] of each active run (one panel per run, one line per unit)."""
    active = {k: c for k, c in runs.items() if "actuator_force_front_inner_N" in c}
    if not active:
        raise ValueError("no active run (no actuator_force_* columns) to plot")
    fig = _figure(6.8, 2.6 + 1.8 * len(active))
    axes = fig.subplots(len(active), 1, sharex=True, squeeze=False)[:, 0]
    spans, context = _context(runs, track, vehicle)
    for ax, (label, c) in zip(axes, active.items(), strict=True):
        shade_sections(ax, spans, label=ax is axes[0])
        for unit, color in zip(UNITS, ("tab:blue", "tab:orange", "tab:green", "tab:red"),
                               strict=True):
            ax.plot(c["t_s"], c[f"actuator_force_{unit}_N"], color=color, lw=1.2,
                    label=unit.replace("_", " "))
        ax.set_ylabel("actuator force [N]")
        ax.set_title(label, fontsize=9, pad=LABEL_PAD if ax is axes[0] else 4)
        ax.grid(alpha=0.3)
        ax.margins(x=0)
    axes[-1].set_xlabel("time t [s]")
    legend_outside(fig, axes[0], ncol=4, fontsize=7.5)
    fig.suptitle("\n".join(["Actuator forces of the active runs", *wrap(context, 100)]),
                 fontsize=9)
    return _save(fig, Path(path))


def plot_active(runs: Mapping[str, Columns], out_dir: str | Path, prefix: str = "", *,
                track=None, vehicle=None) -> list[Path]:
    """All four figures in ``out_dir``: ``<prefix>figure9_lateral_displacement.png``,
    ``<prefix>figure10_yaw_angle.png``, ``<prefix>figure11_front_inner_guide_force.png`` and
    (with an active run) ``<prefix>actuator_forces.png``. ``track`` and ``vehicle`` (the
    runs') give the exact section boundaries and the caption line; the legend names the
    runs."""
    d = Path(out_dir)
    kw = {"track": track, "vehicle": vehicle}
    out = [plot_figure9(runs, d / f"{prefix}figure9_lateral_displacement.png", **kw),
           plot_figure10(runs, d / f"{prefix}figure10_yaw_angle.png", **kw),
           plot_figure11(runs, d / f"{prefix}figure11_front_inner_guide_force.png", **kw)]
    if any("actuator_force_front_inner_N" in c for c in runs.values()):
        out.append(plot_actuators(runs, d / f"{prefix}actuator_forces.png", **kw))
    return out
