"""JAX's persistent compilation cache for the command line.

A ``jaxtrack`` command compiles its rollouts with XLA on first use, seconds per rollout; the
cache keeps XLA's compiled code on disk, so the next process that runs the same rollout (same
shapes, solver settings, jax version) loads it instead of compiling. Only the command line
turns it on (the library never changes it: a program that imports jaxtrack keeps its own JAX
configuration).

Where: ``$JAXTRACK_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/jaxtrack``, else
``~/.cache/jaxtrack``. Off: ``--no-cache`` on any command, or ``JAXTRACK_NO_CACHE=1``. The
cache is safe to delete at any time. What it does not keep is the tracing of the Python
functions (diffrax and equinox), which every process still pays.

Measured on the 2-core development machine under load (about 12): a second
``jaxtrack simulate --no-plots`` process takes 16 s with the cache against 47 s without; of
its 7 s in ``simulate``, tracing the rollout takes 3.3 s and lowering it 1.2 s. Ahead-of-time
export (``jax.export``) could skip those two, about a quarter of the process, but the
rollout's inputs and outputs are equinox modules that ``jax.export`` cannot serialise without
registering each of them, and rebuilding the output structure would need a trace; not done.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

ENV_DIR = "JAXTRACK_CACHE_DIR"
ENV_OFF = "JAXTRACK_NO_CACHE"
# Keep every compilation: besides the rollout (seconds), the dozen small ones of a command add
# up to about a second that the cache saves too (0.9 s under load, with jax.monitoring).
MIN_COMPILE_TIME_S = 0.0


def cache_dir(environ: Mapping[str, str], no_cache: bool = False) -> Path | None:
    """The cache directory for this environment, or None when the cache is turned off."""
    if no_cache or environ.get(ENV_OFF, "").strip().lower() not in ("", "0", "false", "no"):
        return None
    if environ.get(ENV_DIR):
        return Path(environ[ENV_DIR]).expanduser()
    base = environ.get("XDG_CACHE_HOME") or str(Path("~/.cache").expanduser())
    return Path(base).expanduser() / "jaxtrack"


def enable(path: Path | None) -> None:
    """Point JAX's persistent compilation cache at ``path`` (None: leave it off)."""
    if path is None:
        return
    import jax

    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_TIME_S)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
