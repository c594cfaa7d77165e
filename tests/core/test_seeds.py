"""The one run-seed split, given a seed sequence (one repetition of an experiment)."""

import numpy as np

from ratslam2.core.seeds import split_run_seed


def _draws(seeds):
    return [np.random.default_rng(s).random(3).tolist() for s in (seeds.world, seeds.sensors, seeds.estimator)]


def test_a_seed_sequence_splits_like_its_own_spawn_and_is_left_unchanged():
    child = np.random.SeedSequence(11).spawn(4)[2]
    want = [np.random.default_rng(c).random(3).tolist() for c in np.random.SeedSequence(11).spawn(4)[2].spawn(3)]
    assert _draws(split_run_seed(child)) == want
    assert child.n_children_spawned == 0
    assert _draws(split_run_seed(child)) == want  # a second split gives the same streams


def test_repetitions_and_streams_are_distinct():
    children = np.random.SeedSequence(11).spawn(2)
    a, b = (_draws(split_run_seed(c)) for c in children)
    assert a != b
    assert len({tuple(d) for d in a}) == 3
    assert _draws(split_run_seed(0)) != _draws(split_run_seed(children[0]))
