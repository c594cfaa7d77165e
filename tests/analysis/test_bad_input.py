"""Bad input, table-driven: every case exits 2 with one line on stderr, no traceback, and leaves
nothing new on disk (no results, no cache entry, no partial report)."""

from __future__ import annotations

import os
from pathlib import Path

import pandas as pd
import pytest
from synthetic_episode import make_episode

from analysis.cli import main

TINY = (Path(__file__).resolve().parents[2] / "scenarios" / "specs" / "tiny.toml").read_text()
ROOMS = (Path(__file__).resolve().parents[2] / "scenarios" / "specs" / "families" / "rooms.toml").read_text()


def _spec(old: str, new: str, base: str = TINY) -> str:
    assert old in base, old
    return base.replace(old, new, 1)


# ------------------------------------------------------------------ inputs the cases refer to
WP = '\n[[trajectory]]\nkind = "waypoints"\npoints = [[2.5, 2.5]]\n'
SPECS = {
    "width-negative": _spec("width = 6.0", "width = -1.0"),
    "width-huge": _spec("width = 6.0", "width = 1e308"),
    "width-nan": _spec("width = 6.0", "width = nan"),
    "steps-huge": _spec("steps = 4\n", "steps = 10000000\n"),
    "panels-huge": _spec("height = 6.0", "height = 6.0\nwall_panels = 100000000"),
    "panels-zero": _spec("height = 6.0", "height = 6.0\nwall_panels = 0"),
    "landmarks-overlap": _spec("{ id = 1, x = 4.5, y = 4.5", "{ id = 1, x = 4.5, y = 1.6"),
    "landmark-id-twice": _spec("{ id = 1,", "{ id = 0,"),
    "landmark-outside": _spec("{ id = 1, x = 4.5", "{ id = 1, x = 7.5"),
    "landmark-id-negative": _spec("{ id = 1,", "{ id = -1,"),
    "color-out-of-range": _spec("color = [0.9, 0.1, 0.1]", "color = [2.0, 0.1, 0.1]"),
    "unknown-top-key": _spec('name = "tiny"', 'name = "tiny"\nbogus = 1'),
    "unknown-world-key": _spec("height = 6.0", "height = 6.0\nbogus = 1"),
    "name-escapes": _spec('name = "tiny"', 'name = "../../../../elsewhere/x"'),
    "name-absolute": _spec('name = "tiny"', 'name = "/tmp/x"'),
    "name-empty": _spec('name = "tiny"', 'name = ""'),
    "mode-unknown": _spec('mode = "physics"', 'mode = "flying"'),
    "dt-zero": _spec("dt = 0.25", "dt = 0.0"),
    "dt-huge": _spec("dt = 0.25", "dt = 5.0"),
    "start-outside": _spec("start = { x = 1.5,", "start = { x = 9.5,"),
    "camera-width-zero": _spec("width = 32", "width = 0"),
    "camera-width-huge": _spec("width = 32", "width = 100000"),
    "segment-unknown": _spec('kind = "forward"', 'kind = "teleport"'),
    "forward-too-fast": _spec("distance = 0.5", "distance = 50.0"),
    "turn-too-fast": _spec("angle_deg = 60.0", "angle_deg = 6000.0"),
    "steps-zero": _spec("steps = 4\n", "steps = 0\n"),
    "no-trajectory": TINY.split("[[trajectory]]")[0],
    "kidnap-beyond-route": TINY + '\n[[events]]\nkind = "kidnap"\nstep = 500\nto = "start"\n',
    "visited-beyond-route": TINY + ('\n[[events]]\nkind = "kidnap"\nafter_segment = 0\n'
                                    'to = "visited"\nvisited_step = 40\n'),
    "kidnap-two-moments": TINY + ('\n[[events]]\nkind = "kidnap"\nstep = 5\nto = "start"\n'
                                  '\n[[events]]\nkind = "kidnap"\nstep = 5\nto = "start"\n'),
    "kidnap-pose-missing": TINY + '\n[[events]]\nkind = "kidnap"\nstep = 5\nto = "pose"\n',
    "malformed-toml": 'name = "tiny\n[world',
    "not-a-table": "trajectory = 3\n" + TINY,
    "waypoint-speed-denormal": TINY + WP + "speed = 5e-324\n",
    "waypoint-speed-subnormal": TINY + WP + "speed = 1e-310\n",
    "waypoint-speed-huge": TINY + WP + "speed = 1e300\n",
    "waypoint-tolerance-zero": TINY + WP + "tolerance = 0.0\n",
    "waypoint-tolerance-denormal": TINY + WP + "tolerance = 5e-324\n",
    "waypoint-laps-zero": TINY + WP + "laps = 0\n",
    "waypoint-max-steps-zero": TINY + WP + "max_steps = 0\n",
    "waypoint-outside": TINY + '\n[[trajectory]]\nkind = "waypoints"\npoints = [[25.0, 2.5]]\n',
    "waypoint-no-points": TINY + '\n[[trajectory]]\nkind = "waypoints"\npoints = []\n',
    "waypoint-point-shape": TINY + '\n[[trajectory]]\nkind = "waypoints"\npoints = [[1.0, 2.0, 3.0]]\n',
    "waypoint-point-nan": TINY + '\n[[trajectory]]\nkind = "waypoints"\npoints = [[nan, 2.0]]\n',
    "waypoint-via-negative": TINY + WP + "via_clearance = -1.0\n",
    "kinematic-dt-denormal": _spec('mode = "physics"\ndt = 0.25', 'mode = "kinematic"\ndt = 5e-324'),
    "kinematic-dt-subnormal": _spec('mode = "physics"\ndt = 0.25', 'mode = "kinematic"\ndt = 1e-310'),
    "dt-string": _spec("dt = 0.25", 'dt = "fast"'),
    "dt-negative": _spec("dt = 0.25", "dt = -0.25"),
    "physics-hz-zero": _spec("dt = 0.25", "dt = 0.25\nphysics_hz = 0"),
    "physics-hz-huge": _spec("dt = 0.25", "dt = 0.25\nphysics_hz = 10000000"),
    "max-speed-zero": _spec("dt = 0.25", "dt = 0.25\nmax_speed = 0.0"),
    "translation-fraction-huge": _spec("translation_fraction = 0.02", "translation_fraction = 1e308"),
    "translation-fraction-negative": _spec("translation_fraction = 0.02", "translation_fraction = -0.1"),
    "rotation-floor-huge": _spec("rotation_floor = 0.002", "rotation_floor = 1e308"),
    "rotation-floor-nan": _spec("rotation_floor = 0.002", "rotation_floor = nan"),
    "calibration-unknown": _spec("rotation_floor = 0.002", 'rotation_floor = 0.002\ncalibration = "nope"'),
    "width-inf": _spec("width = 6.0", "width = inf"),
    "width-string": _spec("width = 6.0", 'width = "wide"'),
    "start-theta-nan": _spec("theta_deg = 0.0 }", "theta_deg = nan }"),
    "start-x-string": _spec("start = { x = 1.5,", 'start = { x = "a",'),
    "landmark-x-nan": _spec("{ id = 1, x = 4.5", "{ id = 1, x = nan"),
    "landmark-id-float": _spec("{ id = 1,", "{ id = 1.5,"),
    "landmark-color-short": _spec("color = [0.9, 0.1, 0.1]", "color = [0.9, 0.1]"),
    "landmark-radius-negative": _spec("color = [0.9, 0.1, 0.1] }", "color = [0.9, 0.1, 0.1], radius = -0.1 }"),
    "camera-height-zero": _spec("height = 24", "height = 0"),
    "camera-fov-zero": _spec("height = 24", "height = 24\nfov_deg = 0.0"),
    "camera-fov-huge": _spec("height = 24", "height = 24\nfov_deg = 720.0"),
    "landmark-range-negative": TINY + "\n[sensors.landmarks]\nmax_range = -1.0\n",
    "landmark-sigma-nan": TINY + "\n[sensors.landmarks]\nrange_sigma = nan\n",
    "landmark-identities-string": TINY + '\n[sensors.landmarks]\nidentities = "yes"\n',
    "forward-distance-nan": _spec("distance = 0.5", "distance = nan"),
    "turn-angle-inf": _spec("angle_deg = 60.0", "angle_deg = inf"),
    "steps-float": _spec("steps = 4\n", "steps = 4.5\n"),
    "steps-negative": _spec("steps = 4\n", "steps = -4\n"),
    "kidnap-pose-outside": TINY + ('\n[[events]]\nkind = "kidnap"\nstep = 5\nto = "pose"\n'
                                   'x = 50.0\ny = 1.0\ntheta_deg = 0.0\n'),
    "kidnap-theta-nan": TINY + ('\n[[events]]\nkind = "kidnap"\nstep = 5\nto = "pose"\n'
                                'x = 2.0\ny = 1.0\ntheta_deg = nan\n'),
    "kidnap-step-zero": TINY + '\n[[events]]\nkind = "kidnap"\nstep = 0\nto = "start"\n',
    "kidnap-visited-negative": TINY + ('\n[[events]]\nkind = "kidnap"\nstep = 8\nto = "visited"\n'
                                       'visited_step = -3\n'),
    "kidnap-unknown-target": TINY + '\n[[events]]\nkind = "kidnap"\nstep = 5\nto = "moon"\n',
    "event-unknown-kind": TINY + '\n[[events]]\nkind = "earthquake"\nstep = 5\n',
    "events-not-a-list": "events = 3\n" + TINY,
    "description-number": _spec('description = "Tiny', 'description = 3\nx = "Tiny'),
    "appearance-unknown": _spec("height = 6.0", 'height = 6.0\nappearance = { kind = "shiny" }'),
    "texture-kind-unknown": _spec("height = 6.0", 'height = 6.0\nappearance = { kind = "textured", '
                                  'kinds = ["marble"] }'),
    "texels-zero": _spec("height = 6.0", 'height = 6.0\nappearance = { kind = "textured", '
                         'texels_per_m = 0.0 }'),
    "texture-contrast-huge": _spec("height = 6.0", 'height = 6.0\nappearance = { contrast = 3.0 }'),
    "camera-kind-unknown": _spec("width = 32", 'kind = "fisheye"\nwidth = 32'),
    "panorama-two-views": _spec("width = 32", 'kind = "panoramic"\nviews = 2\nwidth = 32'),
    "panorama-too-tall": _spec("width = 32", 'kind = "panoramic"\nwidth = 32'),
    "panorama-fov": _spec("width = 32", 'kind = "panoramic"\nfov_deg = 90.0\nwidth = 96'),
    "views-on-forward": _spec("width = 32", "views = 4\nwidth = 32"),
}
FAMILIES = {
    "min-above-max": _spec("width = [10.0, 16.0]", "width = [16.0, 10.0]", ROOMS),
    "pillars-cannot-fit": _spec("count = [4, 8]", "count = [400, 800]", ROOMS),
    "unknown-route-kind": _spec('kind = "loops"', 'kind = "teleport"', ROOMS),
    "unknown-key": _spec("[arena]", "[arena]\nbogus = 1", ROOMS),
    "unknown-table": ROOMS + "\n[weather]\nrain = 1\n",
    "negative-steps": _spec("steps = [450, 800]", "steps = [-5, 800]", ROOMS),
    "empty-range": _spec("height = [7.0, 11.0]", "height = []", ROOMS),
    "unknown-mode": _spec('modes = ["physics"]', 'modes = ["flying"]', ROOMS),
    "steps-over-limit": _spec("steps = [450, 800]", "steps = [100000000, 100000000]", ROOMS),
    "loop-steps-over-limit": _spec("steps = [450, 800]", "steps = [20000, 20000]", ROOMS),
    "pillars-over-limit": _spec("count = [4, 8]", "count = [50000, 50000]", ROOMS),
    "width-over-limit": _spec("width = [10.0, 16.0]", "width = [10.0, 1e300]", ROOMS),
    "panels-over-limit": _spec("panels = [4, 6]", "panels = [4, 6000000]", ROOMS),
    "steps-float": _spec("steps = [450, 800]", "steps = [450.5, 800]", ROOMS),
    "revisit-above-one": _spec("revisit = 0.4", "revisit = 1.5", ROOMS),
    "width-nan": _spec("width = [10.0, 16.0]", "width = [nan, 16.0]", ROOMS),
    "kinds-empty": ROOMS + "\n[kidnap]\nkinds = []\n",
    "kinds-unknown": ROOMS + '\n[kidnap]\nkinds = ["sideways"]\n',
    "speed-too-fast": _spec("[route]", "[route]\nspeed = 5.0", ROOMS),
    "rat-scale-zero": _spec('kind = "loops"', 'kind = "ratinabox"\nrat_scale = 0.0', ROOMS),
    "rat-spacing-huge": _spec('kind = "loops"', 'kind = "ratinabox"\nspacing = 50.0', ROOMS),
    "family-texture-kind": ROOMS + '\n[appearance]\nkinds = ["marble"]\n',
    "family-appearance-kind": ROOMS + '\n[appearance]\nkind = "textured"\n',
    "family-panoramic": ROOMS + '\n[sensors.camera]\nkind = "panoramic"\n',
}
GRIDS = {
    "params-not-table": 'scenarios = ["{ep}"]\nseeds = 1\n[[estimators]]\nestimator = "odometry"\nparams = 3\n',
    "grid-not-table": 'scenarios = ["{ep}"]\nseeds = 1\n[[estimators]]\nestimator = "odometry"\ngrid = 3\n',
    "label-attribute": ('scenarios = ["{ep}"]\nseeds = 1\n[[estimators]]\nestimator = "odometry"\n'
                        'label = "{propagate_covariance.__class__}"\n'
                        '[estimators.grid]\npropagate_covariance = [true]\n'),
    "seeds-zero": 'scenarios = ["{ep}"]\nseeds = 0\n[[estimators]]\nestimator = "odometry"\n',
    "seeds-huge": 'scenarios = ["{ep}"]\nseeds = 100000000000\n[[estimators]]\nestimator = "odometry"\n',
    "unknown-estimator": 'scenarios = ["{ep}"]\nseeds = 1\n[[estimators]]\nestimator = "nope"\n',
    "unknown-key": 'scenarios = ["{ep}"]\nseeds = 1\nbogus = 2\n[[estimators]]\nestimator = "odometry"\n',
    "no-scenarios": 'scenarios = []\nseeds = 1\n[[estimators]]\nestimator = "odometry"\n',
    "unknown-param": ('scenarios = ["{ep}"]\nseeds = 1\n[[estimators]]\nestimator = "odometry"\n'
                      '[estimators.grid]\nbogus = [1]\n'),
    "missing-episode": 'scenarios = ["nope.npz"]\nseeds = 1\n[[estimators]]\nestimator = "odometry"\n',
    "malformed": 'scenarios = [\n',
    "unknown-scenario": 'scenarios = ["no-such-scenario"]\nseeds = 1\n[[estimators]]\nestimator = "odometry"\n',
    "too-big": ('scenarios = ["{ep}"]\nseeds = 1000\n[[estimators]]\nestimator = "odometry"\n'
                '[estimators.grid]\ninitial_sigma_xy = [' + ", ".join(["0.1"] * 200) + ']\n'),
}
ESTIMATOR_FILES = {
    "unknown-key": 'estimator = "ekf"\nbogus = 1\n',
    "unknown-param": 'estimator = "ekf"\n[params]\nbogus = 1\n',
    "bad-value": 'estimator = "ekf"\n[params]\nrange_sigma = -1.0\n',
    "unknown-preset": 'estimator = "ekf"\npreset = "nope"\n',
    "unknown-estimator": 'estimator = "nope"\n',
    "malformed": 'estimator = "ekf\n',
    "bad-nested": 'estimator = "ratslam2"\n[params.belief]\nbogus = 1\n',
}
CLASS = """
from ratslam2.core.interface import Estimate, Pose2, Sensor


class Estimator:
    name = "mine"
    uses = frozenset({{Sensor.ODOMETRY}})
    config_class = {config}
    presets = {{}}

    def reset(self, initial_pose, seed, setup):
        self.pose = initial_pose

    def step(self, step):
        {body}
"""
MODULES = {
    "syntaxerr": "def broken(:\n",
    "raiser": "raise RuntimeError('licence server down')\n",
    "importer": "import module_that_is_not_there\n",
    "notaclass": "Estimator = 3\n",
    "halfclass": "class Estimator:\n    name = 'half'\n",
    "exitzero": "import sys\nsys.exit(0)\n",
    "exitseven": "import sys\nsys.exit(7)\n",
    "interrupts": "raise KeyboardInterrupt\n",
    "configint": CLASS.format(config="int", body="return Estimate(self.pose)"),
    "stepgenexit": CLASS.format(config="None", body="raise GeneratorExit"),
    "stepraises": CLASS.format(config="None", body="raise RuntimeError('bang')"),
    "stepexits": CLASS.format(config="None", body="raise SystemExit(3)"),
    "stepbadpose": CLASS.format(config="None", body="return Estimate(Pose2(float('nan'), 0.0, 0.0))"),
    "stepnotestimate": CLASS.format(config="None", body="return 3"),
    "camerauser": CLASS.format(config="None", body="return Estimate(self.pose)").replace(
        "Sensor.ODOMETRY", "Sensor.CAMERA"),
    "buildraises": CLASS.format(config="None", body="return Estimate(self.pose)").replace(
        "    def reset", "    def __init__(self):\n        raise RuntimeError('no licence')\n\n    def reset"),
}


@pytest.fixture(scope="module")
def inputs_root(tmp_path_factory):
    """Every input file, written once for the module: ``ROOT/in/...``."""
    tmp_path = tmp_path_factory.mktemp("bad-input")
    inputs = tmp_path / "in"
    inputs.mkdir()
    ep = make_episode(n=20, kidnap_step=None, seed=0).save(inputs / "ep.npz")
    for name, text in SPECS.items():
        (inputs / f"spec-{name}.toml").write_text(text)
    (inputs / "spec-nonutf8.toml").write_bytes(b'name = "\xff\xfe"\n')
    for name, text in FAMILIES.items():
        (inputs / f"family-{name}.toml").write_text(text)
    for name, text in GRIDS.items():
        (inputs / f"grid-{name}.toml").write_text(text.replace("{ep}", str(ep)))
    for name, text in ESTIMATOR_FILES.items():
        (inputs / f"est-{name}.toml").write_text(text)
    for name, text in MODULES.items():
        (inputs / f"{name}.py").write_text(text)
    # results folders, one per kind of damage
    main(["compare", "--scenarios", str(ep), "--estimators", "odometry", "--seeds", "1",
          "--out", str(inputs / "good"), "--workers", "1", "--no-progress"])
    for name in ("garbage", "no-ate", "run-id-out", "bad-json", "bad-trajectory"):
        dst = inputs / name
        dst.mkdir()
        os.system(f"cp -r {inputs / 'good'}/. {dst}")  # noqa: S605 (a test's own files)
    (inputs / "garbage" / "runs.csv").write_bytes(b"\xff\xfe\x00\x01garbage")
    pd.read_csv(inputs / "no-ate" / "runs.csv").drop(columns="ate_m").to_csv(
        inputs / "no-ate" / "runs.csv", index=False)
    runs = pd.read_csv(inputs / "run-id-out" / "runs.csv")
    runs.loc[0, "run_id"] = "../../../../etc"
    runs.to_csv(inputs / "run-id-out" / "runs.csv", index=False)
    next((inputs / "bad-json" / "runs").glob("*/run.json")).write_text("{nope")
    next((inputs / "bad-trajectory" / "runs").glob("*/trajectory.csv")).write_bytes(b"\xff\x00")
    (inputs / "empty").mkdir()
    main(["regress", str(inputs / "good"), "--baseline", str(inputs / "baseline.csv"), "--update"])
    base = pd.read_csv(inputs / "baseline.csv")
    pd.concat([base, base.iloc[:1]]).to_csv(inputs / "baseline-dup.csv", index=False)
    nan = base.copy()
    nan.loc[nan.metric == "ate_m", "value"] = float("nan")
    nan.to_csv(inputs / "baseline-nan.csv", index=False)
    base.drop(columns="n_seeds").to_csv(inputs / "baseline-nocol.csv", index=False)
    bad = base.copy()
    bad.loc[0, "metric"] = "bogus"
    bad.to_csv(inputs / "baseline-metric.csv", index=False)
    (inputs / "baseline-garbage.csv").write_bytes(b'a,"b\n\x00\xff')
    (inputs / "baseline-header.csv").write_text(",".join(base.columns) + "\n")
    for name, column, value in (("seeds-fraction", "n_seeds", "2.7"), ("recovery-maybe", "value", "maybe"),
                                ("steps-inf", "value", "inf"), ("ate-text", "value", "good")):
        bad = base.astype(str).copy()
        metric = "ate_m" if name == "ate-text" else ("recovery_rate" if name == "recovery-maybe" else "steps_to_recover")
        row = bad.index[bad.metric == metric][0] if name != "seeds-fraction" else 0
        bad.loc[row, column] = value
        bad.to_csv(inputs / f"baseline-{name}.csv", index=False)
    (inputs / "a-file").write_text("x")
    _damaged_results(inputs)
    _damaged_episodes(inputs, ep)
    return tmp_path


def _copy_good(inputs: Path, name: str) -> Path:
    dst = inputs / name
    dst.mkdir()
    os.system(f"cp -r {inputs / 'good'}/. {dst}")  # noqa: S605 (a test's own files)
    return dst


def _damaged_results(inputs: Path) -> None:
    """Results folders whose run.json, runs.csv or lock is damaged in one way each."""
    import json

    for name, record in (("json-list", []), ("json-empty", {}), ("json-noscenario", "drop"),
                         ("json-estimator-text", "estimator")):
        dst = _copy_good(inputs, name)
        path = next((dst / "runs").glob("*/run.json"))
        if record == "drop":
            record = json.loads(path.read_text())
            del record["scenario"]
        elif record == "estimator":
            record = {**json.loads(path.read_text()), "estimator": "odometry"}
        path.write_text(json.dumps(record))
        (dst / "run-dir").symlink_to(path.parent)  # for animate: the run folder by a fixed name
    text = (inputs / "good" / "runs.csv").read_text()
    _copy_good(inputs, "runs-cut")
    (inputs / "runs-cut" / "runs.csv").write_text(text[: text.index("\n") + 1 + len(text.split("\n")[1]) // 2])
    runs = pd.read_csv(inputs / "good" / "runs.csv")
    for name, column, value in (("ate-lots", "ate_m", "lots"), ("seed-text", "seed", "first"),
                                ("steps-text", "n_steps", "many")):
        _copy_good(inputs, name)
        bad = runs.astype(object).copy()
        bad.loc[0, column] = value
        bad.to_csv(inputs / name / "runs.csv", index=False)
    _copy_good(inputs, "dup-rows")
    pd.concat([runs] * 3).to_csv(inputs / "dup-rows" / "runs.csv", index=False)
    _copy_good(inputs, "seed-fraction")
    frac = runs.copy()
    frac["seed"] = 0.5
    frac.to_csv(inputs / "seed-fraction" / "runs.csv", index=False)
    (inputs / "lock-target").write_text("")
    (inputs / "lock-link").mkdir()
    (inputs / "lock-link" / ".lock").symlink_to(inputs / "lock-target")


def _damaged_episodes(inputs: Path, ep: Path) -> None:
    """Episode files whose checksum is right but whose metadata is not what an episode holds."""
    import json

    import numpy as np

    from scenarios.episode import content_checksum, save_arrays

    data = dict(np.load(ep))
    meta = json.loads(bytes(data.pop("meta")).decode())
    meta.pop("checksum")

    def write(name, new_meta):
        if isinstance(new_meta, dict):
            new_meta = {**new_meta, "checksum": content_checksum(new_meta, data)}
        save_arrays(inputs / f"ep-{name}.npz",
                    {**data, "meta": np.frombuffer(json.dumps(new_meta).encode(), dtype=np.uint8)})

    write("meta-list", [1, 2, 3])
    write("no-dt", {**meta, "setup": {k: v for k, v in meta["setup"].items() if k != "dt"}})
    write("dt-fast", {**meta, "setup": {**meta["setup"], "dt": "fast"}})
    write("dt-zero", {**meta, "setup": {**meta["setup"], "dt": 0.0}})
    write("kidnaps-text", {**meta, "kidnaps": "none"})
    write("kidnaps-short", {**meta, "kidnaps": [[3, 1.0]]})
    write("no-setup", {k: v for k, v in meta.items() if k != "setup"})
    write("pose-short", {**meta, "initial_pose": [1.0]})
    write("bounds-flat", {**meta, "setup": {**meta["setup"], "bounds": [0, 0, 0, 0]}})


@pytest.fixture
def env(inputs_root, tmp_path, monkeypatch):
    """The inputs, a fresh working folder as cwd and an empty episode cache inside ``tmp_path``."""
    (tmp_path / "work").mkdir()
    monkeypatch.chdir(tmp_path / "work")
    monkeypatch.setenv("RATSLAM2_CACHE", str(tmp_path / "cache"))
    monkeypatch.syspath_prepend(str(inputs_root / "in"))
    for name in MODULES:  # a module that failed to import is not cached, but be sure
        monkeypatch.delitem(__import__("sys").modules, name, raising=False)
    return inputs_root, tmp_path


def _cmp(*extra):
    return ["compare", "--workers", "1", "--no-progress", "--out", "{tmp}/out", *extra]


EP = "{tmp}/in/ep.npz"
CASES: list[tuple[str, list[str]]] = []
CASES += [(f"spec {k}", _cmp("--scenarios", f"{{tmp}}/in/spec-{k}.toml", "--estimators", "odometry"))
          for k in [*SPECS, "nonutf8"]]
CASES += [(f"show spec {k}", ["scenarios", "show", f"{{tmp}}/in/spec-{k}.toml"])
          for k in ("width-huge", "landmarks-overlap", "name-escapes", "visited-beyond-route")]
CASES += [(f"record spec {k}", ["scenarios", "record", f"{{tmp}}/in/spec-{k}.toml"])
          for k in ("steps-huge", "panels-huge", "name-absolute")]
CASES += [(f"family {k}", ["scenarios", "draw", f"{{tmp}}/in/family-{k}.toml", "--split", "test",
                           "--world", "0", "--out", "{tmp}/out.toml"]) for k in FAMILIES]
CASES += [(f"grid {k}", ["sweep", f"{{tmp}}/in/grid-{k}.toml", "--out", "{tmp}/out", "--workers", "1",
                         "--no-progress"]) for k in GRIDS]
CASES += [(f"estimator file {k}", _cmp("--scenarios", EP, "--estimators", f"{{tmp}}/in/est-{k}.toml"))
          for k in ESTIMATOR_FILES]
CASES += [(f"estimator module {k}", _cmp("--scenarios", EP, "--estimators", f"{k}:Estimator"))
          for k in MODULES]
CASES += [
    ("compare unknown scenario", _cmp("--scenarios", "nope")),
    ("compare missing toml", _cmp("--scenarios", "{tmp}/in/missing.toml")),
    ("compare missing npz", _cmp("--scenarios", "{tmp}/in/missing.npz")),
    ("compare unknown estimator", _cmp("--scenarios", EP, "--estimators", "nope")),
    ("compare unknown preset", _cmp("--scenarios", EP, "--estimators", "ekf:nope")),
    ("compare module missing", _cmp("--scenarios", EP, "--estimators", "no_such_module:X")),
    ("compare class missing", _cmp("--scenarios", EP, "--estimators", "os.path:NoSuchClass")),
    ("compare class path shape", _cmp("--scenarios", EP, "--estimators", "a:b:c")),
    ("compare seeds zero", _cmp("--scenarios", EP, "--seeds", "0")),
    ("compare seeds negative", _cmp("--scenarios", EP, "--seeds", "-1")),
    ("compare seeds huge", _cmp("--scenarios", EP, "--seeds", "100000000000")),
    ("compare seeds not a number", _cmp("--scenarios", EP, "--seeds", "x")),
    ("compare workers zero", _cmp("--scenarios", EP, "--workers", "0")),
    ("compare unknown family", _cmp("--family", "nope")),
    ("compare bad split", _cmp("--family", "rooms", "--split", "train")),
    ("compare worlds zero", _cmp("--family", "rooms", "--worlds", "0")),
    ("compare worlds huge", _cmp("--family", "rooms", "--worlds", "100000000")),
    ("compare world ref bad split", _cmp("--scenarios", "rooms:train:1")),
    ("compare world ref unknown family", _cmp("--scenarios", "nope:test:1")),
    ("compare world ref unknown axis", _cmp("--scenarios", "rooms+shiny:test:1")),
    ("compare world ref axis twice", _cmp("--scenarios", "rooms+textured+plain:test:1")),
    ("compare unknown appearance", _cmp("--family", "rooms", "--worlds", "1", "--appearance", "shiny")),
    ("compare unknown camera", _cmp("--family", "rooms", "--worlds", "1", "--camera", "fisheye")),
    ("scenarios draw unknown appearance", ["scenarios", "draw", "rooms", "--split", "test", "--world",
                                           "0", "--appearance", "shiny"]),
    ("scenarios draw unknown camera", ["scenarios", "draw", "rooms", "--split", "test", "--world",
                                       "0", "--camera", "fisheye"]),
    ("compare unknown option", _cmp("--bogus")),
    ("scenarios show unknown", ["scenarios", "show", "nope"]),
    ("scenarios record unknown", ["scenarios", "record", "nope"]),
    ("scenarios draw unknown family", ["scenarios", "draw", "nope", "--split", "test", "--world", "0"]),
    ("scenarios draw bad split", ["scenarios", "draw", "rooms", "--split", "x", "--world", "0"]),
    ("scenarios draw negative world", ["scenarios", "draw", "rooms", "--split", "test", "--world", "-1"]),
    ("scenarios unknown action", ["scenarios", "nope"]),
    ("estimators show unknown", ["estimators", "show", "nope"]),
    ("report missing folder", ["report", "{tmp}/in/nope"]),
    ("report empty folder", ["report", "{tmp}/in/empty"]),
    ("report garbage runs.csv", ["report", "{tmp}/in/garbage", "--out", "{tmp}/out"]),
    ("report runs.csv without ate_m", ["report", "{tmp}/in/no-ate", "--out", "{tmp}/out"]),
    ("report run_id outside", ["report", "{tmp}/in/run-id-out", "--out", "{tmp}/out"]),
    ("report bad run.json", ["report", "{tmp}/in/bad-json", "--out", "{tmp}/out"]),
    ("report bad trajectory", ["report", "{tmp}/in/bad-trajectory", "--out", "{tmp}/out"]),
    ("report out is a file", ["report", "{tmp}/in/good", "--out", "{tmp}/in/a-file"]),
    ("regress missing results", ["regress", "{tmp}/in/nope", "--baseline", "{tmp}/in/baseline.csv"]),
    ("regress missing baseline", ["regress", "{tmp}/in/good", "--baseline", "{tmp}/in/nope.csv"]),
    ("regress duplicate rows", ["regress", "{tmp}/in/good", "--baseline", "{tmp}/in/baseline-dup.csv"]),
    ("regress nan baseline", ["regress", "{tmp}/in/good", "--baseline", "{tmp}/in/baseline-nan.csv"]),
    ("regress missing column", ["regress", "{tmp}/in/good", "--baseline", "{tmp}/in/baseline-nocol.csv"]),
    ("regress unknown metric", ["regress", "{tmp}/in/good", "--baseline", "{tmp}/in/baseline-metric.csv"]),
    ("regress garbage baseline", ["regress", "{tmp}/in/good", "--baseline", "{tmp}/in/baseline-garbage.csv"]),
    ("regress garbage results", ["regress", "{tmp}/in/garbage", "--baseline", "{tmp}/in/baseline.csv"]),
    ("regress tolerance not a number", ["regress", "{tmp}/in/good", "--baseline", "{tmp}/in/baseline.csv",
                                        "--tolerance", "x"]),
    ("regress tolerance negative", ["regress", "{tmp}/in/good", "--baseline", "{tmp}/in/baseline.csv",
                                    "--tolerance", "-1"]),
    ("regress tolerance unknown metric", ["regress", "{tmp}/in/good", "--baseline",
                                          "{tmp}/in/baseline.csv", "--tolerance", "ate=0.1"]),
    ("regress abs tolerance shape", ["regress", "{tmp}/in/good", "--baseline", "{tmp}/in/baseline.csv",
                                     "--abs-tolerance", "ate_m"]),
    ("regress update into a folder", ["regress", "{tmp}/in/good", "--baseline", "{tmp}/in/empty",
                                      "--update"]),
    ("sweep missing grid", ["sweep", "{tmp}/in/nope.toml"]),
    ("sweep address without dask", ["sweep", "{tmp}/in/grid-seeds-zero.toml", "--address", "tcp://x:1"]),
    ("scaffold too big", ["scaffold", "info", "--modules", "1000x1000x1000"]),
    ("scaffold bad modules", ["scaffold", "info", "--modules", "abc"]),
    ("scaffold nh zero", ["scaffold", "info", "--modules", "3x3x3", "--nh", "0"]),
    ("scaffold bad init", ["scaffold", "info", "--init", "foo"]),
    ("experiment unknown", ["experiment", "nope"]),
    ("bench unknown", ["bench", "nope"]),
    ("calibrate bad mode", ["calibrate", "--mode", "flying"]),
    ("unknown command", ["nope"]),
]
CASES += [(f"report {k}", ["report", f"{{tmp}}/in/{k}", "--out", "{tmp}/out"])
          for k in ("json-list", "json-empty", "json-noscenario", "json-estimator-text", "runs-cut",
                    "ate-lots", "seed-text", "steps-text")]
CASES += [(f"animate {k}", ["animate", f"{{tmp}}/in/{k}/run-dir", "--out", "{tmp}/out.gif"])
          for k in ("json-list", "json-empty", "json-noscenario", "json-estimator-text")]
CASES += [(f"regress baseline {k}", ["regress", "{tmp}/in/good", "--baseline", f"{{tmp}}/in/baseline-{k}.csv"])
          for k in ("seeds-fraction", "recovery-maybe", "steps-inf", "ate-text")]
CASES += [(f"regress results {k}", ["regress", f"{{tmp}}/in/{k}", "--baseline", "{tmp}/in/baseline.csv"])
          for k in ("runs-cut", "ate-lots", "dup-rows", "seed-fraction", "seed-text")]
CASES += [(f"episode {k}", _cmp("--scenarios", f"{{tmp}}/in/ep-{k}.npz", "--seeds", "1"))
          for k in ("meta-list", "no-dt", "dt-fast", "dt-zero", "kidnaps-text", "kidnaps-short",
                    "no-setup", "pose-short", "bounds-flat")]
CASES += [(f"episode {k} named", _cmp("--scenarios", f"{{tmp}}/in/ep-{k}.npz", "--estimators", "odometry"))
          for k in ("meta-list", "no-dt", "kidnaps-short")]
CASES += [
    ("regress header-only baseline allow-new", ["regress", "{tmp}/in/good", "--baseline",
                                                "{tmp}/in/baseline-header.csv", "--allow-new"]),
    ("regress header-only baseline", ["regress", "{tmp}/in/good", "--baseline", "{tmp}/in/baseline-header.csv"]),
    ("compare lock is a link", ["compare", "--workers", "1", "--no-progress", "--out", "{tmp}/in/lock-link",
                                "--scenarios", EP, "--estimators", "odometry", "--seeds", "1"]),
    ("compare good and failing estimators", _cmp("--scenarios", EP, "--estimators", "odometry",
                                                 "stepraises:Estimator", "--seeds", "1")),
    ("compare good and camera estimators", _cmp("--scenarios", EP, "--estimators", "odometry",
                                                "camerauser:Estimator", "--seeds", "1")),
    ("compare camera estimator on plaza1", _cmp("--scenarios", "plaza1", "--estimators", "ratslam", "--seeds", "1")),
    ("compare ratslam2 on plaza1", _cmp("--scenarios", "plaza1", "--estimators", "ratslam2", "--seeds", "1")),
    ("compare ekf on plaza1", _cmp("--scenarios", "plaza1", "--estimators", "odometry", "ekf", "--seeds", "1")),
    ("compare visual-graph on an episode without a camera", _cmp("--scenarios", EP, "--estimators", "visual-graph")),
    ("compare range ekf on an episode without ranges", _cmp("--scenarios", EP, "--estimators", "ekf-ranges")),
    ("sweep dashboard not a port", ["sweep", "{tmp}/in/grid-seeds-zero.toml", "--dashboard", "127.0.0.1:notaport"]),
    ("sweep dashboard port too big", ["sweep", "{tmp}/in/grid-seeds-zero.toml", "--dashboard", "127.0.0.1:99999"]),
    ("sweep dashboard no host", ["sweep", "{tmp}/in/grid-seeds-zero.toml", "--dashboard", "8787"]),
    ("sweep dry-run unknown scenario", ["sweep", "{tmp}/in/grid-unknown-scenario.toml", "--dry-run"]),
    ("experiment unknown option", ["experiment", "closure-ceiling", "--set", "nosuch=1"]),
    ("experiment option for another", ["experiment", "seed-slam", "--set", "inits=sparse"]),
    ("scenarios show negative seed", ["scenarios", "show", "plaza1", "--seed", "-3"]),
    ("scenarios record negative seed", ["scenarios", "record", "tiny", "--seed", "-3"]),
    ("scenarios check unknown family", ["scenarios", "check", "nope", "--worlds", "1"]),
    ("scenarios check worlds zero", ["scenarios", "check", "rooms", "--worlds", "0"]),
    ("scenarios check record too many", ["scenarios", "check", "rooms", "--worlds", "2", "--record", "3"]),
    ("compare rerun unknown scenario", _cmp("--scenarios", "nope", "--rerun")),
]


def _tree(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


@pytest.mark.parametrize("argv", [c[1] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_exit_2_and_leaves_nothing(env, capsys, argv):
    inputs, here = env
    argv = [a.replace("{tmp}", str(here if a.startswith("{tmp}/out") else inputs)) for a in argv]
    before = _tree(inputs) | _tree(here)
    capsys.readouterr()
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own usage errors
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("ratslam2: error:"), err
    assert "Traceback" not in err
    after = _tree(inputs) | _tree(here)
    assert after - before == set(), f"left behind: {sorted(after - before)}"

def test_the_table_holds_more_than_two_hundred_cases():
    assert len(CASES) > 200
