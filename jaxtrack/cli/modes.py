"""``jaxtrack modes``: modal analysis of the linearised vehicle, passive and closed loop.

Prints, for the full 20-state model and the condensed 4-state body model, every mode's
eigenvalue, natural frequency (Hz and rad/s), damping ratio and label, passive and under the
printed gain of eq. (11) (read positions first) and the LQR gain of the printed weights, and
under any saved gain (``--gain FILE``: a ``jaxtrack tune`` result or a gain file with named
state columns, :func:`jaxtrack.read_gain`). ``--json`` prints the same tables as JSON instead.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

GAINS = ("passive", "paper", "lqr")


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``modes`` on the CLI's sub-parsers."""
    p = subparsers.add_parser(
        "modes", help="modal analysis of the linearised model (passive and closed loop)",
        description="Eigenvalues, natural frequencies, damping ratios and mode labels of the "
                    "linearised model (full 20 states and condensed body model), passive, "
                    "under the paper's printed gain and under the LQR gain of the printed "
                    "weights Q = diag(1, 4, 5, 1), R = 1e-10 I.")
    p.add_argument("--speed", type=float, default=20.0, metavar="M/S",
                   help="forward speed [m/s] (default: 20)")
    p.add_argument("--vehicle", type=Path, metavar="FILE",
                   help="vehicle parameters TOML (default: the paper's)")
    p.add_argument("--gain", nargs="+", default=list(GAINS), metavar="CASE",
                   help="which cases to analyse: passive, paper, lqr, and/or gain files "
                        "(a 'jaxtrack tune' result.json or --out directory, or a TOML/JSON "
                        "gain with states = [column names] and K; see 'simulate --help' and "
                        "docs/tuning.md) (default: passive paper lqr)")
    p.add_argument("--json", action="store_true", help="print JSON instead of tables")
    p.set_defaults(func=run)
    return p


def analyse(vehicle, speed: float, gains=GAINS, files=None) -> dict[str, Any]:
    """``{model: {gain: [mode rows]}}`` for the full and the condensed body model.

    ``files``: ``{name: K}`` of further gains (4, 4) or (4, 20), in the order of
    :data:`jaxtrack.STATE_NAMES`; a 20-state gain is analysed on the full model only.
    """
    import jaxtrack as jt

    full = jt.linearize(vehicle, speed)
    body = jt.body_model(vehicle, speed)
    K_lqr = jt.lqr_gain(body)[0]
    K = {"passive": None, "paper": jt.paper_gain("positions_first"), "lqr": K_lqr,
         **(files or {})}
    out: dict[str, Any] = {}
    for name, ss in (("full", full), ("body", body)):
        out[name] = {}
        for g in [*gains, *(files or {})]:
            if K[g] is not None and K[g].shape[1] != 4 and name == "body":
                continue  # a full-state gain does not act on the condensed body model
            cl = ss if K[g] is None else ss.closed_loop(K[g])
            out[name][g] = jt.modes(cl, vehicle).as_rows()
    return out


def format_tables(result: dict[str, Any], speed: float) -> str:
    titles = {"passive": "passive", "paper": "printed K (columns [y, phi, dy, dphi])",
              "lqr": "LQR, Q = diag(1, 4, 5, 1), R = 1e-10 I, on the body model"}
    titles.update({g: f"gain file {g}" for per in result.values() for g in per
                   if g not in titles})
    lines = []
    for model, per in result.items():
        for g, rows in per.items():
            lines += [f"{model} model, {titles[g]}, v = {speed:g} m/s",
                      f"  {'eigenvalue [1/s]':>26}{'f_n [Hz]':>10}{'w_n [rad/s]':>13}"
                      f"{'zeta':>8}  mode"]
            for r in rows:
                re, im = r["eigenvalue_real_1_s"], r["eigenvalue_imag_1_s"]
                ev = f"{re:.4f}" + (f" +- {im:.4f}i" if im > 0 else "")
                lines.append(f"  {ev:>26}{r['f_n_Hz']:>10.3f}{r['omega_n_rad_s']:>13.3f}"
                             f"{r['damping_ratio']:>8.3f}  {r['label']} ({r['dominant_state']})")
            lines.append("")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Run the ``modes`` command; returns the exit status."""
    import numpy as np

    import jaxtrack as jt
    from jaxtrack.cli import args as _args

    _args.positive("--speed", args.speed, "m/s")
    vehicle = (_args.load("--vehicle", jt.VehicleParams.from_toml, args.vehicle)
               if args.vehicle else jt.VehicleParams())
    from jaxtrack.cli.active import load_gain

    files = {g: np.asarray(load_gain("--gain", Path(g), vehicle).K)
             for g in args.gain if g not in GAINS}
    result = analyse(vehicle, args.speed, tuple(g for g in args.gain if g in GAINS), files)
    if args.json:
        print(json.dumps({"speed_m_s": args.speed, "models": result}, indent=2))
    else:
        print(format_tables(result, args.speed))
    return 0
