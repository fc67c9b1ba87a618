"""``jaxtrack sweep``: parameter studies over speeds and vehicle parameters.

``jaxtrack sweep --param K_g=150e3:300e3:7 --speeds 12:20:9 --out DIR`` runs the grid with
:func:`jaxtrack.sweep` and writes ``sweep.csv`` (long form, units in the column names),
``axes.json``, ``summary.json`` and one figure per varying axis (Figures 4-6 of the paper).
``jaxtrack sweep --study paper --out DIR`` runs the paper's four studies (guide-spring
stiffness, speed, guide-arm spacing, preload), draws their figures and writes the
reproduction report (``--report``, default ``DIR/reproduction_sweeps.md``, with a JSON twin).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # numpy is imported where it is used: --help starts without it
    import numpy as np


def parse_values(text: str, option: str) -> np.ndarray:
    """``start:stop:num`` (inclusive linspace), a comma list ``a,b,c`` or one number."""
    import numpy as np

    t = text.strip()
    try:
        if ":" in t:
            parts = t.split(":")
            if len(parts) != 3:
                raise ValueError
            start, stop, num = float(parts[0]), float(parts[1]), parts[2]
            n = int(num)
            if str(n) != num.strip() or n < 1:
                raise ValueError
            return np.linspace(start, stop, n)
        return np.array([float(v) for v in t.split(",")])
    except ValueError:
        raise ValueError(f"{option} {text!r}: expected start:stop:num (num an integer >= 1), "
                         "a comma list a,b,c or one number") from None


def parse_param(text: str) -> tuple[str, np.ndarray]:
    """``NAME=VALUES`` of ``--param``."""
    if "=" not in text:
        raise ValueError(f"--param {text!r}: expected NAME=start:stop:num or NAME=a,b,c")
    name, values = text.split("=", 1)
    return name.strip(), parse_values(values, f"--param {name.strip()}=")


def check_values(speeds: np.ndarray, grid: dict[str, np.ndarray]) -> None:
    """Refuse, before any work, a value that :func:`jaxtrack.sweep` could not run (NaN, a
    non-positive speed, mass or stiffness): the library would flag such members failed; on the
    command line it is a typing error. The message names the option, the value and the unit."""
    from jaxtrack.studies.grid import grid_axes, value_problems

    axes, units = grid_axes(speeds, grid)
    for name, msgs in value_problems(axes, units).items():
        bad = next((m for m in msgs if m), None)
        if bad is not None:
            option = "--speeds" if name == "speed" else f"--param {name}"
            raise ValueError(f"{option}: {bad}")


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``sweep`` on the CLI's sub-parsers."""
    p = subparsers.add_parser(
        "sweep", help="parameter study over speeds and vehicle parameters (Figures 4-6)",
        description="Run the model over the Cartesian product of speeds and vehicle "
                    "parameters (vectorised, chunked, sharded over all local devices) and "
                    "write the peaks and steady-curve values with their figures.")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUES",
                   help="a swept VehicleParams field (or the track's smoothing), e.g. "
                        "K_g=150e3:300e3:7 (start:stop:num) or F_p=2000,3000; repeatable")
    p.add_argument("--speeds", default="20", metavar="VALUES",
                   help="speeds [m/s], start:stop:num or a comma list (default: 20)")
    p.add_argument("--study", choices=["paper"],
                   help="run the paper's four studies and write the reproduction report")
    p.add_argument("--out", type=Path, default=Path("results/sweep"), metavar="DIR",
                   help="output directory (default: results/sweep)")
    p.add_argument("--report", type=Path, metavar="FILE",
                   help="--study paper: report path (default: DIR/reproduction_sweeps.md; "
                        "a .json twin is written beside it)")
    p.add_argument("--vehicle", type=Path, metavar="FILE", help="vehicle TOML (default: paper)")
    p.add_argument("--track", type=Path, metavar="FILE", help="track TOML (default: paper)")
    p.add_argument("--solver", default="exponential", metavar="NAME",
                   help="exponential (default) or an adaptive reference: tsit5, dopri8, "
                        "kvaerno5, kvaerno3 (see docs/sweeps.md)")
    p.add_argument("--guide-force-tol", type=float, default=0.01, metavar="N",
                   help="accepted error of the guide-spring forces [N] (default: 0.01)")
    p.add_argument("--n-save", type=int, default=1201, metavar="N",
                   help="samples per run, at the same fractions of each run (default: 1201)")
    p.add_argument("--duration", type=float, metavar="S",
                   help="fixed duration of every run [s] (default: track length / speed)")
    p.add_argument("--chunk-size", type=int, metavar="N",
                   help="runs per compiled call (default: from free memory)")
    p.add_argument("--histories", action="store_true",
                   help="also write the time histories (histories.csv, long form)")
    p.add_argument("--no-plots", action="store_true", help="do not write the figures")
    p.add_argument("--no-progress", action="store_true", help="no progress line on stderr")
    p.set_defaults(func=run)
    return p


def _inputs(args):
    import jaxtrack as jt
    from jaxtrack.cli.args import load

    vehicle = load("--vehicle", jt.VehicleParams.from_toml, args.vehicle) if args.vehicle else None
    track = load("--track", jt.Track.from_toml, args.track) if args.track else None
    return vehicle, track


def _options(args) -> dict[str, Any]:
    """The sweep's keyword options; the values are checked here, before any work."""
    import jaxtrack as jt
    from jaxtrack.cli import args as _args

    _args.positive("--guide-force-tol", args.guide_force_tol, "N")
    for option, value, low in (("--n-save", args.n_save, 2), ("--chunk-size", args.chunk_size, 1)):
        if value is not None:
            _args.at_least(option, value, low, "the number")
    if args.duration is not None:
        _args.positive("--duration", args.duration, "s")
    return dict(settings=jt.SolverSettings(args.solver, args.guide_force_tol),
                n_save=args.n_save,
                duration=args.duration, chunk_size=args.chunk_size,
                progress=not args.no_progress)


def run(args: argparse.Namespace) -> int:
    """Run the ``sweep`` command; returns the exit status."""
    if args.study == "paper":
        return run_paper_study(args)
    import jaxtrack as jt

    if args.report is not None:
        raise ValueError(f"--report {args.report}: only with --study paper")
    grid = dict(parse_param(t) for t in args.param)
    speeds = parse_values(args.speeds, "--speeds")
    check_values(speeds, grid)
    vehicle, track = _inputs(args)
    opts = _options(args)
    with jt.OutputDir(args.out, option="--out", command="jaxtrack sweep") as out:
        res = jt.sweep(vehicle, track, speeds=speeds, histories=args.histories, **grid, **opts)
        paths = res.save(out.stage)
        if not args.no_plots:
            from jaxtrack.plots import sweep as plots_sweep

            varying = [n for n, v in res.axes.items() if len(v) > 1]
            for axis in varying:
                sub, at = res, {}
                for other in varying:  # the other axes at their middle value, if more than two
                    if other != axis and len(varying) > 2:
                        at[other] = float(res.axes[other][len(res.axes[other]) // 2])
                        sub = sub.sel(**{other: at[other]})
                paths.append(plots_sweep.plot_effect(
                    sub, axis, out / f"effect_{axis}.png",
                    caption=_caption(res, vehicle, track, axis, at)))
        names = [out.relative(p) for p in paths]
    print(format_table(res))
    print(f"wrote {len(names)} files to {args.out}/: {', '.join(names)}")
    if res.info.get("interrupted"):  # Ctrl-C: the finished runs were written, the rest failed
        n_done = int((~res.failed).sum())
        print(f"jaxtrack sweep: interrupted: {n_done} of {res.failed.size} runs finished and "
              "written; the others are marked failed (axes.json: info.interrupted = true)",
              file=sys.stderr)
        return 130
    return 0


def _caption(res, vehicle, track, axis: str, at: dict[str, float]) -> str:
    """The figure's caption line: vehicle, track and the values held fixed."""
    import jaxtrack as jt
    from jaxtrack.plots.context import caption

    fixed = {n: float(v[0]) for n, v in res.axes.items() if len(v) == 1 and n != axis} | at
    units = {"speed": "m/s"} | dict(res.units)
    text = ", ".join(f"{n} = {x:g} {units.get(n, '')}".rstrip() for n, x in fixed.items())
    return caption(vehicle=vehicle or jt.VehicleParams.paper(),
                   track=track or jt.Track.paper(), controller="passive",
                   extra=f"fixed: {text}" if text else "")


def format_table(res) -> str:
    """A plain-text table of the main peaks, one row per grid point."""
    import numpy as np

    names = list(res.axes)
    mesh = np.meshgrid(*res.axes.values(), indexing="ij")
    cols = [("peak_lat_accel_body_m_s2", "a_peak m/s2", 1.0),
            ("steady_lat_accel_body_m_s2", "a_steady", 1.0),
            ("peak_yaw_rate_body_rad_s", "yaw rate mrad/s", 1e3),
            ("peak_guide_force_front_inner_N", "F front in N", 1.0),
            ("peak_guide_force_rear_inner_N", "F rear in N", 1.0)]
    info = res.info
    lines = [f"jaxtrack sweep: {res.failed.size} runs, solver {info['solver']} "
             f"(guide-force tolerance {info['guide_force_tol_N']:g} N), "
             f"{info['n_chunks']} chunk(s) of {info['chunk_size']} on {len(info['devices'])} "
             f"device(s); compile {info['compile_s']:.1f} s, run {info['run_s']:.2f} s, "
             f"total {info['total_s']:.1f} s"]
    head = "".join(f"{n:>12}" for n in names) + "".join(f"{c[1]:>17}" for c in cols)
    lines.append(head)
    flat = [m.ravel() for m in mesh]
    for i in range(res.failed.size):
        row = "".join(f"{flat[j][i]:>12.6g}" for j in range(len(names)))
        if res.failed.ravel()[i]:
            row += "   FAILED"
        else:
            row += "".join(f"{np.ravel(res.summary[c[0]])[i] * c[2]:>17.5g}" for c in cols)
        lines.append(row)
    return "\n".join(lines)


# ------------------------------------------------------------------- the paper's studies


def run_paper_study(args: argparse.Namespace) -> int:
    """The four studies of section 3 (:func:`jaxtrack.studies.paper_sweeps.paper_sweeps`),
    their figures and the reproduction report.

    The report path and ``--out`` are checked and opened before the first sweep; the results
    replace the previous run's as a set (:class:`jaxtrack.OutputDir`), and so do the report
    and its JSON twin.
    """
    import jaxtrack as jt
    from jaxtrack.cli.args import report_paths

    if args.param:
        raise ValueError(f"--param {args.param[0]}: --study paper runs its own grids; drop "
                         "--param (or --study)")
    vehicle, track = _inputs(args)
    opts = _options(args)
    out: Path = args.out
    report, twin = report_paths("--report", args.report or out / "reproduction_sweeps.md")
    with contextlib.ExitStack() as stack:
        od = stack.enter_context(jt.OutputDir(out, option="--out",
                                              command="jaxtrack sweep --study paper"))
        try:  # the report inside --out is part of its set; elsewhere it is a set of its own
            rel = report.resolve().relative_to(out.resolve())
            rd, report_staged = od, od / rel
        except ValueError:
            rd = jt.OutputDir(report.parent, option="--report", name=f"report-{report.stem}",
                              command="jaxtrack sweep --study paper")
            report_staged = rd / report.name
        if rd is not od:  # entered last, so committed first; if that fails, the results
            # are aborted too (the report describes them)
            stack.enter_context(rd)
        _write_paper_study(args, vehicle, track, opts, od, report_staged)
    print(f"wrote {report} and {twin}; results and figures in {out}/")
    return 0


def _write_paper_study(args, vehicle, track, opts, od, report_staged: Path) -> None:
    """Run the studies and write their results, figures, report and JSON twin into the open
    output set(s)."""
    import jaxtrack as jt
    from jaxtrack.studies.paper_sweeps import paper_sweeps
    from jaxtrack.studies.paper_sweeps_report import render_report

    study = paper_sweeps(vehicle, track, **opts)
    for key, res in study.results.items():
        res.save(od / key)
    numbers = study.numbers
    if not args.no_plots:
        from jaxtrack.plots import sweep as plots_sweep
        from jaxtrack.plots.context import caption

        paths = plots_sweep.plot_paper_studies(
            study.results, od.stage, caption=caption(
                vehicle=vehicle or jt.VehicleParams.paper(), track=track or jt.Track.paper()))
        paths.append(plots_sweep.plot_speed_cant(study.cants, od.stage))
        numbers["figures"] = [str(od.final(p)) for p in paths]  # where they are after commit
    jt.write_json(report_staged.with_suffix(".json"), numbers)
    jt.write_text(report_staged, render_report(numbers, args.out))
