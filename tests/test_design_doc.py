"""docs/design.md against the code: its import rules are the layering test's, the paths and
modules it names exist, and its table of ratslam2/core/ names every module there."""

from __future__ import annotations

import importlib
import re

import pytest

from tests.test_layering import NO_PLOTTING, PACKAGES, ROOT, RULES

DESIGN = (ROOT / "docs" / "design.md").read_text()

def _rules_table() -> dict[str, tuple[str, str]]:
    block = DESIGN.split("<!-- import-rules -->", 1)[1].split("<!-- /import-rules -->", 1)[0]
    rows = {}
    for line in block.strip().splitlines()[2:]:
        layer, project, third = (c.strip() for c in line.strip().strip("|").split("|"))
        rows[re.match(r"`([\w.]+)`", layer).group(1)] = (project, third)
    return rows


def test_the_import_rules_stated_are_the_ones_the_layering_test_checks():
    rows = _rules_table()
    assert set(rows) == set(RULES) | {"analysis"}
    assert rows["analysis"] == ("everything", "any")
    for layer, (project, third) in RULES.items():
        stated_project, stated_third = rows[layer]
        assert set(re.findall(r"`([\w.]+)`", stated_project)) == set(project), layer
        if third is None:
            assert stated_third == "any but " + ", ".join(NO_PLOTTING), layer
        else:
            assert {t.strip() for t in stated_third.split(",")} == set(third), layer


def test_the_rules_table_is_read():
    assert _rules_table()["ratslam2.core"] == ("`ratslam2.core`", "numpy, scipy")


def _named_paths() -> set[str]:
    tops = "|".join(PACKAGES + ("docs", "tests"))
    return set(re.findall(rf"`((?:{tops})/[\w/.-]*\.(?:py|toml|csv|md))`", DESIGN))


def test_every_path_it_names_exists():
    paths = {p for p in _named_paths() if "NAME" not in p}  # NAME: a template ("baselines/NAME.py")
    assert len(paths) > 20
    missing = sorted(p for p in paths if not (ROOT / p).exists())
    assert not missing, missing


def _resolves(dotted: str) -> bool:
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        name = ".".join(parts[:cut])
        base = ROOT.joinpath(*parts[:cut])
        if base.with_suffix(".py").exists() or (base / "__init__.py").exists():
            obj = importlib.import_module(name)
            for attr in parts[cut:]:
                if not hasattr(obj, attr):
                    return False
                obj = getattr(obj, attr)
            return True
    return False


def test_every_dotted_name_it_names_resolves():
    tops = "|".join(PACKAGES)
    names = set(re.findall(rf"`((?:{tops})(?:\.\w+)+)(?:\(\))?`", DESIGN))
    assert "analysis.evaluate.scoring.score_run" in names
    bad = sorted(n for n in names if not _resolves(n))
    assert not bad, bad


@pytest.mark.parametrize("dotted, ok", [("ratslam2.core.se2.compose", True), ("ratslam2.core.se2.nope", False),
                                        ("ratslam2.core.nomodule", False)])
def test_the_resolver_tells_a_name_from_a_missing_one(dotted, ok):
    assert _resolves(dotted) is ok


def test_the_core_table_names_every_core_module():
    section = DESIGN.split("What sits where in `ratslam2/core/`:", 1)[1].split("\n\n", 2)[1]
    named = set(re.findall(r"^\| `(\w+)\.py` \|", section, flags=re.M))
    modules = {p.stem for p in (ROOT / "ratslam2" / "core").glob("*.py") if p.stem != "__init__"}
    assert named == modules
