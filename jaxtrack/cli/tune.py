"""``jaxtrack tune``: gradient-based tuning of the guidance (the ``tuning`` package).

``jaxtrack tune --objective guide_force_front_inner_peak=1 --vary K --steps 60 --out DIR``
tunes the feedback gain (and/or any physical vehicle parameter by name) over a set of speeds,
prints a progress line per ``--log-every`` steps to stderr, the start-versus-tuned table and
the tuned gain with its state names, and writes ``history.csv``, ``history.json``,
``result.json``, ``vehicle.toml``, ``gain.toml`` and two figures (``convergence.png``,
``tuned_vs_start.png``) to ``--out`` (reload with ``tuning.load_result(DIR)``; simulate the
tuned gain with ``jaxtrack simulate --gain DIR``). The ``tuning`` package is imported inside
the command, never when jaxtrack is imported. ``jaxtrack tune --identify`` instead runs the two
identifications (K_g, C_g from the printed eigenvalues; Q, R from the printed gain) and writes
``tuning/identified.json`` (or ``--identified-out``).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

TRACKS = ("short", "paper")


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``tune`` on the CLI's sub-parsers."""
    p = subparsers.add_parser(
        "tune", help="tune the gain and/or guide springs by gradient descent (or --identify)",
        description="Minimise a rollout objective over a set of speeds with optax, through "
                    "the differentiable simulator: the feedback gain K (from the LQR gain), "
                    "any physical vehicle parameter by name (K_g, C_g, F_p, m_e, K_alpha, ..., "
                    "within bounds), or both. With "
                    "--identify: fit K_g, C_g to the printed eigenvalues and Q, R to the "
                    "printed gain, and write the identified values.")
    p.add_argument("--objective", default="guide_force_front_inner_peak=1", metavar="TERMS",
                   help="weighted metrics 'name=w,name=w' (names of tuning.METRICS, unit "
                        "suffix optional; default: guide_force_front_inner_peak=1)")
    p.add_argument("--vary", default="K", metavar="VARS",
                   help="decision variables, comma separated: K (the gain) and/or physical "
                        "vehicle parameters by name (K_g, C_g, F_p, m_b, J_bz, m_e, J_ez, K_gw, "
                        "C_gw, h_c, K_alpha, K_alpha_p, l_g, l_e, l_x, u_stop, K_stop, l_r: "
                        "the fields of jaxtrack.FIELDS marked tunable, each within its "
                        "default bounds, unit as in vehicle.toml) (default: K)")
    p.add_argument("--steps", type=int, default=50, metavar="N", help="optimiser steps")
    p.add_argument("--out", type=Path, default=Path("results/tune"), metavar="DIR",
                   help="output directory (default: results/tune)")
    p.add_argument("--speeds", default="12,14,16,18,20", metavar="M/S,...",
                   help="speeds of the robust objective [m/s] (default: 12,14,16,18,20)")
    p.add_argument("--aggregate", choices=("max", "mean"), default="max",
                   help="worst speed (default) or mean over the speeds")
    p.add_argument("--track", default="short", metavar="short|paper|FILE",
                   help="'short' (10 m straight, 30 m cubic parabola, 40 m of the R = 720 m, "
                        "90 mm arc; default), 'paper' or a track TOML")
    p.add_argument("--vehicle", type=Path, metavar="FILE",
                   help="vehicle parameters TOML (default: the paper's)")
    p.add_argument("--start", choices=("lqr", "zero", "paper"), default="lqr",
                   help="starting gain (default: LQR of the printed Q, R at 20 m/s)")
    p.add_argument("--feedback", choices=("body", "full"), default="body",
                   help="K on the 4 body states (default) or all 20 states")
    p.add_argument("--u-limit", type=float, default=math.inf, metavar="N",
                   help="actuator force limit [N] (penalty; default: none)")
    p.add_argument("--guide-force-limit", type=float, default=math.inf, metavar="N",
                   help="guide-spring force limit [N] (penalty; default: none)")
    p.add_argument("--max-abscissa", type=float, default=-0.5, metavar="1/S",
                   help="required closed-loop spectral abscissa [1/s] (default: -0.5)")
    p.add_argument("--optimizer", choices=("lbfgs", "adam"), default="lbfgs",
                   help="optax L-BFGS with its zoom line search (default: about 4 steps to "
                        "90 %% of the final improvement on the default problem, against 25-70 "
                        "for Adam; docs/tuning.md) or adam with cosine decay")
    p.add_argument("--lr", type=float, default=0.05,
                   help="Adam step size in units of the LQR gain's column RMS (default: 0.05; "
                        "0.2 converged in 25 steps instead of 70 on the default problem)")
    p.add_argument("--n-save", type=int, default=201, metavar="N",
                   help="saved samples per rollout (default: 201)")
    p.add_argument("--solver", default="exponential", metavar="NAME",
                   help="exponential (default: the linear part exact, fixed grid of steps of "
                        "at most 50 ms), or an adaptive reference: tsit5, kvaerno5, kvaerno3, "
                        "dopri8")
    p.add_argument("--guide-force-tol", type=float, default=None, metavar="N",
                   help="stated guide-spring force accuracy [N] (default: tuning's, 0.25 N; "
                        "the adaptive solvers derive rtol/atol from it)")
    p.add_argument("--rtol", type=float, default=None, metavar="X",
                   help="adaptive solvers only: relative tolerance (default: from "
                        "--guide-force-tol)")
    p.add_argument("--atol", type=float, default=None, metavar="X",
                   help="adaptive solvers only: absolute tolerance in state units (default: "
                        "from --guide-force-tol)")
    p.add_argument("--no-plots", action="store_true",
                   help="do not write convergence.png and tuned_vs_start.png")
    p.add_argument("--log-every", type=int, default=5, metavar="N",
                   help="progress line every N steps (default: 5)")
    p.add_argument("--identify", action="store_true",
                   help="run the identifications instead of a tuning run")
    p.add_argument("--identified-out", type=Path, metavar="FILE",
                   help="where --identify writes (default: tuning/identified.json)")
    p.set_defaults(func=run)
    return p


def short_track():
    """The short curve entry used for tuning runs (80 m: 4 s at 20 m/s)."""
    import jaxtrack as jt

    return jt.Track.from_segments([jt.Straight(10.0), jt.Transition(30.0, "cubic_parabola"),
                                   jt.Arc(40.0, 720.0, 0.090)], name="short")


def _speeds(text: str) -> list[float]:
    try:
        speeds = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"--speeds {text!r}: give comma-separated speeds in m/s") from None
    if not speeds or not all(math.isfinite(v) and v > 0 for v in speeds):
        raise ValueError(f"--speeds {text!r}: give positive, finite speeds in m/s")
    return speeds


def run(args: argparse.Namespace) -> int:
    """Run the ``tune`` command; returns the exit status.

    The options, the files and the output directory are checked before the first rollout;
    the results replace the previous run's in ``--out`` as a set (:class:`jaxtrack.OutputDir`).
    """
    import jaxtrack as jt
    from jaxtrack.cli import args as _args

    vehicle = (_args.load("--vehicle", jt.VehicleParams.from_toml, args.vehicle)
               if args.vehicle else None)
    if args.identify:
        from tuning import identify

        out = _args.out_file("--identified-out", args.identified_out or
                             identify.IDENTIFIED_JSON)
        data = identify.identify_all(out, vehicle=vehicle)
        print(format_identified(data))
        print(f"wrote {out}")
        return 0
    if args.steps < 0:
        raise ValueError(f"--steps {args.steps} must be >= 0")
    _args.at_least("--n-save", args.n_save, 2, "the number of saved samples")
    _args.at_least("--log-every", args.log_every, 0, "the progress interval (steps)")
    if args.rtol is not None:
        _args.fraction("--rtol", args.rtol)
    if args.atol is not None:
        _args.positive("--atol", args.atol, "", "the absolute tolerance (state units)")
    if args.guide_force_tol is not None:
        _args.positive("--guide-force-tol", args.guide_force_tol, "N",
                       "the accepted guide-force error")
    _args.positive("--lr", args.lr, "", "the Adam step size")
    for option, value in (("--u-limit", args.u_limit),
                          ("--guide-force-limit", args.guide_force_limit)):
        if not value > 0:
            raise ValueError(f"{option} {value!r} N: must be positive (omit it for no limit)")
    if not math.isfinite(args.max_abscissa):
        raise ValueError(f"--max-abscissa {args.max_abscissa!r} 1/s: must be finite")
    speeds = _speeds(args.speeds)
    if args.track == "short":
        track = short_track()
    elif args.track == "paper":
        track = jt.Track.paper()
    else:
        track = _args.load("--track", jt.Track.from_toml, Path(args.track))
    import tuning

    with jt.OutputDir(args.out, option="--out", command="jaxtrack tune") as out:
        objective = tuning.Objective.create(
            args.objective, track, speeds, aggregate=args.aggregate,
            n_save=args.n_save, settings=jt.SolverSettings(
                solver=args.solver, guide_force_tol=(tuning.TUNING_SETTINGS.guide_force_tol
                                                     if args.guide_force_tol is None
                                                     else args.guide_force_tol),
                rtol=args.rtol, atol=args.atol),
            u_limit=args.u_limit, guide_force_limit=args.guide_force_limit,
            max_abscissa=args.max_abscissa)
        result = tuning.tune(objective, vary=args.vary, vehicle=vehicle, K0=args.start,
                             feedback=args.feedback, optimizer=args.optimizer,
                             learning_rate=args.lr, steps=args.steps,
                             log_every=args.log_every)
        result.write_to(out)
        written = ["history.csv", "history.json", "result.json", "vehicle.toml", "gain.toml"]
        if not args.no_plots:
            print("simulating the start and the tuned design for the figures ...",
                  file=sys.stderr, flush=True)
            written += [out.relative(p) for p in write_figures(result, out.stage)]
    print(result.table())
    print(result.gain_table())
    print(f"wrote {', '.join(written)} to {args.out}/")
    print(f"simulate it: jaxtrack simulate --gain {args.out}"
          + (f" --vehicle {args.out / 'vehicle.toml'}"
             if any(v != "K" for v in result.config["vary"]) else ""))
    return 0


def write_figures(result, out_dir: Path) -> list[Path]:
    """``convergence.png`` and ``tuned_vs_start.png`` of a tuning result into ``out_dir``.

    The comparison simulates the start and the tuned design (:func:`jaxtrack.simulate` with the
    objective's integration settings and save grid) at the speed whose tuned cost is highest.
    """
    import numpy as np

    import jaxtrack as jt
    from jaxtrack import plots
    from tuning.result import speed_cost_key

    obj, cfg = result.objective, result.config
    speeds = [float(v) for v in np.asarray(obj.speeds)]
    terms = " + ".join(f"{w:g} x {m}" for m, w in obj.terms.items())
    where = f"track {obj.track.name!r} ({float(obj.track.length):g} m)"
    h = result.history
    per_speed = {v: [r[speed_cost_key(v)] for r in h] for v in speeds}
    paths = [plots.plot_convergence(
        [r["step"] for r in h], [r["objective"] for r in h], [r["objective_exact"] for r in h],
        out_dir / "convergence.png", per_speed=per_speed,
        title=f"jaxtrack tune: convergence of {obj.aggregate} over {len(speeds)} speeds "
              f"({', '.join(f'{v:g}' for v in speeds)} m/s), {where}\nobjective {terms}; "
              f"vary {', '.join(cfg['vary'])}; {cfg['optimizer']}")]
    worst = max(result.final["per_speed"], key=lambda r: r["cost"])["speed_m_s"]
    t1 = float(obj.track.length) / worst
    runs = {}
    for label, veh, ctrl in ((f"start ({cfg['K0']} gain)", result.start_vehicle,
                              result.start_controller),
                             ("tuned", result.vehicle, result.controller)):
        traj = jt.simulate(veh, obj.track, worst, controller=ctrl, settings=obj.settings,
                           dt_save=t1 / (obj.n_save - 1))
        runs[label] = traj.columns()
    gf = "guide_force_front_inner_peak_N"
    a, b = (result.initial["per_speed"], result.final["per_speed"])
    i = [r["speed_m_s"] for r in a].index(worst)
    paths.append(plots.plot_tuned_vs_start(
        runs, out_dir / "tuned_vs_start.png",
        title=f"jaxtrack tune: start vs tuned at {worst:g} m/s (the worst speed), {where}; "
              f"vary {', '.join(cfg['vary'])}\npeak front inner guide force "
              f"{a[i]['metrics'][gf]:.0f} -> {b[i]['metrics'][gf]:.0f} N; objective {terms}",
        track=obj.track))
    return paths


def format_identified(data: dict[str, Any]) -> str:
    """The identified values and their residuals as text."""
    s, w = data["guide_spring"], data["weights"]
    lines = [f"guide spring (full model, {s['speed_m_s']:g} m/s): K_g = "
             f"{s['K_g_N_per_m']:.1f} N/m, C_g = {s['C_g_N_s_per_m']:.1f} N s/m; eigenvalue "
             f"mismatch {100 * s['mismatch']:.3f} % (start {100 * s['mismatch_start']:.3f} %)"]
    for (re, im), (pr, pi) in zip(s["eigenvalues"], s["paper_eigenvalues"], strict=True):
        lines.append(f"  model {re:.3f} +- {im:.3f}i   paper {pr:.2f} +- {pi:.2f}i")
    lines.append(f"weights (condensed body model): best column reading {w['best_columns']!r}")
    for c, f in w["fits"].items():
        q = ", ".join(f"{x:.4g}" for x in f["Q_diag_at_printed_R"])
        lines.append(f"  {c:16s} Q = diag({q}) at R = 1e-10: gain mismatch "
                     f"{100 * f['mismatch']:.3f} % (printed Q: "
                     f"{100 * f['mismatch_printed_weights']:.2f} %)")
    return "\n".join(lines)
