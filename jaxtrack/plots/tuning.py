"""Figures of a tuning run (``jaxtrack tune``): convergence, and the tuned design against its start.

Sits on top of the library and is never imported by it; takes plain data (a tuning history as a
list of dicts, and columns dicts of :meth:`jaxtrack.Trajectory.columns`), writes PNGs through
:func:`jaxtrack.io.save_figure` and returns their paths. The track sections are shaded by the
one rule of :func:`jaxtrack.plots.context.sections`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from jaxtrack.io import save_figure
from jaxtrack.plots.context import SECTION_COLORS, sections
from jaxtrack.plots.figures import DPI

Columns = dict[str, np.ndarray]


def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def plot_convergence(steps: Sequence[float], objective: Sequence[float],
                     objective_exact: Sequence[float], path: str | Path, *,
                     per_speed: Mapping[float, Sequence[float]] | None = None,
                     title: str) -> Path:
    """The objective against the optimiser step: the aggregate (smooth, and with exact peaks)
    and the cost at each speed (``per_speed``: ``{speed [m/s]: costs}``), in the objective's
    normalised units (each term about 1 at the start)."""
    steps = np.asarray(steps, dtype=float)
    fig = _figure(7.5, 4.0)
    ax = fig.add_subplot()
    # the aggregate first and light, so the speed that sets it stays visible on top of it
    ax.plot(steps, objective, "-", color="0.6", lw=4.0,
            label="objective (smooth:\nwhat the gradient sees)")
    ax.plot(steps, objective_exact, "k--", lw=1.2, label="objective\n(exact peaks)")
    marker = "o" if len(steps) <= 30 else None
    for v, costs in (per_speed or {}).items():
        ax.plot(steps, costs, lw=1.2, marker=marker, ms=3, label=f"cost at {float(v):g} m/s")
    ax.set_xlabel("optimiser step")
    ax.set_ylabel("cost (normalised at the start)")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    return save_figure(fig, path, dpi=DPI)


# (column, label, scale, unit) of the comparison's panels
PANELS = (
    ("guide_force_front_inner_N", "front inner guide force", 1.0, "N"),
    ("guide_force_rear_inner_N", "rear inner guide force", 1.0, "N"),
    ("yaw_rate_body_rad_s", "body yaw rate", 1e3, "mrad/s"),
    ("actuator_force_front_inner_N", "front inner actuator force", 1.0, "N"),
)


def plot_tuned_vs_start(runs: Mapping[str, Columns], path: str | Path, *, title: str,
                        panels: Sequence[tuple[str, str, float, str]] = PANELS,
                        track=None) -> Path:
    """The start and the tuned design over the run, one panel per quantity of ``panels``
    (default: the inner guide forces, the body yaw rate and the front inner actuator force),
    the track's transition and arc shaded (``track``: the run's :class:`~jaxtrack.Track`, for the
    exact boundaries). ``runs``: ``{label: columns}``, start first."""
    first = next(iter(runs.values()))
    panels = [p for p in panels if p[0] in first]
    fig = _figure(7.0, 1.9 * len(panels) + 0.8)
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    spans = (sections(first, track) if track is not None or {"curvature_1_m", "s_m"} <= set(first)
             else [])
    styles = ({"color": "0.45", "ls": "--", "lw": 1.3}, {"color": "tab:blue", "lw": 1.6},
              {"color": "tab:red", "lw": 1.2})
    for ax, (key, label, scale, unit) in zip(axes, panels, strict=True):
        for a, b, kind in spans:
            if kind != "straight":
                ax.axvspan(a, b, color=SECTION_COLORS[kind], zorder=0, lw=0)
        for (name, c), style in zip(runs.items(), styles, strict=False):
            ax.plot(c["t_s"], np.asarray(c[key]) * scale, label=name, **style)
        ax.set_ylabel(f"{label}\n[{unit}]", fontsize=8)
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    kinds = sorted({k for *_, k in spans if k != "straight"})
    from matplotlib.patches import Patch

    handles += [Patch(color=SECTION_COLORS[k]) for k in kinds]
    labels += [f"{k} (shaded)" for k in kinds]
    fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), fontsize=7.5)
    axes[-1].set_xlabel("time t [s]")
    fig.suptitle(title, fontsize=9)
    return save_figure(fig, path, dpi=DPI)


__all__ = ["plot_convergence", "plot_tuned_vs_start", "PANELS"]
