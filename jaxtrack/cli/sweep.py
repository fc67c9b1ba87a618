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
import math
import time
from pathlib import Path
from typing import Any

import numpy as np


def parse_values(text: str, option: str) -> np.ndarray:
    """``start:stop:num`` (inclusive linspace), a comma list ``a,b,c`` or one number."""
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
    vehicle, track = _inputs(args)
    opts = _options(args)
    with jt.OutputDir(args.out, option="--out", command="jaxtrack sweep") as out:
        res = jt.sweep(vehicle, track, speeds=speeds, histories=args.histories, **grid, **opts)
        paths = res.save(out.stage)
        if not args.no_plots:
            from jaxtrack.plots import sweep as plots_sweep

            varying = [n for n, v in res.axes.items() if len(v) > 1]
            for axis in varying:
                sub = res
                for other in varying:  # the other axes at their middle value, if more than two
                    if other != axis and len(varying) > 2:
                        sub = sub.sel(**{other: float(res.axes[other][len(res.axes[other])
                                                                      // 2])})
                paths.append(plots_sweep.plot_effect(sub, axis, out / f"effect_{axis}.png"))
        names = [out.relative(p) for p in paths]
    print(format_table(res))
    print(f"wrote {len(names)} files to {args.out}/: {', '.join(names)}")
    return 0


def format_table(res) -> str:
    """A plain-text table of the main peaks, one row per grid point."""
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

K_G0, KG_FACTORS = 240e3, (0.7, 0.8, 0.9, 1.0, 1.1, 1.19, 1.3)
SPEEDS = tuple(float(v) for v in range(12, 21))
L_X = (1.425, 1.625, 1.825, 2.025, 2.225, 2.425, 2.625)
F_P = (100.0, 200.0, 300.0, 500.0, 1000.0, 2000.0, 3000.0, 4000.0, 6000.0)
PAPER = {"K_g_plus19_lat_accel_pct": 0.06, "K_g_plus19_yaw_rate_pct": -16.0,
         "lat_accel_12_m_s2": 0.05, "lat_accel_20_m_s2": 0.37}


def quasi_static(v, radius: float, theta: float, g: float = 9.81):
    """Steady in-plane lateral acceleration on the arc, ``v^2/R cos(theta) - g sin(theta)``."""
    return np.asarray(v, float) ** 2 / radius * math.cos(theta) - g * math.sin(theta)


def cant_for(a12: float, a20: float, radius: float, g: float = 9.81) -> dict[str, float]:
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


K_GW = 320e3  # guiding-tire stiffness of the paper's appendix [N/m]


def _series(k0: float, k1: float, k_tires: float) -> dict[str, float]:
    """Guide spring in series with its two guiding tires: the unit's stiffness [kN/m]."""
    a, b = k0 * k_tires / (k0 + k_tires), k1 * k_tires / (k1 + k_tires)
    return {"base_kN_m": a / 1e3, "plus19_kN_m": b / 1e3, "change_pct": 100 * (b - a) / a}


def _pct(a: float, b: float) -> float:
    return 100.0 * (b - a) / abs(a)


def run_paper_study(args: argparse.Namespace) -> int:
    """The four studies of section 3, their figures and the reproduction report.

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
    vehicle = vehicle or jt.VehicleParams.paper()
    track = track or jt.Track.paper()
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
        _paper_study(args, vehicle, track, opts, od, report_staged)
    print(f"wrote {report} and {twin}; results and figures in {out}/")
    return 0


def _paper_study(args, vehicle, track, opts, od, report_staged: Path) -> None:
    """The work of :func:`run_paper_study`, writing into the open output set(s)."""
    import jaxtrack as jt
    from jaxtrack.model.track import PAPER_CANT_BASE

    out: Path = args.out
    timings: dict[str, float] = {}
    results: dict[str, Any] = {}

    def timed(key, **kw):
        t0 = time.perf_counter()
        res = jt.sweep(vehicle, track, **kw, **opts)
        timings[key] = time.perf_counter() - t0
        res.save(od / key)
        results[key] = res
        return res

    kg = timed("K_g", speeds=20.0, K_g=[K_G0 * f for f in KG_FACTORS])
    sp = timed("speed", speeds=SPEEDS)
    timed("l_x", speeds=20.0, l_x=L_X)
    # The paper's eq. (4) puts the running tires at +-l_x: move them with the guide arms.
    timed("l_x_tied", speeds=20.0, l_x=L_X, ties={"l_r": "l_x"})
    timed("F_p", speeds=20.0, F_p=F_P)
    # What the printed 0.05 -> 0.37 m/s^2 would need: the cant that gives 0.05 at 12 m/s.
    theta0 = float(np.max(np.abs(np.asarray(track.cant_start))))
    radius = 1.0 / float(np.max(np.abs(np.asarray(track.curvature_start))))
    need = cant_for(PAPER["lat_accel_12_m_s2"], PAPER["lat_accel_20_m_s2"], radius)
    cant_m = PAPER_CANT_BASE * math.sin(math.radians(need["theta_deg_at_R"]))
    alt = jt.Track.from_dict({**track.to_dict(), "segment": [
        {**s, "cant_m": cant_m} if s["type"] == "arc" else s
        for s in track.to_dict()["segment"]]})
    t0 = time.perf_counter()
    sp_alt = jt.sweep(vehicle, alt, speeds=SPEEDS, **opts)
    timings["speed_alt_cant"] = time.perf_counter() - t0
    sp_alt.save(od / "speed_alt_cant")

    figures: list[str] = []
    if not args.no_plots:
        from jaxtrack.plots import sweep as plots_sweep

        paths = plots_sweep.plot_paper_studies(results, od.stage)
        paths.append(plots_sweep.plot_speed_cant(
            {f"cant {math.degrees(theta0):.2f} deg (paper)": (sp, theta0, radius),
             f"cant {need['theta_deg_at_R']:.2f} deg": (sp_alt, math.radians(
                 need["theta_deg_at_R"]), radius)}, od.stage))
        figures = [str(od.final(p)) for p in paths]  # where they are after the commit

    numbers = _numbers(kg, sp, results["l_x"], results["l_x_tied"], results["F_p"], sp_alt,
                       theta0, radius, need, cant_m)
    numbers["timings_s"] = timings
    numbers["figures"] = figures
    numbers["settings"] = {k: v for k, v in opts.items() if k not in ("progress", "settings")}
    numbers["settings"]["solver"] = opts["settings"].solver
    numbers["settings"]["guide_force_tol_N"] = opts["settings"].guide_force_tol
    numbers["sweep_info"] = {k: {i: r.info[i] for i in ("solver", "levels", "n_save",
                                                        "chunk_size", "devices", "compile_s",
                                                        "run_s")}
                             for k, r in results.items()}
    jt.write_json(report_staged.with_suffix(".json"), numbers)
    jt.write_text(report_staged, render_report(numbers, out))


def _row(res, i) -> dict[str, float]:
    s = res.summary
    forces = [float(np.ravel(s[f"peak_guide_force_{u}_N"])[i]) for u in
              ("front_inner", "front_outer", "rear_inner", "rear_outer")]
    return {
        "peak_lat_accel_m_s2": float(np.ravel(s["peak_lat_accel_body_m_s2"])[i]),
        "steady_lat_accel_m_s2": float(np.ravel(s["steady_lat_accel_body_m_s2"])[i]),
        "peak_abs_yaw_rate_rad_s": abs(float(np.ravel(s["peak_yaw_rate_body_rad_s"])[i])),
        "peak_abs_y_body_m": abs(float(np.ravel(s["peak_y_body_m"])[i])),
        "peak_guide_force_N": max(forces),
        "peak_guide_force_by_unit_N": dict(zip(("front_inner", "front_outer", "rear_inner",
                                                "rear_outer"), forces, strict=True)),
        "min_guide_tire_deflection_m": float(np.ravel(s["min_guide_tire_deflection_m"])[i]),
        "contact_lost": bool(np.ravel(s["contact_lost"])[i]),
        "failed": bool(np.ravel(res.failed)[i]),
    }


def _numbers(kg, sp, lx, lx_tied, fp, sp_alt, theta0, radius, need, cant_m) -> dict[str, Any]:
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
            "series": _series(kg_vals[i0], kg_vals[i1], 2 * K_GW),
        },
        "speed": {
            "values_m_s": v.tolist(), "rows": rows_v,
            "quasi_static_m_s2": quasi_static(v, radius, theta0).tolist(),
            "cant_deg": math.degrees(theta0), "radius_m": radius,
            "balance_speed_m_s": math.sqrt(9.81 * radius * math.tan(theta0)),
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


def render_report(n: dict[str, Any], out: Path) -> str:
    """docs/reproduction_sweeps.md from the study's numbers."""
    kg, sp, need = n["K_g"], n["speed"], n["what_it_would_take"]
    p = n["paper"]
    a12, a20 = sp["lat_accel_peak_12_20_m_s2"]
    s12, s20 = sp["lat_accel_steady_12_20_m_s2"]
    q = sp["quasi_static_m_s2"]
    v = sp["values_m_s"]
    L = [
        "# Reproduction of the parameter studies (section 3, Figures 4-6, preload)",
        "",
        "Generated by `jaxtrack sweep --study paper --out " + str(out) + " --report "
        "docs/reproduction_sweeps.md` (numbers also in `docs/reproduction_sweeps.json`). "
        "Vehicle: the paper's appendix with the documented assumptions (docs/model.md); "
        "track: `Track.paper()` (30 m straight, 60 m cubic-parabola transition, R = 720 m "
        "arc with 90 mm cant, 3.00 deg). Every run goes from rest on the straight to the end "
        "of the arc; peaks are the signed values of largest magnitude over the run, steady "
        "values the mean over its last 10 % (on the arc). Integrator: "
        f"`{n['settings']['solver']}` (docs/sweeps.md), guide forces to "
        f"{n['settings']['guide_force_tol_N']:g} N, {n['settings']['n_save']} samples per run.",
        "",
        "## Figure 4: guide-spring stiffness (v = 20 m/s)",
        "",
        "| quantity | paper | model |",
        "|---|---|---|",
        f"| K_g {kg['base_N_per_m'] / 1e3:g} -> {kg['plus19_N_per_m'] / 1e3:g} kN/m "
        "(+19 %): change of the peak lateral acceleration | "
        f"{p['K_g_plus19_lat_accel_pct']:+g} % | {kg['lat_accel_peak_change_pct']:+.2f} % |",
        "| same: change of the steady lateral acceleration | - | "
        f"{kg['lat_accel_steady_change_pct']:+.3f} % |",
        "| same: change of the peak yaw rate | "
        f"{p['K_g_plus19_yaw_rate_pct']:+g} % | {kg['yaw_rate_peak_change_pct']:+.1f} % |",
        "| same: change of the peak guide-spring force | - | "
        f"{kg['guide_force_peak_change_pct']:+.2f} % |",
        "",
        "| K_g [kN/m] | peak a [m/s^2] | steady a [m/s^2] | peak abs yaw rate [mrad/s] | "
        "peak guide force [N] |",
        "|---|---|---|---|---|",
    ]
    for val, r in zip(kg["values_N_per_m"], kg["rows"], strict=True):
        L.append(f"| {val / 1e3:g} | {r['peak_lat_accel_m_s2']:+.4f} | "
                 f"{r['steady_lat_accel_m_s2']:+.4f} | {r['peak_abs_yaw_rate_rad_s'] * 1e3:.4f} "
                 f"| {r['peak_guide_force_N']:.1f} |")
    ser = n["K_g"]["series"]
    L += [
        "",
        "The steady lateral acceleration does not depend on K_g at all: it is the cant "
        "deficiency v^2/R cos(theta) - g sin(theta), which the springs transmit whatever their "
        "stiffness; this is the paper's \"little effect on lateral acceleration\". The *peak* "
        "at 20 m/s is the transient at the entry of the arc (the steady value is only "
        "+0.041 m/s^2 there), which a stiffer guidance transmits more strongly: +"
        f"{kg['lat_accel_peak_change_pct']:.1f} %. The yaw rate falls by "
        f"{-kg['yaw_rate_peak_change_pct']:.1f} %, not 16 %: each guide spring acts in series "
        "with its two guiding tires (2 x 320 kN/m), so +19 % on K_g is +"
        f"{ser['change_pct']:.1f} % on the unit's stiffness ({ser['base_kN_m']:.1f} -> "
        f"{ser['plus19_kN_m']:.1f} kN/m), and the running tires (unchanged) carry part of the "
        "yaw restoring and damping. A -16 % would need the yaw rate to scale almost as 1/K_g; "
        "in the model it scales as K_g^"
        f"{kg['yaw_rate_elasticity']:.2f} at 240 kN/m. K_g itself is an assumption (not "
        "printed, docs/model.md): the paper's base value, and so its percentages, are unknown.",
        "",
        "## Figure 5: speed",
        "",
        "| v [m/s] | peak a [m/s^2] | steady a [m/s^2] | v^2/R cos(theta) - g sin(theta) "
        "| peak abs yaw rate [mrad/s] | peak guide force [N] |",
        "|---|---|---|---|---|---|",
    ]
    for i, r in enumerate(sp["rows"]):
        L.append(f"| {v[i]:g} | {r['peak_lat_accel_m_s2']:+.4f} | "
                 f"{r['steady_lat_accel_m_s2']:+.4f} | {q[i]:+.4f} | "
                 f"{r['peak_abs_yaw_rate_rad_s'] * 1e3:.4f} | {r['peak_guide_force_N']:.1f} |")
    L += [
        "",
        f"The paper: the lateral acceleration \"increases from {p['lat_accel_12_m_s2']} m/s^2 "
        f"to {p['lat_accel_20_m_s2']} m/s^2\" from 12 to 20 m/s. The model: peak "
        f"{a12:+.3f} -> {a20:+.3f} m/s^2, steady {s12:+.3f} -> {s20:+.3f} m/s^2.",
        "",
        "Why they differ (physics, not numerics). On the arc the guide springs and running "
        "tires must supply the in-plane acceleration that the cant does not: in steady "
        "curving the body's lateral acceleration is v^2/R cos(theta) - g sin(theta) "
        f"(the column above; the model's steady values agree with it). With R = "
        f"{sp['radius_m']:g} m and theta = {sp['cant_deg']:.2f} deg the cant balances "
        f"v = sqrt(g R tan theta) = {sp['balance_speed_m_s']:.2f} m/s: at 12 m/s the vehicle "
        f"is over-canted ({q[0]:+.3f} m/s^2, pushed to the inside of the curve), at 20 m/s "
        f"nearly balanced ({q[-1]:+.3f} m/s^2). With this cant the acceleration's magnitude "
        "therefore *falls* from 12 to 20 m/s, so the paper's 0.05 -> 0.37 m/s^2 cannot be "
        "steady values (nor peaks, which add only the transition's transient) of the printed "
        "cant. The printed rise, 0.32 m/s^2, is close to the cant-free rise "
        f"(400 - 144)/R = {256 / sp['radius_m']:.3f} m/s^2: the numbers behave as if the cant "
        "were much smaller.",
        "",
        f"What it would take: at R = {sp['radius_m']:g} m, a cant angle of "
        f"{need['theta_deg_at_R']:.2f} deg ({need['cant_m'] * 1e3:.1f} mm on the "
        f"{1.7197:.4f} m base instead of 90 mm) gives 0.05 m/s^2 at 12 m/s and then "
        f"{need['a20_at_that_theta']:.3f} m/s^2 at 20 m/s (quasi-static); fitting both "
        f"printed values needs R = {need['fit_R_m']:.0f} m with {need['fit_theta_deg']:.2f} "
        "deg. The model run with that cant gives peak "
        f"{need['model_peak_12_20_m_s2'][0]:+.3f} -> {need['model_peak_12_20_m_s2'][1]:+.3f} "
        f"m/s^2 and steady {need['model_steady_12_20_m_s2'][0]:+.3f} -> "
        f"{need['model_steady_12_20_m_s2'][1]:+.3f} m/s^2 (figure `speed_cant_check.png`). "
        "Alternatively the paper reports magnitudes with the speeds swapped: with the printed "
        f"cant the model gives |a| = {abs(a12):.2f} m/s^2 at 12 m/s and {abs(a20):.2f} m/s^2 "
        "at 20 m/s (peaks).",
        "",
        "## Figure 6: guide-arm spacing l_x (v = 20 m/s)",
        "",
        "Two readings of l_x: the guide arms alone (the running tires stay at l_r = 2.025 m), "
        "and guide arms and running tires together (l_r = l_x, as the paper's eq. (4) and (6) "
        "place the running tires at +-l_x; `ties={\"l_r\": \"l_x\"}`).",
        "",
        "| l_x [m] | peak a [m/s^2] | peak abs yaw rate [mrad/s] | peak guide force [N] | "
        "with l_r = l_x: peak abs yaw rate [mrad/s] | peak guide force [N] |",
        "|---|---|---|---|---|---|",
    ]
    lx, lt = n["l_x"]["rows"], n["l_x"]["rows_l_r_tied"]
    for val, r, t in zip(n["l_x"]["values_m"], lx, lt, strict=True):
        L.append(f"| {val:g} | {r['peak_lat_accel_m_s2']:+.4f} | "
                 f"{r['peak_abs_yaw_rate_rad_s'] * 1e3:.4f} | {r['peak_guide_force_N']:.1f} | "
                 f"{t['peak_abs_yaw_rate_rad_s'] * 1e3:.4f} | {t['peak_guide_force_N']:.1f} |")
    lo, hi = n["l_x"]["values_m"][0], n["l_x"]["values_m"][-1]
    trend = "decreases" if lt[0]["peak_abs_yaw_rate_rad_s"] < lt[-1][
        "peak_abs_yaw_rate_rad_s"] else "increases"
    L += [
        "",
        "The paper: shortening l_x reduces the yaw motion, while the maximal guide force and "
        "the lateral acceleration change little. The model agrees on the guide force and the "
        f"lateral acceleration (peak {lx[0]['peak_lat_accel_m_s2']:+.3f} -> "
        f"{lx[-1]['peak_lat_accel_m_s2']:+.3f} m/s^2, guide force "
        f"{lx[0]['peak_guide_force_N']:.0f} -> {lx[-1]['peak_guide_force_N']:.0f} N for "
        f"l_x {lo:g} -> {hi:g} m) but not on the yaw: shortening the guide arms alone "
        f"*raises* the peak yaw rate ({lx[-1]['peak_abs_yaw_rate_rad_s'] * 1e3:.3f} mrad/s at "
        f"{hi:g} m, {lx[0]['peak_abs_yaw_rate_rad_s'] * 1e3:.3f} mrad/s at {lo:g} m), since "
        "the springs' yaw stiffness 4 K_g l_x^2 falls with l_x^2 while the yaw excitation by "
        "the curvature rate does not. Moving the running tires with them, shortening l_x "
        f"{trend} the yaw rate "
        f"({lt[-1]['peak_abs_yaw_rate_rad_s'] * 1e3:.3f} -> "
        f"{lt[0]['peak_abs_yaw_rate_rad_s'] * 1e3:.3f} mrad/s). The paper's claim is "
        "therefore not a property of this model for either reading (the data of its Figure 6 "
        "are not in the text, so its mechanism cannot be checked).",
        "",
        "## Preload F_p (v = 20 m/s)",
        "",
        "| F_p [N] | peak a [m/s^2] | peak abs yaw rate [mrad/s] | peak abs y_b [mm] | peak "
        "guide force [N] | min guiding-tire deflection [mm] | contact lost |",
        "|---|---|---|---|---|---|---|",
    ]
    for val, r in zip(n["F_p"]["values_N"], n["F_p"]["rows"], strict=True):
        L.append(f"| {val:g} | {r['peak_lat_accel_m_s2']:+.4f} | "
                 f"{r['peak_abs_yaw_rate_rad_s'] * 1e3:.4f} | {r['peak_abs_y_body_m'] * 1e3:.3f} "
                 f"| {r['peak_guide_force_N']:.1f} | "
                 f"{r['min_guide_tire_deflection_m'] * 1e3:.3f} | "
                 f"{'yes' if r['contact_lost'] else 'no'} |")
    fp = n["F_p"]["rows"]
    fpv = n["F_p"]["values_N"]
    kept = [r for r in fp if not r["contact_lost"]]
    lost = [v for v, r in zip(fpv, fp, strict=True) if r["contact_lost"]]
    yaw = [r["peak_abs_yaw_rate_rad_s"] * 1e3 for r in kept]
    L += [
        "",
        "The paper: variations of the preload have little effect on yaw and lateral motion, "
        "but an appropriate preload is needed for normal running. The model: while every "
        "guiding tire stays in contact the preloads of the two sides cancel in the body's "
        "equations, so the motion does not change at all (peak yaw rate "
        f"{min(yaw):.4f} .. {max(yaw):.4f} mrad/s over those runs) and the guide force "
        "shifts by the preload; "
        + (f"below {min(v for v in fpv if v not in lost):g} N a guiding tire lifts off "
           f"(F_p = {', '.join(f'{v:g}' for v in lost)} N), and the guidance then changes: "
           "the preload's role is to keep the tires in contact."
           if lost else "no run of the grid loses contact."),
        "",
        "## Files",
        "",
        f"Under `{out}/`: one directory per study (`sweep.csv`, `axes.json`, `summary.json`) "
        "and the figures " + ", ".join(f"`{Path(f).name}`" for f in n["figures"]) + ".",
        "",
        "Wall time of each study (compile included): " + ", ".join(
            f"{k} {t:.1f} s" for k, t in n["timings_s"].items()) + ".",
        "",
    ]
    return "\n".join(L)
