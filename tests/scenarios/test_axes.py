"""The appearance and camera axes: paired worlds, the panorama's geometry, textures, round trips."""

import dataclasses
import math

import numpy as np
import pytest

from ratslam2.core.interface import Pose2
from ratslam2.core.setup import CameraSetup
from scenarios.appearance import Appearance, floor_texture, surface_texture
from scenarios.bullet import connect
from scenarios.family import load_family, parse_world_ref, world_ref
from scenarios.panorama import column_angles
from scenarios.record import record, setup_for
from scenarios.sensors import render_camera
from scenarios.spec import CameraSpec, Landmark, WorldSpec, spec_to_dict
from scenarios.spec_io import load_spec
from scenarios.world import build_world

PAIRED = """
name = "paired"
description = "a small physics family with a kidnap, for the axes' tests"
[arena]
width = [6.0, 6.5]
height = [6.0, 6.5]
[pillars]
count = [2, 2]
min_spacing = 2.0
[route]
steps = [40, 50]
min_leg = 1.5
[kidnap]
kinds = ["visited"]
[robot]
modes = ["physics"]
[sensors.camera]
width = 16
height = 12
[odometry]
translation_fraction = 0.02
rotation_floor = 0.002
"""

TINY_HASH = "7b7eeb7ade69320c"
ROOMS_TEST_0_HASH = "6cfc870c35ac58d5"
AXES = [("plain", "forward"), ("textured", "forward"), ("plain", "panoramic"),
        ("textured", "panoramic")]


@pytest.fixture(scope="module")
def paired(tmp_path_factory):
    path = tmp_path_factory.mktemp("paired") / "paired.toml"
    path.write_text(PAIRED)
    return load_family(path)


def _without_axes(spec) -> dict:
    d = spec_to_dict(spec)
    for key in ("name", "description"):
        d.pop(key)
    d["world"].pop("appearance", None)
    d["sensors"].pop("camera")
    return d


def test_world_refs_name_the_axes_in_any_order_and_refuse_unknown_ones():
    assert world_ref("rooms", "test", 7) == "rooms:test:7"
    assert world_ref("rooms", "test", 7, "textured", "panoramic") == "rooms+textured+panoramic:test:7"
    assert world_ref("rooms", "test", 7, camera="panoramic") == "rooms+panoramic:test:7"
    for text in ("rooms+panoramic+textured:test:7", "rooms+textured+panoramic:test:7"):
        ref = parse_world_ref(text)
        assert (ref.family, ref.split, ref.world, ref.appearance, ref.camera) == (
            "rooms", "test", 7, "textured", "panoramic")
        assert ref.label == "rooms+textured+panoramic"
    ref = parse_world_ref("rooms+plain+forward:tune:2")
    assert (ref.appearance, ref.camera, ref.label) == ("plain", "forward", "rooms")
    with pytest.raises(ValueError, match="unknown axis 'shiny'"):
        parse_world_ref("rooms+shiny:test:1")
    with pytest.raises(ValueError, match="appearance is given twice"):
        parse_world_ref("rooms+textured+plain:test:1")
    with pytest.raises(ValueError, match="camera must be one of"):
        world_ref("rooms", "test", 1, camera="fisheye")


@pytest.mark.parametrize("family", ["rooms", "kidnap", "aliased", "long"])
def test_a_world_index_has_one_geometry_route_and_kidnaps_under_every_axis(family):
    fam = load_family(family)
    for world in (0, 3):
        specs = {axes: fam.draw("test", world, *axes) for axes in AXES}
        plain = _without_axes(specs[("plain", "forward")])
        for axes, spec in specs.items():
            assert _without_axes(spec) == plain, axes
            assert spec.world.appearance.textured == (axes[0] == "textured")
            assert spec.sensors.camera.panoramic == (axes[1] == "panoramic")
        assert specs[("plain", "forward")] == fam.draw("test", world)
        # The texture seed is the world's, whatever the camera.
        assert (specs[("textured", "forward")].world.appearance
                == specs[("textured", "panoramic")].world.appearance)
    assert (fam.draw("test", 0, "textured").world.appearance.seed
            != fam.draw("test", 1, "textured").world.appearance.seed)


def test_recorded_truth_odometry_landmarks_and_kidnaps_are_identical_under_every_axis(paired):
    episodes = {axes: record(paired.draw("test", 0, *axes), 3) for axes in AXES}
    ref = episodes[("plain", "forward")]
    assert len(ref.kidnaps) == 1
    for axes, ep in episodes.items():
        for name in ("times", "odometry", "truth", "landmarks"):
            assert getattr(ep, name).tobytes() == getattr(ref, name).tobytes(), (axes, name)
        assert [(k.step, k.pose) for k in ep.kidnaps] == [(k.step, k.pose) for k in ref.kidnaps]
    assert episodes[("plain", "panoramic")].images.shape[1:] == (20, 96, 3)
    assert episodes[("textured", "forward")].images.shape[1:] == (12, 16, 3)
    # The textures change what the camera sees.
    diff = np.abs(episodes[("textured", "forward")].images.astype(int) - ref.images.astype(int))
    assert diff.mean() > 10


def test_the_panoramic_camera_is_told_as_a_360_degree_panorama(paired):
    setup = setup_for(paired.draw("test", 0, camera="panoramic"))
    assert setup.camera.field_of_view == pytest.approx(2 * math.pi)
    assert setup.camera.panoramic
    assert not setup_for(paired.draw("test", 0)).camera.panoramic
    assert CameraSetup(64, 48, 2 * math.pi - 1e-10).panoramic
    assert not CameraSetup(64, 48, math.radians(300)).panoramic


@pytest.fixture(scope="module")
def beacon_world():
    """A plain 8 x 8 m kinematic-free world with a red pillar east and a green one north of the
    centre, and a textured copy."""
    pillars = (Landmark(0, 6.0, 4.0, color=(1.0, 0.0, 0.0), radius=0.3),
               Landmark(1, 4.0, 6.0, color=(0.0, 1.0, 0.0), radius=0.3))
    out = {}
    for kind in ("plain", "textured"):
        spec = WorldSpec(width=8.0, height=8.0, wall_colors=((0.5, 0.5, 0.5),) * 4, landmarks=pillars,
                         appearance=Appearance(kind=kind, seed=4))
        client = connect()
        from scenarios.spec import StartPose

        build_world(client, spec, StartPose(4.0, 4.0), np.random.default_rng(0))
        out[kind] = client
    yield out
    for client in out.values():
        client.disconnect()


def test_the_panorama_centre_column_looks_ahead_and_its_left_sees_left(beacon_world):
    client = beacon_world["plain"]
    cam = CameraSpec(kind="panoramic")
    img = render_camera(client, Pose2(4.0, 4.0, 0.0), cam).astype(int)  # facing the red pillar
    row = img[cam.height // 2]
    red = np.flatnonzero((row[:, 0] > 150) & (row[:, 1] < 60) & (row[:, 2] < 60))
    green = np.flatnonzero((row[:, 1] > 150) & (row[:, 0] < 60) & (row[:, 2] < 60))
    angles = column_angles(cam.width)
    assert cam.width // 2 in red and abs(angles[red]).max() < math.radians(15)
    # The green pillar is 90 degrees to the left: a quarter of the strip left of centre.
    assert abs(np.degrees(angles[green]).mean() - 90.0) < 5.0
    assert green.mean() < cam.width // 2


@pytest.mark.parametrize("kind", ["plain", "textured"])
def test_a_pure_rotation_of_the_robot_is_a_roll_of_the_panorama(beacon_world, kind):
    client = beacon_world[kind]
    cam = CameraSpec(kind="panoramic")
    w = cam.width
    base = render_camera(client, Pose2(3.3, 4.6, 0.4), cam).astype(int)
    for k in (w // cam.views, 2 * w // cam.views, 5, -7):
        turned = render_camera(client, Pose2(3.3, 4.6, 0.4 + 2 * math.pi * k / w), cam).astype(int)
        errors = [np.abs(turned - np.roll(base, shift, axis=1)).mean() for shift in range(w)]
        assert int(np.argmin(errors)) == k % w, k
        if k % (w // cam.views) == 0:  # the same views rendered: the same image, rolled
            assert errors[k % w] < 0.5
        else:
            assert errors[k % w] < 0.25 * np.median(errors)


def test_textures_are_deterministic_alike_for_alike_surfaces_and_different_otherwise():
    app = Appearance(kind="textured", seed=11)
    a = surface_texture(app, (0.8, 0.2, 0.2), (1, 0, 4), 48, 96)
    assert a.shape == (48, 96, 3) and a.dtype == np.uint8
    assert np.array_equal(a, surface_texture(app, (0.8, 0.2, 0.2), (1, 0, 4), 48, 96))
    others = [surface_texture(app, (0.8, 0.2, 0.2), (1, 1, 4), 48, 96),
              surface_texture(app, (0.2, 0.8, 0.2), (1, 0, 4), 48, 96),
              surface_texture(Appearance(kind="textured", seed=12), (0.8, 0.2, 0.2), (1, 0, 4), 48, 96)]
    for other in others:
        assert np.abs(a.astype(int) - other.astype(int)).mean() > 5
    floor = floor_texture(Appearance(kind="textured", seed=3, symmetric=True), 33, 40)
    assert np.array_equal(floor, floor[::-1, ::-1])
    assert not np.array_equal(floor_texture(Appearance(kind="textured", seed=3), 33, 40)[::-1, ::-1],
                              floor_texture(Appearance(kind="textured", seed=3), 33, 40))


def _mirror_views(kind: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Views from a pose, its point-symmetric twin and an unrelated pose in a mirrored world."""
    from scenarios.spec import StartPose

    s, e = (0.8, 0.3, 0.2), (0.2, 0.4, 0.8)
    pillars = (Landmark(0, 2.5, 3.0, color=(0.9, 0.9, 0.1)), Landmark(1, 7.5, 5.0, color=(0.9, 0.9, 0.1)))
    spec = WorldSpec(width=10.0, height=8.0, wall_colors=(s, e, s, e), wall_panels=3,
                     landmarks=pillars, appearance=Appearance(kind=kind, seed=5, symmetric=True))
    client = connect()
    try:
        build_world(client, spec, StartPose(1.0, 1.0), np.random.default_rng(0))
        cam = CameraSpec(width=32, height=24)
        return tuple(render_camera(client, pose, cam).astype(int) for pose in (
            Pose2(3.0, 2.0, 0.7), Pose2(7.0, 6.0, 0.7 + math.pi), Pose2(3.0, 6.0, 0.7)))
    finally:
        client.disconnect()


def test_a_mirrored_textured_world_looks_alike_from_point_symmetric_poses():
    # TinyRenderer's light comes from one fixed direction, so walls facing opposite ways are
    # shaded apart a little in the plain world too: textures must not add to that.
    plain = _mirror_views("plain")
    here, mirror, elsewhere = _mirror_views("textured")
    alike = np.abs(here - mirror).mean()
    assert alike < np.abs(plain[0] - plain[1]).mean() + 1.0
    assert np.abs(here - elsewhere).mean() > 5 * alike
    assert np.abs(here - plain[0]).mean() > 5 * alike  # and the textures are there


def test_plain_specs_keep_their_data_and_hash():
    # Hashes computed by the code before the axes existed.
    assert load_spec("tiny").hash == TINY_HASH
    assert load_spec("rooms:test:0").hash == ROOMS_TEST_0_HASH
    d = spec_to_dict(load_spec("tiny"))
    assert "appearance" not in d["world"] and "kind" not in d["sensors"]["camera"]
    textured = dataclasses.replace(load_spec("tiny").world, appearance=Appearance(kind="textured"))
    assert dataclasses.replace(load_spec("tiny"), world=textured).hash != TINY_HASH


def test_a_textured_panoramic_world_drawn_to_toml_replays_bit_identically(paired, tmp_path):
    from analysis.cli import main

    out = tmp_path / "world.toml"
    fam_path = tmp_path / "paired.toml"
    fam_path.write_text(PAIRED)
    assert main(["scenarios", "draw", str(fam_path), "--split", "test", "--world", "1",
                 "--appearance", "textured", "--camera", "panoramic", "--out", str(out)]) == 0
    drawn = paired.draw("test", 1, "textured", "panoramic")
    back = load_spec(out)
    assert back == drawn and back.hash == drawn.hash
    a, b = record(back, 0), record(drawn, 0)
    for name in ("odometry", "truth", "landmarks", "images"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name


def test_a_family_appearance_table_sets_its_textured_worlds_textures(paired, tmp_path):
    path = tmp_path / "striped.toml"
    path.write_text(PAIRED.replace('name = "paired"', 'name = "striped"')
                    + '[appearance]\nkinds = ["stripes"]\ntexels_per_m = 16.0\n')
    fam = load_family(path)
    app = fam.draw("test", 0, "textured").world.appearance
    assert (app.kind, app.kinds, app.texels_per_m, app.symmetric) == ("textured", ("stripes",), 16.0, False)
    assert fam.draw("test", 0).world.appearance == Appearance()
    assert load_family("aliased").draw("test", 0, "textured").world.appearance.symmetric
