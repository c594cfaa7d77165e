"""Building and validating configuration dataclasses: the one builder and the one validator family.

Every configuration in the project is a frozen dataclass that validates itself in
``__post_init__`` with the ``check_*`` functions below, so a bad value is reported the same way
everywhere: ``"<Config>.<field> must be <what is allowed>, got <value>"``, for example
``"EKFConfig.gate_probability must be in (0, 1], got 1.5"``.

:func:`from_mapping` turns a nested mapping, as read from TOML, into such a dataclass: unknown keys
are rejected with the full path of the field, nested dataclass fields are built recursively (an
error inside one is prefixed with its path, e.g. ``params.noise: ...``), and lists become tuples so
the result stays hashable and frozen.

The validators (each raises ``ValueError`` naming ``owner.name``; booleans are never numbers;
numpy scalars are accepted where Python numbers are):

- :func:`check_finite` — a finite real number;
- :func:`check_positive` — finite and > 0 (or >= 0 with ``allow_zero``);
- :func:`check_range` — finite and within ``[low, high]``, either end open on request;
- :func:`check_probability` — in [0, 1] (either end open on request);
- :func:`check_integer` — an integer in ``[minimum, maximum]``;
- :func:`check_choice` — one of a fixed set of values;
- :func:`check_bool` — ``True`` or ``False``;
- :func:`require_positive` — :func:`check_positive` over several fields of one config.

:class:`RelocalisationKnob` is what a camera-only estimator's configuration declares (its
``relocalisation_knob()`` method) as the one setting that makes it relocalise more or less
readily: the kidnap-recovery operating curve (``ratslam2 experiment kidnap-curve``) sweeps it.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

__all__ = [
    "RelocalisationKnob",
    "from_mapping",
    "to_mapping",
    "load_toml",
    "check_finite",
    "check_positive",
    "check_range",
    "check_probability",
    "check_integer",
    "check_choice",
    "check_bool",
    "require_positive",
    "estimator_config",
]

T = TypeVar("T")


def _dataclass_type(tp: Any) -> type | None:
    """The dataclass in a field's annotation (``X`` or ``X | None``), else None."""
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        return tp
    for arg in typing.get_args(tp):
        if dataclasses.is_dataclass(arg) and isinstance(arg, type):
            return arg
    return None


def _freeze(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_freeze(v) for v in value)
    return value


def _nest_dotted(data: Mapping[str, Any], where: str) -> Mapping[str, Any]:
    """``{"a.b": 1, "a": {"c": 2}}`` as ``{"a": {"b": 1, "c": 2}}`` (dotted keys name nested fields)."""
    if not any(isinstance(k, str) and "." in k for k in data):
        return data
    out: dict[str, Any] = {}
    for key, value in data.items():
        head, dot, rest = str(key).partition(".")
        items = {rest: value} if dot else value
        if dot or (head in out and isinstance(value, Mapping)):
            inner = out.setdefault(head, {})
            if not isinstance(inner, dict) or not isinstance(items, Mapping):
                raise ValueError(f"{where}: {key!r} sets fields inside {head!r}, which is not a table")
            both = sorted(set(items) & set(inner))
            if both:
                raise ValueError(f"{where}: {head}.{both[0]} is given twice")
            inner.update(items)
        elif head in out:
            raise ValueError(f"{where}: {key!r} is given twice")
        else:
            out[head] = dict(value) if isinstance(value, Mapping) else value
    return out


def from_mapping(cls: type[T], data: Mapping[str, Any], base: T | None = None, path: str = "") -> T:
    """Build ``cls`` from ``data``, starting from ``base`` (or the defaults) for missing keys.

    Parameters
    ----------
    cls : type
        A dataclass type.
    data : Mapping
        Field values; nested mappings, or dotted keys (``"noise.motion_noise_scale"``), for nested
        dataclass fields.
    base : cls, optional
        Values for the keys ``data`` leaves out (for example a preset).
    path : str
        Prefix for error messages (the enclosing table's name).

    Raises
    ------
    ValueError
        On an unknown key (named with its full path) or when the dataclass's own validation fails.
    """
    if not isinstance(data, Mapping):
        raise ValueError(f"{path or cls.__name__} must be a table, got {type(data).__name__}")
    data = _nest_dotted(data, path or cls.__name__)
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        where = f"{path}." if path else ""
        raise ValueError(
            f"unknown key {where}{unknown[0]} for {cls.__name__}; allowed: {', '.join(sorted(fields))}"
        )
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        sub = _dataclass_type(hints.get(name))
        full = f"{path}.{name}" if path else name
        if sub is not None and isinstance(value, Mapping):
            inner_base = getattr(base, name, None) if base is not None else None
            if inner_base is not None and not isinstance(inner_base, sub):
                inner_base = None
            try:
                kwargs[name] = from_mapping(sub, value, inner_base, full)
            except ValueError as exc:
                text = str(exc)
                raise ValueError(text if text.startswith(("unknown key", f"{full}")) else f"{full}: {text}") from None
        else:
            kwargs[name] = _freeze(value)
    try:
        if base is not None:
            return dataclasses.replace(base, **kwargs)
        return cls(**kwargs)
    except TypeError as exc:  # a missing required field
        raise ValueError(f"{path or cls.__name__}: {exc}") from None


def to_mapping(config: Any) -> dict[str, Any]:
    """A plain nested dict of a configuration dataclass (tuples become lists), for TOML/JSON."""

    def plain(v: Any) -> Any:
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            return {f.name: plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
        if isinstance(v, (tuple, list)):
            return [plain(x) for x in v]
        if isinstance(v, Mapping):
            return {str(k): plain(x) for k, x in v.items()}
        if hasattr(v, "value") and hasattr(type(v), "__members__"):  # Enum
            return v.value
        return v

    return plain(config)


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file; a syntax or encoding error becomes a ``ValueError`` naming the file."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: malformed TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ValueError(f"{path}: is a folder, not a TOML file") from None


def _is_real(value: Any) -> bool:
    """A Python or numpy real number (int or float), not a bool."""
    if isinstance(value, bool):
        return False
    if isinstance(value, (int, float)):
        return True
    return getattr(getattr(value, "dtype", None), "kind", "") in ("i", "u", "f") and getattr(value, "ndim", 1) == 0


def _is_integer(value: Any) -> bool:
    """A Python or numpy integer, not a bool."""
    if isinstance(value, bool):
        return False
    if isinstance(value, int):
        return True
    return getattr(getattr(value, "dtype", None), "kind", "") in ("i", "u") and getattr(value, "ndim", 1) == 0


def check_finite(owner: str, name: str, value: Any) -> None:
    """Raise ``ValueError`` naming ``owner.name`` unless ``value`` is a finite real number."""
    if not (_is_real(value) and math.isfinite(value)):
        raise ValueError(f"{owner}.{name} must be a finite number, got {value!r}")


def check_positive(owner: str, name: str, value: Any, *, allow_zero: bool = False) -> None:
    """Raise ``ValueError`` naming ``owner.name`` unless ``value`` is a finite real > 0 (or >= 0).

    The message reads ``"<owner>.<name> must be > 0, got -1"`` (``>= 0`` with ``allow_zero``).
    """
    bound = ">= 0" if allow_zero else "> 0"
    if not (_is_real(value) and math.isfinite(value)):
        raise ValueError(f"{owner}.{name} must be a finite number {bound}, got {value!r}")
    if not (value >= 0 if allow_zero else value > 0):
        raise ValueError(f"{owner}.{name} must be {bound}, got {value!r}")


def check_range(
    owner: str,
    name: str,
    value: Any,
    low: float,
    high: float,
    *,
    low_open: bool = False,
    high_open: bool = False,
    unit: str = "",
) -> None:
    """Raise ``ValueError`` naming ``owner.name`` unless ``low <= value <= high`` (finite real).

    ``low_open`` / ``high_open`` exclude that end; the message spells the interval, e.g.
    ``"MCLConfig.resample_threshold must be in [0, 1], got 2"``. ``unit`` is named after it.
    """
    interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    what = f" ({unit})" if unit else ""
    ok = _is_real(value) and math.isfinite(value)
    ok = ok and (value > low if low_open else value >= low) and (value < high if high_open else value <= high)
    if not ok:
        raise ValueError(f"{owner}.{name} must be in {interval}{what}, got {value!r}")


def check_probability(
    owner: str, name: str, value: Any, *, zero: bool = True, one: bool = True
) -> None:
    """:func:`check_range` on [0, 1]; ``zero=False`` / ``one=False`` exclude that end."""
    check_range(owner, name, value, 0.0, 1.0, low_open=not zero, high_open=not one)


def check_integer(
    owner: str,
    name: str,
    value: Any,
    *,
    minimum: int = 0,
    maximum: int | None = None,
    unit: str = "",
) -> None:
    """Raise ``ValueError`` naming ``owner.name`` unless ``value`` is an integer in range.

    Booleans are not integers here; numpy integer scalars are. ``unit`` (e.g. ``"cells"``) is
    named in the message: ``"<owner>.<name> must be an integer >= 1 (cells), got 0"``.
    """
    what = f" ({unit})" if unit else ""
    if maximum is None:
        if not (_is_integer(value) and value >= minimum):
            raise ValueError(f"{owner}.{name} must be an integer >= {minimum}{what}, got {value!r}")
    elif not (_is_integer(value) and minimum <= value <= maximum):
        raise ValueError(
            f"{owner}.{name} must be an integer in [{minimum}, {maximum}]{what}, got {value!r}"
        )


def check_choice(owner: str, name: str, value: Any, choices) -> None:
    """Raise ``ValueError`` naming ``owner.name`` unless ``value`` is one of ``choices``."""
    choices = tuple(choices)
    if isinstance(value, bool) or value not in choices:
        allowed = ", ".join(repr(c) for c in choices)
        raise ValueError(f"{owner}.{name} must be one of {allowed}, got {value!r}")


def check_bool(owner: str, name: str, value: Any) -> None:
    """Raise ``ValueError`` naming ``owner.name`` unless ``value`` is ``True`` or ``False``."""
    if not isinstance(value, bool):
        raise ValueError(f"{owner}.{name} must be true or false, got {value!r}")


def require_positive(owner: str, config: Any, names, *, allow_zero: bool = False) -> None:
    """:func:`check_positive` for each named field of ``config`` (a ``__post_init__`` helper)."""
    for name in names:
        check_positive(owner, name, getattr(config, name), allow_zero=allow_zero)


def estimator_config(owner: str, config_class: type[T], config: Any, default: T | None = None) -> T:
    """An estimator's configuration: ``config``, or ``default`` (else ``config_class()``) when it
    is None; ``ValueError`` naming ``owner`` unless it is a ``config_class``."""
    if config is None:
        return config_class() if default is None else default
    if not isinstance(config, config_class):
        name = config_class.__name__
        article = "an" if name[:1] in "AEIOU" else "a"
        raise ValueError(f"{owner} config must be {article} {name}, got {type(config).__name__}")
    return config


@dataclasses.dataclass(frozen=True)
class RelocalisationKnob:
    """The one setting of an estimator's configuration that sets how readily it relocalises.

    Parameters
    ----------
    path : str
        The field, as a dotted override (``"hypotheses.long_path"``).
    values : tuple of float
        The values an operating curve sweeps, from the most reluctant to the readiest.
    readier : str
        ``"lower"`` or ``"higher"``: which way relocalises more readily.
    unit : str
        The field's unit (``"m"``, ``"views"``, ...), for tables.
    fixed : tuple of (str, Any)
        Other overrides every swept point needs (e.g. the detector switched on), as
        ``(path, value)`` pairs; empty for most.
    """

    path: str
    values: tuple
    readier: str
    unit: str = ""
    fixed: tuple = ()

    def __post_init__(self) -> None:
        o = "RelocalisationKnob"
        if not isinstance(self.path, str) or not self.path or " " in self.path:
            raise ValueError(f"{o}.path must be a dotted field name, got {self.path!r}")
        check_choice(o, "readier", self.readier, ("lower", "higher"))
        values = tuple(self.values)
        if not values:
            raise ValueError(f"{o}.values must list one or more values")
        for i, v in enumerate(values):
            check_finite(o, f"values[{i}]", v)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "fixed", tuple((str(k), v) for k, v in self.fixed))

    def params(self, value) -> dict:
        """The overrides (``EstimatorSpec.params``) of the point ``value``: the knob and ``fixed``."""
        return {**dict(self.fixed), self.path: value}

