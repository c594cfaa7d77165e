"""The original RatSLAM's local view cells: templates re-activated by a repeated view."""

import numpy as np
import pytest

from baselines.ratslam.local_view import LocalView, LocalViewConfig, template_errors
from baselines.ratslam.template_match import best_template, lower_bounds, template_keys


def _scene(seed, width=72, height=48):
    """A random scene of 2 x 2 pixel blocks, so a 2-pixel image shift is 1 template column."""
    rng = np.random.default_rng(seed)
    blocks = rng.integers(0, 256, size=(height // 2, width // 2, 3), dtype=np.uint8)
    return np.repeat(np.repeat(blocks, 2, axis=0), 2, axis=1)


def _noisy(img, seed, amp=3):
    rng = np.random.default_rng(seed)
    return np.clip(img.astype(int) + rng.integers(-amp, amp + 1, size=img.shape), 0, 255).astype(np.uint8)


def test_a_repeated_view_reactivates_its_template_and_makes_no_new_one():
    lv = LocalView(LocalViewConfig(), decay_floor=1.0)
    a, b = _scene(1)[:, :64], _scene(2)[:, :64]
    assert lv.observe(a, np.zeros(3))[::2] == (0, True)
    assert lv.observe(b, np.ones(3))[::2] == (1, True)
    vt, err, new = lv.observe(_noisy(a, 3), np.full(3, 5.0))
    assert (vt, new) == (0, False) and err <= 0.03
    assert lv.n == 2 and np.allclose(lv.cells[0], 0.0)  # learned where it was first seen


def test_a_view_shifted_sideways_matches_within_vt_shift_match_only():
    scene = _scene(4)
    left, right = scene[:, 4:68], scene[:, 0:64]  # 4 px = 2 template columns apart
    lv = LocalView(LocalViewConfig(vt_shift_match=2), decay_floor=1.0)
    lv.observe(left, np.zeros(3))
    assert lv.observe(right, np.zeros(3))[::2] == (0, False)
    rigid = LocalView(LocalViewConfig(vt_shift_match=0), decay_floor=1.0)
    rigid.observe(left, np.zeros(3))
    assert rigid.observe(right, np.zeros(3))[::2] == (1, True)


def test_template_errors_is_the_mean_absolute_difference_at_the_best_shift():
    rng = np.random.default_rng(0)
    view = rng.random((4, 10))
    shifted = np.roll(view, 1, axis=1)
    out = template_errors(np.stack([view, view + 0.1, shifted]), view, shift=2, step=1)
    assert out[0] == pytest.approx(0.0) and out[1] == pytest.approx(0.1)
    assert out[2] == pytest.approx(0.0)  # shift 1 is within +-2
    assert template_errors(shifted[None], view, shift=0, step=1)[0] == pytest.approx(np.abs(shifted - view).mean())


def test_an_active_template_injects_less_each_step_and_a_recent_one_none():
    lv = LocalView(LocalViewConfig(), decay_floor=1.0)
    for k in range(12):
        lv.observe(_scene(10 + k)[:, :64], np.zeros(3))
    assert lv.energy(11, None, 0.15, 10) == 0.0  # among the 10 newest
    first = lv.energy(0, None, 0.15, 10)
    assert first == pytest.approx(0.15 * (30 - np.exp(1.2)) / 30)
    again = lv.energy(0, 0, 0.15, 10)
    third = lv.energy(0, 0, 0.15, 10)
    assert first > again > 0 and third == 0.0
    for _ in range(100):
        lv.restore(0.05)
    assert lv.energy(0, None, 0.15, 10) == pytest.approx(first)


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("vt_shift_match", 16, r"ratslam\.local_view\.vt_shift_match must be an integer in \[0, 15\]"),
        ("image_crop_x_max", 0, r"ratslam\.local_view\.image_crop_x_max must be -1 or > image_crop_x_min"),
        ("vt_match_threshold", -0.1, r"ratslam\.local_view\.vt_match_threshold must be >= 0"),
        ("template_x_size", 0, r"ratslam\.local_view\.template_x_size must be an integer >= 1"),
    ],
)
def test_bad_local_view_settings_are_one_line_errors(field, value, message):
    with pytest.raises(ValueError, match=message) as err:
        LocalViewConfig(**{field: value})
    assert "\n" not in str(err.value)


def test_colour_templates_tell_apart_views_that_look_alike_in_grey():
    from ratslam2.core.images import grey

    red = np.zeros((48, 64, 3), dtype=np.uint8)
    red[..., 0] = 200
    level = int(round(255 * grey(red)[0, 0]))  # a grey of the same luma
    flat = np.full((48, 64, 3), level, dtype=np.uint8)
    for colour, expected in ((False, (0, False)), (True, (1, True))):
        lv = LocalView(LocalViewConfig(vt_colour=colour), decay_floor=1.0)
        lv.observe(red, np.zeros(3))
        assert lv.observe(flat, np.zeros(3))[::2] == expected
    assert LocalView(LocalViewConfig(vt_colour=True), 1.0).view(red).shape == (36, 32)


def _errors_by_roll(templates, view, shift, step, wrap):
    """The comparison written out: each shift's mean absolute difference, the smallest kept."""
    cols = view.shape[1]
    if wrap:
        errs = [np.abs(np.roll(templates, -o, axis=2) - view[None]).mean(axis=(1, 2)) for o in range(0, cols, step)]
    else:
        width = cols - 2 * shift
        errs = [np.abs(templates[:, :, o:o + width] - view[None, :, shift:shift + width]).mean(axis=(1, 2))
                for o in range(0, 2 * shift + 1, step)]
    return np.min(errs, axis=0)


def _random_bank(rng, coarse):
    rows, cols, n = int(rng.integers(1, 14)), int(rng.integers(3, 40)), int(rng.integers(1, 60))
    templates, view = rng.random((n, rows, cols)), rng.random((rows, cols))
    if coarse:  # few distinct levels: many equal errors
        templates, view = np.round(templates * 3) / 3, np.round(view * 3) / 3
    k = int(rng.integers(0, n))
    templates[k] = np.roll(view, int(rng.integers(0, cols)), axis=1)  # an exact match
    templates[min(k + 1, n - 1)] = templates[k]  # ... twice
    return templates, view


def test_template_errors_equal_the_written_out_comparison_to_the_last_bit():
    rng = np.random.default_rng(5)
    for trial in range(300):
        templates, view = _random_bank(rng, coarse=trial % 3 == 0)
        step, shift = int(rng.integers(1, 4)), int(rng.integers(0, (view.shape[1] - 1) // 2 + 1))
        for wrap in (False, True):
            got = template_errors(templates, view, shift, step, wrap)
            assert np.array_equal(got, _errors_by_roll(templates, view, shift, step, wrap))


@pytest.mark.parametrize("wrap", [False, True])
def test_the_bounded_search_finds_the_full_comparisons_best_template(wrap):
    rng = np.random.default_rng(6 + wrap)
    for trial in range(300):
        templates, view = _random_bank(rng, coarse=trial % 3 == 0)
        if trial % 2:  # no exact match
            templates += rng.random(templates.shape) * 0.05
        step, shift = int(rng.integers(1, 4)), int(rng.integers(0, (view.shape[1] - 1) // 2 + 1))
        errs = _errors_by_roll(templates, view, shift, step, wrap)
        keys = template_keys(templates, shift, step, wrap)
        assert np.all(lower_bounds(keys, view, shift, step, wrap) <= errs + 1e-12)
        best, err = best_template(templates, keys, view, shift, step, wrap)
        assert (best, err) == (int(np.argmin(errs)), float(errs.min()))


def test_a_panoramic_local_view_matches_a_rolled_view_of_a_template_among_many():
    lv = LocalView(LocalViewConfig(image_crop_y_max=20, template_y_size=4), decay_floor=1.0, wrap=True)
    scenes = [_scene(100 + k, width=64, height=20) for k in range(300)]  # more than the first capacity
    for k, scene in enumerate(scenes):
        assert lv.observe(scene, np.full(3, float(k)))[::2] == (k, True)
    vt, err, new = lv.observe(np.roll(scenes[123], 8, axis=1), np.zeros(3))  # turned by 8 px = 4 columns
    assert (vt, new) == (123, False) and err == pytest.approx(0.0, abs=1e-12)
    assert np.array_equal(lv.keys[:lv.n], np.sort(lv.templates[:lv.n], axis=2))


def test_the_bounded_search_among_some_templates_answers_with_their_index():
    rng = np.random.default_rng(8)
    for trial in range(100):
        templates, view = _random_bank(rng, coarse=trial % 3 == 0)
        among = np.flatnonzero(rng.random(len(templates)) < 0.7)
        if among.size == 0:
            continue
        errs = _errors_by_roll(templates[among], view, 1, 1, wrap=False)
        keys = template_keys(templates, 1, 1, False)
        got = best_template(templates, keys, view, 1, 1, False, among=among)
        assert got == (int(among[np.argmin(errs)]), float(errs.min()))
