"""Reading and writing scenario specs: plain data and TOML to a spec and back, and loading one.

:func:`load_spec` takes a shipped scenario's name (``scenarios/specs/NAME.toml``), a ``.toml``
path, or a drawn world's reference ``FAMILY:SPLIT:WORLD`` (see :mod:`scenarios.family`);
:func:`parse_spec` builds a :class:`~scenarios.spec.ScenarioSpec` from plain data, naming any bad
field by its full path, and :func:`scenarios.spec.spec_to_dict` / :func:`spec_to_toml` invert it.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from ratslam2.core.config import load_toml
from scenarios.route import _SEGMENTS
from scenarios.spec import ScenarioSpec, spec_to_dict
from scenarios.validation import SpecError

__all__ = [
    "load_spec",
    "parse_spec",
    "spec_to_toml",
    "shipped_scenarios",
]


def _build(cls: type, data: Any, path: str) -> Any:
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
        return _build(_SEGMENTS[kind], value, path)
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        return _build(tp, value, path)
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


def parse_spec(data: Mapping[str, Any]) -> ScenarioSpec:
    """Build a :class:`ScenarioSpec` from plain data (a TOML document, or :func:`scenarios.spec.spec_to_dict`)."""
    return _build(ScenarioSpec, data, "")


def spec_to_toml(spec: ScenarioSpec, header: str = "") -> str:
    """The spec as a TOML document (``header`` lines become leading comments); loading it with
    :func:`load_spec` gives an equal spec (floats are written exactly)."""
    import tomli_w

    comments = "".join(f"# {line}\n" for line in header.splitlines())
    return comments + tomli_w.dumps(spec_to_dict(spec))


def _specs_dir() -> Path:
    return Path(str(resources.files("scenarios") / "specs"))


def shipped_scenarios() -> list[str]:
    """Names of the scenario specs shipped in ``scenarios/specs`` (sorted)."""
    return sorted(p.stem for p in _specs_dir().glob("*.toml"))


def load_spec(name_or_path: str | Path) -> ScenarioSpec:
    """Load a shipped scenario by name, a spec from a ``.toml`` path, or a drawn world by its
    reference ``FAMILY:SPLIT:WORLD`` (see :mod:`scenarios.family`).

    Raises
    ------
    ValueError
        For an unknown name (listing the known ones), malformed TOML or an invalid spec.
    """
    text = str(name_or_path)
    from scenarios.family import load_family, parse_world_ref  # family imports this module

    ref = parse_world_ref(text)
    if ref is not None and not Path(text).is_file():
        return load_family(ref.family).draw(ref.split, ref.world, ref.appearance, ref.camera)
    path = Path(text)
    if text.endswith(".toml") or path.is_file():
        if not path.is_file():
            raise ValueError(f"scenario spec file {text!r} does not exist")
        where = str(path)
    else:
        path = _specs_dir() / f"{text}.toml"
        if not path.is_file():
            raise ValueError(f"unknown scenario {text!r}; known: {', '.join(shipped_scenarios())}")
        where = text
    data = load_toml(path)
    try:
        return parse_spec(data)
    except ValueError as exc:
        raise ValueError(f"scenario {where}: {exc}") from None
