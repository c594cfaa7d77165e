"""The one config builder and the one validator family every config dataclass uses."""

import dataclasses

import numpy as np
import pytest

from ratslam2.core.config import (
    check_bool,
    check_choice,
    check_finite,
    check_integer,
    check_positive,
    check_probability,
    check_range,
    estimator_config,
    from_mapping,
    require_positive,
    to_mapping,
)


@pytest.mark.parametrize("value", [0, 3, np.int64(2), np.uint8(7)])
def test_check_integer_accepts_python_and_numpy_integers(value):
    check_integer("owner", "field", value)


@pytest.mark.parametrize("value", [True, 1.0, "2", None, -1, np.float64(2.0), np.array([1])])
def test_check_integer_rejects_everything_else_naming_the_field(value):
    with pytest.raises(ValueError, match=r"owner\.field must be an integer >= 0 \(cells\)"):
        check_integer("owner", "field", value, unit="cells")


def test_check_integer_minimum_and_maximum():
    with pytest.raises(ValueError, match=">= 1"):
        check_integer("o", "n", 0, minimum=1)
    check_integer("o", "n", 5, minimum=1, maximum=5)
    with pytest.raises(ValueError, match=r"^o\.n must be an integer in \[1, 5\], got 6$"):
        check_integer("o", "n", 6, minimum=1, maximum=5)


def test_check_positive_message_names_the_config_field_and_value():
    with pytest.raises(ValueError, match=r"^EKFConfig\.motion_noise must be > 0, got -1$"):
        check_positive("EKFConfig", "motion_noise", -1)
    check_positive("o", "x", 0.0, allow_zero=True)
    check_positive("o", "x", np.float32(0.5))
    with pytest.raises(ValueError, match=r"^o\.x must be >= 0, got -0\.5$"):
        check_positive("o", "x", -0.5, allow_zero=True)
    for bad in (float("nan"), float("inf"), False, "1", None):
        with pytest.raises(ValueError, match=r"o\.x must be a finite number > 0"):
            check_positive("o", "x", bad)


def test_check_finite_range_and_probability():
    check_finite("o", "x", -3.5)
    for bad in (float("nan"), True, "0"):
        with pytest.raises(ValueError, match=r"^o\.x must be a finite number, got"):
            check_finite("o", "x", bad)
    check_range("o", "x", 2.0, 0.0, 2.0)
    with pytest.raises(ValueError, match=r"^o\.x must be in \[0, 2\) \(m\), got 2\.0$"):
        check_range("o", "x", 2.0, 0.0, 2.0, high_open=True, unit="m")
    with pytest.raises(ValueError, match=r"must be in \(0, 1\], got 0"):
        check_probability("o", "p", 0, zero=False)
    check_probability("o", "p", 0)
    check_probability("o", "p", 1.0)
    for bad in (1.01, -0.1, float("nan"), True):
        with pytest.raises(ValueError, match=r"o\.p must be in \[0, 1\]"):
            check_probability("o", "p", bad)


def test_check_choice_and_bool():
    check_choice("o", "mode", "map", ("slam", "map"))
    with pytest.raises(ValueError, match=r"^o\.mode must be one of 'slam', 'map', got 'ukf'$"):
        check_choice("o", "mode", "ukf", ("slam", "map"))
    with pytest.raises(ValueError, match="must be one of 0, 1, got True"):
        check_choice("o", "k", True, (0, 1))
    check_bool("o", "b", False)
    with pytest.raises(ValueError, match=r"^o\.b must be true or false, got 1$"):
        check_bool("o", "b", 1)


@dataclasses.dataclass(frozen=True)
class _Inner:
    scale: float = 1.0

    def __post_init__(self):
        check_positive("_Inner", "scale", self.scale)


@dataclasses.dataclass(frozen=True)
class _Outer:
    inner: _Inner = dataclasses.field(default_factory=_Inner)
    sizes: tuple = (1, 2)
    sigma: float = 0.5

    def __post_init__(self):
        require_positive("_Outer", self, ("sigma",))


def test_from_mapping_builds_nested_sections_from_tables_or_dotted_keys():
    base = _Outer(inner=_Inner(3.0), sigma=0.1)
    assert from_mapping(_Outer, {"inner": {"scale": 2.0}}) == _Outer(_Inner(2.0))
    assert from_mapping(_Outer, {"inner.scale": 2.0, "sizes": [3]}) == _Outer(_Inner(2.0), (3,))
    assert from_mapping(_Outer, {"sizes": [4]}, base=base) == _Outer(_Inner(3.0), (4,), 0.1)
    assert from_mapping(_Outer, to_mapping(base)) == base  # round trip through plain data


def test_from_mapping_errors_name_the_path_the_config_and_the_field():
    with pytest.raises(ValueError, match=r"^params\.inner: _Inner\.scale must be > 0, got -1$"):
        from_mapping(_Outer, {"inner": {"scale": -1}}, path="params")
    with pytest.raises(ValueError, match=r"^params\.inner: _Inner\.scale must be > 0, got 0$"):
        from_mapping(_Outer, {"inner.scale": 0}, path="params")
    with pytest.raises(ValueError, match=r"^unknown key params\.inner\.scal for _Inner; allowed: scale$"):
        from_mapping(_Outer, {"inner.scal": 1.0}, path="params")
    with pytest.raises(ValueError, match=r"^_Outer\.sigma must be > 0, got 0$"):
        from_mapping(_Outer, {"sigma": 0}, path="params")
    with pytest.raises(ValueError, match="given twice"):
        from_mapping(_Outer, {"inner.scale": 1.0, "inner": {"scale": 2.0}})
    with pytest.raises(ValueError, match="'sigma.x' sets fields inside 'sigma', which is not a table"):
        from_mapping(_Outer, {"sigma": 2.0, "sigma.x": 1.0})
    with pytest.raises(ValueError, match="'sigma' is given twice"):
        from_mapping(_Outer, {"sigma.x": 1.0, "sigma": 2.0})


def test_estimator_config_gives_the_default_for_none_and_names_the_owner_otherwise():
    @dataclasses.dataclass(frozen=True)
    class EngineConfig:
        gain: float = 1.0

    assert estimator_config("Engine", EngineConfig, None) == EngineConfig()
    assert estimator_config("Engine", EngineConfig, None, default=EngineConfig(2.0)).gain == 2.0
    given = EngineConfig(3.0)
    assert estimator_config("Engine", EngineConfig, given) is given
    with pytest.raises(ValueError, match=r"^Engine config must be an EngineConfig, got dict$"):
        estimator_config("Engine", EngineConfig, {"gain": 3.0})
