"""The README's two first-screen commands work on a fresh copy of the repository (slow).

The commands are read from README.md itself (the first fenced code blocks), so the test fails
when the README drifts from what works. They run in a temporary copy of the working tree (the
files git tracks or would track, without ignored build outputs or virtualenvs) with a real,
fresh virtualenv: no site packages from this interpreter.
"""

import os
import re
import shutil
import subprocess
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FENCE = re.compile(r"^```[a-z]*\n(.*?)^```", re.MULTILINE | re.DOTALL)


def readme_commands(text: str, n: int = 2) -> list[str]:
    """The first ``n`` command lines of the fenced code blocks of a README."""
    commands = []
    for block in FENCE.findall(text):
        for line in block.splitlines():
            line = line.strip()
            if line and not line.startswith("#"):
                commands.append(line)
    return commands[:n]


def test_readme_commands_are_the_documented_ones():
    install, test = readme_commands((ROOT / "README.md").read_text())
    assert "-m venv .venv" in install
    assert '.venv/bin/pip install -e ".[test]"' in install
    assert install.endswith(".venv/bin/jaxtrack simulate")
    assert test == ".venv/bin/python -m pytest"


def _copy_worktree(dest: Path) -> None:
    files = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"], cwd=ROOT,
        capture_output=True, check=True).stdout.decode().split("\0")
    for rel in filter(None, files):
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)


@pytest.mark.slow
def test_readme_commands_work_in_a_fresh_venv(tmp_path):
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("needs the git checkout to copy the working tree")
    install, test = readme_commands((ROOT / "README.md").read_text())
    python = install.split()[0]
    if shutil.which(python) is None:
        pytest.skip(f"{python} is not on PATH (the README says to use python3 then)")
    repo = tmp_path / "repo"
    _copy_worktree(repo)
    env = {k: v for k, v in os.environ.items()
           if k not in ("VIRTUAL_ENV", "PYTHONPATH", "PYTHONHOME")}
    for command, limit in ((install, 1800), (test, 1800)):
        t0 = time.perf_counter()
        r = subprocess.run(command, shell=True, cwd=repo, env=env, capture_output=True,
                           text=True, timeout=limit)
        print(f"{command}: exit {r.returncode} in {time.perf_counter() - t0:.0f} s")
        assert r.returncode == 0, f"{command}\n{r.stdout[-4000:]}\n{r.stderr[-4000:]}"
    assert (repo / "results/simulate/summary.json").is_file()
    assert (repo / "results/simulate/figure3.png").is_file()
    assert not (repo / ".venv/lib/python3.11/site-packages/jaxtrack").exists()  # editable
