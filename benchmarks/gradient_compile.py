"""Where the tuning gradient's first call goes: tracing, lowering, XLA's compilation.

    python benchmarks/gradient_compile.py

The tuning objective's reverse-mode value and gradient (``tuning.optimize.value_and_grad``) on
the 80 m tuning track at 20 m/s, 201 samples, guide-force peak and yaw-rate RMS, varying the
LQR gain and K_g (the case of benchmarks/compile_options.py), with the track tables made
once outside, as ``tuning.tune`` does (``tuning.optimize.track_tables``). Times
``jax.jit(...).trace``, ``.lower()`` and ``.compile()`` separately, the compilation once with
jaxtrack's CPU options (jaxtrack.numerics.xla.CPU_OPTIONS) and once with XLA's defaults, from
the same lowering, and checks that both executables give the same objective. Prints the
figures; writes nothing.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]  # `tuning` package


def _timed(f) -> float:
    t = time.perf_counter()
    f()
    return time.perf_counter() - t


def main() -> None:
    import equinox as eqx
    import jax
    import numpy as np

    import jaxtrack as jt
    import tuning
    from jaxtrack.cli.tune import short_track
    from jaxtrack.numerics import xla
    from tuning import optimize as tu

    veh = jt.VehicleParams.paper()
    obj = tuning.Objective.create("guide_force_front_inner_peak=1,yaw_rate_rms=1",
                                  short_track(), (20.0,), n_save=201, u_limit=1500.0)
    K0 = np.asarray(jt.lqr_controller(veh, 20.0).K)
    problem, z = tu.make_problem(obj, veh, vary=("K", "K_g"), K0=K0)
    t = time.perf_counter()
    tables = jax.block_until_ready(tu.track_tables(z, problem))  # once per run, as tuning.tune does
    print(f"track tables (once per tuning run), first call {time.perf_counter() - t:.2f} s")
    dyn, static = eqx.partition((z, problem, tables), eqx.is_array)

    def value_and_grad(dyn):
        z, p, tab = eqx.combine(dyn, static)
        return tu._value_and_grad.__wrapped__(z, p, tab)  # the function under jaxtrack's jit

    t0 = time.perf_counter()
    traced = jax.jit(value_and_grad).trace(dyn)
    t1 = time.perf_counter()
    lowered = traced.lower()
    t2 = time.perf_counter()
    print(f"trace {t1 - t0:.2f} s, lower {t2 - t1:.2f} s, "
          f"HLO text {len(lowered.as_text()) / 1e6:.2f} MB")
    values = {}
    for name, opts in (("jaxtrack's options", xla.CPU_OPTIONS), ("XLA's defaults", None)):
        t = time.perf_counter()
        compiled = lowered.compile(compiler_options=opts)
        print(f"compile, {name}: {time.perf_counter() - t:.2f} s")
        values[name] = float(compiled(dyn)[0])
        run = lambda c=compiled: jax.block_until_ready(c(dyn))
        best = min(_timed(run) for _ in range(5))
        print(f"  warm call {1e3 * best:.1f} ms (fastest of 5)")
    print("objective:", values)
    a, b = values.values()
    if abs(a - b) > 1e-9 * abs(b):
        raise SystemExit(f"the two executables disagree: {a!r} vs {b!r}")


if __name__ == "__main__":
    main()
