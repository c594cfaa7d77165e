"""The plain-poses ablation of the map loop (``ratslam2:poses``): nodes named by their map pose,
no grid label, nothing stored in the memory; on the synthetic textured square of test_slam."""

from __future__ import annotations

import dataclasses
from dataclasses import replace

import numpy as np
import pytest

from analysis.cli import main
from analysis.run.estimators import EstimatorSpec
from ratslam2.model.grid_frame import GridFrame
from ratslam2.model.map_config import ExperienceMapConfig
from ratslam2.model.recall import Recall
from ratslam2.model.slam import RatSLAM2
from tests.analysis.synthetic_episode import make_episode
from tests.model.test_slam import _ours, _pos_err, _run, _world


def _differences(a, b) -> set[str]:
    """The ``section.field`` keys whose values differ between two configurations."""
    out = set()
    for f in dataclasses.fields(a):
        sa, sb = getattr(a, f.name), getattr(b, f.name)
        out |= {f"{f.name}.{g.name}" for g in dataclasses.fields(sa) if getattr(sa, g.name) != getattr(sb, g.name)}
    return out


def test_the_poses_preset_is_the_views_preset_with_plain_pose_places_and_nothing_else():
    poses = EstimatorSpec("ratslam2", "poses", {}).config()
    views = EstimatorSpec("ratslam2", "views", {}).config()
    ours = EstimatorSpec("ratslam2", None, {}).config()
    assert poses.experience_map.place == "pose" and views.experience_map.place == "grid"
    assert ours.experience_map.place == "grid"
    assert _differences(poses, views) == {"experience_map.place"}
    assert _differences(poses, ours) == {"experience_map.place", "experience_map.propose"}
    assert _differences(views, ours) == {"experience_map.propose"}


def test_plain_poses_never_form_a_grid_state_and_still_relocalise_after_a_kidnap(monkeypatch):
    setup, start, steps, truth = _world(200, kidnap_at=150, kidnap_to=60)
    cfg = _ours(experience_map=replace(_ours().experience_map, propose="views", place="pose"))

    def refuse(*args, **kwargs):
        raise AssertionError("a grid state was formed or the memory used")

    est = RatSLAM2(cfg)
    est.reset(start, 0, setup)
    for name in ("place", "label"):  # module states formed at the grid's position, and a label of them
        monkeypatch.setattr(GridFrame, name, refuse)
    for name in ("store", "grid_at", "recall"):
        monkeypatch.setattr(Recall, name, refuse)
    est_steps = [est.step(s) for s in steps]
    run = est.state
    assert run.recall.n_memories == 0 and run.recall.learner.n_stored == 0 and est.n_memories == 0
    m = run.tracker.map
    assert m.n > 20
    # every node is named by the estimate at the step it was made (its map pose then), not a grid cell
    made = np.array([e.pose.as_array() for e in est_steps])[m.steps[: m.n]]
    np.testing.assert_allclose(m.labels[: m.n], made, atol=1e-12)
    assert sum(e.info["stored"] for e in est_steps) == m.n
    rel = np.flatnonzero([e.info["relocalised"] for e in est_steps])
    assert len(rel) == 1 and 150 <= rel[0] <= 162
    assert _pos_err(est_steps, truth)[rel[0] + 1:].max() < 0.6


def test_the_grid_loop_names_its_nodes_by_grid_cells_where_poses_name_them_by_metres():
    # the observable the test above relies on tells the two apart: grid labels are whole cells
    setup, start, steps, truth = _world(120)
    grid = RatSLAM2(_ours())
    est = _run(grid, setup, start, steps)
    m = grid.map
    made = np.array([e.pose.as_array() for e in est])[m.steps[: m.n]]
    assert np.all(m.labels[: m.n] == np.round(m.labels[: m.n]))  # integer cells
    assert not np.allclose(m.labels[: m.n], made)
    assert grid.n_memories == m.n


@pytest.mark.parametrize("fields, message", [
    ({"place": "cells"}, r"experience_map.place must be one of grid, pose, got 'cells'"),
    ({"place": "pose"}, r"experience_map.place = pose needs experience_map.propose = views"),
])
def test_a_bad_place_is_refused_in_one_line_naming_the_field(fields, message):
    with pytest.raises(ValueError, match=message) as err:
        ExperienceMapConfig(enabled=True, **fields)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("params, message", [
    ('place = "cells"', "experience_map.place must be one of grid, pose, got 'cells'"),
    ('place = "pose"\npropose = "memory"', "experience_map.place = pose needs experience_map.propose = views"),
])
def test_a_bad_place_in_an_estimator_file_exits_2_in_one_line_and_writes_nothing(tmp_path, capsys, params, message):
    ep = make_episode(n=20, kidnap_step=None, seed=0).save(tmp_path / "ep.npz")
    toml = tmp_path / "est.toml"
    toml.write_text(f'estimator = "ratslam2"\n[params.experience_map]\n{params}\n')
    before = sorted(tmp_path.rglob("*"))
    code = main(["compare", "--scenarios", str(ep), "--estimators", str(toml), "--seeds", "1",
                 "--out", str(tmp_path / "out"), "--workers", "1", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and message in err and "Traceback" not in err
    assert sorted(tmp_path.rglob("*")) == before
