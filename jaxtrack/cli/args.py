"""Checks shared by the sub-commands, run before any work starts.

Every error is a ``ValueError`` whose message starts with the option (and the file, for file
options), the value and its unit; ``jaxtrack/cli/__init__.py`` prints it and exits with status 2.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")


def load(option: str, loader: Callable[[Path], T], path: Path) -> T:
    """Read a file with ``loader``; any error names the option and the file."""
    try:
        return loader(path)
    except FileNotFoundError:
        raise ValueError(f"{option} {path}: no such file") from None
    except IsADirectoryError:
        raise ValueError(f"{option} {path}: is a directory, not a file") from None
    except OSError as e:
        raise ValueError(f"{option} {path}: cannot read it ({e.strerror or e})") from None
    except ValueError as e:  # includes tomllib.TOMLDecodeError
        msg = str(e)
        named = msg.startswith(str(path))  # the library's message may name the file already
        raise ValueError(f"{option} {msg}" if named else f"{option} {path}: {msg}") from None


def _value(x: float) -> str:
    return f"{x!r}" if isinstance(x, float) else str(x)


def positive(option: str, value: float, unit: str, what: str = "") -> float:
    """``value`` if it is finite and > 0 (``what``: what the value is, for the message)."""
    if not (math.isfinite(value) and value > 0):
        unit = f" {unit}" if unit else ""
        raise ValueError(f"{option} {_value(value)}{unit}: {what + ' ' if what else ''}must be "
                         "positive and finite")
    return value


def fraction(option: str, value: float) -> float:
    """A relative tolerance: strictly between 0 and 1."""
    if not (math.isfinite(value) and 0 < value < 1):
        raise ValueError(f"{option} {_value(value)}: a relative tolerance must lie in (0, 1) "
                         "(dimensionless; e.g. 1e-8)")
    return value


def at_least(option: str, value: int, low: int, what: str) -> int:
    """An integer count ``>= low``."""
    if value < low:
        raise ValueError(f"{option} {value}: {what} must be >= {low}")
    return value


def report_paths(option: str, path: Path) -> tuple[Path, Path]:
    """A Markdown report path and its JSON twin (same name, ``.json``), which must differ."""
    if path.suffix.lower() == ".json":
        raise ValueError(f"{option} {path}: the report is Markdown and its JSON twin is written "
                         f"beside it as {path.with_suffix('.json').name}; give a .md path "
                         f"(e.g. {path.with_suffix('.md')})")
    if path.exists() and path.is_dir():
        raise ValueError(f"{option} {path}: is a directory; give the report's file name")
    if not path.name:
        raise ValueError(f"{option} {path!s}: give the report's file name")
    return path, path.with_suffix(".json")


def out_file(option: str, path: Path) -> Path:
    """A single output file: not a directory, and its directory creatable."""
    if path.exists() and path.is_dir():
        raise ValueError(f"{option} {path}: is a directory; give a file name")
    p = path.parent
    while not p.exists() and p.parent != p:
        p = p.parent
    if p.exists() and not p.is_dir():
        raise ValueError(f"{option} {path}: cannot create its directory: {p} is a file")
    return path
