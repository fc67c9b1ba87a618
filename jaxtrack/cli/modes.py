"""``jaxtrack modes``: modal analysis of the linearised vehicle, passive and closed loop.

Prints, for the full 20-state model and the condensed 4-state body model, every mode's
eigenvalue (a real one as a real number), natural frequency (Hz and rad/s), damping ratio,
participation shares (body lateral / body yaw / beams, of the squared modal displacement at the
guidance) and a distinct name (repeated kinds are numbered, "beam yaw 3/8"), passive and under
the printed gain of eq. (11) (read positions first), the LQR gain of the printed weights and any
saved gain (``--gain FILE``: a ``jaxtrack tune`` result or a gain file with named state
columns, :func:`jaxtrack.read_gain`); then the gains, on the body states in the plant's order
``[y_b, dy_b, phi_b, dphi_b]`` (the one order of every gain and weight jaxtrack shows).
``--json`` prints the same as JSON instead.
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
    """``{model: {gain: [mode rows]}}`` for the full and the condensed body model, and under
    ``"gains"`` each gain used, on named states.

    ``files``: ``{name: K}`` of further gains (4, 4) or (4, 20), in the order of
    :data:`jaxtrack.STATE_NAMES`; a 20-state gain is analysed on the full model only.
    """
    import numpy as np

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
    out["gains"] = {}
    for g in [*gains, *(files or {})]:
        if K[g] is None:
            continue
        states = list(jt.STATE_NAMES[:np.shape(K[g])[1]])
        out["gains"][g] = {"states": states, "unit": [_gain_unit(x) for x in states],
                           "K": np.asarray(K[g]).tolist()}
    return out


#: Units of the gain's columns, in the order of jaxtrack.BODY_STATE_NAMES.
GAIN_UNITS = ["N/m", "N s/m", "N/rad", "N s/rad"]


def _gain_unit(state: str) -> str:
    """Unit of a gain column on ``state`` (a lateral or yaw displacement, or its rate)."""
    rate = state.startswith("d")
    angle = "phi" in state
    return f"N{' s' if rate else ''}/{'rad' if angle else 'm'}"
TITLES = {"passive": "passive",
          "paper": "printed K of eq. (11) (columns read [y_b, phi_b, dy_b, dphi_b], shown "
                   "converted to [y_b, dy_b, phi_b, dphi_b])",
          "lqr": "LQR, Q = diag(1, 4, 5, 1) on [y_b, dy_b, phi_b, dphi_b], R = 1e-10 I, on "
                 "the body model"}


def _eigenvalue(r: dict[str, Any]) -> str:
    re, im = r["eigenvalue_real_1_s"], r["eigenvalue_imag_1_s"]
    return f"{re:.4f}" if r.get("real", im == 0) else f"{re:.4f} +- {im:.4f}i"


def format_tables(result: dict[str, Any], speed: float) -> str:
    """The tables as printed: one per model and gain, then the gains on named states."""
    lines = ["Shares: body lateral / body yaw / beams, of the squared modal displacement at the "
             "guidance (y_b, l_x phi_b, y_e, l_g phi_e).", ""]
    for model, per in result.items():
        if model == "gains":
            continue
        for g, rows in per.items():
            lines += [f"{model} model, {TITLES.get(g, f'gain file {g}')}, v = {speed:g} m/s",
                      f"  {'eigenvalue [1/s]':>26}{'f_n [Hz]':>10}{'w_n [rad/s]':>13}"
                      f"{'zeta':>8}  {'lat/yaw/beams [%]':<18} mode"]
            for r in rows:
                p = r["participation"]
                share = (f"{100 * p['body lateral']:3.0f}/{100 * p['body yaw']:3.0f}/"
                         f"{100 * (p['beam lateral'] + p['beam yaw']):3.0f}")
                lines.append(f"  {_eigenvalue(r):>26}{r['f_n_Hz']:>10.3f}"
                             f"{r['omega_n_rad_s']:>13.3f}{r['damping_ratio']:>8.3f}  "
                             f"{share:<18} {r.get('name', r['label'])} ({r['dominant_state']})")
            lines.append("")
    for g, d in result.get("gains", {}).items():
        lines.append(f"gain K, {TITLES.get(g, f'gain file {g}')} [" + ", ".join(d["unit"]) + "]:")
        lines.append("  " + "".join(f"{s:>12}" for s in d["states"]))
        lines += ["  " + "".join(f"{k:>12.5g}" for k in row) for row in d["K"]]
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
    from jaxtrack.cli import status
    from jaxtrack.cli.active import load_gain

    files = {g: np.asarray(load_gain("--gain", Path(g), vehicle).K)
             for g in args.gain if g not in GAINS}
    with status.step("modes", f"linearising the model at {args.speed:g} m/s and solving the "
                     "eigenvalue problems"):
        result = analyse(vehicle, args.speed, tuple(g for g in args.gain if g in GAINS), files)
    if args.json:
        print(json.dumps({"speed_m_s": args.speed, "models": result}, indent=2))
    else:
        print(format_tables(result, args.speed))
    return 0
