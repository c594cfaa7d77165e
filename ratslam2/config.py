"""Building validated configuration dataclasses from plain mappings (TOML tables).

Every configuration in the project is a frozen dataclass that validates itself in
``__post_init__``. :func:`from_mapping` turns a nested mapping, as read from TOML, into such a
dataclass: unknown keys are rejected with the full path of the field, nested dataclass fields are
built recursively, and lists become tuples so the result stays hashable and frozen.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

__all__ = ["from_mapping", "to_mapping", "load_toml", "check_positive", "require_positive"]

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


def from_mapping(cls: type[T], data: Mapping[str, Any], base: T | None = None, path: str = "") -> T:
    """Build ``cls`` from ``data``, starting from ``base`` (or the defaults) for missing keys.

    Parameters
    ----------
    cls : type
        A dataclass type.
    data : Mapping
        Field values; nested mappings for nested dataclass fields.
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
            kwargs[name] = from_mapping(sub, value, inner_base, full)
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
    """Read a TOML file; a syntax error becomes a ``ValueError`` naming the file."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: malformed TOML: {exc}") from None
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file") from None



def check_positive(owner: str, name: str, value: Any, *, allow_zero: bool = False) -> None:
    """Raise ``ValueError`` naming ``owner.name`` unless ``value`` is a finite real > 0 (or >= 0).

    Booleans are not numbers here; numpy integer and float scalars are.
    """
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if not ok:  # numpy scalars
        ok = getattr(getattr(value, "dtype", None), "kind", "") in ("i", "u", "f")
    ok = ok and math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{owner}.{name} must be a finite number {bound}, got {value!r}")


def check_integer(owner: str, name: str, value: Any, *, minimum: int = 0, unit: str = "") -> None:
    """Raise ``ValueError`` naming ``owner.name`` unless ``value`` is an integer >= ``minimum``.

    Booleans are not integers here; numpy integer scalars are. ``unit`` (e.g. ``"cells"``) is
    named in the message.
    """
    ok = isinstance(value, int) and not isinstance(value, bool)
    ok = ok or getattr(getattr(value, "dtype", None), "kind", "") in ("i", "u")
    if not (ok and value >= minimum):
        what = f" ({unit})" if unit else ""
        raise ValueError(f"{owner}.{name} must be an integer >= {minimum}{what}, got {value!r}")


def require_positive(owner: str, config: Any, names, *, allow_zero: bool = False) -> None:
    """:func:`check_positive` for each named field of ``config`` (a ``__post_init__`` helper)."""
    for name in names:
        check_positive(owner, name, getattr(config, name), allow_zero=allow_zero)
