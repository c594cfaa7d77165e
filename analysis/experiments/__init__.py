"""The experiments that reproduce the report's figures, one module a family.

Each module defines ``EXPERIMENTS``, a tuple of :class:`Experiment`; ``ratslam2 experiment NAME``
finds them here. An experiment writes at least one CSV and one PNG figure into ``args.out`` and
returns their paths. Writes go through :func:`analysis.run.io.atomic_write` helpers so an interrupted
experiment leaves no half-written file.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Experiment", "ExperimentArgs", "all_experiments"]


@dataclass(frozen=True)
class ExperimentArgs:
    """What every experiment receives.

    ``runs`` None means the experiment's own default (the report's, e.g. 10 runs); ``quick``
    shrinks sizes for smoke tests; ``mnist`` is a folder of MNIST IDX files, if the user has one.
    """

    out: Path
    runs: int | None = None
    seed: int = 0
    quick: bool = False
    mnist: Path | None = None
    options: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Experiment:
    name: str
    summary: str
    run: Callable[[ExperimentArgs], list[Path]]
    #: The ``--set KEY=VALUE`` keys it reads; any other key is refused.
    options: frozenset[str] = frozenset()


def all_experiments() -> dict[str, Experiment]:
    """Every experiment defined in this package, by name."""
    found: dict[str, Experiment] = {}
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{__name__}.{info.name}")
        for exp in getattr(module, "EXPERIMENTS", ()):
            if exp.name in found:
                raise RuntimeError(f"experiment {exp.name!r} defined twice")
            found[exp.name] = exp
    return found
