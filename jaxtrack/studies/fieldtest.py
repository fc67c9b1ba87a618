"""A synthetic field test: a "measured" run made from a hidden vehicle, with what a real test
has and the fitted model does not know.

:func:`field_run` simulates the hidden vehicle and returns the run as a measured-run CSV and
conditions TOML (:mod:`tuning.measured`'s format), seeded:

* **sensor noise and bias**: white Gaussian noise of the given standard deviation on each
  channel and a constant bias per channel (``bias_sigmas`` times the noise level);
* **a sample rate different from the model's** (``sample_rate_hz``, default 200 Hz, against the
  fit's 100 Hz save grid), and a clock that starts ``time_offset_s`` late;
* **irregular rails**: a random pair of rails (``jaxtrack.realise_rails``) from the one-sided
  alignment and gauge PSDs ``S(Omega) = A / (Omega^2 + Omega_c^2)`` [m^2/(rad/m)] (a simple
  roll-off: the shape, not the level, of published guideway spectra) over the wavelength band
  ``rail_band_m``, with a survey of them that carries white survey error
  (``survey_noise_m``); the fitted model runs on the surveyed rails (the run's TOML names the
  rails file and states the survey's error, so the loader Wiener-smooths the survey:
  :func:`jaxtrack.denoise_survey`), never the true ones;
* **a different track smoothing**: the hidden track is the design track with its moving-average
  window ``true_smoothing_m`` (default 3 m) instead of the 2 m of the track file the model reads;
* **a speed that varies**: ``v(s) = v0 (1 + a sin(2 pi s / L + phase))`` along the track, the
  phase drawn from the seed. The model's
  speed is constant per rollout, so the hidden run is simulated as ``n_pieces`` consecutive
  constant-speed rollouts over equal lengths of track, each at the speed of its midpoint,
  the state carried from one piece's end to the next piece's start (piecewise-constant speed
  with continuous state: the dynamics see every speed change as a step in v). The "measured"
  time axis is the pieces' times run together; the run's TOML gives the piece speeds as its
  speed history (each piece's speed at its start and one sample before its end, linear in
  between: the steps as a speed sensor sampled with the channels sees them) and the CSV an
  odometer column ``station_m``; the fit runs in station and follows the history in
  constant-speed pieces (``tuning.fit.speed_pieces``).

The hidden parameters and every setting are returned with the run (``truth``) and written to
``truth.json``; the fit never reads them.
"""

from __future__ import annotations

import math
import types
from pathlib import Path
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import jaxtrack as jt
from jaxtrack.numerics.xla import filter_jit

#: The default channels of the field test: what a test vehicle is usually instrumented with
#: (the guide-spring load cells of the front and rear inner units, a lateral accelerometer and a
#: yaw-rate gyro on the body).
DEFAULT_CHANNELS = ("guide_force_front_inner_N", "guide_force_rear_inner_N",
                    "lat_accel_body_m_s2", "yaw_rate_abs_body_rad_s")
#: Sensor noise (one standard deviation) of each default channel, in its unit.
DEFAULT_NOISE = {"guide_force_front_inner_N": 15.0, "guide_force_rear_inner_N": 15.0,
                 "lat_accel_body_m_s2": 0.02, "yaw_rate_abs_body_rad_s": 2e-3,
                 "y_body_m": 2e-4}
#: The hidden vehicle of the default field test: the paper's with these factors.
DEFAULT_HIDDEN = {"K_g": 1.25, "C_g": 0.8, "K_alpha": 1.15}


def field_track(smoothing: float = 2.0, *, radius: float = 300.0, cant: float = 0.09,
                name: str = "fieldtest"):
    """The field test's track: 20 m straight, 40 m cubic-parabola transition, 60 m of arc
    (default R = 300 m, 90 mm cant), with the given smoothing window [m]."""
    return jt.Track.from_segments(
        [jt.Straight(20.0), jt.Transition(40.0), jt.Arc(60.0, radius, cant, "left")],
        smoothing=smoothing, name=name)


def rail_spectra(level: float = 2e-8, corner_wavelength_m: float = 20.0):
    """The alignment and gauge PSDs ``S(Omega) = A / (Omega^2 + Omega_c^2)`` [m^2/(rad/m)]
    (``A = level`` [m^2 rad/m], ``Omega_c = 2 pi / corner_wavelength_m``), gauge at a quarter of
    the alignment's level. Level 2e-8 gives about 0.25 mm RMS alignment over 3-50 m wavelengths
    (2e-7, 0.8 mm, drives guide-force residuals of about 15 times the load cells' noise, which
    an output-error fit without the rail survey cannot absorb: docs/identification.md)."""
    oc = 2 * math.pi / corner_wavelength_m
    return types.SimpleNamespace(alignment=lambda om: level / (om**2 + oc**2),
                                 gauge=lambda om: 0.25 * level / (om**2 + oc**2))


class _Obs(eqx.Module):
    names: tuple[str, ...] = eqx.field(static=True)

    def __call__(self, L, a, y):
        from jaxtrack.studies.measured import channel_values

        v = channel_values(L, a, y, 0.0, 1)
        return jnp.stack([v[n] for n in self.names]), L.curvature, L.s


@filter_jit
def _pieces(vehicle, track, speeds, starts, lengths, n_save: int, substeps: int, obs):
    """Consecutive constant-speed rollouts (lax.scan), the state carried over."""
    settings = jt.SolverSettings(substeps=substeps)

    def piece(y, xs):
        v, s0, ds = xs
        r = jt.rollout(jt.Model(vehicle, track, v, s0), ds / v, n_save, settings, y0=y,
                       observe=obs)
        vals, kappa, s = r.observed
        return r.ys[-1], (r.ts, vals, kappa, s, r.ok)

    _, out = jax.lax.scan(piece, jnp.zeros(jt.N_STATES), (speeds, starts, lengths))
    return out


def simulate_varying(vehicle, track, v0: float, amplitude: float, n_pieces: int,
                     channels=DEFAULT_CHANNELS, dt: float = 0.0025, phase: float = 0.0):
    """The hidden run at the speed ``v0 (1 + amplitude sin(2 pi s / L + phase))``, as
    ``n_pieces`` constant-speed pieces: ``(t, s, speed, values, (piece start times, piece
    speeds))`` on a fine grid (``values`` (n, C) in the channels' units). Raises if a piece's
    rollout failed."""
    L = float(track.length)
    edges = np.linspace(0.0, L, n_pieces + 1)
    mids = 0.5 * (edges[1:] + edges[:-1])
    speeds = v0 * (1 + amplitude * np.sin(2 * np.pi * mids / L + phase))
    lengths = np.diff(edges)
    # from the slowest speed the variation allows, so every seed shares one compiled run
    n_save = int(math.ceil(float(np.max(lengths)) / (v0 * (1 - abs(amplitude))) / dt)) + 1
    sub = 1
    ts, vals, kappa, s, ok = _pieces(vehicle, track, jnp.asarray(speeds), jnp.asarray(edges[:-1]),
                                     jnp.asarray(lengths), n_save, sub, _Obs(tuple(channels)))
    if not bool(np.all(np.asarray(ok))):
        raise RuntimeError("fieldtest: the hidden run's rollout failed")
    ts, vals, kappa, s = (np.asarray(x) for x in (ts, vals, kappa, s))
    t_start = np.concatenate([[0.0], np.cumsum(lengths / speeds)[:-1]])
    t = (ts + t_start[:, None])[:, :-1].ravel()  # drop each piece's end (next piece's start)
    vv = np.repeat(speeds, n_save - 1)
    kk = kappa[:, :-1].ravel()
    x = vals[:, :-1].reshape(-1, len(channels))
    for c, n in enumerate(channels):
        if n == "yaw_rate_abs_body_rad_s":
            x[:, c] = x[:, c] + vv * kk
    return t, s[:, :-1].ravel(), vv, x, (t_start, speeds)


def field_run(out_dir: str | Path | None, seed: int = 0, *, v0: float = 15.0,
              hidden: dict[str, float] | None = None, channels=DEFAULT_CHANNELS,
              noise: dict[str, float] | None = None, bias_sigmas: float = 3.0,
              sample_rate_hz: float = 200.0, time_offset_s: float = 0.0,
              rails: bool = True, rail_level: float = 2e-8, rail_band_m=(3.0, 50.0),
              true_smoothing_m: float = 3.0, speed_variation: float = 0.05,
              n_pieces: int = 8, track=None, name: str | None = None,
              survey_noise_m: float | None = 2e-5,
              state_survey_noise: bool = True) -> dict[str, Any]:
    """Make one synthetic measured run from a hidden vehicle (see the module docstring).

    Args:
        out_dir: where to write ``<name>.csv``, ``<name>.toml``, ``track.toml`` and
            ``<name>_truth.json`` (None: nothing written; the run is returned in memory).
        seed: seeds the rails, the noise and the biases.
        v0: mean speed [m/s] (the speed at the track's start and end).
        hidden: the hidden vehicle as ``{field: value}`` (default: the paper's vehicle with
            :data:`DEFAULT_HIDDEN`'s factors).
        channels: the measured columns.
        noise: sensor noise sigma per channel [its unit] (default :data:`DEFAULT_NOISE`).
        bias_sigmas: each channel's bias is N(0, (bias_sigmas sigma)^2).
        sample_rate_hz: the measurement's sample rate [Hz].
        time_offset_s: the sensors' clock lags by this [s].
        rails, rail_level, rail_band_m: irregular rails (:func:`rail_spectra`) in that band [m].
        true_smoothing_m: the hidden track's smoothing window [m] (the file says 2 m).
        speed_variation: relative amplitude ``a`` of the speed variation.
        n_pieces: constant-speed pieces of the hidden run.
        track: the design track (default :func:`field_track`, smoothing 2 m).
        survey_noise_m: with ``rails``: the run comes with a survey of its rails, the true
            rails plus white survey error of this standard deviation [m] at each 0.25 m
            sample (``<name>_rails.csv``, named in the TOML: the fit runs on it); None: no
            survey (the fit runs on the design rails, docs/identification.md says what that
            does to the estimates).
        state_survey_noise: the run's TOML states the survey's error (``survey_noise_m``, as
            a survey's specification does), so that the loader Wiener-smooths the survey
            (:func:`jaxtrack.denoise_survey`); False: the fit reads the survey as it is (the
            errors-in-variables bias on C_g of docs/identification.md, section 7).

    Returns:
        ``{"csv": path or None, "toml": ..., "columns": {...}, "conditions": {...},
        "truth": {...}, "run": MeasuredRun}``.
    """
    from jaxtrack.studies.measured import MeasuredRun, write_run

    name = name or f"fieldtest_v{v0:g}_seed{seed}"
    design = field_track(2.0) if track is None else track
    truth_track = jt.Track.from_dict({**design.to_dict(), "smoothing_m": true_smoothing_m})
    base = jt.VehicleParams.paper()
    hid = ({k: f * float(getattr(base, k)) for k, f in DEFAULT_HIDDEN.items()}
           if hidden is None else dict(hidden))
    vehicle = base.replace(**hid)
    key = jax.random.PRNGKey(seed)
    k_rails, k_noise, k_bias = jax.random.split(key, 3)
    hidden_track = truth_track
    survey = None
    if rails:
        L = float(design.length)
        ri = jt.realise_rails(rail_spectra(rail_level), k_rails, L + 10.0, 0.25,
                              tuple(rail_band_m))
        hidden_track = jt.Guideway(truth_track, ri)
        if survey_noise_m is not None:
            srng = np.random.default_rng(seed + 104729)
            st = float(ri.s_start) + float(ri.ds) * np.arange(np.asarray(ri.left).size)
            err = srng.normal(size=(2, st.size)) * survey_noise_m
            survey = {"station_m": st, "left_m": np.asarray(ri.left) + err[0],
                      "right_m": np.asarray(ri.right) + err[1]}
    phase = float(np.random.default_rng(seed + 7919).uniform(0, 2 * np.pi))
    t, s, vv, x, (t_start, speeds) = simulate_varying(vehicle, hidden_track, v0,
                                                      speed_variation, n_pieces, channels,
                                                      phase=phase)
    noise = {**DEFAULT_NOISE, **(noise or {})}
    sig = np.array([noise[c] for c in channels])
    rng = np.random.default_rng(np.asarray(jax.random.key_data(k_noise)).ravel()[-1])
    bias = np.asarray(jax.random.normal(k_bias, (len(channels),))) * bias_sigmas * sig
    t_meas = np.arange(0.0, t[-1], 1.0 / sample_rate_hz)
    clean = np.column_stack([np.interp(t_meas - time_offset_s, t, x[:, c])
                             for c in range(len(channels))])
    meas = clean + bias + rng.normal(size=clean.shape) * sig
    station = np.interp(t_meas, t, s)
    columns = {"time_s": t_meas, "station_m": station}
    columns.update({c: meas[:, i] for i, c in enumerate(channels)})
    # the speed history as a speed sensor sampled with the channels sees the steps: each
    # piece's speed from its start to one sample before its end (linear in between)
    t_end = np.append(t_start[1:], t[-1])
    ht = np.column_stack([t_start, t_end - 1.0 / sample_rate_hz]).ravel()
    hv = np.repeat(speeds, 2)
    conditions = {"name": name, "track": "track.toml",
                  "speed_history": {"time_s": ht.tolist(), "speed_m_s": hv.tolist()}}
    if survey is not None:
        conditions = {**conditions, "rails": f"{name}_rails.csv"}
        if state_survey_noise:
            conditions["survey_noise_m"] = float(survey_noise_m)
    truth = dict(seed=seed, v0_m_s=v0, hidden=hid, bias={c: float(b) for c, b in
                                                       zip(channels, bias, strict=True)},
                 noise={c: float(noise[c]) for c in channels}, sample_rate_hz=sample_rate_hz,
                 time_offset_s=time_offset_s, rails=rails, rail_level=rail_level,
                 rail_band_m=list(rail_band_m), survey_noise_m=survey_noise_m,
                 state_survey_noise=state_survey_noise,
                 true_smoothing_m=true_smoothing_m,
                 design_smoothing_m=float(design.smoothing), speed_variation=speed_variation,
                 n_pieces=n_pieces, speed_phase_rad=phase, piece_speeds_m_s=speeds.tolist())
    out = dict(csv=None, toml=None, columns=columns, conditions=conditions, truth=truth)
    if out_dir is not None:
        d = Path(out_dir)
        d.mkdir(parents=True, exist_ok=True)
        jt.write_text(d / "track.toml", _track_toml(design))
        out["csv"] = d / f"{name}.csv"
        out["toml"] = write_run(out["csv"], columns, conditions)
        if survey is not None:
            jt.write_csv(d / f"{name}_rails.csv", survey)
        jt.write_json(d / f"{name}_truth.json", truth)
    # the run as the loader reads it from the files (the survey smoothed where its error is
    # stated)
    surveyed, stated, raw = None, None, None
    if survey is not None:
        surveyed = jt.RailIrregularity.from_arrays(survey["station_m"], survey["left_m"],
                                                   survey["right_m"])
        if state_survey_noise:
            stated, raw = float(survey_noise_m), surveyed
            surveyed = jt.denoise_survey(surveyed, stated)
    out["run"] = MeasuredRun(
        name, "station", station, t_meas, {c: meas[:, i] for i, c in enumerate(channels)},
        design, float(np.trapezoid(hv, ht) / (ht[-1] - ht[0])), (ht, hv), 0.0, base,
        surveyed, {}, f"<fieldtest seed {seed}>", stated, raw)
    return out


def _track_toml(track) -> str:
    """A track file (the schema of jaxtrack/data/paper_track.toml) for ``track``."""
    d = track.to_dict()
    val = lambda v: f'"{v}"' if isinstance(v, str) else repr(v)
    lines = ["# the field test's design track (a jaxtrack track file)"]
    lines += [f"{k} = {val(v)}" for k, v in d.items() if k != "segment"]
    for seg in d["segment"]:
        lines += ["", "[[segment]]"] + [f"{k} = {val(v)}" for k, v in seg.items()]
    return "\n".join(lines) + "\n"


__all__ = ["DEFAULT_CHANNELS", "DEFAULT_NOISE", "DEFAULT_HIDDEN", "field_track", "rail_spectra",
           "simulate_varying", "field_run"]
