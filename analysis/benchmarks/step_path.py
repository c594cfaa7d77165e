"""How far one step of RatSLAM 2.0 reaches: the project modules and functions it passes through.

Each loop's preset (the map loop's ``ratslam2``, the grid loop's ``ratslam2:report``) replays seed
0 of ``square-loop`` (``seed-kidnap`` in quick mode); over steps 100-299 (10-35 quick) a profile
hook (:func:`sys.setprofile`) records every Python function of the project (``ratslam2``,
``baselines``, ``scenarios``, ``analysis``) called inside ``step``, and the rows give the median
and largest number of distinct modules and functions per step. A measure of how many places a
reader must visit to follow a step, not of speed.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from analysis.benchmarks import Benchmark, BenchResult

__all__ = ["BENCHMARKS", "reach", "run"]

_ROOT = Path(__file__).resolve().parents[2]
_PACKAGES = ("ratslam2", "baselines", "scenarios", "analysis")


def _project_module(filename: str) -> str | None:
    """The dotted module of a project source file, or None for any other file."""
    try:
        rel = Path(filename).resolve().relative_to(_ROOT)
    except ValueError:
        return None
    if rel.parts[0] not in _PACKAGES or rel.suffix != ".py":
        return None
    parts = rel.with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def reach(estimator, steps) -> list[set[tuple[str, str]]]:
    """The project functions each call of ``estimator.step`` passes through.

    Returns one set per step in ``steps``, of ``(module, qualified function name)`` pairs.
    """
    seen: set[tuple[str, str]] = set()
    names: dict[str, str | None] = {}

    def hook(frame, event, _arg):
        if event == "call":
            code = frame.f_code
            if code.co_filename not in names:
                names[code.co_filename] = _project_module(code.co_filename)
            module = names[code.co_filename]
            if module is not None:
                seen.add((module, code.co_qualname))

    out = []
    for step in steps:
        seen = set()
        sys.setprofile(hook)
        try:
            estimator.step(step)
        finally:
            sys.setprofile(None)
        out.append(seen)
    return out


def run(quick: bool) -> list[BenchResult]:
    from analysis.run.estimators import parse_estimator
    from analysis.run.runner import load_episode
    from ratslam2.core.seeds import split_run_seed

    scenario, first, last = ("seed-kidnap", 10, 36) if quick else ("square-loop", 100, 300)
    episode = load_episode(scenario, 0)
    last = min(last, len(episode))
    rows = []
    for name, loop in (("ratslam2", "map loop"), ("ratslam2:report", "grid loop")):
        est = parse_estimator(name).build()
        est.reset(episode.initial_pose, split_run_seed(0).estimator, episode.setup)
        for i in range(first):
            est.step(episode.step(i))
        passed = reach(est, [episode.step(i) for i in range(first, last)])
        modules = np.array([len({m for m, _ in s}) for s in passed])
        functions = np.array([len(s) for s in passed])
        note = f"{name}, {scenario} steps {first}-{last - 1}"
        rows += [BenchResult("step-path", f"{loop}: modules per step (median / max)",
                             float(np.median(modules)), "modules", f"max {modules.max()}; {note}"),
                 BenchResult("step-path", f"{loop}: functions per step (median / max)",
                             float(np.median(functions)), "functions", f"max {functions.max()}; {note}")]
    return rows


BENCHMARKS = (
    Benchmark("step-path", "Project modules and functions one RatSLAM 2.0 step passes through", run),
)
