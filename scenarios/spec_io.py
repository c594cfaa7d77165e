"""Reading and writing scenario specs: plain data and TOML to a spec and back, and loading one.

:func:`load_spec` takes a shipped scenario's name (``scenarios/specs/NAME.toml``), a ``.toml``
path, or a drawn world's reference ``FAMILY:SPLIT:WORLD`` (see :mod:`scenarios.family`);
:func:`parse_spec` builds a :class:`~scenarios.spec.ScenarioSpec` from plain data, naming any bad
field by its full path, and :func:`scenarios.spec.spec_to_dict` / :func:`spec_to_toml` invert it.
"""

from __future__ import annotations

from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from ratslam2.core.config import load_toml
from scenarios.family import load_family, parse_world_ref
from scenarios.spec import ScenarioSpec, spec_to_dict
from scenarios.spec_build import build

__all__ = [
    "load_spec",
    "parse_spec",
    "spec_to_toml",
    "shipped_scenarios",
]


def parse_spec(data: Mapping[str, Any]) -> ScenarioSpec:
    """Build a :class:`ScenarioSpec` from plain data (a TOML document, or :func:`scenarios.spec.spec_to_dict`)."""
    return build(ScenarioSpec, data, "")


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
