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

Columns = dict[str, np.ndarray]
UNITS = CURVE_UNIT_NAMES
STYLES = ({"color": "0.25", "lw": 1.6}, {"color": "tab:red", "lw": 1.4},
          {"color": "tab:blue", "lw": 1.4}, {"color": "tab:green", "lw": 1.4})
DPI = 150


def _figure(width: float = 6.4, height: float = 3.6) -> Figure:
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _shade_curve(ax, cols: Columns) -> None:
    """Shade the transition (light) and the circular arc (darker) from the curvature."""
    t, k = cols["t_s"], np.abs(cols["curvature_1_m"])
    if not np.any(k > 0):
        return
    kmax = k.max()
    arc = k > 0.98 * kmax
    trans = (k > 0.02 * kmax) & ~arc
    for mask, color, label in ((trans, "#fff2cc", "transition"), (arc, "#dbe9f6", "arc")):
        if mask.any():
            ax.fill_between(t, 0, 1, where=mask, color=color, transform=ax.get_xaxis_transform(),
                            lw=0, label=label, zorder=0)


def _save(fig: Figure, path: Path) -> Path:
    """Write the figure atomically (temporary file renamed into place, jaxtrack.io)."""
    return save_figure(fig, path)


def _time_plot(runs: Mapping[str, Columns], key: str, scale: float, ylabel: str, title: str,
               path: Path) -> Path:
    fig = _figure()
    ax = fig.add_subplot()
    first = next(iter(runs.values()))
    _shade_curve(ax, first)
    for (label, c), style in zip(runs.items(), STYLES, strict=False):
        ax.plot(c["t_s"], c[key] * scale, label=label, **style)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return _save(fig, path)


def plot_figure9(runs: Mapping[str, Columns], path: str | Path) -> Path:
    """Figure 9: body lateral displacement y_b [mm], passive and active."""
    return _time_plot(runs, "y_body_m", 1e3, "body lateral displacement y_b [mm]",
                      "Figure 9: lateral displacement of the vehicle body", Path(path))


def plot_figure10(runs: Mapping[str, Columns], path: str | Path) -> Path:
    """Figure 10: body yaw angle phi_b [mrad], passive and active."""
    return _time_plot(runs, "yaw_body_rad", 1e3, "body yaw angle phi_b [mrad]",
                      "Figure 10: yaw angle of the vehicle body", Path(path))


def plot_figure11(runs: Mapping[str, Columns], path: str | Path) -> Path:
    """Figure 11: front inner guide force [N]: spring (solid) and spring + actuator (dashed)."""
    fig = _figure()
    ax = fig.add_subplot()
    first = next(iter(runs.values()))
    _shade_curve(ax, first)
    for (label, c), style in zip(runs.items(), STYLES, strict=False):
        ax.plot(c["t_s"], c["guide_force_front_inner_N"], label=f"{label}: spring", **style)
        if "actuator_force_front_inner_N" in c:
            total = c["guide_force_front_inner_N"] + c["actuator_force_front_inner_N"]
            ax.plot(c["t_s"], total, ls="--", label=f"{label}: spring + actuator", **style)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("front inner guide force [N]")
    ax.set_title("Figure 11: front inner guiding force", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    return _save(fig, Path(path))


def plot_actuators(runs: Mapping[str, Columns], path: str | Path) -> Path:
    """Actuator forces [N] of each active run (one panel per run, one line per unit)."""
    active = {k: c for k, c in runs.items() if "actuator_force_front_inner_N" in c}
    if not active:
        raise ValueError("no active run (no actuator_force_* columns) to plot")
    fig = _figure(6.4, 2.4 + 1.6 * len(active))
    axes = fig.subplots(len(active), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (label, c) in zip(axes, active.items(), strict=True):
        _shade_curve(ax, c)
        for unit, color in zip(UNITS, ("tab:blue", "tab:orange", "tab:green", "tab:red"),
                               strict=True):
            ax.plot(c["t_s"], c[f"actuator_force_{unit}_N"], color=color, lw=1.2,
                    label=unit.replace("_", " "))
        ax.set_ylabel("actuator force [N]")
        ax.set_title(label, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=3, loc="best")
    axes[-1].set_xlabel("time t [s]")
    return _save(fig, Path(path))


def plot_active(runs: Mapping[str, Columns], out_dir: str | Path, prefix: str = ""
                ) -> list[Path]:
    """All four figures in ``out_dir``: ``<prefix>figure9_lateral_displacement.png``,
    ``<prefix>figure10_yaw_angle.png``, ``<prefix>figure11_front_inner_guide_force.png`` and
    (with an active run) ``<prefix>actuator_forces.png``."""
    d = Path(out_dir)
    out = [plot_figure9(runs, d / f"{prefix}figure9_lateral_displacement.png"),
           plot_figure10(runs, d / f"{prefix}figure10_yaw_angle.png"),
           plot_figure11(runs, d / f"{prefix}figure11_front_inner_guide_force.png")]
    if any("actuator_force_front_inner_N" in c for c in runs.values()):
        out.append(plot_actuators(runs, d / f"{prefix}actuator_forces.png"))
    return out
