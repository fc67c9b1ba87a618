"""Benchmark of one simulation and of the bare rollout gradient: compile and solve times (issue 9).

    python benchmarks/simulate.py            # 5 repeats (about 1 minute on a quiet machine)
    python benchmarks/simulate.py --quick    # 2 repeats

Cases, each in this one process (the paper case: Track.paper(), 20 m/s, rest to the end of
the track, 1201 samples at 10 ms, default SolverSettings, passive):

* ``simulate``: ``jaxtrack.simulate`` first call (compilation of every rung of the tolerance
  ladder it climbs, and the runs) and warm calls (everything once compiled: the ladder's runs,
  the checks, the Trajectory); the fastest warm call is "the solve once compiled".
* ``accepted_rollout``: the compiled rollout at the substeps the ladder accepted alone.
* ``rollout_gradient``: ``jax.grad`` (reverse mode) of a smooth rollout objective (the mean
  squared deviation of the four guide-spring forces from the preload) with respect to the gain
  and K_g of the LQR-controlled vehicle, at the accepted substeps:
  compile (``lower`` + ``compile``, with jaxtrack's XLA options as its own programs) and run
  time, and the forward (same function without ``grad``) for the ratio.

Writes benchmarks/results/simulate.json (temporary file, then ``os.replace``).
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import sys
import time
from pathlib import Path

_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402

import jaxtrack as jt  # noqa: E402
from jaxtrack.numerics import xla  # noqa: E402

OUT = _HERE / "results" / "simulate.json"
SPEED = 20.0


def _maxrss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _timed(fn, repeats: int) -> tuple[float, list[float]]:
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        runs.append(time.perf_counter() - t0)
    return min(runs), runs


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="2 repeats instead of 5")
    p.add_argument("--out", type=Path, default=OUT)
    args = p.parse_args(argv)
    repeats = 2 if args.quick else 5
    load_before = os.getloadavg()
    vehicle, track = jt.VehicleParams.paper(), jt.Track.paper()
    out: dict = {}

    t0 = time.perf_counter()
    traj = jt.simulate(vehicle, track, SPEED)
    first = time.perf_counter() - t0
    warm, runs = _timed(lambda: jt.simulate(vehicle, track, SPEED).y, repeats)
    how = traj.integration
    out["simulate"] = dict(first_call_s=first, warm_min_s=warm, warm_runs_s=runs,
                           n_save=int(traj.t.shape[0]), integration=how,
                           maxrss_MiB=_maxrss_mib())

    sub = how.get("substeps") or 1
    settings = jt.SolverSettings(substeps=sub)
    t1 = float(track.length) / SPEED
    n_save = int(traj.t.shape[0])
    model = jt.Model(vehicle, track, jnp.asarray(SPEED), jnp.asarray(0.0))
    ro = jax.jit(lambda m: jt.rollout(m, t1, n_save, settings).ys)
    t0 = time.perf_counter()
    exe = ro.lower(model).compile(compiler_options=xla.compiler_options() or None)
    c = time.perf_counter() - t0
    best, runs = _timed(lambda: exe(model), repeats)
    out["accepted_rollout"] = dict(substeps=sub, compile_s=c, run_min_s=best, runs_s=runs)

    K0 = jnp.asarray(jt.lqr_controller(vehicle, SPEED).K)
    p0 = (K0, jnp.asarray(vehicle.K_g))

    def objective(p):
        K, K_g = p
        m = jt.Model(vehicle.replace(K_g=K_g), track, jnp.asarray(SPEED), jnp.asarray(0.0),
                     jt.Controller(K))
        F = jt.rollout(m, t1, n_save, settings).observed[0].spring_force
        return jnp.mean((F - vehicle.F_p) ** 2)

    grad = {}
    for name, fn in (("forward", objective), ("reverse", jax.grad(objective))):
        t0 = time.perf_counter()
        exe = jax.jit(fn).lower(p0).compile(compiler_options=xla.compiler_options() or None)
        c = time.perf_counter() - t0
        best, runs = _timed(lambda exe=exe: exe(p0), repeats)
        grad[name] = dict(compile_s=c, run_min_s=best, runs_s=runs)
    grad["ratio_reverse_over_forward"] = grad["reverse"]["run_min_s"] / grad["forward"]["run_min_s"]
    out["rollout_gradient"] = grad

    meta = dict(command="python benchmarks/simulate.py" + (" --quick" if args.quick else ""),
                case=f"Track.paper(), {SPEED} m/s, {n_save} samples, default settings",
                repeats=repeats, jax=jax.__version__, backend=jax.default_backend(),
                machine=dict(platform=platform.platform(), cpu_count=os.cpu_count(),
                             load_average_before=load_before,
                             load_average_after=os.getloadavg()))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    jt.write_json(args.out, dict(meta=meta, cases=out))  # atomic: temp file, then rename
    s, a, g = out["simulate"], out["accepted_rollout"], out["rollout_gradient"]
    print(f"simulate (paper, {SPEED} m/s, {n_save} samples; min of {repeats}; load "
          f"{load_before} before, {meta['machine']['load_average_after']} after)")
    print(f"  simulate: first call {s['first_call_s']:.2f} s, warm {1e3 * s['warm_min_s']:.1f} ms "
          f"(solver {how.get('solver')}, substeps {how.get('substeps')})")
    print(f"  accepted rollout ({sub} substeps): compile {a['compile_s']:.2f} s, run "
          f"{1e3 * a['run_min_s']:.1f} ms")
    print(f"  rollout gradient (K, K_g): compile forward {g['forward']['compile_s']:.2f} s, "
          f"reverse {g['reverse']['compile_s']:.2f} s; run forward "
          f"{1e3 * g['forward']['run_min_s']:.1f} ms, reverse "
          f"{1e3 * g['reverse']['run_min_s']:.1f} ms (ratio "
          f"{g['ratio_reverse_over_forward']:.2f})")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
