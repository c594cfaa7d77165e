"""Place recognition: a revisit is found by its run of views, a different place is not, the
robot's wake is excluded, and the sideways shift gives the heading offset with its sign."""

import math

import numpy as np
import pytest
from rendered_views import panel_colours, render

from baselines.place_recognition import (
    PlaceRecognitionConfig,
    PlaceRecognizer,
    shifted_similarities,
)

FOV = math.radians(90.0)


def _recognizer(**kwargs):
    cfg = PlaceRecognitionConfig(**{"sequence_length": 4, "exclude_recent": 10, "threshold": 0.8, **kwargs})
    return PlaceRecognizer(cfg, (24, 32), FOV)


def _feed(rec, poses, colours):
    return [rec.add(render(p, colours)) for p in poses]


def test_a_revisit_is_found_at_the_right_view_and_a_different_place_is_rejected():
    colours = panel_colours(seed=1)
    rec = _recognizer()
    route = [(x, 3.0, 0.0) for x in np.arange(2.0, 8.0, 0.2)]  # 30 views facing the east wall
    elsewhere = [(8.0, y, np.pi) for y in np.arange(3.0, 8.0, 0.25)]  # 20 views facing west
    assert not any(_feed(rec, route + elsewhere, colours))
    first = len(route) + len(elsewhere)
    # a different place, never seen: facing the north wall
    unseen = [(x, 2.0, np.pi / 2) for x in np.arange(1.5, 3.5, 0.2)]
    assert not any(_feed(rec, unseen, colours))
    # back on the route, a little to the side: found once four views in a row match
    start = first + len(unseen)
    again = [(x + 0.03, 3.05, 0.01) for x in np.arange(2.0, 4.0, 0.2)]
    matches = _feed(rec, again, colours)
    assert matches[:3] == [None] * 3
    found = [m for m in matches if m is not None]
    assert len(found) >= 5
    for m in found:  # each at the route view with the same offset into the route
        assert abs(m.view - (m.query - start)) <= 1
        assert m.score >= rec.config.threshold


def test_the_robots_own_wake_is_never_a_match():
    colours = panel_colours(seed=2)
    rec = _recognizer(exclude_recent=30, sequence_length=1)
    assert not any(_feed(rec, [(5.0, 5.0, 0.3)] * 25, colours))  # standing still: all alike
    short = _recognizer(exclude_recent=5, sequence_length=1)
    assert any(_feed(short, [(5.0, 5.0, 0.3)] * 25, colours))  # the same views beyond the wake


@pytest.mark.parametrize("turn", [1, -1])
def test_the_best_shift_gives_the_heading_offset_with_its_sign(turn):
    colours = panel_colours(seed=3)
    rec = _recognizer(sequence_length=1, exclude_recent=1, threshold=0.5)
    column = FOV / rec.config.cols
    rec.add(render((5.0, 5.0, 0.2), colours))
    m = rec.add(render((5.0, 5.0, 0.2 + 2 * turn * column), colours))  # turned two columns
    assert m is not None and m.view == 0
    assert m.shift == 2 * turn
    assert m.heading_offset == pytest.approx(2 * turn * column)


def test_shifted_similarity_of_a_rolled_descriptor_is_one_at_its_shift():
    rng = np.random.default_rng(0)
    stored = rng.normal(size=(3, 8, 5))
    query = np.roll(stored[1], 2, axis=0)  # query column a = stored column a - 2
    sim, shift = shifted_similarities(stored, np.sum(stored ** 2, axis=2), query, 3)
    assert shift[1] == 2 and sim[1] == pytest.approx(1.0)
    assert np.all(sim[[0, 2]] < 0.9)


@pytest.mark.parametrize("kwargs, message", [
    ({"threshold": 1.5}, r"PlaceRecognitionConfig\.threshold"),
    ({"sequence_length": 0}, r"PlaceRecognitionConfig\.sequence_length"),
    ({"exclude_recent": 0}, r"PlaceRecognitionConfig\.exclude_recent"),
    ({"max_shift": 16}, r"PlaceRecognitionConfig\.max_shift"),
    ({"crop": (0.6, 0.4)}, r"PlaceRecognitionConfig\.crop"),
    ({"colour": 1}, r"PlaceRecognitionConfig\.colour"),
])
def test_bad_configurations_name_the_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PlaceRecognitionConfig(**kwargs)
