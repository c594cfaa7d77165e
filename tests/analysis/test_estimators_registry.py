"""The estimator registry: every built-in follows the convention; the spellings that reach one."""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest

from analysis.cli import main
from analysis.commands.estimators import catalogue, preset_differences
from analysis.run import estimators as reg
from ratslam2.core.interface import Estimator, Sensor


@pytest.mark.parametrize("name", sorted(reg.BUILTIN))
def test_builtin_follows_the_estimator_convention(name):
    cls = reg.load_class(reg.BUILTIN[name])
    assert isinstance(cls.name, str) and cls.name
    assert isinstance(cls.uses, frozenset) and cls.uses and all(isinstance(s, Sensor) for s in cls.uses)
    assert dataclasses.is_dataclass(cls.config_class)
    assert "default" in cls.presets
    for preset, config in cls.presets.items():
        assert isinstance(config, cls.config_class), preset
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(config, dataclasses.fields(config)[0].name, None)
    assert isinstance(cls(), Estimator)
    assert cls().config == cls.presets["default"] or cls().config == cls.config_class()


@pytest.mark.parametrize("text", list(reg.DEFAULT_ESTIMATORS))
def test_default_estimators_parse_with_their_label(text):
    spec = reg.parse_estimator(text)
    assert spec.label == text
    assert spec.to_dict()["class"] == reg.BUILTIN[text.partition(":")[0]]


def test_list_shows_every_name_and_preset_with_what_it_uses(capsys):
    assert main(["estimators", "list"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    for name, path in reg.BUILTIN.items():
        cls = reg.load_class(path)
        for preset in cls.presets:
            label = name if preset == "default" else f"{name}:{preset}"
            (line,) = [ln for ln in lines if ln.split()[0] == label]
            for sensor in cls.uses:
                assert sensor.value in line
    assert "propagate_covariance=False" in [ln for ln in lines if ln.startswith("odometry:no-covariance")][0]


def test_list_tolerates_an_estimator_that_does_not_import(monkeypatch, capsys):
    monkeypatch.setitem(reg.BUILTIN, "half-built", "baselines.not_there_yet:Thing")
    assert main(["estimators", "list"]) == 0
    (line,) = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("half-built")]
    assert "unavailable" in line and "not_there_yet" in line
    assert any(r["label"] == "odometry" for r in catalogue())


def test_list_names_a_registered_class_that_lacks_the_registry_attributes(monkeypatch, capsys):
    monkeypatch.setitem(reg.BUILTIN, "bare", "ratslam2.core.contract:ContractError")
    assert main(["estimators", "list"]) == 0
    (line,) = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("bare")]
    assert "unavailable" in line and "missing name, uses, config_class, presets, reset, step" in line


def test_preset_differences_name_nested_fields():
    @dataclasses.dataclass(frozen=True)
    class Inner:
        a: float = 1.0

    @dataclasses.dataclass(frozen=True)
    class Outer:
        inner: Inner = Inner()
        b: int = 2

    assert preset_differences(Outer(), Outer(inner=Inner(3.0))) == {"inner.a": 3.0}


def test_show_writes_a_toml_file_that_parses_back_to_the_same_configuration(tmp_path, capsys):
    assert main(["estimators", "show", "odometry:no-covariance"]) == 0
    path = tmp_path / "mine.toml"
    path.write_text(capsys.readouterr().out)
    spec = reg.parse_estimator(str(path))
    assert spec.label == "odometry:no-covariance"
    assert spec.config() == reg.parse_estimator("odometry:no-covariance").config()


def test_toml_file_with_overrides_and_a_label(tmp_path):
    path = tmp_path / "dr.toml"
    path.write_text('estimator = "odometry"\nlabel = "dr-wide"\n[params]\ninitial_sigma_xy = 0.3\n')
    spec = reg.parse_estimator(str(path))
    assert spec.label == "dr-wide"
    assert spec.build().config.initial_sigma_xy == 0.3
    path.write_text('estimator = "odometry"\n[params]\ninitial_sigma_xy = -1.0\n')
    with pytest.raises(ValueError, match="initial_sigma_xy"):
        reg.parse_estimator(str(path))
    path.write_text('estimator = "odometry"\n[params]\nwhatever = 1\n')
    with pytest.raises(ValueError, match="whatever"):
        reg.parse_estimator(str(path))


def test_a_users_class_by_module_path(tmp_path, monkeypatch):
    (tmp_path / "user_est_pkg").mkdir()
    (tmp_path / "user_est_pkg" / "__init__.py").write_text("")
    (tmp_path / "user_est_pkg" / "mine.py").write_text(
        "from ratslam2.core.interface import Estimate, Sensor\n"
        "class Still:\n"
        "    name = 'still'\n"
        "    uses = frozenset({Sensor.ODOMETRY})\n"
        "    config_class = None\n"
        "    presets = {}\n"
        "    def reset(self, pose, seed, setup): self.pose = pose\n"
        "    def step(self, step): return Estimate(self.pose)\n"
        "class NoRegistryAttributes:\n"
        "    name = 'bare'\n"
        "    uses = frozenset({Sensor.ODOMETRY})\n"
        "    def reset(self, pose, seed, setup): self.pose = pose\n"
        "    def step(self, step): return Estimate(self.pose)\n"
        "class BadUses(Still):\n"
        "    uses = {'odometry'}\n"
        "class NotAnEstimator:\n"
        "    pass\n"
        "not_a_class = 3\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    spec = reg.parse_estimator("user_est_pkg.mine:Still")
    assert spec.label == "still"  # the class's name labels its rows
    assert reg.EstimatorSpec("user_est_pkg.mine:Still", label="mine").label == "mine"
    assert isinstance(spec.build(), Estimator)
    with pytest.raises(ValueError, match=r"NoRegistryAttributes.*EstimatorFamily\): missing config_class, presets$"):
        reg.parse_estimator("user_est_pkg.mine:NoRegistryAttributes")
    with pytest.raises(ValueError, match=r"uses must be a frozenset of ratslam2\.core\.interface\.Sensor"):
        reg.parse_estimator("user_est_pkg.mine:BadUses")
    with pytest.raises(ValueError, match="missing name, uses, config_class, presets, reset, step"):
        reg.parse_estimator("user_est_pkg.mine:NotAnEstimator")
    with pytest.raises(ValueError, match="it is not a class but a int"):
        reg.parse_estimator("user_est_pkg.mine:not_a_class")
    with pytest.raises(ValueError, match="cannot import"):
        reg.parse_estimator("user_est_pkg.missing:Still")
    sys.modules.pop("user_est_pkg.mine", None)
    sys.modules.pop("user_est_pkg", None)


def test_builtin_classes_satisfy_the_registry_protocol():
    from ratslam2.core.contract import family_problems
    from ratslam2.core.interface import EstimatorFamily

    for name, path in reg.BUILTIN.items():
        cls = reg.load_class(path)
        assert family_problems(cls) == [], name
        assert isinstance(cls, EstimatorFamily), name


def test_preset_of_the_wrong_type_is_named():
    from dataclasses import dataclass

    from ratslam2.core.contract import family_problems

    @dataclass(frozen=True)
    class Cfg:
        gain: float = 1.0

    class Wrong:
        name = "w"
        uses = frozenset({Sensor.ODOMETRY})
        config_class = Cfg
        presets = {"default": Cfg(), "odd": 3}

        def reset(self, pose, seed, setup): ...

        def step(self, step): ...

    assert family_problems(Wrong) == ["presets 'odd' are not Cfg instances"]
    Wrong.presets = {"odd": Cfg()}
    assert family_problems(Wrong) == ["presets must include 'default', got 'odd'"]
    Wrong.config_class, Wrong.presets = int, {}  # a class, but no configuration: refused at load
    assert family_problems(Wrong) == ["config_class must be a dataclass or None, got <class 'int'>"]


def test_noise_section_is_one_nested_table_in_params(tmp_path):
    path = tmp_path / "ekf.toml"
    path.write_text('estimator = "ekf"\npreset = "nominal"\n[params.noise]\nmotion_noise_scale = 2.0\n')
    noise = reg.parse_estimator(str(path)).config().noise
    assert (noise.motion_noise_scale, noise.turn_rotation_sigma) == (2.0, 0.0)  # the preset's other fields kept
    dotted = reg.EstimatorSpec("ekf", "nominal", params={"noise.motion_noise_scale": 2.0}).config()
    assert dotted.noise == noise
    path.write_text('estimator = "ekf"\n[params.noise]\nmotion_noise_scale = -1\n')
    with pytest.raises(ValueError, match=r"params\.noise: NoiseConfig\.motion_noise_scale must be > 0, got -1"):
        reg.parse_estimator(str(path))


def test_unknown_name_lists_the_builtins():
    with pytest.raises(ValueError, match="odometry"):
        reg.parse_estimator("kalmanish")


def test_defaults_run_where_the_robot_has_the_sensors_they_use():
    from ratslam2.core.setup import CameraSetup, LandmarkSensorSetup, RangeSensorSetup, SensorSetup
    from scenarios.record import setup_for
    from scenarios.spec_io import load_spec

    def running(setup):
        return {t for t in reg.DEFAULT_ESTIMATORS + reg.RANGE_ESTIMATORS
                if reg.runs_on(reg.parse_estimator(t).build(), setup)}

    bare = SensorSetup(dt=0.1, bounds=(0.0, 0.0, 5.0, 5.0))
    assert running(bare) == {"odometry"}
    camera = dataclasses.replace(bare, camera=CameraSetup(64, 48, 1.5))
    assert running(camera) == {"odometry", "ratslam", "ratslam2", "ratslam2:report"}
    landmarks = dataclasses.replace(bare, landmark_sensor=LandmarkSensorSetup(
        max_range=5.0, field_of_view=3.0, range_sigma=0.1, bearing_sigma=0.05))
    assert running(landmarks) == set(reg.DEFAULT_ESTIMATORS) - {"ratslam", "ratslam2", "ratslam2:report"}
    ranges = dataclasses.replace(bare, range_sensor=RangeSensorSetup(range_sigma=0.1, max_range=50.0))
    assert running(ranges) == {"odometry", *reg.RANGE_ESTIMATORS}
    # a shipped scenario carries landmarks and a camera: every default runs there, no range one
    assert running(setup_for(load_spec("square-loop"))) == set(reg.DEFAULT_ESTIMATORS)


@pytest.mark.parametrize("label", sorted(reg.SEED_FREE))
def test_a_seed_free_estimator_gives_the_same_numbers_for_every_seed(label):
    """What lets ``compare`` run these on seed 0 only on recorded data: the seed changes nothing."""
    from analysis.run.estimators import parse_estimator
    from ratslam2.core.contract import synthetic_episode
    from tests.baselines.test_range_estimators import _setup, _stream

    spec = parse_estimator(label)
    if "ranges" in label or label.startswith("range-graph"):
        start, steps, _ = _stream(n=40)
        setup = _setup()
    else:
        episode = synthetic_episode(40, 0)
        start, steps, setup = episode.initial_pose, episode.steps, episode.setup
    traces = []
    for seed in (0, 7):
        est = spec.build()
        est.reset(start, seed, setup)
        traces.append(np.array([est.step(s).pose.as_array() for s in steps]))
    assert np.array_equal(traces[0], traces[1])
    assert np.ptp(traces[0][:, 0]) > 0.5  # it moved: the comparison is not of two empty runs
