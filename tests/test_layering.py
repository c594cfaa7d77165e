"""The layering of docs/design.md, checked on every module by its source (ast) and by importing it.

``ratslam2.core`` imports nothing of the project but itself; ``ratslam2.model`` only the core;
``baselines`` and ``scenarios`` only ``ratslam2.core`` of ``ratslam2``, never ``analysis`` and
never each other; none of these imports pandas or matplotlib, and the core and the model import
no third-party package but numpy and scipy. No import circle joins project modules.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("ratslam2", "baselines", "scenarios", "analysis")

#: Per layer (a module prefix): the project prefixes it may import, and the third-party packages it
#: may import (None: any but FORBIDDEN_EVERYWHERE_BELOW_ANALYSIS). The most specific prefix wins.
#: docs/design.md states the same table (tests/test_design_doc.py compares them).
RULES: dict[str, tuple[tuple[str, ...], tuple[str, ...] | None]] = {
    "ratslam2.core": (("ratslam2.core",), ("numpy", "scipy")),
    "ratslam2.model": (("ratslam2.core", "ratslam2.model"), ("numpy", "scipy")),
    "ratslam2": (("ratslam2.core",), ("numpy", "scipy")),  # the package's __init__: re-exports
    "baselines": (("ratslam2.core", "baselines"), None),
    "scenarios": (("ratslam2.core", "scenarios"), None),
}
#: Never imported by ratslam2, baselines or scenarios (analysis alone draws and tabulates).
NO_PLOTTING = ("pandas", "matplotlib")

#: The packages in which no module is on an import circle: every one.
CIRCLE_FREE = PACKAGES


def module_name(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def project_modules(root: Path = ROOT) -> dict[str, Path]:
    """Every module of the four packages, by dotted name."""
    return {module_name(p, root): p for pkg in PACKAGES for p in sorted((root / pkg).rglob("*.py"))}


def imported_names(name: str, source: str, is_package: bool = False) -> set[str]:
    """Every dotted name the source imports (at module level, in a function or under
    ``TYPE_CHECKING`` alike); ``from a import b`` gives ``a`` and ``a.b``."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_package else name.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.add(mod)
            out.update(f"{mod}.{a.name}" for a in node.names if a.name != "*")
    return out


def _under(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def layer_of(name: str) -> str | None:
    """The most specific prefix of RULES that ``name`` is under."""
    hits = [p for p in RULES if _under(name, p)]
    return max(hits, key=len) if hits else None


def violations(name: str, source: str, is_package: bool = False) -> list[str]:
    """What the module ``name`` with ``source`` imports against RULES, as ``"name imports X"``."""
    layer = layer_of(name)
    if layer is None:
        return []
    allowed_project, allowed_third = RULES[layer]
    found = []
    for imp in sorted(imported_names(name, source, is_package)):
        top = imp.split(".")[0]
        if top in PACKAGES:
            # "import ratslam2" / "from ratslam2 import X" load only the package's re-exports
            ok = imp == "ratslam2" or any(_under(imp, p) for p in allowed_project) or (
                imp.startswith("ratslam2.") and imp.count(".") == 1 and imp.split(".")[1] in _REEXPORTED)
            if not ok:
                found.append(f"{name} imports {imp}")
        elif top in NO_PLOTTING:
            found.append(f"{name} imports {imp}")
        elif top in sys.stdlib_module_names or top == "__future__":
            continue
        elif allowed_third is not None and top not in allowed_third:
            found.append(f"{name} imports {imp}")
    return found


def _reexported() -> frozenset[str]:
    import ratslam2

    return frozenset(ratslam2.__all__)


_REEXPORTED = _reexported()


def test_every_module_keeps_its_layer_by_its_source():
    modules = project_modules()
    assert {"ratslam2.core.interface", "ratslam2.model.slam", "baselines.ratslam.estimator",
            "scenarios.record", "analysis.run.runner"} <= set(modules)  # the walk reaches subpackages
    found = [v for name, path in modules.items()
             for v in violations(name, path.read_text(), path.name == "__init__.py")]
    assert not found, "\n".join(found)


@pytest.mark.parametrize("name, line, expect", [
    ("ratslam2.core.newmod", "from ratslam2.model import slam", "ratslam2.core.newmod imports ratslam2.model"),
    ("ratslam2.core.newmod", "import pybullet", "imports pybullet"),
    ("ratslam2.core.newmod", "from . import interface\nfrom ..model.grid import Grid",
     "imports ratslam2.model.grid"),
    ("ratslam2.model.newmod", "import baselines.ekf", "imports baselines.ekf"),
    ("ratslam2.model.newmod", "from analysis.run import runner", "imports analysis.run"),
    ("baselines.newmod", "from ratslam2.model.senses import Senses", "imports ratslam2.model.senses"),
    ("baselines.newmod", "from scenarios.episode import Episode", "imports scenarios.episode"),
    ("baselines.newmod", "import pandas as pd", "imports pandas"),
    ("scenarios.newmod", "from baselines.noise import NoiseConfig", "imports baselines.noise"),
    ("scenarios.newmod", "def f():\n    import matplotlib.pyplot as plt\n", "imports matplotlib.pyplot"),
    ("scenarios.newmod", "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import analysis.api\n",
     "imports analysis.api"),
])
def test_a_module_that_breaks_a_rule_is_named(name, line, expect):
    assert any(expect in v for v in violations(name, line)), violations(name, line)


@pytest.mark.parametrize("name, line", [
    ("ratslam2.core.newmod", "import math\nimport numpy as np\nfrom scipy import linalg\nfrom . import se2"),
    ("ratslam2.model.newmod", "from ratslam2.core.interface import Step\nfrom .grid import x"),
    ("baselines.newmod", "import gtsam\nfrom ratslam2.core import se2\nfrom ratslam2 import Pose2"),
    ("scenarios.newmod", "import pybullet\nfrom ratslam2.core.setup import SensorSetup"),
    ("analysis.newmod", "import pandas\nfrom ratslam2.model.slam import RatSLAM2"),
])
def test_a_module_within_its_layer_passes(name, line):
    assert violations(name, line) == []


def test_a_temporary_module_is_caught_in_a_tree_of_its_own(tmp_path):
    """The walk over a tree finds a module added to it, in a nested subpackage."""
    bad = tmp_path / "baselines" / "deep" / "bad.py"
    bad.parent.mkdir(parents=True)
    bad.write_text("from ratslam2.model.slam import RatSLAM2\n")
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "scenarios" / "fine.py").write_text("from ratslam2.core import se2\n")
    found = [v for name, path in project_modules(tmp_path).items() for v in violations(name, path.read_text())]
    assert found and all(v.startswith("baselines.deep.bad imports ratslam2.model.slam") for v in found)


def _modules_after_import(stmt: str) -> set[str]:
    code = f"import sys; {stmt}; print('\\n'.join(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, cwd=ROOT)
    return set(out.stdout.split())


@pytest.mark.parametrize("layer, forbidden", [
    ("ratslam2.core", ("ratslam2.model", "baselines", "scenarios", "analysis", "pybullet", "gtsam", "filterpy")
     + NO_PLOTTING),
    ("ratslam2", ("baselines", "scenarios", "analysis", "pybullet", "gtsam", "filterpy") + NO_PLOTTING),
    ("baselines", ("ratslam2.model", "scenarios", "analysis") + NO_PLOTTING),
    ("scenarios", ("ratslam2.model", "baselines", "analysis") + NO_PLOTTING),
])
def test_importing_every_module_of_a_layer_loads_nothing_it_may_not(layer, forbidden):
    names = sorted(n for n in project_modules() if _under(n, layer))
    assert len(names) > 5
    loaded = _modules_after_import("; ".join(f"import {n}" for n in names))
    assert set(names) <= loaded
    hits = sorted(m for m in loaded if any(_under(m, f) for f in forbidden))
    assert not hits, hits


def import_graph(root: Path = ROOT) -> dict[str, set[str]]:
    """Edges between project modules: each module to the modules its source imports."""
    modules = project_modules(root)
    graph = {}
    for name, path in modules.items():
        names = imported_names(name, path.read_text(), path.name == "__init__.py")
        graph[name] = {n for n in names if n in modules and n != name}
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def test_circles_are_found():
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}) == [["a", "b", "c"]]
    assert circles({"a": {"b"}, "b": set()}) == []


def test_a_circle_through_a_type_checking_import_is_found(tmp_path):
    pkg = tmp_path / "ratslam2" / "core"
    pkg.mkdir(parents=True)
    (pkg / "one.py").write_text("from ratslam2.core.two import X\n")
    (pkg / "two.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                                "    from ratslam2.core.one import Y\nX = 1\n")
    assert circles(import_graph(tmp_path)) == [["ratslam2.core.one", "ratslam2.core.two"]]


def test_no_import_circle_touches_the_circle_free_packages():
    bad = [c for c in circles(import_graph()) if any(_under(m, p) for m in c for p in CIRCLE_FREE)]
    assert not bad, bad
