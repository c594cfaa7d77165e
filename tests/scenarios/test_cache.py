"""The episode cache: a corrupted or tampered file is named in a warning and recorded again."""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest

from scenarios.episode import Episode
from scenarios.record import CacheWarning, cache_path, episode_for
from scenarios.spec_io import load_spec

SCENARIO = "seed-kidnap"  # kinematic, 35 steps: records in well under a second


def _truncate(path):
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _flip(path):
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))


def _empty(path):
    path.write_bytes(b"")


def _tamper(path):
    """A valid file whose truth was moved by 1 m: the checksum no longer matches."""
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["truth"] = arrays["truth"] + np.array([1.0, 0.0, 0.0])
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    path.write_bytes(buf.getvalue())


def _other_seed(path):
    """A genuine episode of another seed renamed into this one's place."""
    other = cache_path(load_spec(SCENARIO), 1, path.parent)
    episode_for(SCENARIO, 1, path.parent)
    path.write_bytes(other.read_bytes())


def _folder(path):
    """A folder where the entry's file belongs."""
    path.unlink()
    path.mkdir()
    (path / "stray").write_text("x")


@pytest.mark.parametrize("damage", [_truncate, _flip, _empty, _tamper, _other_seed, _folder])
def test_a_damaged_cached_episode_is_named_and_recorded_again(tmp_path, damage):
    good = episode_for(SCENARIO, 0, tmp_path)
    path = cache_path(load_spec(SCENARIO), 0, tmp_path)
    damage(path)
    with pytest.warns(CacheWarning, match=str(path)):
        again = episode_for(SCENARIO, 0, tmp_path)
    np.testing.assert_array_equal(again.truth, good.truth)
    np.testing.assert_array_equal(again.odometry, good.odometry)
    assert Episode.load(path).spec_hash == good.spec_hash  # the file itself was repaired


def test_a_tampered_file_is_refused_by_load(tmp_path):
    episode_for(SCENARIO, 0, tmp_path)
    path = cache_path(load_spec(SCENARIO), 0, tmp_path)
    _tamper(path)
    with pytest.raises(ValueError, match="checksum mismatch"):
        Episode.load(path)
    with zipfile.ZipFile(path) as z:
        assert "meta.npy" in z.namelist()
    meta = json.loads(bytes(np.load(path)["meta"]).decode())
    assert len(meta["checksum"]) == 64


def test_no_scenario_name_makes_the_cache_write_outside_its_folder(tmp_path):
    from scenarios.spec import spec_to_dict
    from scenarios.spec_io import parse_spec

    data = spec_to_dict(load_spec(SCENARIO))
    for hostile in ("../../../../elsewhere/x", "/abs/x", "a/b", "..", "x" * 300):
        data["name"] = hostile
        with pytest.raises(ValueError, match="name must be a plain name"):
            parse_spec(data)
