"""The notebooks run top to bottom, and each committed .ipynb matches its jupytext text twin.

Executing them is slow (a fresh kernel and JAX compilations per notebook): those tests carry
the ``slow`` marker and run in CI's ``pytest -m slow`` step, in quick mode
(``JAXTRACK_NB_QUICK=1``). The sync and public-API checks are fast and run by default.
"""

import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("notebooks_run_all", ROOT / "notebooks" /
                                               "run_all.py")
run_all = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = run_all
_spec.loader.exec_module(run_all)

NOTEBOOKS = run_all.NOTEBOOKS
IDS = [p.stem for p in NOTEBOOKS]


def test_notebooks_exist():
    assert len(NOTEBOOKS) >= 1, "no notebooks/NN_*.py twins found"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_ipynb_in_sync_with_text_twin(path):
    """The .ipynb has the same cells (type and source) as its py:percent twin."""
    import nbformat

    ipynb = path.with_suffix(".ipynb")
    assert ipynb.exists(), f"{ipynb.name} missing: run `jupytext --to ipynb {path.name}`"
    twin = run_all.cell_sources(run_all.read(path))
    paired = run_all.cell_sources(nbformat.read(ipynb, as_version=4))
    assert paired == twin, (f"{ipynb.name} is out of sync with {path.name}: regenerate it with "
                            f"`jupytext --to ipynb notebooks/{path.name}`")


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_notebook_uses_public_api_and_quick_switch(path):
    text = path.read_text()
    private = re.findall(r"(?:jaxtrack|tuning)\._\w+|from \.\w*_", text)
    assert not private, f"{path.name} uses private modules: {private}"
    assert 'os.environ.get("JAXTRACK_NB_QUICK", "0")' in text, (
        f"{path.name} has no JAXTRACK_NB_QUICK switch")


@pytest.fixture(scope="session")
def kernel():
    run_all.ensure_kernel()
    return run_all.KERNEL


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_notebook_runs_in_quick_mode(path, kernel, record_property):
    """Executes the twin on a fresh kernel with JAXTRACK_NB_QUICK=1; any cell error fails."""
    elapsed, nb = run_all.execute(path, quick=True)
    record_property("seconds", round(elapsed, 1))
    print(f"{path.name}: {elapsed:.1f} s (quick mode)")
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors


def test_run_all_writes_timings_only_when_asked(tmp_path, monkeypatch, capsys):
    """``run_all.py`` leaves the tracked timings.json alone unless ``--timings`` is given
    (the notebooks' execution is replaced by a fixed time; nothing is run)."""
    import json

    monkeypatch.setattr(run_all, "ensure_kernel", lambda: None)
    monkeypatch.setattr(run_all, "execute", lambda path, quick=True: (1.5, None))
    monkeypatch.setattr(run_all, "HERE", tmp_path)  # where the default timings.json would go
    first = NOTEBOOKS[0].name[:2]
    before = (ROOT / "notebooks" / "timings.json").read_bytes()
    assert run_all.main([first]) == 0
    assert not list(tmp_path.iterdir())
    assert (ROOT / "notebooks" / "timings.json").read_bytes() == before
    assert run_all.main([first, "--timings"]) == 0  # the default file (here in tmp_path)
    assert [p.name for p in tmp_path.iterdir()] == ["timings.json"]
    out = tmp_path / "t.json"
    assert run_all.main([first, "--timings", str(out)]) == 0
    written = json.loads(out.read_text())
    assert written["quick"] == {NOTEBOOKS[0].stem: 1.5}
    assert written["cores"] >= 1
    capsys.readouterr()
