"""Figures of the parameter studies (the paper's Figures 4-6 and the preload study), as PNGs.

Sits on top of the library and is never imported by it. Like :mod:`jaxtrack.plots`, uses
matplotlib's object API with the Agg renderer (no pyplot, no global backend switch). Every
function takes a :class:`~jaxtrack.SweepResult` and a path, writes a PNG and returns its path.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from jaxtrack.io import save_figure
from jaxtrack.model.dynamics import CURVE_UNIT_NAMES, quasi_static_lateral_acceleration
from jaxtrack.model.params import default
from jaxtrack.plots.context import wrap

UNITS = CURVE_UNIT_NAMES
UNIT_LABELS = ("front inner", "front outer", "rear inner", "rear outer")
UNIT_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red")
DPI = 150
# Axis label and scale of the swept field in the figures.
AXIS_LABELS = {
    "speed": ("vehicle speed v [m/s]", 1.0),
    "K_g": ("guide-spring stiffness K_g [kN/m]", 1e-3),
    "l_x": ("half spacing of the guide arms l_x [m]", 1.0),
    "F_p": ("guide-spring preload F_p [kN]", 1e-3),
}


STYLES = ("-", "--", ":", "-.")


def _value(value: float, name: str) -> str:
    """A family member's value in the figure's unit (kN/m for K_g, kN for F_p)."""
    scale = AXIS_LABELS.get(name, ("", 1.0))[1]
    return f"{value * scale:g}"


def _axis_label(name: str, unit: str) -> tuple[str, float]:
    return AXIS_LABELS.get(name, (f"{name} [{unit}]", 1.0))


def _squeeze(result, axis: str):
    """``(x, family_name, family_values, select)`` for a result varying along ``axis`` and at
    most one other axis (drawn as a family of lines)."""
    if axis not in result.axes:
        raise ValueError(f"no axis {axis!r}; axes: {', '.join(result.axes)}")
    others = [n for n, v in result.axes.items() if n != axis and len(v) > 1]
    if len(others) > 1:
        raise ValueError(f"plot_effect draws {axis!r} and at most one other varying axis; "
                         f"also varying: {others} (use result.sel(...))")
    family = others[0] if others else None
    fam_vals = result.axes[family] if family else [None]

    def select(key, value):
        sub = result.sel(**{family: value}) if family else result
        arr = np.asarray(sub.summary[key], float)
        return arr.reshape(-1) if arr.ndim else arr[None]

    return result.axes[axis], family, fam_vals, select


def _split_at_sign_changes(x: np.ndarray, y: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Runs of ``(x, y)`` of one sign: a signed peak (the value of largest magnitude) jumps
    from one extreme to the other where the sign changes, so no line may join the two."""
    sign = np.sign(y)
    cut = np.flatnonzero((sign[1:] * sign[:-1]) < 0) + 1
    return list(zip(np.split(x, cut), np.split(y, cut), strict=True))


def plot_effect(result, axis: str, path: str | Path, *, title: str | None = None,
                caption: str = "") -> Path:
    """Peak lateral acceleration, peak yaw rate and peak guide forces against ``axis``.

    Three panels as in the paper's Figures 4-6: (a) the body's lateral acceleration, signed
    peak (largest magnitude; its line is broken where the sign changes, since the peak jumps
    between the two extremes there) and steady-curve value; (b) the largest yaw rate
    magnitude; (c) the largest guide-spring force of each unit (preload included). Failed
    runs are gaps. ``caption``: the line under the title that names the track, the vehicle
    and the fixed values (:func:`jaxtrack.plots.context.caption`).
    """
    x, family, fam_vals, select = _squeeze(result, axis)
    xlabel, xs = _axis_label(axis, result.units[axis])
    shown = list(fam_vals)
    if len(shown) > len(STYLES):  # one line style per member: the ends and evenly between
        pick = np.unique(np.round(np.linspace(0, len(shown) - 1, len(STYLES))).astype(int))
        shown = [shown[i] for i in pick]
    fig = Figure(figsize=(11.0, 4.0), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axs = fig.subplots(1, 3)
    for k, fv in enumerate(shown):
        ls = STYLES[k]
        first = k == 0
        peak = select("peak_lat_accel_body_m_s2", fv)
        steady = select("steady_lat_accel_body_m_s2", fv)
        for j, (xp, yp) in enumerate(_split_at_sign_changes(x * xs, peak)):
            axs[0].plot(xp, yp, "o" + ls, color="tab:blue", ms=4,
                        label="signed peak (largest magnitude)" if first and j == 0 else None)
        axs[0].plot(x * xs, steady, "s" + ls, color="tab:gray", ms=3, mfc="none",
                    label="steady curve" if first else None)
        yaw = np.abs(select("peak_yaw_rate_body_rad_s", fv)) * 1e3
        axs[1].plot(x * xs, yaw, "o" + ls, color="tab:purple", ms=4)
        for u, lab, c in zip(UNITS, UNIT_LABELS, UNIT_COLORS, strict=True):
            f = select(f"peak_guide_force_{u}_N", fv) * 1e-3
            axs[2].plot(x * xs, f, "o" + ls, color=c, ms=3, label=lab if first else None)
    axs[0].axhline(0.0, color="k", lw=0.6)
    axs[0].set_ylabel("body lateral acceleration [m/s$^2$]")
    axs[0].set_title("(a) lateral acceleration", fontsize=10)
    axs[1].set_ylabel("largest |yaw rate| [mrad/s]")
    axs[1].set_title("(b) yaw angular velocity", fontsize=10)
    axs[2].set_ylabel("peak guide-spring force [kN]")
    axs[2].set_title("(c) guide-spring forces (preload included)", fontsize=10)
    for ax in axs:
        ax.set_xlabel(xlabel)
        ax.grid(True, lw=0.4, alpha=0.6)
    for ax, ncol in ((axs[0], 1), (axs[2], 2)):  # below the panel, off the data
        ax.legend(fontsize=7, ncol=ncol, loc="upper center", bbox_to_anchor=(0.5, -0.2),
                  frameon=False)
    if family:  # the line style of each member of the family, once for the figure
        handles = [Line2D([], [], color="k", ls=STYLES[k], lw=1.2) for k in range(len(shown))]
        labels = [_value(fv, family) for fv in shown]
        more = "" if len(shown) == len(fam_vals) else f" ({len(shown)} of {len(fam_vals)} values)"
        fig.legend(handles, labels, loc="outside lower center", ncol=len(shown), fontsize=7.5,
                   frameon=False, title_fontsize=7.5,
                   title=f"line style: {_axis_label(family, result.units[family])[0]}{more}")
    failed = int(np.sum(result.failed))
    note = f" ({failed} failed runs not drawn)" if failed else ""
    fig.suptitle("\n".join([(title or f"Effect of {axis}") + note, *wrap(caption, 160)]),
                 fontsize=10)
    return save_figure(fig, path, dpi=DPI)  # atomic: temporary file renamed into place


# The paper's figures: study name -> (axis, file name, title).
PAPER_FIGURES = {
    "K_g": ("K_g", "figure4_guide_spring_stiffness.png",
            "Figure 4: effect of the guide-spring stiffness (v = 20 m/s)"),
    "speed": ("speed", "figure5_speed.png", "Figure 5: effect of the vehicle speed"),
    "l_x": ("l_x", "figure6_l_x.png",
            "Figure 6: effect of the guide-arm spacing l_x (v = 20 m/s)"),
    "F_p": ("F_p", "preload_study.png", "Preload study: effect of F_p (v = 20 m/s)"),
}


def plot_paper_studies(results: dict, directory: str | Path, caption: str = "") -> list[Path]:
    """Figures 4-6 and the preload study from ``{study: SweepResult}`` (keys of
    :data:`PAPER_FIGURES`; missing studies are skipped); ``caption`` names the vehicle and
    the track under each title."""
    d = Path(directory)
    paths = []
    for key, (axis, name, title) in PAPER_FIGURES.items():
        if key in results:
            paths.append(plot_effect(results[key], axis, d / name, title=title,
                                     caption=caption))
    return paths


def plot_speed_cant(results: dict, directory: str | Path, paper: tuple | None = None) -> Path:
    """Peak and steady lateral acceleration against speed for several cants, with the
    paper's two printed values and the quasi-static curve of each cant.

    ``results``: ``{label: (SweepResult over speed, cant angle [rad], radius [m])}``;
    ``paper``: the printed values at 12 and 20 m/s [m/s^2] (default: ``model/paper.py``).
    """
    if paper is None:
        from jaxtrack.model.paper import SECTION3

        paper = (SECTION3["lat_accel_12_m_s2"], SECTION3["lat_accel_20_m_s2"])
    fig = Figure(figsize=(6.0, 4.0), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    colors = ["tab:blue", "tab:red", "tab:green", "tab:purple"]
    for k, (label, (res, theta, radius)) in enumerate(results.items()):
        v = res.axes["speed"]
        c = colors[k % len(colors)]
        peak = np.asarray(res.summary["peak_lat_accel_body_m_s2"], float).reshape(len(v), -1)
        steady = np.asarray(res.summary["steady_lat_accel_body_m_s2"], float).reshape(
            len(v), -1)
        ax.plot(v, peak[:, 0], "o-", color=c, ms=4, label=f"peak, {label}")
        ax.plot(v, steady[:, 0], "s--", color=c, ms=3, mfc="none", label=f"steady, {label}")
        vv = np.linspace(v.min(), v.max(), 100)
        ax.plot(vv, quasi_static_lateral_acceleration(vv, 1.0 / radius, theta, default("g")), ":",
                color=c,
                lw=1, label=f"$v^2/R\\,\\cos\\theta - g\\sin\\theta$, {label}")
    ax.plot([12.0, 20.0], list(paper), "k*", ms=10, label="paper (section 3)")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("vehicle speed v [m/s]")
    ax.set_ylabel("body lateral acceleration [m/s$^2$]")
    ax.set_title("Lateral acceleration against speed: cant and the paper's values", fontsize=9)
    ax.grid(True, lw=0.4, alpha=0.6)
    ax.legend(fontsize=6.5)
    return save_figure(fig, Path(directory) / "speed_cant_check.png", dpi=DPI)
