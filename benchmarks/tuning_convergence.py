"""Steps to 90 % of the final improvement: Adam (two variable scalings, two step sizes), L-BFGS.

    python benchmarks/tuning_convergence.py                 # no actuator limit
    python benchmarks/tuning_convergence.py --u-limit 1500  # actuator force limit [N]

The ``jaxtrack tune`` default problem: ``guide_force_front_inner_peak=1`` (worst of the speeds,
normalised at the start, so ``1 - objective_exact`` is the relative cut of the dynamic peak,
above the preload), the 80 m curve entry of ``jaxtrack.cli.tune.short_track``, speeds 12, 14,
16, 18, 20 m/s, 201 samples, from the LQR gain, ``vary="K"``. Step counts, not timings: they do
not depend on the machine's load. Prints one line per variant and writes
benchmarks/results/tuning_convergence[_u<limit>].json.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]

import numpy as np  # noqa: E402

import jaxtrack as jt  # noqa: E402
import tuning  # noqa: E402
from jaxtrack.cli.tune import short_track  # noqa: E402

VARIANTS = {"adam_column_lr0.05": (dict(optimizer="adam", scaling="column"), 100),
            "adam_entry_lr0.05": (dict(optimizer="adam", scaling="entry"), 100),
            "adam_column_lr0.2": (dict(optimizer="adam", scaling="column", learning_rate=0.2),
                                  100),
            "lbfgs_column": (dict(optimizer="lbfgs", scaling="column"), 30)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--u-limit", type=float, default=math.inf)
    args = ap.parse_args()
    obj = tuning.Objective.create("guide_force_front_inner_peak=1", short_track(),
                                  (12.0, 14.0, 16.0, 18.0, 20.0), u_limit=args.u_limit)
    out = {}
    for name, (kw, steps) in VARIANTS.items():
        res = tuning.tune(obj, vary="K", steps=steps, log_every=0, **kw)
        J = np.array([r["objective_exact"] for r in res.history])
        cut = J[0] - np.minimum.accumulate(J)
        k90 = int(np.argmax(cut >= 0.9 * cut[-1]))
        out[name] = dict(steps=steps, dynamic_peak_cut_final=float(cut[-1]),
                         dynamic_peak_cut_at_step_20=float(cut[20]), steps_to_90pct=k90,
                         evaluations_to_90pct=res.history[k90]["evaluations"],
                         evaluations_total=res.history[-1]["evaluations"],
                         actuator_force_peak_N=res.final["worst_over_speeds"][
                             "actuator_force_peak_N"], stable=res.final["stable"])
        print(name, out[name], flush=True)
    tag = "" if math.isinf(args.u_limit) else f"_u{args.u_limit:g}"
    jt.write_json(_HERE / "results" / f"tuning_convergence{tag}.json",
                  dict(command=" ".join(["python benchmarks/tuning_convergence.py"]
                                        + sys.argv[1:]), variants=out))


if __name__ == "__main__":
    main()
