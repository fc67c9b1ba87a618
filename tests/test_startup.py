"""Start-up: the command line parses and prints its help without importing JAX, and the lazy
``jaxtrack/__init__.py`` still switches float64 on before the library creates any array.

Each check runs in a fresh interpreter (this process has JAX and float64 on already, from
tests/conftest.py), with this checkout first on the path.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("jax", "jaxlib", "numpy", "equinox", "diffrax", "matplotlib", "optax")


def _python(code: str) -> str:
    """Run ``code`` in a fresh interpreter (no x64 from the environment); its stdout."""
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                          cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_help_of_every_command_imports_no_jax():
    from jaxtrack.cli import COMMANDS

    out = _python(f"""
import contextlib, io, sys
from jaxtrack.cli import main
for argv in [["--help"]] + [[c, "--help"] for c in {COMMANDS!r}]:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        try:
            main(argv)
        except SystemExit as e:
            assert e.code == 0, (argv, e.code)
    assert "usage: jaxtrack" in buf.getvalue(), argv
print(sorted({{m.split(".")[0] for m in sys.modules}} & set({HEAVY!r})))
""")
    assert out.strip() == "[]", f"--help imported {out.strip()}"


def test_import_jaxtrack_is_light_and_the_api_loads_on_first_use():
    out = _python("""
import sys
import jaxtrack as jt
print("jax" in sys.modules)
assert "simulate" in dir(jt) and "VehicleParams" in jt.__all__
sim = jt.simulate
from jaxtrack.studies.simulate import simulate
assert sim is simulate and "simulate" in vars(jt)
from jaxtrack import plots, Track
assert plots.plot_track and Track is jt.Track
try:
    jt.no_such_name
except AttributeError as e:
    print(e)
""")
    lines = out.splitlines()
    assert lines[0] == "False"
    assert lines[1] == "module 'jaxtrack' has no attribute 'no_such_name'"


@pytest.mark.parametrize("first", [
    "import jaxtrack as jt; v = jt.VehicleParams.paper(); t = jt.Track.paper()",
    "from jaxtrack.model.params import VehicleParams; v = VehicleParams.paper();"
    "from jaxtrack.model.track import Track; t = Track.paper()",
    "import jax; import jaxtrack as jt; assert jax.numpy.ones(1).dtype == 'float64';"
    "v = jt.VehicleParams.paper(); t = jt.Track.paper()",
])
def test_float64_is_on_before_the_library_creates_an_array(first):
    """Whichever way the library is reached first, its parameters and track arrays (built at
    the first use) are float64, and so are the arrays created after it."""
    out = _python(first + """
import jax, jax.numpy as jnp
leaves = jax.tree_util.tree_leaves(v) + jax.tree_util.tree_leaves(t)
print(sorted({str(x.dtype) for x in leaves if hasattr(x, "dtype")}), jnp.ones(1).dtype)
""")
    assert out.split() == ["['float64']", "float64"], out
