"""Seed-shared recording: a kept noise-free trace gives every seed the episode record() makes."""

from __future__ import annotations

import hashlib
import json
import warnings

import numpy as np
import pytest

import scenarios.record as rec
from scenarios.episode import load_arrays
from scenarios.family import load_family
from scenarios.record import CacheWarning, cache_path, episode_for, record, record_traced
from scenarios.spec_io import load_spec, parse_spec, spec_to_toml
from scenarios.trace import trace_path

SMALL = """
name = "small"
description = "a small kinematic family for tests"
[arena]
width = [6.0, 7.0]
height = [6.0, 7.0]
[pillars]
count = [2, 3]
min_spacing = 2.0
[route]
steps = [40, 60]
min_leg = 1.5
[kidnap]
kinds = ["visited"]
[robot]
modes = ["kinematic"]
[sensors.camera]
width = 16
height = 12
[odometry]
translation_fraction = 0.02
"""


def _payload(path):
    """Every array of a saved episode, the metadata included, as bytes."""
    return {name: (a.dtype.str, a.shape, a.tobytes()) for name, a in load_arrays(path).items()}


def _same_as_recorded(spec, seed, path, tmp_path):
    fresh = record(spec, seed).save(tmp_path / f"fresh-{seed}.npz")
    assert _payload(path) == _payload(fresh)


@pytest.fixture
def family_world(tmp_path):
    (tmp_path / "small.toml").write_text(SMALL)
    spec = load_family(tmp_path / "small.toml").draw("test", 1)
    path = tmp_path / "world.toml"
    path.write_text(spec_to_toml(spec, header="a drawn world"))
    return str(path)


@pytest.mark.parametrize("which", ["tiny", "family"])
def test_the_second_seed_is_made_from_the_kept_trace_and_is_the_recorded_episode(
        which, family_world, tmp_path, monkeypatch):
    name = "tiny" if which == "tiny" else family_world
    spec = load_spec(name)
    cache = tmp_path / "cache"
    episode_for(name, 0, cache)
    assert trace_path(spec, cache).is_file()
    made = []
    original = rec.record_traced
    monkeypatch.setattr(rec, "record_traced", lambda *a, **k: made.append(a) or original(*a, **k))
    episode_for(name, 1, cache)  # from the trace: no simulation
    assert made == []
    for seed in (0, 1):
        _same_as_recorded(spec, seed, cache_path(spec, seed, cache), tmp_path)
    a, b = (_payload(cache_path(spec, s, cache)) for s in (0, 1))
    assert a["truth"] == b["truth"] and a["odometry"] != b["odometry"]  # only the noise differs


def test_a_recording_that_draws_from_the_world_stream_keeps_no_trace(tmp_path):
    spec = parse_spec({
        "name": "tour",
        "world": {"width": 6.0, "height": 6.0, "landmarks": [{"id": 1, "x": 4.0, "y": 4.0}]},
        "robot": {"mode": "kinematic", "start": {"x": 1.0, "y": 1.0, "theta_deg": 0.0}},
        "sensors": {"camera": {"enabled": False}},
        "trajectory": [{"kind": "random_tour", "steps": 30, "speed": 0.5}],
    })
    _, _, shared = record_traced(spec, 0)
    assert not shared
    path = tmp_path / "tour.toml"
    path.write_text(spec_to_toml(spec, header="a random tour"))
    episode_for(str(path), 0, tmp_path / "cache")
    assert not trace_path(spec, tmp_path / "cache").exists()
    assert record(spec, 0).truth.tolist() != record(spec, 1).truth.tolist()  # the tour differs


def test_a_damaged_trace_is_recorded_again_with_a_warning(tmp_path):
    spec = load_spec("tiny")
    cache = tmp_path / "cache"
    episode_for("tiny", 0, cache)
    where = trace_path(spec, cache)
    arrays = load_arrays(where)
    meta = json.loads(bytes(arrays["meta"]).decode())
    arrays["truth"] = arrays["truth"] + 1.0  # the truth moved by 1 m
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez_compressed(where, **arrays)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        episode_for("tiny", 1, cache)
    assert any(issubclass(w.category, CacheWarning) and "checksum" in str(w.message) for w in caught)
    _same_as_recorded(spec, 1, cache_path(spec, 1, cache), tmp_path)


#: sha256 (first 16 hex digits) of every array of the episode but its metadata, made by the
#: recorder before recordings were split into a trace and its noise (commit 1368520): the
#: kept-trace path must reproduce those episodes, not only agree with itself.
RECORDED_BEFORE_TRACES = {
    ("tiny", 0): "7222ff0547820f8d",
    ("tiny", 1): "c0625515a43ac5b1",
    ("rooms:test:0", 0): "f4161847929a3f52",
    ("rooms:test:0", 1): "ab5dced12354665b",
}


def _digest(path) -> str:
    h = hashlib.sha256()
    arrays = load_arrays(path)
    for name in sorted(arrays):
        if name == "meta":
            continue
        a = arrays[name]
        for part in (name.encode(), a.dtype.str.encode(), str(a.shape).encode(), a.tobytes()):
            h.update(part)
    return h.hexdigest()[:16]


@pytest.mark.parametrize("name", ["tiny", "rooms:test:0"])
def test_episodes_made_over_a_kept_trace_are_those_the_recorder_made_before(name, tmp_path):
    cache = tmp_path / "cache"
    for seed in (0, 1):  # seed 1 is made from seed 0's kept trace
        episode_for(name, seed, cache)
        assert _digest(cache_path(load_spec(name), seed, cache)) == RECORDED_BEFORE_TRACES[(name, seed)]
    assert trace_path(load_spec(name), cache).is_file()
