"""Compile time against run time of the tuning gradient under XLA's CPU compile options.

The tuning objective's reverse-mode gradient (the ``gradient`` case of ``benchmarks/tuning.py``:
the short test track, 201 samples, the guide-force and yaw-rate objective, vary K and K_g) is
lowered once and compiled under each option set given as JSON (default: XLA's defaults, then
``xla_backend_optimization_level = 0`` with ``xla_cpu_parallel_codegen_split_count = 2``); each
line prints the compile wall time, the fastest of five runs and the objective value (which must
not change). Issue 9 asks for a gradient compile under 10 s: this measures how far the compile
options alone go, and what they cost per gradient evaluation.

    python benchmarks/tuning_compile_options.py [SPEEDS] [OPTIONS_JSON]
    python benchmarks/tuning_compile_options.py 20 '[{}, {"xla_backend_optimization_level": 0}]'
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]  # `tuning` package

import jax  # noqa: E402
import numpy as np  # noqa: E402

import jaxtrack as jt  # noqa: E402
import tuning  # noqa: E402
from jaxtrack.cli.tune import short_track  # noqa: E402
from tuning import optimize as tu  # noqa: E402

DEFAULT = [{}, {"xla_backend_optimization_level": 0, "xla_cpu_parallel_codegen_split_count": 2}]


def main(argv: list[str]) -> int:
    speeds = tuple(float(x) for x in argv[0].split(",")) if argv else (20.0,)
    options = json.loads(argv[1]) if len(argv) > 1 else DEFAULT
    obj = tuning.Objective.create("guide_force_front_inner_peak=1,yaw_rate_rms=1",
                                  short_track(), speeds, n_save=201, u_limit=1500.0)
    vehicle = jt.VehicleParams.paper()
    K0 = np.asarray(jt.lqr_controller(vehicle, 20.0).K)
    problem, z = tu.make_problem(obj, vehicle, vary=("K", "K_g"), K0=K0)
    lowered = jax.jit(lambda x: tu.value_and_grad(x, problem)).lower(z)
    for opts in options:
        t0 = time.perf_counter()
        compiled = lowered.compile(compiler_options=opts) if opts else lowered.compile()
        compile_s = time.perf_counter() - t0
        value = float(jax.block_until_ready(compiled(z))[0])
        runs = []
        for _ in range(5):
            t0 = time.perf_counter()
            jax.block_until_ready(compiled(z))
            runs.append(time.perf_counter() - t0)
        print(f"{json.dumps(opts)}: compile {compile_s:.1f} s, run min {min(runs) * 1e3:.1f} ms, "
              f"objective {value:.12g}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
