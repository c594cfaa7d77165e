"""Every field of each RatSLAM 2.0 loop's configuration is read by that loop, and a key a loop
does not read is refused in one line naming where it is read or where it moved."""

from __future__ import annotations

import dataclasses
import math
import sys
from contextlib import contextmanager
from dataclasses import replace

import numpy as np
import pytest

from analysis.run.estimators import EstimatorSpec
from ratslam2.core.experience_map import ExperienceGraphConfig
from ratslam2.core.interface import Pose2
from ratslam2.model import recall as recall_module
from ratslam2.model.kidnap_hypotheses import Candidate
from ratslam2.model.loop_configs import GridLoopConfig, MapLoopConfig, leaf_keys
from ratslam2.model.presets import OURS, REPORT
from ratslam2.model.sections import (
    AttractorConfig,
    BeliefConfig,
    PolicyConfig,
    RecallConfig,
    RelocalisationConfig,
    StoreConfig,
)
from ratslam2.model.senses import SensesConfig
from ratslam2.model.slam import RatSLAM2
from tests.model import synthetic_views as world


@contextmanager
def _recording_reads(config):
    """Record ``section.field`` for every read of a field of one of ``config``'s section objects
    by code other than the dataclass machinery (hash, eq, repr, replace)."""
    sections = {id(getattr(config, f.name)): f.name for f in dataclasses.fields(config)}
    classes = {type(getattr(config, f.name)) for f in dataclasses.fields(config)}
    seen: set[str] = set()
    saved = {cls: cls.__dict__.get("__getattribute__") for cls in classes}

    def reading(self, name):
        value = object.__getattribute__(self, name)
        where = sections.get(id(self))
        if where is not None and not name.startswith("__"):
            caller = sys._getframe(1).f_code.co_filename
            if caller != "<string>" and not caller.endswith("dataclasses.py"):
                seen.add(f"{where}.{name}")
                if name == "graph":  # the map's own fields, handed on to it
                    seen.update(f"{where}.{f.name}" for f in dataclasses.fields(ExperienceGraphConfig))
        return value

    for cls in classes:
        cls.__getattribute__ = reading
    try:
        yield seen
    finally:
        for cls, old in saved.items():
            if old is None:
                del cls.__getattribute__
            else:
                cls.__getattribute__ = old


def _small(config, **kw):
    scaffold = replace(config.scaffold, modules=((2, 2, 2), (3, 3, 3)), n_h=40)
    return replace(config, scaffold=scaffold, senses=replace(config.senses, rows=3, cols=4), **kw)


def _reads(config, n_steps: int = 60, panoramic: bool = False) -> set[str]:
    """The fields of ``config`` its loop reads over a reset and ``n_steps`` of a lap of the
    synthetic circuit, then a kidnap back to its start (seen by a camera said to be a
    panorama when ``panoramic``)."""
    truth = np.concatenate([world.circuit(n_steps), world.circuit(n_steps // 2)])
    jumps = {n_steps: Pose2(*world.circuit(1)[0])}
    steps = world.steps(truth, Pose2(1.0, 1.0, 0.0), {}, np.random.default_rng(1), jumps=jumps)
    recall_module._SCAFFOLDS.clear()  # a cached scaffold is not built again
    est = RatSLAM2(config)
    with _recording_reads(est.config) as seen:
        setup = world.setup()
        if panoramic:
            setup = replace(setup, camera=replace(setup.camera, field_of_view=2 * math.pi))
        est.reset(Pose2(1.0, 1.0, 0.0), 3, setup)
        for s in steps:
            est.step(s)
        est.belief()
        hypotheses = getattr(est.state, "hypotheses", None)
        if hypotheses is not None:  # rivals and corrections: two well supported candidates
            for x in (1.0, 4.0):
                hypotheses.candidates.append(Candidate(np.array([x, 1.0, 0.0]), 0, support=9, nodes={0, 1, 2},
                                                       path=9.0))
            hypotheses.decide(lambda pose: True)
            hypotheses.candidates = hypotheses.candidates[:1]
            hypotheses.decide(lambda pose: True)
    return seen


#: Configurations of each loop that together take every branch that reads a field.
GRID_RUNS = [
    REPORT,
    replace(REPORT, attractor=AttractorConfig(enabled=False),
            belief=BeliefConfig(smoothing="polynomial", decode="crt-mean", cells_per_metre=2.0),
            recall=RecallConfig(place="marginal", wake_steps=5),
            policy=PolicyConfig(store="soft", store_policy="on-change"),
            relocalisation=RelocalisationConfig(enabled=True, familiarity=-0.5, steps=2, distance=0.2)),
]
MAP_RUNS = [
    OURS,
    replace(OURS, policy=StoreConfig(store="soft", store_policy="always"),
            experience_map=replace(OURS.experience_map, propose="views", drift_from_setup=False),
            hypotheses=replace(OURS.hypotheses, min_support=2, min_nodes=1, min_path=0.0)),
    # the plain-poses ablation reads experience_map.place on its own branches
    replace(OURS, experience_map=replace(OURS.experience_map, propose="views", place="pose")),
]
#: The learners and scaffolds whose own fields only their kind reads (the same for both loops).
KINDS = [
    {"memory": {"kind": "hebbian-centred-reinforced", "h_mean": 0.1, "reinforcement": "literal"}},
    {"memory": {"kind": "analytic-pinv"},
     "scaffold": {"init": "mean", "calibration": "exact", "w_gh": "hebbian", "solver": "normal"}},
    {"memory": {"kind": "iterative-pinv", "forgetting": True},
     "scaffold": {"init": "sparse", "calibration": "exact"}},
]


def _with(config, params):
    return dataclasses.replace(config, **{k: replace(getattr(config, k), **v) for k, v in params.items()})


@pytest.mark.parametrize("loop, runs", [(GridLoopConfig, GRID_RUNS), (MapLoopConfig, MAP_RUNS)],
                         ids=["grid", "map"])
def test_every_field_of_a_loop_configuration_is_read_by_the_loop(loop, runs):
    seen: set[str] = set()
    for config in runs + [_with(runs[0], k) for k in KINDS]:
        seen |= _reads(_small(config))
    seen |= _reads(_small(runs[0]), panoramic=True)  # the senses' panoramic_* fields
    # the map loop's experience map is the core's class, shared with the original RatSLAM: its
    # enabled and label_tolerance are validated (MapLoopConfig refuses any other value)
    validated = {"experience_map.enabled", "experience_map.label_tolerance"} if loop is MapLoopConfig else set()
    # memory.learn_views is false for the map loop's preset and read by the learner; memory.dtype
    # and the like are read by every kind
    assert set(leaf_keys(loop)) - seen - validated == set()
    for key in validated:
        section, name = key.split(".")
        value = getattr(getattr(OURS, section), name)
        other = (not value) if isinstance(value, bool) else value + 1.0
        with pytest.raises(ValueError, match=key):
            replace(OURS, **{section: replace(getattr(OURS, section), **{name: other})})


def test_the_loops_share_their_common_sections_and_hold_nothing_else():
    grid, mapped = set(leaf_keys(GridLoopConfig)), set(leaf_keys(MapLoopConfig))
    assert {k for k in grid & mapped if k.split(".")[0] in ("attractor",)} == set()
    assert not any(k.startswith(("experience_map.", "hypotheses.")) for k in grid)
    assert not any(k.startswith("attractor.") for k in mapped)
    assert {"belief.smoothing", "policy.merge", "relocalisation.steps", "recall.place"} <= grid - mapped
    assert {"belief.cells_per_metre", "policy.limits", "relocalisation.distance"} <= grid & mapped


@pytest.mark.parametrize("estimator, params, message", [
    ("ratslam2", {"belief": {"smoothing": "argmax"}},
     r"params.belief.smoothing does nothing in the map loop \(ratslam2\); the grid loop \(ratslam2:report\)"),
    ("ratslam2", {"attractor.enabled": True}, r"params.attractor.enabled does nothing in the map loop"),
    ("ratslam2", {"recall": {"place": "marginal"}}, r"params.recall.place does nothing in the map loop"),
    ("ratslam2:report", {"hypotheses": {"long_path": 3.0}},
     r"params.hypotheses.long_path does nothing in the grid loop \(ratslam2:report\); the map loop"),
    ("ratslam2:report", {"experience_map.label_tolerance": 2.0},
     r"params.experience_map.label_tolerance moved to recall.wake_tolerance"),
    ("ratslam2:report", {"experience_map": {"enabled": True}}, r"params.experience_map.enabled no longer picks"),
    ("ratslam2", {"senses": {"whiten": True}}, r"params.senses.whiten was removed"),
])
def test_a_key_the_loop_does_not_read_is_one_line_naming_who_reads_it(estimator, params, message):
    name, _, preset = estimator.partition(":")
    with pytest.raises(ValueError, match=message) as err:
        EstimatorSpec(name, preset or None, params).config()
    assert "\n" not in str(err.value)


def test_keys_each_loop_reads_still_set_its_fields_from_params():
    grid = EstimatorSpec("ratslam2", "report", {"belief.temperature": 0.05, "policy": {"merge": "additive"}}).config()
    assert isinstance(grid, GridLoopConfig) and grid.belief.temperature == 0.05 and grid.policy.merge == "additive"
    ours = EstimatorSpec("ratslam2", None, {"hypotheses.long_path": 3.0, "senses": {"rows": 6}}).config()
    assert isinstance(ours, MapLoopConfig) and ours.hypotheses.long_path == 3.0
    assert ours.senses == replace(OURS.senses, rows=6) and ours.experience_map == OURS.experience_map
    with pytest.raises(ValueError, match="unknown key params.belief.smothing"):
        EstimatorSpec("ratslam2", "report", {"belief": {"smothing": "argmax"}}).config()
    assert SensesConfig().size == 96
