"""The package's layers: model < numerics < studies (and io) < plots, cli; tuning on the public API.

A lower layer never imports a higher one, and no module imports another module's private name
(a leading underscore): what a client needs is public where it lives.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = {"model": 0, "numerics": 1, "studies": 2, "io": 2, "plots": 3, "cli": 4}


def _layer(module: str) -> int | None:
    parts = module.split(".")
    if parts[0] != "jaxtrack" or len(parts) < 2:
        return None
    return LAYERS.get(parts[1])


def _imports(path: Path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module, [a.name for a in node.names], node.lineno
        elif isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, [], node.lineno


def _modules():
    pkg = ROOT / "jaxtrack"
    return sorted(p for p in pkg.rglob("*.py") if p.parent != pkg or p.name != "__init__.py")


@pytest.mark.skipif(not (ROOT / "jaxtrack" / "model").is_dir(), reason="flat layout")
def test_no_lower_layer_imports_a_higher_one():
    bad = []
    for path in _modules():
        rel = path.relative_to(ROOT).with_suffix("")
        own = _layer(".".join(rel.parts))
        if own is None:
            continue
        for mod, _, line in _imports(path):
            other = _layer(mod)
            if other is not None and other > own:
                bad.append(f"{rel}:{line} imports {mod}")
    assert not bad, "\n".join(bad)


def test_no_private_name_of_another_module_is_imported():
    bad = []
    paths = _modules() + sorted((ROOT / "tuning").glob("*.py"))
    for path in paths:
        for mod, names, line in _imports(path):
            if not mod.startswith(("jaxtrack", "tuning")):
                continue
            private = [n for n in names if n.startswith("_") and not n.startswith("__")]
            if private or any(p.startswith("_") for p in mod.split(".")[1:]):
                bad.append(f"{path.relative_to(ROOT)}:{line} from {mod} import {names}")
    assert not bad, "\n".join(bad)


def test_tuning_uses_only_the_public_api_and_no_diffrax():
    for path in sorted((ROOT / "tuning").glob("*.py")):
        for mod, _, line in _imports(path):
            assert mod != "diffrax" and not mod.startswith("diffrax."), f"{path.name}:{line}"
            assert not mod.startswith("jaxtrack.") or mod.split(".")[1] in (
                "numerics", "studies"), f"{path.name}:{line} imports {mod}"


def test_only_the_rollout_calls_diffeqsolve():
    callers = [p.relative_to(ROOT).as_posix() for p in list((ROOT / "jaxtrack").rglob("*.py"))
               + list((ROOT / "tuning").glob("*.py")) if "diffeqsolve(" in p.read_text()]
    assert callers == ["jaxtrack/numerics/rollout.py"], callers
