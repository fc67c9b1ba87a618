"""Where the test suite's time goes: JAX's tracing and XLA's compilations, per program and file.

A pytest plugin (nothing is changed in the tests):

    PYTHONPATH=benchmarks .venv/bin/python -m pytest -p compile_profile
    python benchmarks/compile_profile.py      # summarises the last run's records

Each pytest process (each xdist worker) records every ``jax.monitoring`` duration event of
tracing (``jaxpr_trace_duration``) and XLA compilation (``backend_compile_duration``) with
the program's name and the running test, and writes them to
``benchmarks/results/compile_profile_<worker>.json`` at the end. The summary adds them up
per program (count, tracing and compile seconds) and per test file, and counts the small
compilations (under ``SMALL`` s: eager operations of new shapes). Only the pytest processes
themselves are seen, not the subprocesses some tests start.
"""

from __future__ import annotations

import collections
import glob
import json
import os
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
SMALL = 0.25  # [s]
EVENTS = ("jaxpr_trace_duration", "backend_compile_duration")
_state = {"test": "collection"}
_rows: list = []


def _listener(name, duration, **kw):
    event = name.rsplit("/", 1)[-1]
    if event in EVENTS:
        _rows.append((_state["test"], event, kw.get("fun_name", "?"), float(duration)))


def pytest_configure(config):
    from jax import monitoring

    monitoring.register_event_duration_secs_listener(_listener)


def pytest_runtest_logstart(nodeid, location):
    _state["test"] = nodeid


def pytest_sessionfinish(session):
    if not _rows:
        return
    worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"compile_profile_{worker}.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(_rows))
    tmp.replace(path)


def summary() -> None:
    rows = []
    for f in glob.glob(str(RESULTS / "compile_profile_*.json")):
        rows += json.loads(Path(f).read_text())
    prog = collections.defaultdict(lambda: [0, 0.0, 0.0])
    files = collections.defaultdict(float)
    small = [0, 0.0]
    for test, event, fun, d in rows:
        if event == "backend_compile_duration" and d < SMALL:
            small[0] += 1
            small[1] += d
            continue
        key = fun.removeprefix("jit(").removesuffix(")")
        if event == "backend_compile_duration":
            prog[key][0] += 1
            prog[key][2] += d
        else:
            prog[key][1] += d
        files[test.split("::")[0]] += d
    print(f"{'program':40s} {'compiles':>8s} {'trace s':>8s} {'compile s':>9s}")
    for k, (n, tr, co) in sorted(prog.items(), key=lambda kv: -(kv[1][1] + kv[1][2]))[:25]:
        if tr + co >= 0.5:
            print(f"{k[:40]:40s} {n:8d} {tr:8.1f} {co:9.1f}")
    print(f"compilations under {SMALL} s: {small[0]}, {small[1]:.1f} s")
    print("tracing + compiling (those above) per test file, s:")
    for k, v in sorted(files.items(), key=lambda kv: -kv[1])[:15]:
        print(f"  {k:40s} {v:6.1f}")


if __name__ == "__main__":
    summary()
