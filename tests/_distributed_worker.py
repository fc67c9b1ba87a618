"""One process of the two-process sweep of tests/test_distributed.py (not a test module).

    python tests/_distributed_worker.py PROCESS_ID NUM_PROCESSES PORT OUT.npz

Joins the cluster with ``jax.distributed.initialize`` (coordinator on 127.0.0.1:PORT, hosted
by process 0), checks that it sees one local CPU device of NUM_PROCESSES, runs :func:`run`
(the same call the test makes in one process for the reference) and writes the gathered
summary, the failed mask and a few facts about the run to OUT.npz.

What each process computes: ``jaxtrack.sweep`` builds a ``Mesh`` over ``jax.devices()``, which
after ``initialize`` holds one CPU device per process, and shards the chunk's members over its
``"batch"`` axis. With SPEEDS (4 members, one chunk) process i's device integrates members
2i and 2i + 1 and no others; the sweep then gathers the shards
(``multihost_utils.process_allgather``), so every process returns the whole grid.
"""

from __future__ import annotations

import sys

SPEEDS = [14.0, 16.0, 18.0, 20.0]
N_SAVE = 61  # samples per run (the track is 60 m long: ~0.05 s between samples)


def short_track():
    """10 m straight, 20 m transition, 30 m arc (the short track of tests/test_sweep.py)."""
    import jaxtrack as jt

    return jt.Track.from_segments([jt.Straight(10.0), jt.Transition(20.0),
                                   jt.Arc(30.0, 720.0, 0.09)], name="short")


def run():
    """The sweep under test, identical in the reference and in every process of the cluster
    (only the public API: positional vehicle and track, ``speeds``, ``n_save``)."""
    import jaxtrack as jt

    return jt.sweep(None, short_track(), speeds=SPEEDS, n_save=N_SAVE)


def main(argv: list[str]) -> int:
    process_id, num_processes, port, out = int(argv[0]), int(argv[1]), int(argv[2]), argv[3]

    import jax

    jax.distributed.initialize(coordinator_address=f"127.0.0.1:{port}",
                               coordinator_bind_address=f"127.0.0.1:{port}",
                               num_processes=num_processes, process_id=process_id,
                               initialization_timeout=60)
    # Only now jaxtrack (it switches float64 on) and the first computation.
    import numpy as np
    from jax.experimental import multihost_utils

    import jaxtrack  # noqa: F401

    assert jax.process_index() == process_id and jax.process_count() == num_processes
    assert len(jax.local_devices()) == 1, jax.local_devices()
    assert len(jax.devices()) == num_processes, jax.devices()
    # Cross-process collectives work before the sweep relies on them (a clearer failure).
    ids = multihost_utils.process_allgather(np.array([process_id]))
    assert np.asarray(ids).ravel().tolist() == list(range(num_processes)), ids

    res = run()
    info = getattr(res, "info", {}) or {}
    np.savez(out, failed=np.asarray(res.failed),
             n_devices=len(info.get("devices", [])), n_processes=info.get("n_processes", -1),
             **{f"summary/{k}": np.asarray(v) for k, v in res.summary.items()})
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
