"""ratslam2.core.paths: no name can make a path leave its folder."""

import pytest

from ratslam2.core.paths import MAX_NAME, inside, safe_name

HOSTILE = ["../../../../elsewhere/x", "/etc/passwd", "..", ".", "", "a/../../b", "C:\\x\\y",
           "name\x00with-nul", "..hidden", "x" * 500, "тест", "a b", "-.-"]


@pytest.mark.parametrize("name", HOSTILE)
def test_a_hostile_name_becomes_one_plain_file_name_inside_the_folder(tmp_path, name):
    safe = safe_name(name)
    assert safe and "/" not in safe and "\\" not in safe and "\x00" not in safe
    assert safe not in (".", "..") and not safe.startswith((".", "-"))
    assert len(safe) <= MAX_NAME
    assert inside(tmp_path, tmp_path / safe).parent == tmp_path.resolve()


def test_plain_names_are_kept_and_changed_ones_do_not_collide():
    assert safe_name("square-loop") == "square-loop"
    assert safe_name("rooms-test-7") == "rooms-test-7"
    assert safe_name("a/b") != safe_name("a-b") and safe_name("a/b") != safe_name("a b")
    assert safe_name("a/b") == safe_name("a/b")


def test_inside_refuses_escapes_and_links_out(tmp_path):
    (tmp_path / "d").mkdir()
    assert inside(tmp_path, "d/x") == (tmp_path / "d" / "x").resolve()
    for bad in ("../x", "/etc/passwd", "d/../../x"):
        with pytest.raises(ValueError, match="outside"):
            inside(tmp_path, bad, "run_id")
    (tmp_path / "link").symlink_to("/tmp")
    with pytest.raises(ValueError, match="outside"):
        inside(tmp_path, "link/x")
