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


def split_run_seed(seed: int | np.random.SeedSequence) -> RunSeeds:
    """Split a run seed into its world, sensor and estimator seed sequences.

    Parameters
    ----------
    seed : int or numpy.random.SeedSequence
        An integer >= 0, or a seed sequence (for instance one child of an experiment's seed,
        one per repetition). A seed sequence is split as a fresh copy of itself, so the result
        does not depend on what was spawned from it before, and it is left unchanged.
    """
    if isinstance(seed, np.random.SeedSequence):
        root = np.random.SeedSequence(seed.entropy, spawn_key=seed.spawn_key, pool_size=seed.pool_size)
    elif isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"run seed must be an integer >= 0 or a SeedSequence, got {seed!r}")
    else:
        root = np.random.SeedSequence(int(seed))
    world, sensors, estimator = root.spawn(3)
    return RunSeeds(world, sensors, estimator)
