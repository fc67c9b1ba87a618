"""``jaxtrack identify``: fit vehicle parameters to measured runs (least squares through the
rollout), with HAC error bars (plus the rail survey's error where a run states it),
identifiability and residual figures.

``jaxtrack identify --run run.csv --fit K_g,C_g,K_alpha --out DIR`` (``--run`` repeatable: runs
at several speeds are fitted together) reads each run's CSV and its conditions TOML
(docs/identification.md), prints a progress line per Levenberg-Marquardt step to stderr and the
table of estimates, and writes to ``--out``: ``vehicle.toml`` (the fitted vehicle, which
``jaxtrack simulate --vehicle`` reads), ``result.json`` (everything), ``parameters.csv``,
``correlation.csv``, ``history.csv``, ``residuals_<run>.csv`` and four figures.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``identify`` on the CLI's sub-parsers."""
    p = subparsers.add_parser(
        "identify", help="fit vehicle parameters to measured runs (least squares, HAC errors)",
        description="Fit physical vehicle parameters by name to one or more measured runs "
                    "(CSV + conditions TOML beside it) by Levenberg-Marquardt through the "
                    "differentiable rollout; report HAC standard errors, correlations, "
                    "identifiability and residual diagnostics; write the fitted vehicle TOML.")
    p.add_argument("--run", action="append", type=Path, required=True, metavar="CSV",
                   help="a measured run's CSV (its conditions: the .toml of the same stem); "
                        "repeat for several runs")
    p.add_argument("--fit", required=True, metavar="FIELDS",
                   help="comma-separated physical VehicleParams fields to fit (K_g, C_g, "
                        "K_alpha, F_p, ...; units as in vehicle.toml)")
    p.add_argument("--out", type=Path, default=Path("results/identify"), metavar="DIR",
                   help="output directory (default: results/identify)")
    p.add_argument("--vehicle", type=Path, metavar="FILE",
                   help="starting vehicle TOML (default: the first run's TOML's, else the "
                        "paper's)")
    p.add_argument("--start", default="", metavar="NAME=VALUE,...",
                   help="starting values of fitted fields in their SI units (K_g=2e5,...)")
    p.add_argument("--offset", action="store_true",
                   help="also fit a time offset of the sensors' clock [s]")
    p.add_argument("--bias", action="store_true",
                   help="also fit a constant bias of each channel in each run")
    p.add_argument("--fit-smoothing", action="store_true",
                   help="also fit the track's smoothing window (a factor on the track file's; "
                        "one for all runs)")
    p.add_argument("--bounded", action="store_true",
                   help="keep each fitted field inside its default bounds (sigmoid) instead of "
                        "only positive (log)")
    p.add_argument("--max-steps", type=int, default=60, metavar="N",
                   help="Levenberg-Marquardt step limit (default 60)")
    p.add_argument("--dt-model", type=float, default=0.01, metavar="S",
                   help="the model's save interval [s] (default 0.01)")
    p.add_argument("--bandwidth", type=float, default=None, metavar="LAGS",
                   help="Newey-West lag window in samples (default: Andrews' AR(1) plug-in)")
    p.add_argument("--survey-draws", type=int, default=None, metavar="N",
                   help="draws of the rail survey's stated error (survey_noise_m in a run's "
                        "TOML) propagated to the standard errors (default 32; 0: HAC alone)")
    p.set_defaults(func=run)
    return p


def _start(text: str) -> dict[str, float]:
    out = {}
    for item in filter(None, (x.strip() for x in text.split(","))):
        name, _, value = item.partition("=")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise ValueError(f"--start {item!r}: write NAME=VALUE with VALUE a number in the "
                             "field's SI unit") from None
        if not (math.isfinite(out[name.strip()]) and out[name.strip()] > 0):
            raise ValueError(f"--start {item!r}: the value must be positive and finite")
    return out


def run(args: argparse.Namespace) -> int:
    import numpy as np

    import jaxtrack as jt
    from jaxtrack.cli import args as _args
    from jaxtrack.studies.measured import load_run
    from tuning.fields import check_fields

    fit = check_fields(args.fit, what="--fit")
    start = _start(args.start)
    for k in start:
        if k not in fit:
            raise ValueError(f"--start {k}: not among the fitted fields --fit {','.join(fit)}")
    _args.positive("--dt-model", args.dt_model, "s")
    if args.survey_draws is not None and args.survey_draws < 0:
        raise ValueError(f"--survey-draws {args.survey_draws}: must be 0 (none) or more")
    if args.max_steps < 1:
        raise ValueError(f"--max-steps {args.max_steps}: must be at least 1")
    runs = [_args.load("--run", load_run, p) for p in args.run]
    names = [r.name for r in runs]
    if len(set(names)) != len(names):
        raise ValueError(f"--run: two runs have the same name {names}; rename one (the "
                         "TOML's name key or the file stem)")
    vehicle = (_args.load("--vehicle", jt.VehicleParams.from_toml, args.vehicle)
               if args.vehicle else None)
    from jaxtrack.plots.identify import plot_all
    from tuning.fit import identify, report_json

    with jt.OutputDir(args.out, option="--out", command="jaxtrack identify") as out:
        rep = identify(runs, fit, vehicle=vehicle, fit_offset=args.offset, fit_bias=args.bias,
                       fit_smoothing=args.fit_smoothing,
                       transform="sigmoid" if args.bounded else "log", start=start,
                       max_steps=args.max_steps, dt_model=args.dt_model,
                       bandwidth=args.bandwidth, progress=sys.stderr,
                       **({} if args.survey_draws is None else
                          {"survey_draws": args.survey_draws}))
        jt.write_text(out / "vehicle.toml", rep["vehicle"].to_toml())
        jt.write_json(out / "result.json", report_json(rep))
        params = {"value": [], "se": [], "se_hac": [], "se_survey": [], "se_iid": [],
                  "ci95_low": [], "ci95_high": [], "identified": []}
        for n in fit:
            params["value"].append(rep["values"][n])
            params["se"].append(rep["se"][n])
            params["se_hac"].append(rep["se_hac"][n])
            params["se_survey"].append(rep["se_survey"][n])
            params["se_iid"].append(rep["se_iid"][n])
            params["ci95_low"].append(rep["ci95"][n][0])
            params["ci95_high"].append(rep["ci95"][n][1])
            params["identified"].append(float(rep["identified"][n]))
        _write_named_csv(out / "parameters.csv", [f"{n} [{jt.FIELDS[n].unit}]" for n in fit],
                         params)
        _write_named_csv(out / "correlation.csv", rep["labels"],
                         {lab: np.asarray(rep["corr"])[:, j]
                          for j, lab in enumerate(rep["labels"])})
        h = rep["history"]
        jt.write_csv(out / "history.csv", {"step": h["step"], "cost_trial": h["cost"],
                                           "cost_accepted": h["cost_accepted"],
                                           **{f"{n}_{_unit_tag(n)}": v
                                              for n, v in h["values"].items()}})
        for r in rep["runs"]:
            cols = {"time_s": r["time_s"], "station_m": r["station_m"]}
            for c in rep["channels"]:
                cols[f"measured_{c}"] = r["measured"][c]
                cols[f"fitted_{c}"] = r["fitted"][c]
                cols[f"residual_{c}"] = r["measured"][c] - r["fitted"][c]
            jt.write_csv(out / f"residuals_{r['name']}.csv", cols)
        plot_all(rep, out.stage)
    print(format_table(rep))
    print(f"wrote {args.out}/vehicle.toml (jaxtrack simulate --vehicle), result.json, "
          "parameters.csv, correlation.csv, history.csv, residuals_*.csv and 4 figures")
    return 0


def _unit_tag(name: str) -> str:
    from jaxtrack.model.params import unit_key

    return unit_key(name)[len(name) + 1:]


def _write_named_csv(path, row_names, columns) -> None:
    """A CSV with a text first column (``name``) and numeric columns."""
    import csv

    import jaxtrack as jt

    with jt.io.atomic_open(path, newline="") as f:
        w = csv.writer(f)
        w.writerow(["name", *columns])
        for i, n in enumerate(row_names):
            w.writerow([n, *(f"{float(columns[c][i]):.10g}" for c in columns)])


def format_table(rep: dict[str, Any]) -> str:
    """The estimates with their standard errors (HAC, plus the rail survey's error where the
    runs state it; and i.i.d.) and 95 % intervals."""
    import jaxtrack as jt

    survey = bool(rep.get("survey_draws"))
    what = "HAC+survey" if survey else "HAC"
    lines = [f"{'field':10s} {'start':>12s} {'fitted':>12s} {'se (' + what + ')':>15s} "
             f"{'se (iid)':>10s}  {'95 % interval (' + what + ')':>33s}  unit"]
    for n in rep["fit"]:
        lo, hi = rep["ci95"][n]
        se = rep["se"][n]
        flag = "" if rep["identified"][n] else "   NOT IDENTIFIED"
        lines.append(f"{n:10s} {rep['start'][n]:12.5g} {rep['values'][n]:12.5g} "
                     f"{se:15.3g} {rep['se_iid'][n]:10.3g}  {'':7s}[{lo:11.5g}, {hi:11.5g}]  "
                     f"{jt.FIELDS[n].unit}{flag}")
    for k, v in rep["extra"].items():
        lines.append(f"{k}: {v['value']:.6g} +- {v['se']:.3g} ({what})")
    if survey:
        lines.append(f"- the rail survey's stated error, propagated by {rep['survey_draws']} "
                     "draws, is part of the standard errors: " + ", ".join(
                         f"{n} {rep['se_survey'][n]:.3g} {jt.FIELDS[n].unit}"
                         for n in rep["fit"]) + " of them (in quadrature)")
    lines += [f"- {s}" for s in rep["statements"]]
    return "\n".join(lines)
