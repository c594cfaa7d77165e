"""The map loop keeps the grid cells of its nodes' labels across steps (``_label_cells``): at
every proposal they equal the cells recomputed directly from every node made before the wake."""

from __future__ import annotations

import numpy as np

import ratslam2.model.map_loop as map_loop
from ratslam2.model.slam import RatSLAM2
from tests.model.test_slam import _ours, _run, _world


def test_the_kept_label_cells_are_those_of_every_node_before_the_wake(monkeypatch):
    setup, start, steps, _ = _world(160, kidnap_at=110, kidnap_to=20)
    kept = map_loop._label_cells
    checked = []

    def checked_cells(run, k):
        cells = kept(run, k)
        m = run.tracker.map
        before = m.made_before(run.t - RatSLAM2(_ours()).config.recall.wake_steps)
        direct = np.unique(m.label_rows(before, run.frame.sizes, run.recall.scaffold.modules.offsets))
        assert k == before.size
        np.testing.assert_array_equal(cells, direct)
        checked.append(k)
        return cells

    monkeypatch.setattr(map_loop, "_label_cells", checked_cells)
    _run(RatSLAM2(_ours()), setup, start, steps)
    assert len(checked) > 5 and len(set(checked)) > 2  # proposals made while the map grew
