"""Benchmark of jaxtrack.sweep against a scipy loop and a linear floor; prints a table and
writes benchmarks/results/sweep.json.

    python benchmarks/sweep.py            # N = 1, 64, 256, 1024 speeds (several minutes)
    python benchmarks/sweep.py --quick    # N = 1, 16, 64

Every case is the paper's run (Track.paper(), rest to the end of the arc) at N speeds evenly
spaced over 12..20 m/s, 1201 samples per run. Measured, each in a fresh process (so compile
times are first-call times and peak memory is the case's own):

(a) jaxtrack.sweep, method "rk4" (the default) and, for small N, "adaptive" (diffrax Tsit5,
    rtol 1e-8, atol 1e-10, the integrator of jaxtrack.simulate); compile time apart from run
    time, steps per run, peak RSS;
(b) what a user would do without jaxtrack: scipy.integrate.solve_ivp in a Python loop over the
    same vector field written in NumPy (benchmarks/_numpy_model.py), LSODA and RK45 at the
    loosest of rtol 1e-6..1e-10 (atol = rtol / 100) whose guide-force error is no larger than
    jaxtrack rk4's on the same run. A few runs are timed and the time per run is extrapolated
    to N (stated in the table);
(c) the floor: the linearised model (jax.jacfwd of jaxtrack.vector_field at rest on straight
    track, and of the track inputs read at the 17 stations the model reads), discretised
    exactly by zero-order hold at the sample step and stepped with lax.scan over the batch.

Accuracy metric: the largest error of the four guide-spring forces over the run [N] against a
tight reference (diffrax Dopri8, rtol 1e-13, atol 1e-15), at 12 and 20 m/s.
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
REF_SPEEDS = (12.0, 20.0)
CORES_AS_DEVICES = (f"--xla_force_host_platform_device_count={os.cpu_count()} "
                    "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")


def _maxrss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


# ------------------------------------------------------------------------ workers

def _forces_of_states(ys, speed):
    """Guide-spring forces (n, 4) [N] of saved states at ``speed`` (real track, jaxtrack)."""
    import jax
    import jax.numpy as jnp

    import jaxtrack as jt
    from jaxtrack.model.dynamics import Model, outputs

    tr = jt.Track.paper()
    m = Model(jt.VehicleParams.paper(), tr, speed, 0.0)
    ts = jnp.linspace(0.0, 1.0, N_SAVE) * (tr.length / speed)
    L, _ = jax.jit(jax.vmap(outputs, in_axes=(0, 0, None)))(ts, jnp.asarray(ys), m)
    return np.asarray(L.spring_force)


def worker_reference(_args) -> dict:
    """Guide-spring forces of the tight reference at REF_SPEEDS."""
    import jax
    import jax.numpy as jnp

    import jaxtrack as jt
    from jaxtrack.model.dynamics import Model
    from jaxtrack.studies.simulate import solve

    tr, veh = jt.Track.paper(), jt.VehicleParams.paper()
    st = jt.SolverSettings("dopri8", 1e-13, 1e-15, max_steps=1_000_000)
    out = {}
    t0 = time.perf_counter()
    for v in REF_SPEEDS:
        sol = jax.jit(lambda v: solve(Model(veh, tr, v, 0.0), tr.length / v, N_SAVE, st))(
            jnp.asarray(v))
        out[str(v)] = _forces_of_states(sol.ys, v).tolist()
    return {"forces": out, "wall_s": time.perf_counter() - t0}


def _errors(forces: dict, ref: dict) -> dict:
    return {v: float(np.max(np.abs(np.asarray(forces[v]) - np.asarray(ref[v])))) for v in ref}


def worker_jaxtrack(args) -> dict:
    """One jaxtrack.sweep case (fresh process): first call, second call, accuracy runs."""
    import jax

    import jaxtrack as jt
    from jaxtrack.studies import sweep as _sweep

    n, method = args.n, args.method
    kw = dict(n_save=N_SAVE, method=method, progress=False)
    if method == "rk4":
        kw["rk4_steps"] = args.rk4_steps
    elif args.solver:
        kw["settings"] = jt.SolverSettings(args.solver, args.rtol, args.rtol * 1e-2)
    speeds = np.linspace(12.0, 20.0, n)
    t0 = time.perf_counter()
    r1 = jt.sweep(speeds=speeds, **kw)
    first = time.perf_counter() - t0
    r2, second, runs = r1, None, [r1.info["run_s"]]
    for _ in range(2 if r1.info["run_s"] < 30 else 0):  # later calls: no compilation
        t0 = time.perf_counter()
        r2 = jt.sweep(speeds=speeds, **kw)
        second = time.perf_counter() - t0 if second is None else second
        runs.append(r2.info["run_s"])
    out = {
        "n": n, "method": method, "first_call_s": first, "compile_s": r1.info["compile_s"],
        "first_call_overhead_s": first - r1.info["run_s"], "run_s": min(runs),
        "runs_s": runs, "second_call_s": second, "per_sim_ms": 1e3 * min(runs) / n,
        "steps_per_run": np.asarray(r2.summary["num_steps"]).tolist() if n <= 16 else [
            int(np.min(r2.summary["num_steps"])), int(np.max(r2.summary["num_steps"]))],
        "chunk_size": r2.info["chunk_size"], "n_chunks": r2.info["n_chunks"],
        "rk4_steps": r2.info["rk4_steps"], "failed": int(np.sum(r2.failed)),
        "maxrss_mb": _maxrss_mb(), "traces": dict(_sweep.TRACES),
        "devices": [str(d) for d in jax.devices()], "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "loadavg_end": os.getloadavg(),
    }
    if args.accuracy:
        # Left curve: units FL, FR, RL, RR are front/rear inner/outer, the reference's order.
        ref = json.loads(Path(args.accuracy).read_text())["forces"]
        r = jt.sweep(speeds=list(REF_SPEEDS), histories=True, **kw)
        names = [f"guide_force_{u}_N" for u in _sweep.UNITS_ORDER]
        forces = {str(v): np.stack([r.histories[q][k] for q in names], axis=-1)
                  for k, v in enumerate(REF_SPEEDS)}
        out["guide_force_error_N"] = _errors(forces, ref)
        out["accuracy_runs_steps"] = np.asarray(r.summary["num_steps"]).tolist()
    return out


def worker_scipy(args) -> dict:
    """solve_ivp in a loop over the NumPy port: tolerance ladder on 20 m/s, then timing."""
    from scipy.integrate import solve_ivp

    sys.path.insert(0, str(HERE))
    from _numpy_model import NumpyModel

    import jaxtrack as jt

    veh, tr = jt.VehicleParams.paper(), jt.Track.paper()
    ref = json.loads(Path(args.accuracy).read_text())["forces"]
    target = json.loads(args.target)

    def run(v, rtol):
        m = NumpyModel(veh, tr, v)
        t1 = float(tr.length) / v
        t0 = time.perf_counter()
        sol = solve_ivp(m, (0.0, t1), np.zeros(20), method=args.method, rtol=rtol,
                        atol=rtol * 1e-2, t_eval=np.linspace(0.0, t1, N_SAVE))
        wall = time.perf_counter() - t0
        F = np.array([m.spring_forces(sol.y[:, i]) for i in range(sol.y.shape[1])])
        err = float(np.max(np.abs(F - np.asarray(ref[str(v)])))) if sol.success else np.inf
        return {"rtol": rtol, "speed": v, "wall_s": wall, "nfev": m.nfev, "error_N": err,
                "steps": int(sol.t.size), "status": int(sol.status)}

    ladder = []
    chosen = None
    for rtol in args.rtols:
        r = run(20.0, rtol)
        ladder.append(r)
        if r["error_N"] <= target["20.0"]:
            chosen = rtol
            break
    timed = [ladder[-1]] if chosen is not None else []
    if chosen is not None and not args.quick:
        timed.append(run(12.0, chosen))
    return {"method": args.method, "ladder": ladder, "chosen_rtol": chosen, "timed": timed,
            "per_sim_s": float(np.mean([t["wall_s"] for t in timed])) if timed else None,
            "eval_us": 1e6 * float(np.mean([t["wall_s"] / t["nfev"] for t in timed]))
            if timed else None,
            "maxrss_mb": _maxrss_mb()}


def worker_floor(args) -> dict:
    """Linearised model, exact ZOH at the sample step, lax.scan over the batch."""
    import jax
    import jax.numpy as jnp

    import jaxtrack as jt
    from jaxtrack.model.dynamics import Model, vector_field
    from jaxtrack.model.track import TrackInputs
    from jaxtrack.studies import sweep as _sweep

    veh, tr = jt.VehicleParams.paper(), jt.Track.paper()
    n = args.n
    speeds = jnp.linspace(12.0, 20.0, n)
    L = float(tr.length)
    taus = np.linspace(0.0, 1.0, N_SAVE)
    t_start = time.perf_counter()
    tab = _sweep._tabulate_fn()(tr, veh, 0.0, L, jnp.asarray(taus))  # shared inputs
    w_all = jax.block_until_ready(jnp.stack(list(tab.table), axis=-1).reshape(N_SAVE, -1))
    first_inputs = time.perf_counter() - t_start  # (n_save, 85): 17 stations x 5 inputs

    def linear_model(v, stations, w):
        def f(y, w):
            table = TrackInputs(*jnp.moveaxis(w.reshape(17, 5), -1, 0))
            return vector_field(0.0, y, Model(veh, _sweep.TabulatedTrack(stations, table), v,
                                              0.0))
        y0 = jnp.zeros(20)
        A = jax.jacfwd(f, argnums=0)(y0, w)
        B = jax.jacfwd(f, argnums=1)(y0, w)
        c = f(y0, w) - B @ w  # affine part (zero at rest on straight track)
        return A, B, c

    side = np.array([1.0, -1.0, 1.0, -1.0])
    x_i = np.array([1.0, 1.0, -1.0, -1.0]) * float(veh.l_x)
    K, Cg = float(veh.K_g), float(veh.C_g)
    C = np.zeros((4, 20))  # guide-spring force rows, F = F_p + C x (linear range)
    for i in range(4):
        C[i, [0, 2, 4 + 4 * i]] = side[i] * K * np.array([1.0, x_i[i], -1.0])
        C[i, [1, 3, 5 + 4 * i]] = side[i] * Cg * np.array([1.0, x_i[i], -1.0])
    C = jnp.asarray(C)

    @jax.jit
    def linearise(speeds, stations0):
        return jax.vmap(linear_model, in_axes=(0, None, None))(speeds, stations0, jnp.zeros(85))

    def discretise(speeds, stations0):
        """Exact ZOH of dx/dt = A x + B w + c over one sample step: expm([[A, I], [0, 0]] dt)
        gives Phi = e^{A dt} and Psi = int_0^dt e^{A s} ds; Gamma = Psi B, gamma = Psi c
        (scipy's expm per run, faster here than a vmapped jax.scipy expm)."""
        from scipy.linalg import expm

        A, B, c = (np.asarray(x) for x in linearise(speeds, stations0))
        dt = L / np.asarray(speeds) / (N_SAVE - 1)
        M = np.zeros((40, 40))
        Phi, Gam, gam = np.empty((n, 20, 20)), np.empty((n, 20, 85)), np.empty((n, 20))
        for k in range(n):
            M[:20, :20], M[:20, 20:] = A[k] * dt[k], np.eye(20) * dt[k]
            E = expm(M)
            Phi[k], Gam[k], gam[k] = E[:20, :20], E[:20, 20:] @ B[k], E[:20, 20:] @ c[k]
        return jnp.asarray(Phi), jnp.asarray(Gam), jnp.asarray(gam)

    @jax.jit
    def scan(Phi, Gam, gam, w_all):
        def step(carry, w):
            x, peak = carry
            x = jnp.einsum("nij,nj->ni", Phi, x) + jnp.einsum("nij,j->ni", Gam, w) + gam
            return (x, jnp.maximum(peak, jnp.abs(veh.F_p + x @ C.T))), None

        init = (jnp.zeros((n, 20)), jnp.full((n, 4), float(veh.F_p)))
        (_, peak), _ = jax.lax.scan(step, init, w_all[:-1])
        return peak

    stations0 = jnp.sort(_sweep.station_offsets(veh))
    t0 = time.perf_counter()
    mats = jax.block_until_ready(discretise(speeds, stations0))
    jax.block_until_ready(scan(*mats, w_all))
    first = time.perf_counter() - t0
    reps = 3
    t0 = time.perf_counter()
    for _ in range(reps):
        mats = jax.block_until_ready(discretise(speeds, stations0))
    disc_s = (time.perf_counter() - t0) / reps
    t0 = time.perf_counter()
    for _ in range(reps):
        jax.block_until_ready(scan(*mats, w_all))
    scan_s = (time.perf_counter() - t0) / reps
    return {"n": n, "first_call_s": first, "discretise_s": disc_s, "scan_s": scan_s,
            "run_s": disc_s + scan_s, "per_sim_ms": 1e3 * (disc_s + scan_s) / n,
            "scan_per_sim_ms": 1e3 * scan_s / n, "inputs_s": first_inputs,
            "steps_per_run": N_SAVE - 1, "maxrss_mb": _maxrss_mb()}


WORKERS = {"reference": worker_reference, "jaxtrack": worker_jaxtrack, "scipy": worker_scipy,
           "floor": worker_floor}


def _spawn(kind: str, *extra: str, env: dict | None = None, prefix: list | None = None,
           required: bool = False) -> dict:
    """Run a worker in a fresh process; a failure of an optional case is recorded, not fatal."""
    cmd = [*(prefix or []), sys.executable, str(Path(__file__).resolve()), "--worker", kind,
           *extra]
    p = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, **(env or {})})
    if p.returncode:
        sys.stderr.write(p.stderr[-2000:])
        if required:
            raise RuntimeError(f"worker {kind} {extra} failed ({p.returncode})")
        return {"error": p.stderr.strip().splitlines()[-1] if p.stderr.strip() else "failed",
                "per_sim_ms": float("nan"), "guide_force_error_N": None}
    return json.loads(p.stdout.strip().splitlines()[-1])


def _log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="N = 1, 16, 64 and fewer scipy runs")
    ap.add_argument("--worker", choices=list(WORKERS))
    ap.add_argument("--n", type=int, default=1)
    ap.add_argument("--method", default="rk4")
    ap.add_argument("--solver")
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--rk4-steps", type=int, default=48_000)
    ap.add_argument("--accuracy")
    ap.add_argument("--target")
    ap.add_argument("--rtols", type=float, nargs="*",
                    default=[1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12])
    ap.add_argument("--table", type=Path, help="print the table of an existing results JSON")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(WORKERS[args.worker](args)))
        return
    if args.table:
        print(format_table(json.loads(args.table.read_text())))
        return

    ns = [1, 16, 64] if args.quick else [1, 64, 256, 1024]
    ref_path = Path(tempfile.mkdtemp(prefix="jaxtrack-bench-")) / "reference.json"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    t_all = time.perf_counter()
    _log("reference (Dopri8, rtol 1e-13) at 12 and 20 m/s")
    ref = _spawn("reference", required=True)
    ref_path.write_text(json.dumps(ref))
    res: dict = {"machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                             "python": platform.python_version(),
                             "loadavg_start": os.getloadavg()}, "n_save": N_SAVE}
    import jax

    res["machine"]["jax"] = jax.__version__
    res["machine"]["xla_flags"] = os.environ.get("XLA_FLAGS", "")
    res["reference_wall_s"] = ref["wall_s"]

    _log("jaxtrack rk4 timings (and accuracy at 12 and 20 m/s)")
    rk4, rk4_cores = {}, {}
    for n in ns:
        extra = ["--n", str(n), "--method", "rk4"]
        if n == ns[0]:
            extra += ["--accuracy", str(ref_path)]
        rk4[n] = _spawn("jaxtrack", *extra, required=True)
        _log(f"  rk4 N={n}: {rk4[n]['per_sim_ms']:.1f} ms/run, compile {rk4[n]['compile_s']:.1f}"
             f" s, first-call overhead {rk4[n]['first_call_overhead_s']:.1f} s")
        # the same with each core a single-threaded XLA device, the batch sharded over them
        rk4_cores[n] = _spawn("jaxtrack", "--n", str(n), env={"XLA_FLAGS": CORES_AS_DEVICES})
        _log(f"  rk4 N={n}, cores as devices: {rk4_cores[n]['per_sim_ms']:.1f} ms/run")
    res["rk4"] = rk4
    res["rk4_cores_as_devices"] = rk4_cores
    res["cores_as_devices_flags"] = CORES_AS_DEVICES
    res["rk4_accuracy_N"] = rk4[ns[0]]["guide_force_error_N"]
    # XLA's use of the two cores: the mid-size case pinned to one core
    n_mid = ns[-2]
    one = _spawn("jaxtrack", "--n", str(n_mid), prefix=["taskset", "-c", "0"])
    res["rk4_one_core"] = one
    _log(f"  rk4 N={n_mid} on one core: {one['per_sim_ms']:.1f} ms/run")

    _log("jaxtrack adaptive (Tsit5 rtol 1e-8) and the other strategies")
    adaptive = {}
    for n in ([1, 16] if args.quick else [1, 16, 64]):
        extra = ["--n", str(n), "--method", "adaptive"] + (
            ["--accuracy", str(ref_path)] if n == 16 else [])
        adaptive[n] = _spawn("jaxtrack", *extra, required=True)
        _log(f"  adaptive N={n}: {adaptive[n]['per_sim_ms']:.0f} ms/run")
    res["adaptive"] = adaptive
    strategies = {"rk4 48000 steps (default)": _spawn(
        "jaxtrack", "--n", "16", "--accuracy", str(ref_path))}
    cases = [("rk4", ["--rk4-steps", "12000"]), ("rk4", ["--rk4-steps", "24000"]),
             ("rk4", ["--rk4-steps", "96000"])]
    if not args.quick:
        cases += [("adaptive", ["--solver", "tsit5", "--rtol", "1e-6"]),
                  ("adaptive", ["--solver", "kvaerno5", "--rtol", "1e-7"]),
                  ("adaptive", ["--solver", "kvaerno5", "--rtol", "1e-6"])]
    for method, extra in cases:
        key = f"{method} {' '.join(extra[1::2])}"
        strategies[key] = _spawn("jaxtrack", "--n", "16", "--method", method, *extra,
                                 "--accuracy", str(ref_path))
        _log(f"  {key}: {strategies[key]['per_sim_ms']:.0f} ms/run, error "
             f"{strategies[key]['guide_force_error_N']}")
    strategies["adaptive tsit5 1e-8 (simulate's default)"] = adaptive[16]
    res["strategies"] = strategies

    _log("scipy solve_ivp loops (NumPy port), matched accuracy")
    target = json.dumps(res["rk4_accuracy_N"])
    scipy_res = {}
    for method in ("RK45", "LSODA"):
        extra = ["--method", method, "--accuracy", str(ref_path), "--target", target]
        if args.quick:
            extra += ["--quick", "--rtols", "1e-8", "1e-9"]
        scipy_res[method] = _spawn("scipy", *extra, required=True)
        _log(f"  {method}: rtol {scipy_res[method]['chosen_rtol']}, "
             f"{scipy_res[method]['per_sim_s']} s/run")
    res["scipy"] = scipy_res

    _log("floor: linearised model, ZOH, lax.scan")
    res["floor"] = {n: _spawn("floor", "--n", str(n), required=True) for n in ns}
    res["total_wall_s"] = time.perf_counter() - t_all
    args.out.write_text(json.dumps(res, indent=1, default=float) + "\n")
    print(format_table(res))
    print(f"\nwrote {args.out}")


def _f(x, fmt: str) -> str:
    return "n/a" if x is None or (isinstance(x, float) and x != x) else format(x, fmt)


def format_table(res: dict) -> str:
    """The benchmark table (per-run times, speed-ups, ratios); works on the saved JSON too."""
    sc = res["scipy"]
    lsoda = sc["LSODA"]["per_sim_s"] or float("nan")
    rk45 = sc["RK45"]["per_sim_s"] or float("nan")
    lines = [
        f"machine: {res['machine']['platform']}, {res['machine']['cpus']} CPUs, "
        f"jax {res['machine']['jax']}, load average at start {res['machine']['loadavg_start']}",
        f"case: the paper's run, N speeds over 12..20 m/s, {res['n_save']} samples per run",
        "guide-force error vs Dopri8 rtol 1e-13 [N] at 12 / 20 m/s:",
    ]
    for k, v in res["strategies"].items():
        e = v.get("guide_force_error_N") or {}
        lines.append(f"  {k:<42} {_f(e.get('12.0'), '.2e'):>9} {_f(e.get('20.0'), '.2e'):>9}"
                     f"   {_f(v.get('per_sim_ms'), '.0f')} ms/run (N=16)")
    for m in ("LSODA", "RK45"):
        r = sc[m]
        last = r["ladder"][-1]
        lines.append(f"scipy {m} (NumPy port, Python loop): rtol {r['chosen_rtol']} "
                     f"(error {last['error_N']:.2e} N at 20 m/s), {_f(r['per_sim_s'], '.1f')} "
                     f"s/run, mean of {len(r['timed'])} timed run(s), extrapolated to N")
    lines += [
        "",
        f"{'N':>5} {'compile s':>10} {'1st-call s':>10} {'run s':>9} {'ms/run':>8} "
        f"{'x LSODA':>8} {'x RK45':>8} {'floor ms/run':>12} {'/floor':>7} {'/scan':>7} "
        f"{'steps':>7} {'maxrss MB':>9} {'cores-as-devices ms/run':>24}",
    ]
    for n, r in res["rk4"].items():
        fl = res["floor"][n]
        cd = res["rk4_cores_as_devices"][n]
        lines.append(
            f"{n:>5} {r['compile_s']:>10.1f} {r['first_call_s']:>10.1f} {r['run_s']:>9.2f} "
            f"{r['per_sim_ms']:>8.1f} {_f(1e3 * lsoda / r['per_sim_ms'], '8.0f')} "
            f"{_f(1e3 * rk45 / r['per_sim_ms'], '8.0f')} {fl['per_sim_ms']:>12.3f} "
            f"{r['per_sim_ms'] / fl['per_sim_ms']:>7.0f} "
            f"{r['per_sim_ms'] / fl['scan_per_sim_ms']:>7.0f} {r['rk4_steps']:>7} "
            f"{r['maxrss_mb']:>9.0f} {_f(cd.get('per_sim_ms'), '24.1f')}")
    one = res["rk4_one_core"]
    lines.append(f"one core (taskset -c 0), N={one['n']}: {one['per_sim_ms']:.1f} ms/run")
    lines.append("adaptive (Tsit5 rtol 1e-8, diffrax, vmapped): " + ", ".join(
        f"N={n}: {r['per_sim_ms']:.0f} ms/run" for n, r in res["adaptive"].items()))
    return "\n".join(lines)


if __name__ == "__main__":
    main()
