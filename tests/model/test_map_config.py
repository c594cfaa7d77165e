"""RatSLAM 2.0's experience-map configuration (ratslam2.model.map_config) and the map's part of it."""

import dataclasses

import pytest

from ratslam2.core.experience_map import ExperienceGraphConfig
from ratslam2.model.map_config import ExperienceMapConfig


def test_config_names_the_bad_field():
    with pytest.raises(ValueError, match="experience_map.drift"):
        ExperienceMapConfig(drift=0.0)
    with pytest.raises(ValueError, match="experience_map.view_match"):
        ExperienceMapConfig(view_match=1.5)
    with pytest.raises(ValueError, match="experience_map.enabled"):
        ExperienceMapConfig(enabled=1)


def test_the_maps_part_is_handed_over_field_for_field():
    cfg = ExperienceMapConfig(enabled=True, drift=0.3, drift_turn=0.4, heading_drift=0.5,
                              heading_drift_path=0.6, recognition_sigma=0.7, recognition_heading=0.8,
                              label_tolerance=2.0, solve_above=3.0, view_match=0.5)
    graph = cfg.graph()
    assert graph == ExperienceGraphConfig(recognition_sigma=0.7, recognition_heading=0.8, drift=0.3,
                                          drift_turn=0.4, heading_drift=0.5, heading_drift_path=0.6,
                                          label_tolerance=2.0, solve_above=3.0)
    assert cfg.odometry_variance(2.0, 1.0) == graph.odometry_variance(2.0, 1.0)
    assert dataclasses.replace(cfg, drift=0.9).graph().drift == 0.9


def test_the_defaults_are_the_maps():
    graph, cfg = ExperienceGraphConfig(), ExperienceMapConfig()
    assert cfg.graph() == graph
