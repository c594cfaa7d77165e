"""``ratslam2 bench slam-profile`` attributes time by (module file, function) names: each name must
still exist, or its part silently reads zero."""

import ast
from pathlib import Path

import pytest

from analysis.benchmarks.slam_profile import PARTS

RATSLAM2 = Path(__file__).parents[2] / "ratslam2"


@pytest.mark.parametrize("part", list(PARTS))
def test_every_profiled_part_names_a_function_that_exists(part):
    for filename, function in PARTS[part]:
        found = sorted(RATSLAM2.rglob(filename))  # ratslam2/core/ or ratslam2/model/
        assert len(found) == 1, f"{part}: {len(found)} files named {filename} under ratslam2/"
        path = found[0]
        defined = {node.name for node in ast.walk(ast.parse(path.read_text()))
                   if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))}
        assert function in defined, f"{part}: ratslam2/{filename} defines no {function}"
