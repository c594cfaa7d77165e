"""The one home of the run-seed split: which random stream each part of a run draws from.

A run seed ``s`` is split by ``numpy.random.SeedSequence(s).spawn(3)`` into three independent
children: 0 builds the world (clutter, random tours), 1 drives the sensors' noise, 2 seeds the
estimator. Recording and replaying the same ``(spec, s)`` therefore reproduces every draw, and
changing an estimator never changes the episode it is scored on (``docs/design.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["RunSeeds", "split_run_seed"]


@dataclass(frozen=True)
class RunSeeds:
    """The three independent seed sequences of one run."""

    world: np.random.SeedSequence
    sensors: np.random.SeedSequence
    estimator: np.random.SeedSequence


def split_run_seed(seed: int) -> RunSeeds:
    """Split a run seed (an int >= 0) into its world, sensor and estimator seed sequences."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"run seed must be an integer >= 0, got {seed!r}")
    world, sensors, estimator = np.random.SeedSequence(int(seed)).spawn(3)
    return RunSeeds(world, sensors, estimator)
