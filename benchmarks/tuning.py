"""Benchmark of one tuning gradient against one forward rollout: time ratios, compile, memory.

    python benchmarks/tuning.py            # the 80 m curve entry, 201 samples, 10 repeats
    python benchmarks/tuning.py --quick    # 3 repeats

Cases (each a compiled ``jax.jit`` of the tuning objective over a (4, 4) gain and K_g: 16 +
18 parameters, every tunable field is in the vector and the unvaried ones are masked; with the
objective's rollouts at ``tuning.TUNING_SETTINGS``: jaxtrack's exponential integrator through
``jaxtrack.rollout``, its substeps fixed by ``tuning.objectives.tuning_settings``):

* ``single``: one speed (20 m/s);
* ``speed_set``: the five speeds 12, 14, 16, 18, 20 m/s, vmapped in one call.

The track tables (``tuning.optimize.track_tables``) are made once and passed to every program,
as ``tuning.tune`` does over a run.

For each:

* ``forward``: the objective value alone (``tuning.optimize.objective_value``);
* ``gradient``: the tuning step (``tuning.optimize.value_and_grad``: value, reverse-mode gradient
  through the rollout's ``lax.scan``, the sanitising, per-speed costs);
* ``jvp``: one forward-mode directional derivative (``jax.jvp`` of the objective value);
* ``gradient_forward_mode``: the whole gradient in forward mode (``jax.jacfwd`` of the
  objective value: one tangent per parameter, masked ones included).

Measured: compile time (``jit(...).lower(z).compile(...)`` with jaxtrack's XLA options,
``jaxtrack.numerics.xla.compiler_options``, as its own programs compile); run time as the
minimum of the repeats
after one warm-up call (the machine is shared with other runs, so the minimum is the least
disturbed; the median is recorded too); XLA's compiled
``memory_analysis()`` (temporary, output and argument bytes); and the growth of the process's
peak RSS (``resource.getrusage(...).ru_maxrss``) over each case's compile and runs, in the
order of the list above, single then speed set (a peak is monotone: a later case shows only
what it adds beyond the earlier peaks). Writes benchmarks/results/tuning.json (atomically: a
temporary file, then ``os.replace``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# Run as a script, this file's directory comes first on sys.path and its name would shadow the
# tuning package.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxtrack as jt  # noqa: E402
import tuning  # noqa: E402
from jaxtrack.cli.tune import short_track  # noqa: E402
from jaxtrack.numerics import xla  # noqa: E402
from tuning import optimize as tu  # noqa: E402

OUT = Path(__file__).with_name("results") / "tuning.json"
SPEED_SETS = {"single": (20.0,), "speed_set": (12.0, 14.0, 16.0, 18.0, 20.0)}
CASES = ("forward", "gradient", "jvp", "gradient_forward_mode")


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


def _time(fn, args, repeats: int) -> tuple[float, list[float]]:
    jax.block_until_ready(fn(*args))  # warm-up: the first call allocates
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        runs.append(time.perf_counter() - t0)
    return min(runs), runs


def bench_case(speeds, repeats: int, n_save: int) -> dict:
    obj = tuning.Objective.create("guide_force_front_inner_peak=1,yaw_rate_rms=1", short_track(),
                                  speeds, n_save=n_save, u_limit=1500.0)
    vehicle = jt.VehicleParams.paper()
    K0 = np.asarray(jt.lqr_controller(vehicle, 20.0).K)
    problem, z = tu.make_problem(obj, vehicle, vary=("K", "K_g"), K0=K0)
    # the tangent: every gain entry and K_g (the fields' order of tuning.fields.tunable_fields)
    phys = jnp.zeros_like(z["phys"]).at[tuning.fields.tunable_fields().index("K_g")].set(1.0)
    dz = dict(K=jnp.ones((4, 4)) / 4.0, phys=phys)
    # the track tables once, as tuning.tune makes them: an argument of every program
    tab = jax.block_until_ready(tu.track_tables(z, problem))
    value = lambda x, t: tu.objective_value(x, problem, tables=t)
    fns = {"forward": (jax.jit(value), (z, tab)),
           "gradient": (jax.jit(lambda x, t: tu.value_and_grad(x, problem, t)), (z, tab)),
           "jvp": (jax.jit(lambda x, d, t: jax.jvp(lambda y: value(y, t), (x,), (d,))),
                   (z, dz, tab)),
           "gradient_forward_mode": (jax.jit(jax.jacfwd(value)), (z, tab))}
    out: dict = {"speeds_m_s": list(speeds), "substeps": obj.settings.substeps}
    results = {}
    for name in CASES:
        fn, args = fns[name]
        rss0 = _maxrss_mib()
        t0 = time.perf_counter()
        compiled = fn.lower(*args).compile(compiler_options=xla.compiler_options() or None)
        compile_s = time.perf_counter() - t0
        best, runs = _time(compiled, args, repeats)
        results[name] = compiled(*args)
        out[name] = dict(compile_s=compile_s, run_min_s=best,
                         run_median_s=float(np.median(runs)), runs_s=runs,
                         maxrss_growth_MiB=_maxrss_mib() - rss0, **_memory(compiled))
    v, grad, sc = results["gradient"]
    leaves = lambda t: np.concatenate([np.ravel(x) for x in jax.tree_util.tree_leaves(t)])
    g_rev, g_fwd = leaves(grad), leaves(results["gradient_forward_mode"])
    d_rev = float(np.dot(g_rev, leaves(dz)))
    out["checks"] = dict(
        all_ok=bool(np.all(sc.rollout.ok)),
        objective=float(v),
        forward_value_rel_diff=abs(float(results["forward"]) / float(v) - 1.0),
        jvp_vs_reverse_rel_diff=abs(float(results["jvp"][1]) / d_rev - 1.0),
        jacfwd_vs_reverse_max_rel_diff=float(np.max(np.abs(g_fwd - g_rev))
                                             / np.max(np.abs(g_rev))))
    out["integration_steps"] = np.asarray(sc.rollout.num_steps).tolist()
    out["error_estimate_N"] = np.asarray(sc.rollout.error_estimate).tolist()
    f = out["forward"]["run_min_s"]
    for name in CASES[1:]:
        out[f"ratio_{name}_over_forward"] = out[name]["run_min_s"] / f
    return out


def _git_state() -> dict:
    """The commit measured, and the files of jaxtrack/ and tuning/ that differ from it."""
    root = Path(__file__).resolve().parents[1]
    try:
        run = lambda *a: subprocess.run(["git", *a], cwd=root, capture_output=True, text=True,
                                        check=True).stdout.rstrip()
        return dict(commit=run("rev-parse", "HEAD"),
                    modified=run("status", "--porcelain", "--", "jaxtrack", "tuning").splitlines())
    except (OSError, subprocess.CalledProcessError):
        return dict(commit=None, modified=None)


def write_atomic(path: Path, data: dict) -> None:
    """Write JSON to ``path`` through a temporary file in the same folder and ``os.replace``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(json.dumps(data, indent=2) + "\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="3 repeats instead of 10")
    p.add_argument("--n-save", type=int, default=201)
    p.add_argument("--out", type=Path, default=OUT)
    args = p.parse_args(argv)
    repeats = 3 if args.quick else 10
    load_before = os.getloadavg()
    results = {name: bench_case(speeds, repeats, args.n_save)
               for name, speeds in SPEED_SETS.items()}
    s = tuning.TUNING_SETTINGS
    meta = dict(command="python benchmarks/tuning.py" + (" --quick" if args.quick else "")
                + (f" --n-save {args.n_save}" if args.n_save != 201 else ""),
                track="80 m: straight 10 m, cubic parabola 30 m, arc 40 m (R 720 m, 90 mm)",
                n_save=args.n_save, solver=s.solver, guide_force_tol_N=s.guide_force_tol,
                max_step_s=tuning.objectives.MAX_STEP,
                parameters=16 + len(tuning.tunable_fields()), repeats=repeats,
                machine=dict(platform=platform.platform(), processor=platform.machine(),
                             cpu_count=os.cpu_count(), load_average_before=load_before,
                             load_average_after=os.getloadavg()),
                jax=jax.__version__, backend=jax.default_backend(), git=_git_state())
    write_atomic(args.out, dict(meta=meta, cases=results))
    print(f"tuning gradient vs forward rollout ({meta['track']}; {args.n_save} samples, "
          f"{s.solver} integrator; min of {repeats}; load average {load_before} before, "
          f"{meta['machine']['load_average_after']} after)")
    print(f"{'case':10s}{'speeds':>7s}{'steps':>7s}{'forward ms':>12s}{'grad ms':>9s}"
          f"{'rev/f':>7s}{'jvp/f':>7s}{'jacfwd/f':>9s}{'compile f/grad/jvp/jacfwd s':>29s}"
          f"{'XLA temp f/grad MiB':>21s}")
    for name, r in results.items():
        f, g, j, jf = (r[c] for c in CASES)
        tmp = (f"{f['temp_MiB']:.1f}/{g['temp_MiB']:.1f}" if f["temp_MiB"] is not None
               else "n/a")
        comp = "/".join(f"{x['compile_s']:.1f}" for x in (f, g, j, jf))
        print(f"{name:10s}{len(r['speeds_m_s']):>7d}{max(r['integration_steps']):>7d}"
              f"{1e3 * f['run_min_s']:>12.2f}{1e3 * g['run_min_s']:>9.2f}"
              f"{r['ratio_gradient_over_forward']:>7.2f}{r['ratio_jvp_over_forward']:>7.2f}"
              f"{r['ratio_gradient_forward_mode_over_forward']:>9.2f}{comp:>29s}{tmp:>21s}")
        print(f"{'':10s}checks: {r['checks']}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
