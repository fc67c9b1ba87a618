"""Execute the notebooks from their jupytext text twins and record how long each takes.

    python notebooks/run_all.py              # quick mode (JAXTRACK_NB_QUICK=1, what CI runs)
    python notebooks/run_all.py --full       # the full problem sizes
    python notebooks/run_all.py 01 05        # only the notebooks whose names start so
    python notebooks/run_all.py --executed /tmp/out   # also keep the executed notebooks
    python notebooks/run_all.py --timings    # also record the times in notebooks/timings.json

Each ``NN_name.py`` (py:percent) is read with jupytext and executed top to bottom on a fresh
``python3`` kernel of this interpreter, with ``notebooks/`` as the working directory (figures
go to ``notebooks/figures/``, which git ignores). The wall time of each notebook is printed;
only with ``--timings [FILE]`` is it merged into ``FILE`` (default: the tracked
``notebooks/timings.json``) under the mode's key. ``tests/test_notebooks.py`` uses the same
functions.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
NOTEBOOKS = sorted(HERE.glob("[0-9][0-9]_*.py"))
KERNEL = "python3"


def ensure_kernel() -> None:
    """Install this interpreter's ``python3`` kernelspec into its prefix if none is found.

    jupyter_client replaces a spec's ``python`` argv[0] by ``sys.executable``, so the spec found
    runs this interpreter (the one with jaxtrack installed).
    """
    from jupyter_client.kernelspec import KernelSpecManager, find_kernel_specs

    if KERNEL not in find_kernel_specs():
        subprocess.run([sys.executable, "-m", "ipykernel", "install", "--sys-prefix"],
                       check=True)
    spec = KernelSpecManager().get_kernel_spec(KERNEL)
    exe = spec.argv[0]
    major, minor = sys.version_info[:2]
    generic = {"python", f"python{major}", f"python{major}.{minor}"}
    if exe not in generic and Path(exe).resolve() != Path(sys.executable).resolve():
        raise RuntimeError(f"the {KERNEL!r} kernelspec in {spec.resource_dir} runs {exe}, not "
                           f"this interpreter ({sys.executable}); remove it or run "
                           f"`{sys.executable} -m ipykernel install --sys-prefix`")


def read(path: Path):
    """The notebook of a py:percent twin, set to run on the ``python3`` kernel."""
    import jupytext

    nb = jupytext.read(path)
    nb.metadata["kernelspec"] = {"name": KERNEL, "display_name": "Python 3",
                                 "language": "python"}
    return nb


def cell_sources(nb) -> list[tuple[str, str]]:
    """``(cell_type, source)`` of every cell, for comparing a twin with its .ipynb."""
    return [(c.cell_type, c.source.strip()) for c in nb.cells]


@contextlib.contextmanager
def _environ(**values: str):
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def execute(path: Path, quick: bool = True, timeout: int = 1200):
    """Run one notebook on a fresh kernel; return ``(seconds, executed notebook)``.

    Raises ``nbclient.exceptions.CellExecutionError`` (with the cell and traceback) on an error.
    ``timeout`` is per cell [s].
    """
    from nbclient import NotebookClient

    nb = read(path)
    client = NotebookClient(nb, timeout=timeout, kernel_name=KERNEL,
                            resources={"metadata": {"path": str(path.parent)}})
    # The kernel inherits this environment: the quick/full switch of every notebook.
    with _environ(JAXTRACK_NB_QUICK="1" if quick else "0"):
        t0 = time.perf_counter()
        client.execute()
        elapsed = time.perf_counter() - t0
    return elapsed, nb


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("only", nargs="*", help="name prefixes of the notebooks to run")
    ap.add_argument("--full", action="store_true", help="full problem sizes (default: quick)")
    ap.add_argument("--timings", type=Path, nargs="?", const=HERE / "timings.json",
                    default=None, metavar="FILE",
                    help="merge the wall times into FILE (default FILE: notebooks/timings.json"
                         "); without --timings nothing is written")
    ap.add_argument("--executed", type=Path, default=None,
                    help="also write the executed notebooks (with outputs) to this directory")
    args = ap.parse_args(argv)
    mode = "full" if args.full else "quick"
    paths = [p for p in NOTEBOOKS if not args.only or any(p.name.startswith(o)
                                                            for o in args.only)]
    ensure_kernel()
    timings = (json.loads(args.timings.read_text())
               if args.timings is not None and args.timings.exists() else {})
    record = timings.setdefault(mode, {})
    failed = []
    for p in paths:
        print(f"[{mode}] {p.name} ...", flush=True)
        try:
            elapsed, nb = execute(p, quick=not args.full)
        except Exception as e:  # report every notebook, then fail
            failed.append(p.name)
            print(f"[{mode}] {p.name} FAILED:\n{e}", flush=True)
            record[p.stem] = None
            continue
        record[p.stem] = round(elapsed, 1)
        if args.executed is not None:
            import nbformat

            args.executed.mkdir(parents=True, exist_ok=True)
            nbformat.write(nb, args.executed / f"{p.stem}.ipynb")
        print(f"[{mode}] {p.name}: {elapsed:.1f} s", flush=True)
    total = sum(record[p.stem] or 0.0 for p in paths)
    print(f"[{mode}] total {total:.1f} s for {len(paths)} notebooks on {os.cpu_count()} cores")
    if args.timings is not None:
        from jaxtrack.io import write_text  # atomic: temporary file renamed into place

        timings["cores"] = os.cpu_count()
        write_text(args.timings, json.dumps(timings, indent=2, sort_keys=True) + "\n")
        print(f"[{mode}] wrote {args.timings}")
    if failed:
        print(f"[{mode}] failed: {', '.join(failed)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
