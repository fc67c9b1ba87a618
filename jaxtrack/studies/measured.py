"""A measured run as data: the CSV of what the sensors read and the TOML of the run's conditions.

Format (docs/identification.md, "A measured run"):

* ``run.csv``: a header row, then one row per sample. One axis column, ``time_s`` (strictly
  increasing) and/or ``station_m`` (strictly increasing: the odometer; when both are given the
  fit is in station), and any subset of the output columns that ``jaxtrack simulate`` writes to
  its ``timeseries.csv`` (:func:`jaxtrack.io.trajectory_columns`: ``guide_force_front_inner_N``,
  ``y_body_m``, ``yaw_rate_abs_body_rad_s``, ``lat_accel_body_m_s2``, ...), with their units in
  the names, at any sampling. An unknown column, a column without its unit, a non-increasing
  axis or a non-finite value is a ``ValueError`` naming the file, the row, the column, the value
  and the unit.
* ``run.toml`` beside it (same stem): the conditions::

      track = "track.toml"          # a jaxtrack track file (relative to the TOML)
      vehicle = "vehicle.toml"      # optional: the starting vehicle (default: the paper's)
      rails = "rails.csv"           # optional: surveyed rails (station_m, left_m, right_m)
      survey_noise_m = 2e-5         # optional, with rails: the survey's white error (1 sigma
                                    # per sample) [m]; the rails are then Wiener-smoothed
                                    # (jaxtrack.denoise_survey) before the model reads them
      speed_m_s = 15.0              # a constant speed, or instead:
      [speed_history]               # a measured speed history (piecewise linear)
      time_s = [0.0, 2.0, 4.0]
      speed_m_s = [14.0, 15.0, 16.0]
      [start]
      station_m = 0.0               # station of the body C.G. at time_s = 0 [m]
      [noise]                       # optional: the sensors' standard deviations (weights)
      guide_force_front_inner_N = 20.0
      [sensor_x_m]                  # optional: where a body sensor sits, ahead of the C.G.
      lat_accel_body_m_s2 = 2.5     # [m] (the accelerometer; default 0: at the C.G.)

The fitted model runs at one constant speed per run (the rollout's speed is a constant): a run
with a speed history is fitted in station, at its mean speed (distance over time), its time
axis mapped to stations through the history (docs/identification.md).
"""

from __future__ import annotations

import csv
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import jax.numpy as jnp
import numpy as np

import jaxtrack as jt

AXES = {"time_s": "s", "station_m": "m"}
#: The channels whose reading depends on where on the body the sensor sits (``[sensor_x_m]``).
POSITIONED = ("lat_accel_body_m_s2",)
#: Columns that describe the run rather than a sensor (never fitted).
CONDITION_COLUMNS = ("t_s", "s_m", "curvature_1_m", "cant_rad")


def channel_names(active: bool = False) -> tuple[str, ...]:
    """The sensor columns a measured run may carry: ``jaxtrack simulate``'s output columns
    (:func:`jaxtrack.io.trajectory_columns`) less the axis and the track description."""
    units = ("front_inner", "front_outer", "rear_inner", "rear_outer")
    names = ["y_body_m", "yaw_body_rad", "yaw_rate_body_rad_s", "yaw_rate_abs_body_rad_s",
             "lat_accel_body_m_s2"]
    names += [f"guide_force_{n}_N" for n in units]
    names += [f"guide_tire_force_{n}_{t}_N" for n in units for t in ("lead", "trail")]
    for end in ("front", "rear"):
        names += [f"running_tire_force_{end}_N", f"running_tire_torque_{end}_N_m",
                  f"slip_angle_{end}_rad"]
    if active:
        names += [f"actuator_force_{n}_N" for n in units]
    for n in units:
        names += [f"guide_tire_deflection_{n}_min_m", f"spring_deflection_{n}_m",
                  f"y_beam_{n}_m", f"yaw_beam_{n}_rad"]
    names.append("lat_vel_body_m_s")
    return tuple(names)


CHANNELS = channel_names()


def unit_of(name: str) -> str:
    """The SI unit of a channel from its name's suffix (``guide_force_front_inner_N`` -> N)."""
    for suf, unit in (("_N_m", "N m"), ("_m_s2", "m/s^2"), ("_rad_s", "rad/s"),
                      ("_1_m", "1/m"), ("_m_s", "m/s"), ("_rad", "rad"), ("_N", "N"),
                      ("_m", "m"), ("_s", "s")):
        if name.endswith(suf):
            return unit
    return "?"


def channel_values(loads, lat_accel, y, speed, direction: int = 1) -> dict[str, Any]:
    """Every channel of :data:`CHANNELS` at one instant, from the model's loads, felt lateral
    acceleration and state (jnp; the same quantities as :func:`jaxtrack.io.trajectory_columns`,
    which tests/test_measured.py checks). ``direction`` names inner/outer by the main curve."""
    L = loads
    left, right = ("inner", "outer") if direction >= 0 else ("outer", "inner")
    unit = {f"front_{left}": 0, f"front_{right}": 1, f"rear_{left}": 2, f"rear_{right}": 3}
    out = {"y_body_m": y[0], "yaw_body_rad": y[2], "yaw_rate_body_rad_s": y[3],
           "yaw_rate_abs_body_rad_s": y[3] + speed * L.curvature,
           "lat_accel_body_m_s2": lat_accel, "lat_vel_body_m_s": y[1]}
    delta_min = jnp.min(L.tire_deflection, axis=1)
    for n, i in unit.items():
        out[f"guide_force_{n}_N"] = L.spring_force[i]
        for j, t in enumerate(("lead", "trail")):
            out[f"guide_tire_force_{n}_{t}_N"] = L.tire_force[i, j]
        out[f"actuator_force_{n}_N"] = L.actuator_force[i]
        out[f"guide_tire_deflection_{n}_min_m"] = delta_min[i]
        out[f"spring_deflection_{n}_m"] = L.spring_deflection[i]
        out[f"y_beam_{n}_m"] = y[4 + 4 * i]
        out[f"yaw_beam_{n}_rad"] = y[6 + 4 * i]
    for k, end in enumerate(("front", "rear")):
        out[f"running_tire_force_{end}_N"] = L.running_force[k]
        out[f"running_tire_torque_{end}_N_m"] = L.aligning_torque[k]
        out[f"slip_angle_{end}_rad"] = L.slip_angle[k]
    return out


@dataclass
class MeasuredRun:
    """One measured run, loaded and checked (SI units throughout).

    Attributes:
        name: a label (the CSV's stem).
        axis: ``"station"`` or ``"time"``: what the fit interpolates the model at.
        station: (n,) the C.G. station of each sample [m] (from ``station_m``, or mapped from
            ``time_s`` through the speed).
        time: (n,) the time of each sample [s] (``time_s``, or mapped from ``station_m``).
        channels: ``{name: (n,) values}`` in the units of their names.
        track: the design track the model runs on (:class:`jaxtrack.Track`).
        speed: the model's constant speed [m/s] (the mean speed of a speed history).
        speed_history: ``(time_s, speed_m_s)`` arrays, or None for a constant speed.
        s0: the station of the C.G. at time 0 [m] (where the model starts, from rest).
        vehicle: the starting vehicle (:class:`jaxtrack.VehicleParams`).
        rails: surveyed rails (``jt.RailIrregularity``) or None; with ``survey_noise_m``, the
            survey after :func:`jaxtrack.denoise_survey`.
        noise: ``{channel: sigma}`` given in the TOML ([unit of the channel]); others estimated.
        source: the CSV path (for messages).
        survey_noise_m: the survey error the rails were smoothed for [m], or None (the survey
            as it is, or no survey).
        survey: the survey as read, before the smoothing (with ``survey_noise_m``; the fit
            propagates the survey's error through the same smoother: ``tuning.fit``).
        sensor_x: ``{channel: x}``, where a body sensor sits, ``x`` [m] ahead of the C.G.
            (:data:`POSITIONED` channels; absent: at the C.G.). An accelerometer there reads
            ``F_b / m_b + x M_b / J_bz`` (:func:`jaxtrack.point_lateral_acceleration`).
    """

    name: str
    axis: str
    station: np.ndarray
    time: np.ndarray
    channels: dict[str, np.ndarray]
    track: Any
    speed: float
    speed_history: tuple[np.ndarray, np.ndarray] | None = None
    s0: float = 0.0
    vehicle: Any = None
    rails: Any = None
    noise: dict[str, float] = field(default_factory=dict)
    source: str = "<run>"
    survey_noise_m: float | None = None
    survey: Any = None
    sensor_x: dict[str, float] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """The model's run time [s]: from s0 to the last sample's station at ``speed``."""
        return float(self.station[-1] - self.s0) / self.speed

    def speed_at_samples(self) -> np.ndarray:
        """The speed at each sample [m/s]: the speed history at the sample's time (held
        beyond its ends), or the constant speed."""
        if self.speed_history is None:
            return np.full(len(self.station), self.speed)
        ht, hv = self.speed_history
        return np.interp(self.time, ht, hv)

    def sigma(self) -> dict[str, float]:
        """Each channel's noise standard deviation [its unit]: the TOML's ``[noise]`` value, or
        the model-free estimate ``std(diff(x)) / sqrt(2)`` (white noise dominates the first
        difference of a signal that is smooth at the sampling rate), floored at 1e-12 of the
        channel's range."""
        out = {}
        for n, x in self.channels.items():
            if n in self.noise:
                out[n] = float(self.noise[n])
            else:
                d = np.diff(x)
                est = float(np.std(d) / math.sqrt(2.0))
                out[n] = max(est, 1e-12 * float(np.ptp(x)) + 1e-300)
        return out


def _err(source, row, column, value, unit, what):
    where = f"{source}: row {row}" if row is not None else f"{source}"
    return ValueError(f"{where}, column {column!r}: value {value!r} {unit}: {what}")



def _numbers(src, header, rows, nonfinite: str) -> np.ndarray:
    """The data rows (file rows 2, 3, ...) as floats, (len(rows), len(header)); a wrong field
    count, a non-number or a non-finite value names the file, row, column, value and unit."""
    data = np.empty((len(rows), len(header)))
    for r, row in enumerate(rows, start=2):
        if len(row) != len(header):
            raise ValueError(f"{src}: row {r} has {len(row)} values, the header {len(header)}")
        for c, (h, v) in enumerate(zip(header, row, strict=True)):
            try:
                x = float(v)
            except ValueError:
                raise _err(src, r, h, v, unit_of(h), "not a number") from None
            if not math.isfinite(x):
                raise _err(src, r, h, v, unit_of(h), nonfinite)
            data[r - 2, c] = x
    return data

def read_run_csv(path: str | Path) -> tuple[dict[str, np.ndarray], str]:
    """The columns of a measured-run CSV, checked; returns ``(columns, axis)``.

    Rows are numbered as in a text editor (the header is row 1)."""
    path = Path(path)
    src = str(path)
    try:
        f = open(path, newline="")
    except OSError as e:
        raise ValueError(f"--run {src}: cannot read ({e.strerror or e})") from None
    with f:
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError(f"{src}: empty file; expected a header row (time_s or station_m and "
                         "the measured columns)")
    header = [h.strip() for h in rows[0]]
    allowed = set(CHANNELS) | set(channel_names(active=True)) | set(AXES) | {"speed_m_s"}
    for h in header:
        if h in allowed:
            continue
        with_unit = sorted(c for c in allowed if c.startswith(h + "_"))
        axis = {"t": "time_s", "time": "time_s", "s": "station_m", "station": "station_m"}
        if h in axis or with_unit:
            raise ValueError(f"{src}: column {h!r} has no unit in its name: write it as "
                             f"{axis.get(h) or with_unit[0]!r} (units in the column names, SI)")
        raise ValueError(f"{src}: unknown column {h!r}; a measured run has time_s and/or "
                         f"station_m and columns of `jaxtrack simulate`'s timeseries.csv: "
                         f"{', '.join(CHANNELS)}")
    if len(set(header)) != len(header):
        raise ValueError(f"{src}: a column name is repeated in the header {header}")
    if not any(a in header for a in AXES):
        raise ValueError(f"{src}: no axis column: give time_s [s] and/or station_m [m]")
    channels = [h for h in header if h not in AXES and h != "speed_m_s"]
    if not channels:
        raise ValueError(f"{src}: no measured column besides the axis; give at least one of "
                         f"{', '.join(CHANNELS[:6])}, ...")
    data = _numbers(src, header, rows[1:], "not finite (NaN or inf): remove the row or fill "
                    "the gap; nothing is fitted to a non-finite value")
    if data.shape[0] < 3:
        raise ValueError(f"{src}: {data.shape[0]} data rows; need at least 3")
    cols = {h: data[:, i] for i, h in enumerate(header)}
    for a, unit in AXES.items():
        if a in cols:
            d = np.diff(cols[a])
            bad = np.flatnonzero(~(d > 0))
            if bad.size:
                i = int(bad[0]) + 1
                prev = float(cols[a][i - 1])
                raise _err(src, i + 2, a, float(cols[a][i]), unit,
                           f"not after the previous row's {prev!r} {unit}: the axis must "
                           "increase strictly")
    axis = "station" if "station_m" in cols else "time"
    return cols, axis


def _resolve(base: Path, value, key: str, src: str) -> Path:
    if not isinstance(value, str):
        raise ValueError(f"{src}: {key} must be a file name (a string), got {value!r}")
    p = Path(value)
    return p if p.is_absolute() else base / p


def _float_list(value, key, unit, src):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{src}: {key} must be a list of numbers in {unit}, got "
                         f"{value!r}") from None
    if arr.ndim != 1 or arr.size < 2:
        raise ValueError(f"{src}: {key} must be a list of at least 2 numbers in {unit}")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise ValueError(f"{src}: {key}[{bad[0]}] = {arr[bad[0]]} {unit} is not finite")
    return arr


def conditions_path(csv_path: str | Path) -> Path:
    """The conditions TOML beside a run CSV (same stem, ``.toml``)."""
    return Path(csv_path).with_suffix(".toml")


def load_run(path: str | Path, conditions: str | Path | None = None) -> MeasuredRun:
    """Load a measured run: the CSV and its conditions TOML (default: beside it, same stem).

    Raises:
        ValueError: naming the file, the row, the column or key, the value and the unit.
    """
    path = Path(path)
    cols, axis = read_run_csv(path)
    tpath = Path(conditions) if conditions is not None else conditions_path(path)
    src = str(tpath)
    try:
        with open(tpath, "rb") as f:
            cond = tomllib.load(f)
    except FileNotFoundError:
        raise ValueError(f"{path}: its conditions file {tpath} is missing (speed_m_s, track, "
                         "...; docs/identification.md)") from None
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{src}: not valid TOML ({e})") from None
    known = {"track", "vehicle", "rails", "survey_noise_m", "speed_m_s", "speed_history",
             "start", "noise", "sensor_x_m", "name", "notes"}
    for k in cond:
        if k not in known:
            raise ValueError(f"{src}: unknown key {k!r}; known keys: {', '.join(sorted(known))}")
    base = tpath.parent
    if "track" not in cond:
        raise ValueError(f"{src}: missing key 'track' (the track file the run was made on)")
    track = jt.Track.from_toml(_resolve(base, cond["track"], "track", src))
    vehicle = (jt.VehicleParams.from_toml(_resolve(base, cond["vehicle"], "vehicle", src))
               if "vehicle" in cond else jt.VehicleParams.paper())
    rails = None
    if "rails" in cond:
        rails = load_rails(_resolve(base, cond["rails"], "rails", src))
    survey_noise, survey = cond.get("survey_noise_m"), None
    if survey_noise is not None:
        if rails is None:
            raise ValueError(f"{src}: survey_noise_m = {survey_noise!r} m is given but no "
                             "rails (the survey it describes)")
        if isinstance(survey_noise, bool) or not isinstance(survey_noise, int | float) or not (
                math.isfinite(survey_noise) and survey_noise > 0):
            raise ValueError(f"{src}: survey_noise_m = {survey_noise!r} m must be a positive "
                             "number (the survey error's standard deviation per sample)")
        survey_noise, survey = float(survey_noise), rails
        rails = jt.denoise_survey(rails, survey_noise)
    start = cond.get("start", {})
    if not isinstance(start, dict) or set(start) - {"station_m"}:
        raise ValueError(f"{src}: [start] takes station_m [m] only, got {start!r}")
    s0 = float(start.get("station_m", 0.0))
    if not math.isfinite(s0):
        raise ValueError(f"{src}: start.station_m = {s0} m is not finite")
    history = None
    if "speed_m_s" in cond and "speed_history" in cond:
        raise ValueError(f"{src}: give speed_m_s or [speed_history], not both")
    if "speed_m_s" in cond:
        v = cond["speed_m_s"]
        if isinstance(v, bool) or not isinstance(v, int | float) or not (
                math.isfinite(v) and v > 0):
            raise ValueError(f"{src}: speed_m_s = {v!r} m/s must be a positive number")
        speed = float(v)
    elif "speed_history" in cond:
        h = cond["speed_history"]
        if not isinstance(h, dict) or set(h) != {"time_s", "speed_m_s"}:
            raise ValueError(f"{src}: [speed_history] needs exactly time_s [s] and speed_m_s "
                             f"[m/s] lists, got {sorted(h) if isinstance(h, dict) else h!r}")
        ht = _float_list(h["time_s"], "speed_history.time_s", "s", src)
        hv = _float_list(h["speed_m_s"], "speed_history.speed_m_s", "m/s", src)
        if ht.size != hv.size:
            raise ValueError(f"{src}: speed_history: {ht.size} times, {hv.size} speeds")
        if np.any(np.diff(ht) <= 0):
            i = int(np.flatnonzero(np.diff(ht) <= 0)[0]) + 1
            raise ValueError(f"{src}: speed_history.time_s[{i}] = {ht[i]} s does not increase")
        if np.any(hv <= 0):
            i = int(np.flatnonzero(hv <= 0)[0])
            raise ValueError(f"{src}: speed_history.speed_m_s[{i}] = {hv[i]} m/s must be > 0")
        history = (ht, hv)
        speed = float(np.trapezoid(hv, ht) / (ht[-1] - ht[0]))
    else:
        raise ValueError(f"{src}: missing speed_m_s (a constant speed [m/s]) or "
                         "[speed_history] (time_s, speed_m_s)")
    noise = cond.get("noise", {})
    for k, v in noise.items():
        if k not in cols or k in AXES:
            raise ValueError(f"{src}: noise.{k}: not a measured column of {path.name}")
        if isinstance(v, bool) or not isinstance(v, int | float) or not (
                math.isfinite(v) and v > 0):
            raise ValueError(f"{src}: noise.{k} = {v!r} {unit_of(k)} must be positive")
    sensor_x = cond.get("sensor_x_m", {})
    if not isinstance(sensor_x, dict):
        raise ValueError(f"{src}: sensor_x_m must be a table of channel = position [m], got "
                         f"{sensor_x!r}")
    for k, v in sensor_x.items():
        if k not in POSITIONED:
            raise ValueError(f"{src}: sensor_x_m.{k}: only {', '.join(POSITIONED)} is read "
                             "where its sensor sits (a yaw rate is the same all over the rigid "
                             "body, a guide force is its spring's, the body's lateral "
                             "displacement is the C.G.'s)")
        if k not in cols:
            raise ValueError(f"{src}: sensor_x_m.{k}: not a measured column of {path.name}")
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ValueError(f"{src}: sensor_x_m.{k} = {v!r} m must be a number (the "
                             "sensor's position ahead of the body C.G.)")
    channels = {k: v for k, v in cols.items() if k not in AXES and k != "speed_m_s"}
    if "station_m" in cols:
        station = cols["station_m"]
        time = cols.get("time_s", (station - s0) / speed)
    else:
        time = cols["time_s"]
        station = s0 + station_of_time(time, speed, history)
    length = float(track.length)
    if station[-1] > length or station[0] < 0:
        raise ValueError(f"{path}: the samples span stations {station[0]:.3f}..{station[-1]:.3f}"
                         f" m, outside the track's 0..{length:.3f} m ({cond['track']})")
    if station[0] < s0:
        raise ValueError(f"{path}: the first sample's station {station[0]:.3f} m is before the "
                         f"start station {s0} m of {src} (the model starts there, from rest)")
    return MeasuredRun(cond.get("name", path.stem), axis, np.asarray(station, float),
                       np.asarray(time, float), channels, track, speed, history, s0, vehicle,
                       rails, {k: float(v) for k, v in noise.items()}, str(path),
                       survey_noise, survey, {k: float(v) for k, v in sensor_x.items()})


def station_of_time(t, speed: float, history=None) -> np.ndarray:
    """Distance travelled [m] at times ``t`` [s] from time 0: ``speed t``, or the integral of
    the piecewise-linear speed history (held constant beyond its ends)."""
    t = np.asarray(t, float)
    if history is None:
        return speed * t
    ht, hv = history
    grid = np.union1d(np.union1d(ht, t), [0.0])
    v = np.interp(grid, ht, hv)
    dist = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(grid))])
    dist -= np.interp(0.0, grid, dist)
    return np.interp(t, grid, dist)


def load_rails(path: str | Path):
    """Surveyed rails: a CSV ``station_m, left_m, right_m`` (uniform stations) ->
    ``jt.RailIrregularity`` (needs the rails hook of the model)."""
    cols, _ = _read_plain_csv(path, ("station_m", "left_m", "right_m"))
    if not hasattr(jt, "RailIrregularity"):
        raise ValueError(f"{path}: surveyed rails need jaxtrack's RailIrregularity (not in this "
                         "version)")
    return jt.RailIrregularity.from_arrays(cols["station_m"], cols["left_m"], cols["right_m"])


def _read_plain_csv(path, names):
    src = str(path)
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except OSError as e:
        raise ValueError(f"{src}: cannot read ({e.strerror or e})") from None
    header = [h.strip() for h in rows[0]] if rows else []
    if sorted(header) != sorted(names):
        raise ValueError(f"{src}: columns {header}; expected exactly {list(names)}")
    data = _numbers(src, header, rows[1:], "not finite")
    return {h: data[:, i] for i, h in enumerate(header)}, None


def write_run(csv_path: str | Path, columns: dict[str, np.ndarray], conditions: dict) -> Path:
    """Write a measured run: ``columns`` (axis and channels) to ``csv_path`` and
    ``conditions`` (the TOML keys above) to the TOML beside it. Returns the TOML's path."""
    csv_path = Path(csv_path)
    jt.write_csv(csv_path, columns)
    jt.write_text(conditions_path(csv_path), conditions_toml(conditions))
    return conditions_path(csv_path)


def conditions_toml(cond: dict) -> str:
    """The conditions dict as TOML text (scalars first, then the tables)."""
    def val(v):
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, list | tuple | np.ndarray):
            return "[" + ", ".join(repr(float(x)) for x in v) + "]"
        return repr(float(v))

    lines = ["# conditions of a measured run (docs/identification.md)"]
    tables = {k: v for k, v in cond.items() if isinstance(v, dict)}
    for k, v in cond.items():
        if k not in tables:
            lines.append(f"{k} = {val(v)}")
    for k, t in tables.items():
        lines += ["", f"[{k}]"] + [f"{kk} = {val(vv)}" for kk, vv in t.items()]
    return "\n".join(lines) + "\n"


__all__ = ["AXES", "CHANNELS", "POSITIONED", "MeasuredRun", "channel_names", "channel_values",
           "unit_of", "read_run_csv", "load_run", "station_of_time", "load_rails", "write_run",
           "conditions_path", "conditions_toml"]
