"""Status lines on stderr: one before every wait that can last more than a second.

``with status.step("simulate", "running the rollout"):`` prints
``jaxtrack simulate: running the rollout ...`` at once and ``... done in 9.8 s`` when the block
ends, so a user knows what the command is waiting for (compilation, above all). stdout keeps
only the results. Imports nothing but the standard library (``jaxtrack --help`` stays instant).
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Iterator


def say(command: str, text: str) -> None:
    """One status line ``jaxtrack <command>: <text>`` on stderr."""
    print(f"jaxtrack {command}: {text}", file=sys.stderr, flush=True)


@contextlib.contextmanager
def step(command: str, text: str) -> Iterator[None]:
    """Announce ``text ...`` now and its wall time when the block has finished."""
    say(command, f"{text} ...")
    t0 = time.perf_counter()
    yield
    say(command, f"  ... done in {time.perf_counter() - t0:.1f} s")
