"""The boundary checks every config dataclass uses."""

import numpy as np
import pytest

from ratslam2.config import check_integer, check_positive


@pytest.mark.parametrize("value", [0, 3, np.int64(2), np.uint8(7)])
def test_check_integer_accepts_python_and_numpy_integers(value):
    check_integer("owner", "field", value)


@pytest.mark.parametrize("value", [True, 1.0, "2", None, -1, np.float64(2.0)])
def test_check_integer_rejects_everything_else_naming_the_field(value):
    with pytest.raises(ValueError, match=r"owner\.field must be an integer >= 0 \(cells\)"):
        check_integer("owner", "field", value, unit="cells")


def test_check_integer_minimum_and_positive_bounds():
    with pytest.raises(ValueError, match=">= 1"):
        check_integer("o", "n", 0, minimum=1)
    check_positive("o", "x", 0.0, allow_zero=True)
    for bad in (0.0, float("nan"), float("inf"), False):
        with pytest.raises(ValueError, match=r"o\.x must be a finite number > 0"):
            check_positive("o", "x", bad)
