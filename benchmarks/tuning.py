"""Benchmark of one tuning gradient against one forward rollout: time ratio and memory.

    python benchmarks/tuning.py            # the 80 m curve entry, 201 samples, 5 repeats
    python benchmarks/tuning.py --quick    # 3 repeats

Cases (each a compiled ``jax.jit`` of the tuning objective over a (4, 4) gain and K_g, with the
objective's rollouts at ``tuning.TUNING_SETTINGS``, rtol 1e-6):

* ``single``: one speed (20 m/s);
* ``speed_set``: the five speeds 12, 14, 16, 18, 20 m/s, vmapped in one call.

For each: ``forward`` is the objective value alone (``tuning.tune.objective_value``), ``gradient``
the tuning step (``tuning.tune.value_and_grad``: value, reverse-mode gradient through diffrax's
default ``RecursiveCheckpointAdjoint``, the sanitising, per-speed costs), and
``gradient_every_step_checkpointed`` the same gradient with a checkpoint for every step
(``RecursiveCheckpointAdjoint(checkpoints=4096)``, through ``tuning.objectives.solve_rollout``;
``jaxtrack.solve`` has no adjoint option). Measured: compile time; run
time as the minimum of the repeats (the machine is shared with other runs, so the minimum is
the least disturbed); XLA's compiled ``memory_analysis()`` (temporary and output bytes); and the
growth of the process's peak RSS (``resource.getrusage(...).ru_maxrss``) over each case's
compile and runs, in the order forward then gradient, single then speed set (a peak is
monotone: a later case shows only what it adds beyond the earlier peaks). Writes
benchmarks/results/tuning.json.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import resource
import sys
import time
from pathlib import Path

# Run as a script, this file's directory comes first on sys.path and its name would shadow the
# tuning package.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]

import diffrax  # noqa: E402
import jax  # noqa: E402
import numpy as np  # noqa: E402

import jaxtrack as jt  # noqa: E402
import tuning  # noqa: E402
from jaxtrack.cli.tune import short_track  # noqa: E402

tu = importlib.import_module("tuning.tune")
OUT = Path(__file__).with_name("results") / "tuning.json"
SPEED_SETS = {"single": (20.0,), "speed_set": (12.0, 14.0, 16.0, 18.0, 20.0)}
CHECKPOINTS = 4096  # more than the accepted + rejected steps of the slowest speed (~2,600)


def _maxrss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def _memory(compiled) -> dict[str, float | None]:
    try:
        m = compiled.memory_analysis()
    except Exception:  # not every backend reports it
        return {"temp_MiB": None, "output_MiB": None, "argument_MiB": None}
    mib = lambda b: float(b) / 2**20
    return {"temp_MiB": mib(m.temp_size_in_bytes), "output_MiB": mib(m.output_size_in_bytes),
            "argument_MiB": mib(m.argument_size_in_bytes)}


def _time(fn, z, repeats: int) -> tuple[float, list[float]]:
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(z))
        runs.append(time.perf_counter() - t0)
    return min(runs), runs


def bench_case(speeds, repeats: int, n_save: int) -> dict:
    obj = tuning.Objective.create("guide_force_front_inner_peak=1,yaw_rate_rms=1", short_track(),
                                  speeds, n_save=n_save, u_limit=1500.0)
    vehicle = jt.VehicleParams.paper()
    K0 = np.asarray(jt.lqr_controller(vehicle, 20.0).K)
    problem, z = tu.make_problem(obj, vehicle, vary=("K", "K_g"), K0=K0)
    # diffrax's default adjoint keeps O(sqrt(max_steps)) = 632 checkpoints for max_steps 2e5
    # and recomputes between them; with a checkpoint per step (more memory) it recomputes none
    every_step = diffrax.RecursiveCheckpointAdjoint(checkpoints=CHECKPOINTS)
    fns = {"forward": jax.jit(lambda z: tu.objective_value(z, problem)),
           "gradient": jax.jit(lambda z: tu.value_and_grad(z, problem)),
           "gradient_every_step_checkpointed": jax.jit(jax.value_and_grad(
               lambda z: tu.objective_value(z, problem, every_step)))}
    out: dict = {"speeds_m_s": list(speeds)}
    for name, fn in fns.items():
        rss0 = _maxrss_mib()
        t0 = time.perf_counter()
        compiled = fn.lower(z).compile()
        compile_s = time.perf_counter() - t0
        best, runs = _time(compiled, z, repeats)
        out[name] = dict(compile_s=compile_s, run_min_s=best, runs_s=runs,
                         maxrss_growth_MiB=_maxrss_mib() - rss0, **_memory(compiled))
    _, _, sc = fns["gradient"](z)
    out["solver_steps"] = np.asarray(sc.rollout.num_steps).tolist()
    out["ratio_gradient_over_forward"] = out["gradient"]["run_min_s"] / out["forward"]["run_min_s"]
    out["ratio_every_step_checkpointed_over_forward"] = (
        out["gradient_every_step_checkpointed"]["run_min_s"] / out["forward"]["run_min_s"])
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="3 repeats instead of 5")
    p.add_argument("--n-save", type=int, default=201)
    p.add_argument("--out", type=Path, default=OUT)
    args = p.parse_args(argv)
    repeats = 3 if args.quick else 5
    results = {name: bench_case(speeds, repeats, args.n_save)
               for name, speeds in SPEED_SETS.items()}
    meta = dict(command="python benchmarks/tuning.py" + (" --quick" if args.quick else ""),
                track="80 m: straight 10 m, cubic parabola 30 m, arc 40 m (R 720 m, 90 mm)",
                n_save=args.n_save, rtol=tuning.TUNING_SETTINGS.rtol,
                atol=tuning.TUNING_SETTINGS.atol, repeats=repeats,
                machine=dict(platform=platform.platform(), processor=platform.machine(),
                             cpu_count=os.cpu_count(), load_average=os.getloadavg()),
                jax=jax.__version__, backend=jax.default_backend())
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(dict(meta=meta, cases=results), indent=2) + "\n")
    print(f"tuning gradient vs forward rollout ({meta['track']}; {args.n_save} samples, rtol "
          f"{meta['rtol']:g}; min of {repeats}; load average {meta['machine']['load_average']})")
    print(f"{'case':10s}{'speeds':>7s}{'steps':>14s}{'forward s':>11s}{'gradient s':>12s}"
          f"{'ratio':>7s}{'compile f/g s':>15s}{'XLA temp f/g MiB':>18s}{'RSS +f/+g MiB':>15s}"
          f"{'ratio, every step checkpointed (XLA temp MiB)':>48s}")
    for name, r in results.items():
        f, g = r["forward"], r["gradient"]
        e = r["gradient_every_step_checkpointed"]
        e_tmp = f"{e['temp_MiB']:.1f}" if e["temp_MiB"] is not None else "n/a"
        steps = "/".join(str(s) for s in r["solver_steps"]) if len(r["solver_steps"]) < 3 \
            else f"{min(r['solver_steps'])}-{max(r['solver_steps'])}"
        tmp = (f"{f['temp_MiB']:.1f}/{g['temp_MiB']:.1f}" if f["temp_MiB"] is not None
               else "n/a")
        print(f"{name:10s}{len(r['speeds_m_s']):>7d}{steps:>14s}{f['run_min_s']:>11.3f}"
              f"{g['run_min_s']:>12.3f}{r['ratio_gradient_over_forward']:>7.2f}"
              f"{f['compile_s']:>8.1f}/{g['compile_s']:<6.1f}{tmp:>18s}"
              f"{f['maxrss_growth_MiB']:>8.0f}/{g['maxrss_growth_MiB']:<6.0f}"
              f"{r['ratio_every_step_checkpointed_over_forward']:>30.2f} ({e_tmp})")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
