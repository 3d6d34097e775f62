"""The one-way import layering of DESIGN.md: robocup_env <- estimators <- agents <- benchmarks.

Read from the source with ``ast`` (every ``import``, at module level or inside a
function), so an import hidden in a function body counts too.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ORDER = ("robocup_env", "estimators", "agents", "benchmarks")
#: third-party packages each package may import (DESIGN.md's table; the estimator wrappers
#: are PettingZoo wrappers, so estimators also use pettingzoo's and gymnasium's types)
THIRD_PARTY = {
    "robocup_env": {"numpy", "numba", "pymunk", "gymnasium", "pettingzoo", "pygame"},
    "estimators": {"numpy", "numba", "scipy", "filterpy", "gymnasium", "pettingzoo"},
}


def _imports(package: str) -> dict[str, set[str]]:
    """Top-level names of absolute imports -> the files that import them."""
    found: dict[str, set[str]] = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                found.setdefault(name.split(".")[0], set()).add(path.relative_to(ROOT).as_posix())
    return found


@pytest.mark.parametrize("package", ORDER)
def test_no_package_imports_a_later_layer(package):
    later = set(ORDER[ORDER.index(package) + 1:])
    imports = _imports(package)
    wrong = {name: sorted(files) for name, files in imports.items() if name in later}
    assert not wrong, f"{package} imports a later layer: {wrong}"


@pytest.mark.parametrize("package", sorted(THIRD_PARTY))
def test_core_packages_import_only_what_design_admits(package):
    allowed = THIRD_PARTY[package] | set(ORDER[:ORDER.index(package) + 1]) | set(sys.stdlib_module_names)
    imports = _imports(package)
    extra = {name: sorted(files) for name, files in imports.items() if name not in allowed}
    assert not extra, f"{package} imports packages DESIGN.md does not admit: {extra}"


def test_importing_the_env_loads_no_renderer_and_no_later_layer():
    """pygame is imported lazily (inside ``render()``), and the env pulls in nothing above it."""
    code = ("import sys, robocup_env; robocup_env.parallel_env().reset(seed=0); "
            "print(sorted(m for m in ('pygame', 'estimators', 'agents', 'benchmarks', 'matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr
