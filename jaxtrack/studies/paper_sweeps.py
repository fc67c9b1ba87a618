"""The parameter studies of section 3 of the paper (Figures 4-6 and the preload).

:func:`paper_sweeps` runs the four studies (guide-spring stiffness around the assumed
240 kN/m, speeds 12..20 m/s, the guide-arm spacing l_x alone and with the running tires tied
to it, the preload F_p) and the speed study again with the cant that the paper's printed
lateral accelerations would need, and returns the results with the numbers of the report.
:func:`jaxtrack.studies.paper_sweeps_report.render_report` turns those numbers into the
Markdown report. The figures are drawn by ``jaxtrack.plots.sweep`` (the library never imports
plotting): ``jaxtrack sweep --study paper`` draws them and fills in the numbers' ``figures``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from jaxtrack.model import paper
from jaxtrack.model.dynamics import quasi_static_lateral_acceleration
from jaxtrack.model.params import VehicleParams, default
from jaxtrack.model.track import PAPER_CANT_BASE, Track
from jaxtrack.numerics.rollout import SolverSettings
from jaxtrack.studies.grid import UNITS_ORDER, SweepResult
from jaxtrack.studies.sweep import sweep

#: The K_g study: factors on the model's (assumed) default K_g.
K_G0, KG_FACTORS = default("K_g"), (0.7, 0.8, 0.9, 1.0, 1.1, 1.19, 1.3)
SPEEDS = tuple(float(v) for v in range(12, 21))
L_X = (1.425, 1.625, 1.825, 2.025, 2.225, 2.425, 2.625)
F_P = (100.0, 200.0, 300.0, 500.0, 1000.0, 2000.0, 3000.0, 4000.0, 6000.0)
PAPER = paper.SECTION3  # the printed results of section 3 (model/paper.py)
K_GW = default("K_gw")  # guiding-tire stiffness of the paper's appendix [N/m]
#: The studies drawn as Figures 4-6 and the preload figure, in the order they run.
STUDIES = ("K_g", "speed", "l_x", "l_x_tied", "F_p")
#: The speed study with the cant the paper's printed values would need.
ALT_CANT = "speed_alt_cant"


def quasi_static(v, radius: float, theta: float, g: float):
    """Steady in-plane lateral acceleration on the arc, ``v^2/R cos(theta) - g sin(theta)``
    (:func:`jaxtrack.quasi_static_lateral_acceleration`) [m/s^2], as a NumPy array."""
    return np.asarray(quasi_static_lateral_acceleration(np.asarray(v, float), 1.0 / radius,
                                                        theta, g))


def cant_for(a12: float, a20: float, radius: float, g: float) -> dict[str, float]:
    """What the paper's two values would need: the cant angle at radius ``radius`` that gives
    ``a12`` at 12 m/s (and what it then gives at 20 m/s), and the (R, theta) pair fitting both.

    Solves ``v^2/R cos(theta) - g sin(theta) = a`` by Newton from the small-angle root.
    """
    A = 144.0 / radius
    theta = (A - a12) / g
    for _ in range(20):
        theta -= (A * math.cos(theta) - g * math.sin(theta) - a12) / (
            -A * math.sin(theta) - g * math.cos(theta))
    c_over_r = (a20 - a12) / (400.0 - 144.0)  # cos(theta)/R from the difference
    theta2 = math.asin((144.0 * c_over_r - a12) / g)
    return {"theta_deg_at_R": math.degrees(theta),
            "a20_at_that_theta": float(quasi_static(20.0, radius, theta, g)),
            "fit_R_m": math.cos(theta2) / c_over_r, "fit_theta_deg": math.degrees(theta2)}


def series(k0: float, k1: float, k_tires: float) -> dict[str, float]:
    """Guide spring in series with its two guiding tires: the unit's stiffness [kN/m]."""
    a, b = k0 * k_tires / (k0 + k_tires), k1 * k_tires / (k1 + k_tires)
    return {"base_kN_m": a / 1e3, "plus19_kN_m": b / 1e3, "change_pct": 100 * (b - a) / a}


def _pct(a: float, b: float) -> float:
    return 100.0 * (b - a) / abs(a)


@dataclass(frozen=True)
class PaperSweeps:
    """What :func:`paper_sweeps` returns.

    Attributes:
        results: ``{study: SweepResult}``, the keys of :data:`STUDIES` and :data:`ALT_CANT`.
        numbers: the report's numbers (the JSON twin of the report); its ``figures`` is empty
            until the caller draws them.
        cants: ``{label: (SweepResult over speed, cant angle [rad], radius [m])}``: the
            printed cant and the one the printed values would need (``plot_speed_cant``).
    """

    results: dict[str, SweepResult]
    numbers: dict[str, Any]
    cants: dict[str, tuple[SweepResult, float, float]]


def paper_sweeps(vehicle: VehicleParams | None = None, track: Track | None = None, *,
                 settings: SolverSettings | None = None, n_save: int = 1201,
                 duration: float | None = None, chunk_size: int | None = None,
                 progress: bool = True) -> PaperSweeps:
    """Run the studies of section 3 and compute the numbers of their report.

    Args:
        vehicle, track: the base vehicle and track (default: the paper's).
        settings, n_save, duration, chunk_size, progress: passed to every
            :func:`~jaxtrack.sweep`.
    """
    vehicle = vehicle or VehicleParams.paper()
    track = track or Track.paper()
    settings = settings or SolverSettings()
    opts = dict(settings=settings, n_save=n_save, duration=duration, chunk_size=chunk_size,
                progress=progress)
    timings: dict[str, float] = {}
    results: dict[str, SweepResult] = {}

    def timed(key, trk=track, **kw):
        t0 = time.perf_counter()
        results[key] = sweep(vehicle, trk, **kw, **opts)
        timings[key] = time.perf_counter() - t0
        return results[key]

    kg = timed("K_g", speeds=20.0, K_g=[K_G0 * f for f in KG_FACTORS])
    sp = timed("speed", speeds=SPEEDS)
    timed("l_x", speeds=20.0, l_x=L_X)
    # The paper's eq. (4) puts the running tires at +-l_x: move them with the guide arms.
    timed("l_x_tied", speeds=20.0, l_x=L_X, ties={"l_r": "l_x"})
    timed("F_p", speeds=20.0, F_p=F_P)
    # What the printed 0.05 -> 0.37 m/s^2 would need: the cant that gives 0.05 at 12 m/s.
    theta0 = float(np.max(np.abs(np.asarray(track.cant_start))))
    radius = 1.0 / float(np.max(np.abs(np.asarray(track.curvature_start))))
    g = float(vehicle.g)
    need = cant_for(PAPER["lat_accel_12_m_s2"], PAPER["lat_accel_20_m_s2"], radius, g)
    cant_m = PAPER_CANT_BASE * math.sin(math.radians(need["theta_deg_at_R"]))
    alt = Track.from_dict({**track.to_dict(), "segment": [
        {**s, "cant_m": cant_m} if s["type"] == "arc" else s
        for s in track.to_dict()["segment"]]})
    sp_alt = timed(ALT_CANT, trk=alt, speeds=SPEEDS)

    numbers = _numbers(kg, sp, results["l_x"], results["l_x_tied"], results["F_p"], sp_alt,
                       theta0, radius, need, cant_m, g)
    numbers["timings_s"] = timings
    numbers["figures"] = []
    numbers["settings"] = {"n_save": n_save, "duration": duration, "chunk_size": chunk_size,
                           "solver": settings.solver,
                           "guide_force_tol_N": settings.guide_force_tol}
    numbers["sweep_info"] = {k: {i: results[k].info[i] for i in (
        "solver", "levels", "n_save", "chunk_size", "devices", "compile_s", "run_s")}
        for k in STUDIES}
    cants = {f"cant {math.degrees(theta0):.2f} deg (paper)": (sp, theta0, radius),
             f"cant {need['theta_deg_at_R']:.2f} deg": (sp_alt, math.radians(
                 need["theta_deg_at_R"]), radius)}
    return PaperSweeps(results, numbers, cants)


def _row(res, i) -> dict[str, float]:
    s = res.summary
    forces = [float(np.ravel(s[f"peak_guide_force_{u}_N"])[i]) for u in UNITS_ORDER]
    return {
        "peak_lat_accel_m_s2": float(np.ravel(s["peak_lat_accel_body_m_s2"])[i]),
        "steady_lat_accel_m_s2": float(np.ravel(s["steady_lat_accel_body_m_s2"])[i]),
        "peak_abs_yaw_rate_rad_s": abs(float(np.ravel(s["peak_yaw_rate_body_rad_s"])[i])),
        "peak_abs_y_body_m": abs(float(np.ravel(s["peak_y_body_m"])[i])),
        "peak_guide_force_N": max(forces),
        "peak_guide_force_by_unit_N": dict(zip(UNITS_ORDER, forces, strict=True)),
        "min_guide_tire_deflection_m": float(np.ravel(s["min_guide_tire_deflection_m"])[i]),
        "contact_lost": bool(np.ravel(s["contact_lost"])[i]),
        "failed": bool(np.ravel(res.failed)[i]),
    }


def _numbers(kg, sp, lx, lx_tied, fp, sp_alt, theta0, radius, need, cant_m, g
             ) -> dict[str, Any]:
    kg_vals = kg.axes["K_g"]
    i0 = int(np.argmin(abs(kg_vals - K_G0)))
    i1 = int(np.argmin(abs(kg_vals - 1.19 * K_G0)))
    r0, r1 = _row(kg, i0), _row(kg, i1)
    v = sp.axes["speed"]
    rows_v = [_row(sp, i) for i in range(len(v))]
    rows_alt = [_row(sp_alt, i) for i in range(len(v))]
    i12, i20 = int(np.argmin(abs(v - 12))), int(np.argmin(abs(v - 20)))
    return {
        "paper": PAPER,
        "K_g": {
            "values_N_per_m": kg_vals.tolist(), "rows": [_row(kg, i) for i in
                                                         range(len(kg_vals))],
            "base_N_per_m": float(kg_vals[i0]), "plus19_N_per_m": float(kg_vals[i1]),
            "lat_accel_peak_change_pct": _pct(abs(r0["peak_lat_accel_m_s2"]),
                                              abs(r1["peak_lat_accel_m_s2"])),
            "lat_accel_steady_change_pct": _pct(abs(r0["steady_lat_accel_m_s2"]),
                                                abs(r1["steady_lat_accel_m_s2"])),
            "yaw_rate_peak_change_pct": _pct(r0["peak_abs_yaw_rate_rad_s"],
                                             r1["peak_abs_yaw_rate_rad_s"]),
            "guide_force_peak_change_pct": _pct(r0["peak_guide_force_N"],
                                                r1["peak_guide_force_N"]),
            "yaw_rate_elasticity": math.log(r1["peak_abs_yaw_rate_rad_s"]
                                            / r0["peak_abs_yaw_rate_rad_s"])
                                   / math.log(kg_vals[i1] / kg_vals[i0]),
            "series": series(kg_vals[i0], kg_vals[i1], 2 * K_GW),
        },
        "speed": {
            "values_m_s": v.tolist(), "rows": rows_v,
            "quasi_static_m_s2": quasi_static(v, radius, theta0, g).tolist(),
            "cant_deg": math.degrees(theta0), "radius_m": radius,
            "balance_speed_m_s": math.sqrt(g * radius * math.tan(theta0)),
            "lat_accel_peak_12_20_m_s2": [rows_v[i12]["peak_lat_accel_m_s2"],
                                          rows_v[i20]["peak_lat_accel_m_s2"]],
            "lat_accel_steady_12_20_m_s2": [rows_v[i12]["steady_lat_accel_m_s2"],
                                            rows_v[i20]["steady_lat_accel_m_s2"]],
            "yaw_rate_peak_12_20_rad_s": [rows_v[i12]["peak_abs_yaw_rate_rad_s"],
                                          rows_v[i20]["peak_abs_yaw_rate_rad_s"]],
        },
        "what_it_would_take": {
            **need, "cant_m": cant_m,
            "model_rows": rows_alt,
            "model_peak_12_20_m_s2": [rows_alt[i12]["peak_lat_accel_m_s2"],
                                      rows_alt[i20]["peak_lat_accel_m_s2"]],
            "model_steady_12_20_m_s2": [rows_alt[i12]["steady_lat_accel_m_s2"],
                                        rows_alt[i20]["steady_lat_accel_m_s2"]],
        },
        "l_x": {"values_m": lx.axes["l_x"].tolist(),
                "rows": [_row(lx, i) for i in range(len(lx.axes["l_x"]))],
                "rows_l_r_tied": [_row(lx_tied, i) for i in range(len(lx.axes["l_x"]))]},
        "F_p": {"values_N": fp.axes["F_p"].tolist(),
                "rows": [_row(fp, i) for i in range(len(fp.axes["F_p"]))]},
    }


__all__ = ["PaperSweeps", "paper_sweeps", "quasi_static", "cant_for", "series", "STUDIES",
           "ALT_CANT", "K_G0", "KG_FACTORS", "SPEEDS", "L_X", "F_P", "PAPER", "K_GW"]
