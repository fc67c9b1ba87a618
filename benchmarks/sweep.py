"""Benchmark of jaxtrack.sweep against a scipy loop and the lean linear floor; prints a table and
writes benchmarks/results/sweep.json (issue 9, item 4).

    python benchmarks/sweep.py             # N = 1, 256, 4096 speeds (about 10 minutes)
    python benchmarks/sweep.py --quick     # N = 1, 256
    python benchmarks/sweep.py --table benchmarks/results/sweep.json [--markdown]

Every case is the paper's run (Track.paper(), rest to the end of the track) at N speeds evenly
spaced over 12..20 m/s, 1201 samples per run, in float64. Each case runs in a fresh process, so
compile times are first-call times and the peak RSS is the case's own. Measured:

(a) jaxtrack.sweep at the default settings (the exponential integrator, guide_force_tol 0.01 N,
    its accuracy ladder: 1, 2, 4, ... substeps per sample interval, then the adaptive
    reference), N = 1, 256, 4096: the compilation of the chunk function (info["compile_s"])
    apart from the run (info["run_s"]); the first call's wall time; the wall time of warm calls
    (everything the user waits for once compiled: tabulation, chunks, transfers; 5 calls, 2 at
    N = 4096) of which the fastest gives "ms per simulation"; the members per ladder level; the
    peak RSS. The same at N = 256 with each core a single-threaded XLA device
    (CORES_AS_DEVICES, set before JAX starts), the batch sharded over them.
(b) what a user would write without jaxtrack: scipy.integrate.solve_ivp in a Python loop over
    the same vector field in NumPy (benchmarks/_numpy_model.py; tests/test_sweep.py checks it
    against jaxtrack.vector_field), at the same accuracy, tuned as a user would: LSODA, BDF and
    Radau, each at the loosest rtol of 1e-3, 1e-4, ... whose guide-force error against the
    reference is <= 0.01 N at both 20 and 12 m/s (atol = rtol x 1 mm, the scale of the
    displacements). BDF and Radau get the Jacobian of the vector field finite-differenced once
    per call, at rest on the straight track at t = 0, passed as a constant matrix (the model is
    linear there up to small terms; the finite differencing is inside the timed call). At the
    chosen rtol three runs are timed, 12, 16 and 20 m/s, and the time per simulation of the
    N-speed grid is extrapolated from them with Simpson's weights (1, 4, 1) / 6 (the cost of a
    run is proportional to its duration L / v). The fastest method counts.
(c) the lean floor: the linearised model (jax.jacfwd of the model's vector field at rest on
    straight track, in the state and in the 13 track inputs of a TrackSample: curvature, cant
    and their station derivatives at the C.G., the chord offsets of the rail at the guiding
    tires and their derivatives), discretised exactly by zero-order hold at the sample step (one
    matrix exponential per member, of [[A, B, c], [0, 0, 0]] dt), and 1200 steps of lax.scan
    over the vmapped batch with the inputs tabulated once at the 1201 stations (shared by every
    speed), keeping the peak guide-spring forces. One compiled function from the speeds to the
    peaks; compile time apart; its own guide-force error against the reference. Run twice,
    with XLA's thread pool and single-threaded (SINGLE_THREAD): the faster counts (on a loaded
    machine, steps synchronised across threads wait for descheduled ones).
(d) accuracy: the largest error of the four guide-spring forces over the run [N] against a tight
    reference (diffrax Dopri8, rtol 1e-12, atol 1e-14, stepping onto the track's breaks) at 12
    and 20 m/s, for jaxtrack.sweep at the default settings (and its own error estimate), for
    each scipy configuration and for the floor.
(e) what the sweep's time goes to at N = 256 (to say what bounds the ratio to the floor): the
    vmapped rollout on the shared table with one substep, its state-free forcing stage
    (exponential.forcing: linear part, phi-functions, forcing at the grid and the exact break
    terms) alone, and both again with the break terms removed from the table.

The ratios of the table are at N = 256: scipy-fastest per simulation / jaxtrack per simulation
(target >= 50, hard >= 10), jaxtrack / floor (target <= 3); compile times (target < 10 s). The
machine is shared: the load average at the start and end of every case is recorded, and times
from a loaded machine are indicative only.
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

import numpy as np

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results" / "sweep.json"
N_SAVE = 1201
SPEEDS = (12.0, 20.0)
REF_SPEEDS = (12.0, 20.0)
TIMED_SPEEDS = (12.0, 16.0, 20.0)  # scipy: Simpson's rule over the speed grid
SIMPSON = (1 / 6, 4 / 6, 1 / 6)
GUIDE_FORCE_TOL = 0.01  # [N], jaxtrack's default
RTOLS = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)
ATOL_SCALE = 1e-3  # atol = rtol x 1 mm
SCIPY_BUDGET_S = 400.0  # per method: stop the ladder past this
REFERENCE = {"solver": "dopri8", "rtol": 1e-12, "atol": 1e-14, "max_steps": 10**6}
SINGLE_THREAD = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
CORES_AS_DEVICES = (f"--xla_force_host_platform_device_count={os.cpu_count()} "
                    "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")
TARGETS = {"scipy_over_jaxtrack_min": 50.0, "scipy_over_jaxtrack_hard": 10.0,
           "jaxtrack_over_floor_max": 3.0, "compile_max_s": 10.0}


def _maxrss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def _cpu_pressure() -> str | None:
    """The kernel's CPU pressure line (share of time some task waited for a CPU)."""
    try:
        return Path("/proc/pressure/cpu").read_text().splitlines()[0]
    except OSError:
        return None


def _max_error(forces, ref) -> float:
    return float(np.max(np.abs(np.asarray(forces) - np.asarray(ref))))


# ------------------------------------------------------------------------ workers

def worker_reference(_args) -> dict:
    """Guide-spring forces (n_save, 4), units FL, FR, RL, RR, of the reference at REF_SPEEDS."""
    import jax
    import jax.numpy as jnp

    import jaxtrack as jt

    veh, tr = jt.VehicleParams.paper(), jt.Track.paper()
    st = jt.SolverSettings(REFERENCE["solver"], rtol=REFERENCE["rtol"], atol=REFERENCE["atol"],
                           max_steps=REFERENCE["max_steps"])
    t0 = time.perf_counter()
    run = jax.jit(jax.vmap(lambda v: jt.rollout(jt.Model(veh, tr, v, 0.0), tr.length / v,
                                                N_SAVE, st)))
    r = run(jnp.asarray(REF_SPEEDS))
    F = np.asarray(r.observed[0].spring_force)
    if not np.all(np.asarray(r.ok)):
        raise RuntimeError("the reference run failed")
    return {"forces": {str(v): F[k].tolist() for k, v in enumerate(REF_SPEEDS)},
            "steps": np.asarray(r.num_steps).tolist(), "wall_s": time.perf_counter() - t0,
            "settings": REFERENCE}


def worker_jaxtrack(args) -> dict:
    """One jaxtrack.sweep case (fresh process): first call, warm calls, accuracy runs."""
    import jax

    import jaxtrack as jt
    from jaxtrack.io import unit_labels
    from jaxtrack.studies.grid import UNITS_ORDER
    from jaxtrack.studies.simulate import main_curve_direction

    n = args.n
    load0 = _load()
    settings = jt.SolverSettings(guide_force_tol=GUIDE_FORCE_TOL)
    kw = dict(n_save=N_SAVE, settings=settings, progress=False)
    speeds = np.linspace(SPEEDS[0], SPEEDS[1], n)
    t0 = time.perf_counter()
    r1 = jt.sweep(speeds=speeds, **kw)
    first = time.perf_counter() - t0
    walls, runs, r = [], [], r1
    for _ in range(args.repeats):  # warm calls: no compilation
        t0 = time.perf_counter()
        r = jt.sweep(speeds=speeds, **kw)
        walls.append(time.perf_counter() - t0)
        runs.append(r.info["run_s"])
    est = np.asarray(r.summary["error_estimate_N"])
    steps = np.asarray(r.summary["num_steps"])
    out = {
        "n": n, "first_call_s": first, "compile_s": r1.info["compile_s"],
        "first_call_run_s": r1.info["run_s"], "first_call_overhead_s": first - r1.info["run_s"],
        "warm_wall_s": walls, "warm_run_s": runs, "wall_s": min(walls), "run_s": min(runs),
        "per_sim_ms": 1e3 * min(walls) / n, "run_per_sim_ms": 1e3 * min(runs) / n,
        "solver": r.info["solver"], "levels": r.info["levels"],
        "members_per_level": r.info["members_per_level"],
        "steps_per_run": [int(steps.min()), int(steps.max())],
        "error_estimate_max_N": float(np.nanmax(est)),
        "chunk_size": r.info["chunk_size"], "n_chunks": r.info["n_chunks"],
        "failed": int(np.sum(r.failed)), "maxrss_mb": _maxrss_mb(),
        "devices": [str(d) for d in jax.devices()], "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "loadavg_start": load0, "loadavg_end": _load(),
    }
    if args.accuracy:
        ref = json.loads(Path(args.accuracy).read_text())["forces"]
        tr = jt.Track.paper()
        labels = unit_labels(main_curve_direction(tr))  # names of units FL, FR, RL, RR
        ra = jt.sweep(speeds=list(REF_SPEEDS), histories=True, **kw)
        err = {}
        for k, v in enumerate(REF_SPEEDS):
            F = np.stack([ra.histories[f"guide_force_{u}_N"][k] for u in labels], axis=-1)
            err[str(v)] = _max_error(F, ref[str(v)])
        out["accuracy"] = {
            "guide_force_error_N": err,
            "error_estimate_N": {str(v): float(ra.summary["error_estimate_N"][k])
                                 for k, v in enumerate(REF_SPEEDS)},
            "members_per_level": ra.info["members_per_level"], "levels": ra.info["levels"],
            "units": labels, "units_order": list(UNITS_ORDER)}
    return out


def worker_scipy(args) -> dict:
    """solve_ivp in a loop over the NumPy port: rtol ladder at 20 and 12 m/s, then timing."""
    from scipy.integrate import solve_ivp

    sys.path.insert(0, str(HERE))
    from _numpy_model import NumpyModel

    import jaxtrack as jt

    veh, tr = jt.VehicleParams.paper(), jt.Track.paper()
    ref = json.loads(Path(args.accuracy).read_text())["forces"]
    method = args.method
    load0 = _load()
    t_start = time.perf_counter()

    def run(v, rtol):
        m = NumpyModel(veh, tr, v)
        t1 = float(tr.length) / v
        t0 = time.perf_counter()
        kw = {}
        if method in ("BDF", "Radau"):  # constant Jacobian, finite-differenced once per call
            y0, eps = np.zeros(20), 1e-7
            f0, J = m(0.0, y0), np.empty((20, 20))
            for j in range(20):  # forward differences, 21 evaluations
                e = np.zeros(20)
                e[j] = eps
                J[:, j] = (m(0.0, y0 + e) - f0) / eps
            kw["jac"] = J
        sol = solve_ivp(m, (0.0, t1), np.zeros(20), method=method, rtol=rtol,
                        atol=rtol * ATOL_SCALE, t_eval=np.linspace(0.0, t1, N_SAVE), **kw)
        wall = time.perf_counter() - t0
        ok = sol.success and sol.y.shape[1] == N_SAVE
        err = (_max_error([m.spring_forces(sol.y[:, i]) for i in range(N_SAVE)], ref[str(v)])
               if ok and str(v) in ref else (None if ok else float("inf")))
        return {"rtol": rtol, "atol": rtol * ATOL_SCALE, "speed": v, "wall_s": wall,
                "nfev": m.nfev, "njev": int(getattr(sol, "njev", 0) or 0),
                "nlu": int(getattr(sol, "nlu", 0) or 0), "error_N": err,
                "status": int(sol.status)}

    ladder, chosen, timed = [], None, {}
    for rtol in args.rtols:
        if time.perf_counter() - t_start > SCIPY_BUDGET_S:
            break
        fast = run(20.0, rtol)
        ladder.append(fast)
        if not fast["error_N"] <= GUIDE_FORCE_TOL:
            continue
        slow = run(12.0, rtol)
        ladder.append(slow)
        if slow["error_N"] <= GUIDE_FORCE_TOL:
            chosen, timed = rtol, {"20.0": fast, "12.0": slow}
            break
    per_sim = None
    if chosen is not None:
        timed["16.0"] = run(16.0, chosen)
        per_sim = float(sum(w * timed[str(v)]["wall_s"]
                            for w, v in zip(SIMPSON, TIMED_SPEEDS, strict=True)))
    return {"method": method,
            "jacobian": ("forward-differenced once per call at rest (t = 0, straight track), "
                         "constant" if method in ("BDF", "Radau") else "LSODA's own"),
            "ladder": ladder, "chosen_rtol": chosen, "timed": timed, "per_sim_s": per_sim,
            "guide_force_error_N": ({v: timed[v]["error_N"] for v in ("12.0", "20.0")}
                                    if chosen is not None else None),
            "eval_us": (1e6 * float(np.mean([t["wall_s"] / t["nfev"] for t in timed.values()]))
                        if timed else None),
            "wall_s": time.perf_counter() - t_start, "maxrss_mb": _maxrss_mb(),
            "loadavg_start": load0, "loadavg_end": _load()}


def worker_floor(args) -> dict:
    """Linearised model, exact ZOH at the sample step, lax.scan over the vmapped batch."""
    import jax
    import jax.numpy as jnp
    from jax.flatten_util import ravel_pytree

    import jaxtrack as jt
    from jaxtrack.model.dynamics import field_at, outputs_at, zero_sample

    veh, tr = jt.VehicleParams.paper(), jt.Track.paper()
    n, L = args.n, float(tr.length)
    load0 = _load()

    # The track inputs at the stations the model reads, tabulated once (shared by all speeds).
    t0 = time.perf_counter()
    stations = jnp.linspace(0.0, 1.0, N_SAVE) * L
    samples = jax.jit(jax.vmap(lambda s: jt.track_sample(tr, s, veh)))(stations)
    z = zero_sample()
    w0, unravel = ravel_pytree(z._replace(s=None))

    def flat(sample):
        return ravel_pytree(sample._replace(s=None))[0]

    W = jax.block_until_ready(jax.vmap(flat)(samples))  # (n_save, 13)
    table_s = time.perf_counter() - t0
    nw = W.shape[1]

    def f(y, w, v):
        return field_at(unravel(w)._replace(s=z.s), y, jt.Model(veh, tr, v, 0.0))

    C = jax.jacfwd(lambda y: outputs_at(z, y, jt.Model(veh, tr, 20.0, 0.0))[0].spring_force)(
        jnp.zeros(20))  # (4, 20): the guide-spring forces are F_p + C x in the linear range
    F_p = float(veh.F_p)

    def discretise(v):
        y0 = jnp.zeros(20)
        A, B, c = jax.jacfwd(f, 0)(y0, w0, v), jax.jacfwd(f, 1)(y0, w0, v), f(y0, w0, v)
        dt = L / v / (N_SAVE - 1)
        M = jnp.zeros((21 + nw, 21 + nw))
        M = M.at[:20, :20].set(A).at[:20, 20:20 + nw].set(B).at[:20, -1].set(c)
        E = jax.scipy.linalg.expm(M * dt)
        return E[:20, :20], E[:20, 20:20 + nw], E[:20, -1]

    def floor(speeds, W, history: bool):
        Phi, Gam, gam = jax.vmap(discretise)(speeds)
        m = speeds.shape[0]

        def step(carry, w):
            x, peak = carry
            x = jnp.einsum("nij,nj->ni", Phi, x) + jnp.einsum("nij,j->ni", Gam, w) + gam
            F = F_p + x @ C.T
            return (x, jnp.maximum(peak, jnp.abs(F))), (F if history else None)

        init = (jnp.zeros((m, 20)), jnp.full((m, 4), F_p))
        (_, peak), Fs = jax.lax.scan(step, init, W[:-1])
        return (peak, Fs) if history else peak

    speeds = jnp.linspace(SPEEDS[0], SPEEDS[1], n)
    t0 = time.perf_counter()
    exe = jax.jit(lambda s, W: floor(s, W, False)).lower(speeds, W).compile()
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    jax.block_until_ready(exe(speeds, W))
    first_run = time.perf_counter() - t0
    runs = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(exe(speeds, W))
        runs.append(time.perf_counter() - t0)
    disc = jax.jit(jax.vmap(discretise)).lower(speeds).compile()
    jax.block_until_ready(disc(speeds))
    d_runs = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(disc(speeds))
        d_runs.append(time.perf_counter() - t0)
    out = {"n": n, "compile_s": compile_s, "first_run_s": first_run, "runs_s": runs,
           "run_s": min(runs), "per_sim_ms": 1e3 * min(runs) / n,
           "discretise_per_sim_ms": 1e3 * min(d_runs) / n, "table_s": table_s,
           "n_inputs": nw, "steps_per_run": N_SAVE - 1, "maxrss_mb": _maxrss_mb(),
           "loadavg_start": load0, "loadavg_end": _load()}
    if args.accuracy:
        ref = json.loads(Path(args.accuracy).read_text())["forces"]
        _, Fs = jax.jit(lambda s, W: floor(s, W, True))(jnp.asarray(REF_SPEEDS), W)
        Fs = np.asarray(Fs)  # (n_save - 1, 2, 4): samples 1 .. n_save - 1
        out["guide_force_error_N"] = {
            str(v): _max_error(np.concatenate([np.full((1, 4), F_p), Fs[:, k]]), ref[str(v)])
            for k, v in enumerate(REF_SPEEDS)}
    return out


def worker_breakdown(args) -> dict:
    """Where the sweep's time goes at N members: the vmapped rollout and its forcing stage."""
    import jax
    import jax.numpy as jnp

    import jaxtrack as jt
    from jaxtrack.numerics import exponential
    from jaxtrack.studies.sweep import _group_table

    veh, tr = jt.VehicleParams.paper(), jt.Track.paper()
    L, n = tr.length, args.n
    load0 = _load()
    table = _group_table(tr, veh, jnp.asarray(0.0), jnp.asarray(float(L)), N_SAVE - 1)
    no_breaks = table._replace(breaks=table.breaks[:0], **{
        k: jax.tree.map(lambda q: q[:0], getattr(table, k))
        for k in ("left", "right", "left_ds", "right_ds")})
    st = jt.SolverSettings()

    def model(v):
        return jt.Model(veh, tr, v, 0.0)

    def forcing(tab):
        return jax.jit(jax.vmap(lambda v: exponential.forcing(model(v), L / v, N_SAVE, 1, tab).F))

    def rollout(tab):
        return jax.jit(jax.vmap(lambda v: jt.rollout(model(v), L / v, N_SAVE, st, substeps=1,
                                                     table=tab).error_estimate))

    speeds = jnp.linspace(SPEEDS[0], SPEEDS[1], n)
    out = {"n": n, "n_breaks": int(table.breaks.shape[0])}
    tab_args = (tr, veh, jnp.asarray(0.0), jnp.asarray(float(L)))
    ts = []
    for _ in range(args.repeats + 1):  # the sweep tabulates its group's track on every call
        t0 = time.perf_counter()
        jax.block_until_ready(_group_table(*tab_args, N_SAVE - 1))
        ts.append(time.perf_counter() - t0)
    out["group_table_ms"] = 1e3 * min(ts[1:])
    for name, fn in (("rollout", rollout(table)), ("forcing", forcing(table)),
                     ("rollout_no_breaks", rollout(no_breaks)),
                     ("forcing_no_breaks", forcing(no_breaks))):
        jax.block_until_ready(fn(speeds))
        ts = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(fn(speeds))
            ts.append(time.perf_counter() - t0)
        out[name + "_per_sim_ms"] = 1e3 * min(ts) / n
    out["loop_per_sim_ms"] = out["rollout_per_sim_ms"] - out["forcing_per_sim_ms"]
    out["break_terms_per_sim_ms"] = out["forcing_per_sim_ms"] - out["forcing_no_breaks_per_sim_ms"]
    out["loadavg_start"], out["loadavg_end"] = load0, _load()
    return out


WORKERS = {"reference": worker_reference, "jaxtrack": worker_jaxtrack, "scipy": worker_scipy,
           "floor": worker_floor, "breakdown": worker_breakdown}


def _spawn(kind: str, *extra: str, env: dict | None = None, required: bool = False) -> dict:
    """Run a worker in a fresh process; a failure of an optional case is recorded, not fatal."""
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", kind, *extra]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, **(env or {})})
    if p.returncode:
        sys.stderr.write(p.stderr[-3000:])
        if required:
            raise RuntimeError(f"worker {kind} {extra} failed ({p.returncode})")
        return {"error": p.stderr.strip().splitlines()[-1] if p.stderr.strip() else "failed",
                "per_sim_ms": float("nan")}
    out = json.loads(p.stdout.strip().splitlines()[-1])
    out["process_wall_s"] = time.perf_counter() - t0
    return out


def _floor(n: int, ref_path: Path | None = None) -> dict:
    """The floor at N = n, with XLA's thread pool (default) and single-threaded: on a shared
    machine a step synchronised across threads waits for a descheduled one (measured: the
    same executable 0.06 s or 4 s at N = 256); the faster is the floor."""
    extra = ["--n", str(n), "--repeats", "7"] + (["--accuracy", str(ref_path)] if ref_path
                                                   else [])
    var = {"default": _spawn("floor", *extra),
           "single_thread": _spawn("floor", *extra, env={"XLA_FLAGS": SINGLE_THREAD})}
    good = {k: v for k, v in var.items() if v.get("per_sim_ms") == v.get("per_sim_ms")}
    best = min(good, key=lambda k: good[k]["per_sim_ms"]) if good else "default"
    out = {**var[best], "variant": best, "variants": var}
    if "guide_force_error_N" not in out:
        out["guide_force_error_N"] = next((v["guide_force_error_N"] for v in var.values()
                                           if v.get("guide_force_error_N")), None)
    _log(f"  floor N={n}: " + ", ".join(f"{k} {v.get('per_sim_ms', float('nan')):.3f}"
                                        for k, v in var.items()) + " ms/sim")
    return out


def _log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def _provenance(rev: str = "HEAD") -> dict:
    """Which jaxtrack was measured: its path, and whether it is the repository's ``rev``."""
    import jaxtrack

    root = HERE.parent
    src = Path(jaxtrack.__file__).resolve().parent

    def git(*a):
        return subprocess.run(["git", "-C", str(root), *a], capture_output=True,
                              text=True).stdout.strip()

    head = git("rev-parse", rev)
    tree = dict(line.split()[2:4][::-1] for line in git("ls-tree", "-r", head, "jaxtrack")
                .splitlines())  # path -> blob
    files = sorted(p for p in src.rglob("*.py") if "__pycache__" not in p.parts)
    blobs = git("hash-object", *map(str, files)).splitlines() if files else []
    here = {f"jaxtrack/{p.relative_to(src)}": b for p, b in zip(files, blobs, strict=True)}
    differ = sorted(k for k in set(tree) | set(here)
                    if k.endswith(".py") and tree.get(k) != here.get(k))
    return {"jaxtrack_path": str(src), "git_head": head, "equals_head": not differ,
            "files_differing_from_head": differ}


def _write_atomic(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    with os.fdopen(fd, "w") as f:
        f.write(json.dumps(data, indent=1, default=float) + "\n")
    os.replace(tmp, path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="N = 1, 256 only")
    ap.add_argument("--worker", choices=list(WORKERS))
    ap.add_argument("--n", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--method", default="LSODA")
    ap.add_argument("--accuracy")
    ap.add_argument("--rtols", type=float, nargs="*", default=list(RTOLS))
    ap.add_argument("--table", type=Path, help="print the table of an existing results JSON")
    ap.add_argument("--markdown", action="store_true", help="with --table: as Markdown")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(WORKERS[args.worker](args), default=float))
        return
    if args.table:
        res = json.loads(args.table.read_text())
        print(format_markdown(res) if args.markdown else format_table(res))
        return

    ns = [1, 256] if args.quick else [1, 256, 4096]
    ref_path = Path(tempfile.mkdtemp(prefix="jaxtrack-bench-")) / "reference.json"
    t_all = time.perf_counter()
    import jax
    import scipy

    res: dict = {"machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                             "python": platform.python_version(), "jax": jax.__version__,
                             "scipy": scipy.__version__, "loadavg_start": _load(),
                             "cpu_pressure_start": _cpu_pressure(),
                             "xla_flags": os.environ.get("XLA_FLAGS", "")},
                 "command": " ".join(["python", "benchmarks/sweep.py", *sys.argv[1:]]),
                 "quick": args.quick, "n_save": N_SAVE, "speeds_m_s": list(SPEEDS),
                 "guide_force_tol_N": GUIDE_FORCE_TOL, "targets": TARGETS,
                 "cores_as_devices_flags": CORES_AS_DEVICES, "single_thread_flags": SINGLE_THREAD,
                 "source": _provenance()}

    _log("reference (Dopri8, rtol 1e-12, atol 1e-14) at 12 and 20 m/s")
    ref = _spawn("reference", required=True)
    ref_path.write_text(json.dumps(ref))
    res["reference"] = {k: ref[k] for k in ("settings", "steps", "wall_s")}

    _log("jaxtrack.sweep, default settings (exponential, 0.01 N)")
    jx = {}
    for n in ns:
        extra = ["--n", str(n), "--repeats", "2" if n > 1024 else "5"]
        if n == 1:
            extra += ["--accuracy", str(ref_path)]
        jx[str(n)] = _spawn("jaxtrack", *extra, required=True)
        r = jx[str(n)]
        _log(f"  N={n}: {r['per_sim_ms']:.2f} ms/sim (run {r['run_per_sim_ms']:.2f}), compile "
             f"{r['compile_s']:.1f} s, first call {r['first_call_s']:.1f} s, levels "
             f"{r['members_per_level']}, load {r['loadavg_end']}")
        if n == 256:
            _log("  floor N=256 (right after, same load)")
            res.setdefault("floor", {})["256"] = _floor(256, ref_path)
    res["jaxtrack"] = jx
    res["accuracy"] = jx["1"]["accuracy"]
    _log("jaxtrack.sweep N=256, cores as devices")
    res["jaxtrack_cores_as_devices"] = {"256": _spawn(
        "jaxtrack", "--n", "256", env={"XLA_FLAGS": CORES_AS_DEVICES})}
    _log(f"  {res['jaxtrack_cores_as_devices']['256'].get('per_sim_ms', float('nan')):.2f} "
         "ms/sim")

    _log("floor: linearised model, exact ZOH, lax.scan")
    for n in ns:
        if str(n) not in res["floor"]:
            res["floor"][str(n)] = _floor(n)

    _log("where the sweep's time goes, N=256")
    res["breakdown"] = _spawn("breakdown", "--n", "256", "--repeats", "5")

    _log("scipy solve_ivp loops (NumPy port) at <= 0.01 N")
    sc = {}
    for method in ("LSODA", "BDF", "Radau"):
        sc[method] = _spawn("scipy", "--method", method, "--accuracy", str(ref_path),
                            "--rtols", *map(str, args.rtols), required=True)
        _log(f"  {method}: rtol {sc[method]['chosen_rtol']}, "
             f"{sc[method]['per_sim_s']} s/sim, errors {sc[method]['guide_force_error_N']}")
    res["scipy"] = sc
    try:
        res["ratios"] = ratios(res)
    except Exception as e:  # keep the measurements
        res["ratios"] = {"error": repr(e)}
    res["machine"]["loadavg_end"] = _load()
    res["machine"]["cpu_pressure_end"] = _cpu_pressure()
    res["total_wall_s"] = time.perf_counter() - t_all
    _write_atomic(args.out, res)
    print(format_table(res))
    print(f"\nwrote {args.out}")


# ------------------------------------------------------------------------ the table

def _f(x, fmt: str) -> str:
    return "n/a" if x is None or (isinstance(x, float) and x != x) else format(x, fmt)


def scipy_fastest(res: dict) -> tuple[str | None, float | None]:
    got = {m: r["per_sim_s"] for m, r in res["scipy"].items() if r.get("per_sim_s")}
    if not got:
        return None, None
    m = min(got, key=got.get)
    return m, got[m]


def ratios(res: dict) -> dict:
    """The target ratios at N = 256 and the compile times, with pass/miss."""
    j = res["jaxtrack"]["256"]
    fl = res["floor"].get("256", {})
    m, s = scipy_fastest(res)
    vs_scipy = 1e3 * s / j["per_sim_ms"] if s else None
    vs_floor = j["per_sim_ms"] / fl["per_sim_ms"] if fl.get("per_sim_ms") else None
    compiles = {f"sweep N={n}": r["compile_s"] for n, r in res["jaxtrack"].items()}
    cd = res.get("jaxtrack_cores_as_devices", {}).get("256", {})
    if "compile_s" in cd:
        compiles["sweep N=256, cores as devices"] = cd["compile_s"]
    t = TARGETS
    return {
        "scipy_fastest": m, "scipy_fastest_per_sim_s": s,
        "scipy_over_jaxtrack": vs_scipy,
        "scipy_over_jaxtrack_meets_target": vs_scipy is not None
        and vs_scipy >= t["scipy_over_jaxtrack_min"],
        "scipy_over_jaxtrack_meets_hard": vs_scipy is not None
        and vs_scipy >= t["scipy_over_jaxtrack_hard"],
        "jaxtrack_over_floor": vs_floor,
        "jaxtrack_over_floor_meets_target": vs_floor is not None
        and vs_floor <= t["jaxtrack_over_floor_max"],
        "compile_s": compiles,
        "compile_meets_target": all(c < t["compile_max_s"] for c in compiles.values()),
    }


def _rows(res: dict) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the main table (one row per N)."""
    _, s = scipy_fastest(res)
    head = ["N", "compile s", "1st call s", "warm call s", "ms/sim", "run ms/sim",
            "members per level", "max est. N", "peak RSS MB", "floor ms/sim", "/ floor",
            "scipy / this", "cores-as-devices ms/sim", "load"]
    rows = []
    for n, r in res["jaxtrack"].items():
        fl = res["floor"].get(n, {})
        cd = res.get("jaxtrack_cores_as_devices", {}).get(n, {})
        rows.append([
            n, _f(r["compile_s"], ".1f"), _f(r["first_call_s"], ".1f"), _f(r["wall_s"], ".2f"),
            _f(r["per_sim_ms"], ".2f"), _f(r["run_per_sim_ms"], ".2f"),
            "/".join(map(str, r["members_per_level"][:len(r["levels"])] or [0])),
            _f(r["error_estimate_max_N"], ".1e"), _f(r["maxrss_mb"], ".0f"),
            _f(fl.get("per_sim_ms"), ".3f"),
            _f(r["per_sim_ms"] / fl["per_sim_ms"] if fl.get("per_sim_ms") else None, ".1f"),
            _f(1e3 * s / r["per_sim_ms"] if s else None, ".0f"),
            _f(cd.get("per_sim_ms"), ".2f") if cd else "-", _f(r["loadavg_end"][0], ".1f")])
    return head, rows


def _lines(res: dict) -> list[str]:
    """The notes under the table (accuracy, scipy, floor, breakdown, targets)."""
    acc = res["accuracy"]
    e, est = acc["guide_force_error_N"], acc["error_estimate_N"]
    ref = res["reference"]
    out = [f"accuracy vs Dopri8 (rtol {ref['settings']['rtol']:g}, atol "
           f"{ref['settings']['atol']:g}; {ref['steps'][0]} / {ref['steps'][1]} steps), max "
           f"guide-spring force error over the run, 12 / 20 m/s: jaxtrack.sweep (default, "
           f"tolerance {res['guide_force_tol_N']} N) {e['12.0']:.1e} / {e['20.0']:.1e} N "
           f"(its estimate {est['12.0']:.1e} / {est['20.0']:.1e} N; members per level "
           f"{acc['members_per_level'][:len(acc['levels'])]})"]
    fl = res["floor"].get("1", res["floor"].get("256", {}))
    fe = next((r["guide_force_error_N"] for r in res["floor"].values()
               if r.get("guide_force_error_N")), None)
    if fe:
        out.append("floor (linearised, ZOH at the 10 ms sample step; the faster of XLA's thread "
                   "pool and one thread: " + ", ".join(
                       f"N={n} {r.get('variant')} ("
                       + " / ".join(_f(v.get('per_sim_ms'), '.3f')
                                    for v in r.get('variants', {}).values()) + ")"
                       for n, r in res["floor"].items()) + f" ms/sim): error {fe['12.0']:.2g} / "
                   f"{fe['20.0']:.2g} N; its one matrix exponential per member is "
                   f"{_f(res['floor'].get('256', fl).get('discretise_per_sim_ms'), '.3f')} "
                   "ms/sim at N = 256")
    for m, r in res["scipy"].items():
        if r["chosen_rtol"] is None:
            out.append(f"scipy {m}: no rtol of {[x['rtol'] for x in r['ladder']]} met "
                       f"{res['guide_force_tol_N']} N within the budget")
            continue
        ge = r["guide_force_error_N"]
        t = r["timed"]
        out.append(f"scipy {m} ({r['jacobian']}): rtol {r['chosen_rtol']:g}, atol "
                   f"{t['20.0']['atol']:g}, error {ge['12.0']:.1e} / {ge['20.0']:.1e} N; runs "
                   f"{t['12.0']['wall_s']:.2f} / {t['16.0']['wall_s']:.2f} / "
                   f"{t['20.0']['wall_s']:.2f} s at 12 / 16 / 20 m/s ({t['12.0']['nfev']} / "
                   f"{t['16.0']['nfev']} / {t['20.0']['nfev']} evaluations), "
                   f"{r['per_sim_s']:.2f} s per simulation (Simpson over the speed grid)")
    b = res.get("breakdown", {})
    if "rollout_per_sim_ms" in b:
        out.append(f"N = 256, vmapped rollout on the shared table, 1 substep: "
                   f"{b['rollout_per_sim_ms']:.2f} ms/sim = forcing stage "
                   f"{b['forcing_per_sim_ms']:.2f} (of which the exact terms of the "
                   f"{b['n_breaks']} break stations {b['break_terms_per_sim_ms']:.2f}) + time "
                   f"loop {b['loop_per_sim_ms']:.2f}; without the break terms "
                   f"{b['rollout_no_breaks_per_sim_ms']:.2f} ms/sim; the group's track table, "
                   f"made on every sweep call (inside run_s: it is dispatched asynchronously), "
                   f"{b['group_table_ms']:.0f} ms")
    r = res["ratios"]
    t = res["targets"]
    out.append(
        f"N = 256: scipy {r['scipy_fastest']} / jaxtrack = {_f(r['scipy_over_jaxtrack'], '.0f')}x"
        f" (target >= {t['scipy_over_jaxtrack_min']:.0f}x: "
        f"{'met' if r['scipy_over_jaxtrack_meets_target'] else 'MISSED'}; hard >= "
        f"{t['scipy_over_jaxtrack_hard']:.0f}x: "
        f"{'met' if r['scipy_over_jaxtrack_meets_hard'] else 'MISSED'}); jaxtrack / floor = "
        f"{_f(r['jaxtrack_over_floor'], '.1f')}x (target <= {t['jaxtrack_over_floor_max']:.0f}x: "
        f"{'met' if r['jaxtrack_over_floor_meets_target'] else 'MISSED'}); compile "
        + ", ".join(f"{k} {v:.1f} s" for k, v in r["compile_s"].items())
        + f" (target < {t['compile_max_s']:.0f} s: "
        f"{'met' if r['compile_meets_target'] else 'MISSED'})")
    m = res["machine"]
    out.append(f"machine: {m['platform']}, {m['cpus']} CPUs, jax {m['jax']}, scipy "
               f"{m['scipy']}; load average {m['loadavg_start']} at the start, "
               f"{m.get('loadavg_end')} at the end (shared machine); {res['total_wall_s']:.0f} s "
               f"in all ({res['command']})")
    return out


def format_table(res: dict) -> str:
    """The benchmark table as text; works on the saved JSON too."""
    head, rows = _rows(res)
    w = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    lines = [f"the paper's run, N speeds over 12..20 m/s, {res['n_save']} samples, "
             f"jaxtrack.sweep default settings (exponential, guide_force_tol "
             f"{res['guide_force_tol_N']} N)", "",
             "  ".join(h.rjust(w[i]) for i, h in enumerate(head))]
    lines += ["  ".join(c.rjust(w[i]) for i, c in enumerate(r)) for r in rows]
    return "\n".join(lines + [""] + [f"* {x}" for x in _lines(res)])


def format_markdown(res: dict) -> str:
    """The benchmark table as Markdown (docs/sweeps.md)."""
    head, rows = _rows(res)
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines + [""] + [f"* {x}" for x in _lines(res)])


if __name__ == "__main__":
    main()
