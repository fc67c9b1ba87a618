"""``--irregularity`` and measured ``--track`` files of ``jaxtrack simulate`` (the guideway).

Not a sub-command: ``jaxtrack/cli/simulate.py`` calls :func:`add_arguments`,
:func:`load_track` and :func:`guideway`. The option's syntax (docs/guideway.md, "Command
line")::

    --irregularity psd:NAME[:CLASS][,seed=N][,band=LMIN-LMAX][,ds=DS]
    --irregularity FILE.csv[,noise_mm=SIGMA]   (a survey: station_m,left_mm,right_mm)

``NAME[:CLASS]``: a spectrum of :func:`jaxtrack.rail_spectrum` (``german:low``,
``german_high``); ``seed`` the integer of ``jax.random.key`` (default 0); ``band`` the
wavelength band in m (default 3-150, EN 13848-1 D1-D3); ``ds`` the station step of the
realised rails in m (default 0.25; ``band``'s LMIN must be >= 2 ds); a survey's ``noise_mm``
its stated white error per sample [mm]: the survey is then Wiener-smoothed
(:func:`jaxtrack.denoise_survey`) before the run reads it. The realisation covers the
track and ``MARGIN_M`` beyond each end, so that every guiding tire (up to l_x + l_g from the
C.G.) reads realised rail over the whole run.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

#: Realised rail beyond each end of the track [m] (more than any tire's distance l_x + l_g).
MARGIN_M = 20.0
DEFAULT_DS_M = 0.25
OPTION = "--irregularity"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Register ``--irregularity`` on ``simulate``'s parser."""
    p.add_argument(OPTION, metavar="SPEC", default=None,
                   help="irregular guide rails: 'psd:NAME[:CLASS][,seed=N][,band=LMIN-LMAX]"
                        "[,ds=DS]' (e.g. psd:german:low,seed=3,band=3-150; one-sided ORE B176 "
                        "spectra, band in m, ds [m] the rail grid step, default 0.25) or a "
                        "survey CSV with columns station_m,left_mm,right_mm, optionally "
                        "',noise_mm=SIGMA' (its white error per sample [mm]: the survey is "
                        "Wiener-smoothed for it) (docs/guideway.md)")


def parse_spec(spec: str) -> dict[str, Any]:
    """``psd:...`` into ``{"kind": "psd", "name", "quality", "seed", "band", "ds"}``, or a
    path into ``{"kind": "survey", "path"}``; errors name the option, the item and the unit."""
    from jaxtrack.model.spectra import DEFAULT_BAND

    if not spec.startswith("psd:"):
        path, *items = spec.split(",")
        out = {"kind": "survey", "path": Path(path), "noise_mm": None}
        for item in items:
            key, eq, value = item.partition("=")
            if key.strip() != "noise_mm" or not eq:
                raise ValueError(f"{OPTION} {spec}: unknown item {item!r} after the survey "
                                 "file; expected noise_mm=SIGMA (its white error [mm])")
            try:
                noise = float(value)
            except ValueError:
                noise = float("nan")
            if not (noise > 0 and noise < float("inf")):
                raise ValueError(f"{OPTION} {spec}: noise_mm = {value!r} mm must be a positive "
                                 "number (the survey's white error per sample)")
            out["noise_mm"] = noise
        return out
    head, *items = spec[4:].split(",")
    name, _, quality = head.partition(":")
    out: dict[str, Any] = {"kind": "psd", "name": name, "quality": quality or None, "seed": 0,
                           "band": DEFAULT_BAND, "ds": DEFAULT_DS_M}
    for item in items:
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq:
            raise ValueError(f"{OPTION} {spec}: item {item!r} must be key=value (seed, band, "
                             "ds)")
        try:
            if key == "seed":
                out["seed"] = int(value)
            elif key == "band":
                lo, sep, hi = value.partition("-")
                if not sep:
                    raise ValueError
                out["band"] = (float(lo), float(hi))
            elif key == "ds":
                out["ds"] = float(value)
            else:
                raise KeyError
        except KeyError:
            raise ValueError(f"{OPTION} {spec}: unknown item {key!r}; expected seed=N, "
                             "band=LMIN-LMAX [m], ds=DS [m]") from None
        except ValueError:
            what = {"seed": "an integer", "band": "two wavelengths LMIN-LMAX in m (e.g. "
                    "3-150)", "ds": "a station step in m"}[key]
            raise ValueError(f"{OPTION} {spec}: {key} = {value!r}: must be {what}") from None
    return out


def load_track(path: Path):
    """``--track FILE``: a design TOML (:meth:`jaxtrack.Track.from_toml`) or a measured
    alignment CSV (:meth:`jaxtrack.MeasuredTrack.from_csv`), by the suffix."""
    import jaxtrack as jt
    from jaxtrack.cli import args as _args

    if path.suffix.lower() == ".csv":
        return _args.load("--track", jt.MeasuredTrack.from_csv, path)
    return _args.load("--track", jt.Track.from_toml, path)


def realise_spec(p: dict[str, Any], length_m: float):
    """The rails of a ``psd:`` spec over ``[-MARGIN_M, length_m + MARGIN_M]`` and its
    description (spectrum constants, band, seed, step, realised RMS)."""
    import jax
    import numpy as np

    from jaxtrack.model.rails import RailIrregularity
    from jaxtrack.model.spectra import rail_spectrum

    spectrum = rail_spectrum(p["name"], p["quality"], band=p["band"])
    total = float(length_m) + 2 * MARGIN_M
    raw = spectrum.realise(jax.random.key(p["seed"]), total, p["ds"])
    s = np.asarray(raw.s_start) + p["ds"] * np.arange(np.asarray(raw.left).shape[0]) - MARGIN_M
    rails = RailIrregularity.from_arrays(s, np.asarray(raw.left), np.asarray(raw.right))
    left, right = np.asarray(rails.left), np.asarray(rails.right)
    return rails, {
        "source": "psd", "spectrum": spectrum.describe(), "seed": p["seed"],
        "ds_m": p["ds"], "stations_m": [float(s[0]), float(s[-1])],
        "realised_alignment_rms_m": float(np.std(0.5 * (left + right))),
        "realised_gauge_rms_m": float(np.std(left - right)),
    }


def guideway(args: argparse.Namespace, track) -> tuple[Any, dict[str, Any] | None]:
    """``(what the run reads, description)``: ``track`` itself without ``--irregularity``,
    else ``jaxtrack.Guideway(track, rails)`` and a description for the summary."""
    spec = getattr(args, "irregularity", None)
    if spec is None:
        return track, None
    import numpy as np

    import jaxtrack as jt
    from jaxtrack.cli import args as _args
    from jaxtrack.model import rail_io

    p = parse_spec(spec)
    if p["kind"] == "survey":
        rails = _args.load(OPTION, rail_io.load_survey, p["path"])
        if p["noise_mm"] is not None:
            try:
                rails = jt.denoise_survey(rails, p["noise_mm"] * 1e-3)
            except ValueError as e:
                raise ValueError(f"{OPTION} {spec}: {e}") from None
        left, right = np.asarray(rails.left), np.asarray(rails.right)
        info = {"source": "survey", "file": str(p["path"]), "ds_m": float(rails.ds),
                "survey_noise_m": None if p["noise_mm"] is None else p["noise_mm"] * 1e-3,
                "stations_m": [float(rails.s_start),
                               float(rails.s_start) + float(rails.ds) * (left.size - 1)],
                "alignment_rms_m": float(np.std(0.5 * (left + right))),
                "gauge_rms_m": float(np.std(left - right))}
    else:
        try:
            rails, info = realise_spec(p, float(track.length))
        except ValueError as e:
            raise ValueError(f"{OPTION} {spec}: {e}") from None
    return jt.Guideway(track, rails), info


def design_track(track):
    """The design :class:`~jaxtrack.Track` under ``track`` (a Guideway's), or None for a
    measured alignment: what the figures take for their section boundaries."""
    import jaxtrack as jt

    track = getattr(track, "track", track)
    return track if isinstance(track, jt.Track) else None


__all__ = ["MARGIN_M", "add_arguments", "design_track", "guideway", "load_track",
           "parse_spec", "realise_spec"]
