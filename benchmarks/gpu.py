"""GPU benchmark: one jaxtrack.sweep call of N = 65 536 members; writes its timings to
benchmarks/results/gpu.json.

    python benchmarks/gpu.py                          # on a GPU machine (target: < 5 min)
    python benchmarks/gpu.py --allow-cpu --n 8        # smoke test on a CPU (writes
                                                      # results/gpu_cpu_smoke.json instead)

The members are the paper's run (Track.paper(), rest to the end of the arc, the sweep's
default samples and integrator) over a grid of speeds 12..20 m/s x guide-spring stiffness
K_g 150..300 kN/m (256 x 256 for N = 65 536). Timed: the whole call (wall), and, where the
sweep reports them (``info``), the compilation and the integration; per simulation is the
integration time / N. Without a GPU the script refuses to run (exit 2) unless --allow-cpu is
given with a small --n.

Not yet run on a GPU (the machine it was written on has none), so its time there (target:
under 5 minutes) is not measured; the progress line on stderr shows the time left per chunk.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
CPU_MAX_N = 256  # members allowed in a CPU smoke test


def grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Speeds [m/s] and K_g [N/m] whose product has n members, as square as n allows."""
    n_k = max(d for d in range(1, math.isqrt(n) + 1) if n % d == 0)
    return np.linspace(12.0, 20.0, n // n_k), np.linspace(150e3, 300e3, n_k)


def write_atomic(path: Path, data: dict) -> None:
    """Write JSON to a temporary file beside ``path``, then rename it onto ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=2)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=65_536, help="sweep members (default 65536)")
    ap.add_argument("--allow-cpu", action="store_true",
                    help=f"run without a GPU (smoke test; needs --n <= {CPU_MAX_N})")
    ap.add_argument("--out", type=Path, default=None,
                    help="result JSON (default results/gpu.json; results/gpu_cpu_smoke.json "
                         "on a CPU)")
    args = ap.parse_args(argv)
    if args.n < 1:
        ap.error("--n must be at least 1")

    import jax

    backend = jax.default_backend()
    if backend != "gpu":
        if not args.allow_cpu:
            print(f"benchmarks/gpu.py: no GPU found (JAX backend {backend!r}, devices "
                  f"{jax.devices()}); this benchmark needs one. For a smoke test on a CPU "
                  f"pass --allow-cpu --n 8.", file=sys.stderr)
            return 2
        if args.n > CPU_MAX_N:
            print(f"benchmarks/gpu.py: --allow-cpu is for a smoke test: --n {args.n} > "
                  f"{CPU_MAX_N}", file=sys.stderr)
            return 2
    out = args.out or RESULTS / ("gpu.json" if backend == "gpu" else "gpu_cpu_smoke.json")

    import jaxtrack as jt

    speeds, k_g = grid(args.n)
    print(f"{args.n} members ({speeds.size} speeds x {k_g.size} K_g) on "
          f"{jax.devices()[0].device_kind} ...", file=sys.stderr)
    t0 = time.perf_counter()
    res = jt.sweep(speeds=speeds, K_g=k_g)
    wall = time.perf_counter() - t0
    info = getattr(res, "info", {}) or {}
    run_s = info.get("run_s")
    dev = jax.devices()[0]
    try:
        stats = dev.memory_stats() or {}
    except Exception:  # not every backend keeps memory statistics
        stats = {}
    data = {
        "n": args.n, "grid": {"speed_m_s": [speeds[0], speeds[-1], speeds.size],
                              "K_g_N_per_m": [k_g[0], k_g[-1], k_g.size]},
        "device": dev.device_kind, "platform": dev.platform, "n_devices": jax.device_count(),
        "smoke_test": backend != "gpu",
        "jax": jax.__version__, "python": platform.python_version(),
        "wall_s": wall, "compile_s": info.get("compile_s"), "run_s": run_s,
        # planning, stiffness estimate, track tables, transfers: the rest of the call
        "setup_s": None if run_s is None else wall - run_s - info.get("compile_s", 0.0),
        "per_sim_ms": None if run_s is None else 1e3 * run_s / args.n,
        "wall_per_sim_ms": 1e3 * wall / args.n,
        "failed": int(np.sum(res.failed)),
        "peak_device_memory_gb": stats.get("peak_bytes_in_use", 0) / 1e9 or None,
        "sweep_info": {k: info[k] for k in ("method", "n_save", "rk4_steps", "chunk_size",
                                            "n_chunks") if k in info},
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    write_atomic(out, data)
    print(json.dumps(data, indent=2))
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
