"""Scenario specs: validation names the bad field; round trips; shipped specs load."""

import dataclasses
from pathlib import Path

import pytest

from scenarios.route import Forward, KidnapEvent
from scenarios.spec import DEFAULT_SCENARIOS, ScenarioSpec, spec_to_dict
from scenarios.spec_io import load_spec, parse_spec, shipped_scenarios


def _base() -> dict:
    return {
        "name": "t",
        "world": {"width": 6.0, "height": 5.0,
                  "landmarks": [{"id": 0, "x": 1.0, "y": 1.0}, {"id": 1, "x": 2.0, "y": 2.0},
                                {"id": 2, "x": 3.0, "y": 3.0}]},
        "robot": {"mode": "kinematic", "start": {"x": 1.0, "y": 2.5}},
        "trajectory": [{"kind": "forward", "steps": 4, "distance": 1.0}],
    }


def _with(path: str, value) -> dict:
    data = _base()
    node = data
    keys = path.split(".")
    for k in keys[:-1]:
        node = node[int(k)] if isinstance(node, list) else node.setdefault(k, {})
    if isinstance(node, list):
        node[int(keys[-1])] = value
    else:
        node[keys[-1]] = value
    return data


@pytest.mark.parametrize(
    "path, value, named",
    [
        ("world.colour", 1, "world.colour"),  # unknown key
        ("world.landmarks.2.x", 12.0, "world.landmarks[2].x"),  # landmark outside the arena
        ("world.landmarks.1.y", -1.0, "world.landmarks[1].y"),
        ("sensors.camera.width", 0, "sensors.camera.width"),  # non-positive resolution
        ("sensors.camera.height", -4, "sensors.camera.height"),
        ("sensors.landmarks.max_range", 0.0, "sensors.landmarks.max_range"),
        ("robot.mode", "teleport", "robot.mode"),
        ("robot.dt", -0.1, "robot.dt"),
        ("robot.start.x", 7.0, "robot.start.x"),
        ("odometry.rotation_floor", -1.0, "rotation_floor"),
        ("trajectory.0.kind", "hover", "trajectory[0].kind"),
        ("trajectory.0.steps", 0, "trajectory[0].steps"),
        ("trajectory.0.distance", 100.0, "trajectory[0].distance"),  # faster than max_speed
        ("world.landmarks.0.color", [2.0, 0.0, 0.0], "world.landmarks[0].color"),
        ("world.wall_colors", [[1, 0, 0], [0, 1, 0], [0, 0, 1], [2, 0, 0]], "world.wall_colors[3]"),
        ("world.clutter.count", -1, "world.clutter.count"),
        ("sensors.camera.fov_deg", 0.0, "sensors.camera.fov_deg"),
    ],
)
def test_bad_spec_value_raises_one_error_naming_the_field(path, value, named):
    with pytest.raises(ValueError) as info:
        parse_spec(_with(path, value))
    assert named in str(info.value)


def test_kidnap_beyond_the_episode_is_rejected_with_its_path():
    data = _base()
    data["events"] = [{"kind": "kidnap", "step": 9, "to": "start"}]
    with pytest.raises(ValueError, match=r"events\[0\]\.step"):
        parse_spec(data)


def test_kidnap_needs_exactly_one_of_step_and_after_segment():
    with pytest.raises(ValueError, match="exactly one"):
        KidnapEvent(to="start")
    with pytest.raises(ValueError, match="exactly one"):
        KidnapEvent(step=3, after_segment=0, to="start")


def test_duplicate_landmark_ids_are_rejected():
    data = _with("world.landmarks.1.id", 0)
    with pytest.raises(ValueError, match=r"world\.landmarks\[1\]\.id"):
        parse_spec(data)


def test_unknown_scenario_name_lists_the_known_ones():
    with pytest.raises(ValueError) as info:
        load_spec("no-such-scenario")
    for name in DEFAULT_SCENARIOS:
        assert name in str(info.value)


def test_malformed_toml_names_the_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    with pytest.raises(ValueError, match="bad.toml"):
        load_spec(str(bad))


def test_every_shipped_spec_loads_and_round_trips():
    assert set(DEFAULT_SCENARIOS) <= set(shipped_scenarios())
    for name in shipped_scenarios():
        spec = load_spec(name)
        assert spec.name == name
        again = parse_spec(spec_to_dict(spec))
        assert again == spec and again.hash == spec.hash


def test_hash_changes_with_any_field_and_not_otherwise():
    spec = parse_spec(_base())
    assert parse_spec(_base()).hash == spec.hash
    moved = dataclasses.replace(spec, trajectory=(Forward(steps=4, distance=0.9),))
    assert moved.hash != spec.hash
    assert isinstance(spec, ScenarioSpec) and len(spec.hash) == 16


def test_spec_from_a_user_toml_file(tmp_path):
    import tomli_w

    path = tmp_path / "mine.toml"
    path.write_bytes(tomli_w.dumps(_base()).encode())
    assert load_spec(str(path)) == parse_spec(_base())


def test_landmark_identities_option_is_validated_and_changes_the_hash_only_when_off():
    spec = parse_spec(_base())
    assert spec.sensors.landmarks.identities is True
    # the gate's baseline holds the hash recorded before the option existed
    assert load_spec("seed-kidnap").hash in (Path(__file__).parents[2] / "analysis" / "gate" / "baseline.csv").read_text()
    blind = parse_spec(_with("sensors.landmarks.identities", False))
    assert blind.sensors.landmarks.identities is False and blind.hash != spec.hash
    assert parse_spec(spec_to_dict(blind)).hash == blind.hash
    with pytest.raises(ValueError, match="sensors.landmarks.identities must be true or false"):
        parse_spec(_with("sensors.landmarks.identities", "no"))
