"""Plain data (a TOML document) to a frozen dataclass, field by field, naming a bad one by its path.

:func:`build` reads the dataclass's type hints: a table becomes a nested dataclass, a list of
tables a tuple of them, a route segment the class its ``kind`` names
(:data:`scenarios.route._SEGMENTS`), any other list a tuple. Scenario specs
(:mod:`scenarios.spec_io`) and families (:mod:`scenarios.family`) are read with it.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from typing import Any

from scenarios.route import _SEGMENTS
from scenarios.validation import SpecError

__all__ = ["build"]


def build(cls: type, data: Any, path: str) -> Any:
    """Build dataclass ``cls`` from a TOML table, naming any bad field by its full ``path``."""
    if not isinstance(data, Mapping):
        raise ValueError(f"{path or 'spec'} must be a table, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    prefix = f"{path}." if path else ""
    if unknown:
        raise ValueError(f"unknown key {prefix}{unknown[0]}; allowed here: {', '.join(sorted(names))}")
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        kwargs[name] = _value(hints[name], value, f"{prefix}{name}")
    try:
        return cls(**kwargs)
    except SpecError as exc:
        raise ValueError(f"{prefix}{exc.field} {exc.detail}") from None
    except ValueError as exc:  # e.g. OdometryNoise's own messages name Class.field
        raise ValueError(f"{path}: {exc}" if path else str(exc)) from None
    except TypeError as exc:
        missing = str(exc).split("argument")[-1].strip(": ")
        raise ValueError(f"{path or 'spec'} is missing required key(s) {missing}") from None


def _is_segment(tp: Any) -> bool:
    return set(typing.get_args(tp)) == set(_SEGMENTS.values())


def _value(tp: Any, value: Any, path: str) -> Any:
    """Convert one TOML value to the annotated type: tables to dataclasses, lists to tuples."""
    if _is_segment(tp):
        kind = value.get("kind") if isinstance(value, Mapping) else None
        if kind not in _SEGMENTS:
            raise ValueError(f"{path}.kind must be one of {', '.join(map(repr, _SEGMENTS))}, got {kind!r}")
        return build(_SEGMENTS[kind], value, path)
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        return build(tp, value, path)
    args = typing.get_args(tp)
    if typing.get_origin(tp) is tuple and len(args) == 2 and args[1] is Ellipsis:
        inner = args[0]
        if _is_segment(inner) or (dataclasses.is_dataclass(inner) and isinstance(inner, type)):
            if not isinstance(value, (list, tuple)):
                raise ValueError(f"{path} must be a list of tables, got {type(value).__name__}")
            return tuple(_value(inner, v, f"{path}[{i}]") for i, v in enumerate(value))
    if isinstance(value, list):
        return tuple(tuple(v) if isinstance(v, list) else v for v in value)
    return value
