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

from jaxtrack.io import save_figure
from jaxtrack.model.dynamics import CURVE_UNIT_NAMES, quasi_static_lateral_acceleration
from jaxtrack.model.params import default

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


def plot_effect(result, axis: str, path: str | Path, *, title: str | None = None) -> Path:
    """Peak lateral acceleration, peak yaw rate and peak guide forces against ``axis``.

    Three panels as in the paper's Figures 4-6: (a) the body's lateral acceleration, signed
    peak (largest magnitude) and steady-curve value; (b) the largest yaw rate magnitude;
    (c) the largest guide-spring force of each unit (preload included). Failed runs are gaps.
    """
    x, family, fam_vals, select = _squeeze(result, axis)
    xlabel, xs = _axis_label(axis, result.units[axis])
    fig = Figure(figsize=(11.0, 3.6), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axs = fig.subplots(1, 3)
    styles = ["-", "--", ":", "-."]
    for k, fv in enumerate(fam_vals):
        ls = styles[k % len(styles)]
        tag = "" if family is None else f", {family} = {fv:g} {result.units[family]}"
        peak = select("peak_lat_accel_body_m_s2", fv)
        steady = select("steady_lat_accel_body_m_s2", fv)
        axs[0].plot(x * xs, peak, "o" + ls, color="tab:blue", ms=4, label="peak" + tag)
        axs[0].plot(x * xs, steady, "s" + ls, color="tab:gray", ms=3, mfc="none",
                    label="steady curve" + tag)
        yaw = np.abs(select("peak_yaw_rate_body_rad_s", fv)) * 1e3
        axs[1].plot(x * xs, yaw, "o" + ls, color="tab:purple", ms=4,
                    label="|peak|" + tag if family else None)
        for u, lab, c in zip(UNITS, UNIT_LABELS, UNIT_COLORS, strict=True):
            f = select(f"peak_guide_force_{u}_N", fv) * 1e-3
            axs[2].plot(x * xs, f, "o" + ls, color=c, ms=3, label=lab if k == 0 else None)
    axs[0].axhline(0.0, color="k", lw=0.6)
    axs[0].set_ylabel("body lateral acceleration [m/s$^2$]")
    axs[0].set_title("(a) lateral acceleration")
    axs[1].set_ylabel("largest |yaw rate| [mrad/s]")
    axs[1].set_title("(b) yaw angular velocity")
    axs[2].set_ylabel("peak guide-spring force [kN]")
    axs[2].set_title("(c) guide-spring forces")
    for ax in axs:
        ax.set_xlabel(xlabel)
        ax.grid(True, lw=0.4, alpha=0.6)
    axs[0].legend(fontsize=7)
    axs[2].legend(fontsize=7, ncol=2)
    if family:
        axs[1].legend(fontsize=7)
    failed = int(np.sum(result.failed))
    note = f" ({failed} failed runs not drawn)" if failed else ""
    fig.suptitle((title or f"Effect of {axis}") + note, fontsize=10)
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


def plot_paper_studies(results: dict, directory: str | Path) -> list[Path]:
    """Figures 4-6 and the preload study from ``{study: SweepResult}`` (keys of
    :data:`PAPER_FIGURES`; missing studies are skipped)."""
    d = Path(directory)
    paths = []
    for key, (axis, name, title) in PAPER_FIGURES.items():
        if key in results:
            paths.append(plot_effect(results[key], axis, d / name, title=title))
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
