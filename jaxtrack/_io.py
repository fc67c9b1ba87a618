"""Open-format output of runs: named columns with units, CSV, JSON summaries."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ._dynamics import TIRE_NAMES


def unit_labels(direction: int) -> list[str]:
    """Paper names of units 0..3 (FL, FR, RL, RR) for a main curve turning ``direction``."""
    left, right = ("inner", "outer") if direction >= 0 else ("outer", "inner")
    return [f"front_{left}", f"front_{right}", f"rear_{left}", f"rear_{right}"]


def trajectory_columns(traj) -> dict[str, np.ndarray]:
    """Time series of a :class:`~jaxtrack.Trajectory`, keyed by names with SI units."""
    L = traj.loads
    y = np.asarray(traj.y)
    names = unit_labels(traj.direction)
    cols: dict[str, np.ndarray] = {
        "t_s": np.asarray(traj.t),
        "s_m": np.asarray(L.s),
        "curvature_1_m": np.asarray(L.curvature),
        "cant_rad": np.asarray(L.cant),
        "y_body_m": y[:, 0],
        "yaw_body_rad": y[:, 2],
        "yaw_rate_body_rad_s": y[:, 3],
        # absolute yaw rate (the frame turns at v kappa): what a gyro on the body reads
        "yaw_rate_abs_body_rad_s": y[:, 3] + float(traj.speed) * np.asarray(L.curvature),
        "lat_accel_body_m_s2": np.asarray(traj.lat_accel),
    }
    F_s = np.asarray(L.spring_force)
    for i, n in _ordered(names):
        cols[f"guide_force_{n}_N"] = F_s[:, i]
    F_t, delta = np.asarray(L.tire_force), np.asarray(L.tire_deflection)
    for i, n in _ordered(names):
        for j, tn in enumerate(TIRE_NAMES):
            cols[f"guide_tire_force_{n}_{tn}_N"] = F_t[:, i, j]
    for k, end in enumerate(("front", "rear")):
        cols[f"running_tire_force_{end}_N"] = np.asarray(L.running_force)[:, k]
        cols[f"running_tire_torque_{end}_N_m"] = np.asarray(L.aligning_torque)[:, k]
        cols[f"slip_angle_{end}_rad"] = np.asarray(L.slip_angle)[:, k]
    if traj.active:
        for i, n in _ordered(names):
            cols[f"actuator_force_{n}_N"] = np.asarray(L.actuator_force)[:, i]
    for i, n in _ordered(names):
        cols[f"guide_tire_deflection_{n}_min_m"] = delta[:, i].min(axis=1)
        cols[f"spring_deflection_{n}_m"] = np.asarray(L.spring_deflection)[:, i]
        cols[f"y_beam_{n}_m"] = y[:, 4 + 4 * i]
        cols[f"yaw_beam_{n}_rad"] = y[:, 6 + 4 * i]
    cols["lat_vel_body_m_s"] = y[:, 1]
    return cols


def _ordered(names):
    """Units in the order front inner, front outer, rear inner, rear outer."""
    order = ["front_inner", "front_outer", "rear_inner", "rear_outer"]
    return sorted(enumerate(names), key=lambda p: order.index(p[1]))


def summarize(traj, steady_fraction: float = 0.1) -> dict[str, Any]:
    """Peak (largest magnitude, signed) and steady-curve value of every column.

    The steady value is the mean over the last ``steady_fraction`` of the run (which the
    default runs end on the circular arc), with its standard deviation as a check.
    """
    cols = trajectory_columns(traj)
    n = len(cols["t_s"])
    k = max(1, int(round(steady_fraction * n)))
    quantities = {}
    for name, c in cols.items():
        if name in ("t_s", "s_m"):
            continue
        i = int(np.argmax(np.abs(c)))
        quantities[name] = {
            "peak": float(c[i]), "t_peak_s": float(cols["t_s"][i]),
            "steady": float(np.mean(c[-k:])), "steady_std": float(np.std(c[-k:])),
            "min": float(np.min(c)), "max": float(np.max(c)),
        }
    delta = np.asarray(traj.loads.tire_deflection)
    lost = np.flatnonzero((delta < 0).any(axis=(1, 2)))
    contact = {
        "min_guide_tire_deflection_m": float(delta.min()),
        "contact_lost": bool(lost.size),
        "first_loss_t_s": float(cols["t_s"][lost[0]]) if lost.size else None,
    }
    return {
        "speed_m_s": float(traj.speed),
        "duration_s": float(cols["t_s"][-1]),
        "num_steps": int(traj.num_steps) if traj.num_steps is not None else None,
        "direction": "left" if traj.direction >= 0 else "right",
        "steady_window_s": [float(cols["t_s"][-k]), float(cols["t_s"][-1])],
        "contact": contact,
        "quantities": quantities,
    }


def write_csv(path: str | Path, columns: dict[str, np.ndarray]) -> None:
    """Write equal-length columns as CSV with a header row (names carry the units)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], float) for n in names])
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        for row in data:
            w.writerow([f"{v:.10g}" for v in row])


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Read a CSV written by :func:`write_csv` back into columns."""
    with open(path, newline="") as f:
        r = csv.reader(f)
        names = next(r)
        rows = np.array([[float(v) for v in row] for row in r])
    return {n: rows[:, i] for i, n in enumerate(names)}


def write_json(path: str | Path, obj: Any) -> None:
    """Write JSON (NaN/inf become null: strict JSON)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as f:
        json.dump(_clean(obj), f, indent=2)
        f.write("\n")


def _clean(obj):
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, np.generic):
        return _clean(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
