"""``ratslam2 estimators list|show``: the built-in estimators, their presets and what they consume.

Everything is read from :data:`analysis.run.estimators.BUILTIN` and the classes' own attributes
(:class:`ratslam2.core.interface.EstimatorFamily`: ``uses``, ``presets``, ``config_class``, and the
docstring), so an estimator registered later shows up without touching this command; one whose
class does not import, or lacks one of those attributes, is listed as unavailable.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Mapping
from typing import Any

__all__ = ["register", "run", "catalogue", "plain_text", "preset_differences"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("estimators", help="list the built-in estimators and presets, or show one's configuration")
    p.add_argument("action", choices=("list", "show"), help="list: every name and preset; show: one as an estimator TOML file")
    p.add_argument("name", nargs="?", help="for show: NAME or NAME:PRESET")
    p.set_defaults(func=run)


def _flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def preset_differences(default: Any, preset: Any) -> dict[str, Any]:
    """Fields (dotted paths) whose value in ``preset`` differs from ``default``."""
    from ratslam2.core.config import to_mapping

    a, b = _flatten(to_mapping(default)), _flatten(to_mapping(preset))
    return {k: v for k, v in b.items() if a.get(k, object()) != v}


_ROLE = re.compile(r":[a-z]+(?::[a-z]+)?:`~?([^`<]*?)(?:\s*<[^>]*>)?`")
_LITERAL = re.compile(r"``([^`]*)``")


def plain_text(text: str) -> str:
    """``text`` without reST markup: roles (``:class:`x```, ``:func:`~a.b```) become their target
    (the last dotted name with ``~``), ``````literals`````` their content."""

    def role(m: re.Match) -> str:
        target = m.group(1).strip()
        return target.rsplit(".", 1)[-1] if m.group(0).split("`", 1)[1].startswith("~") else target

    return _LITERAL.sub(r"\1", _ROLE.sub(role, text))


def _summary(cls: type) -> str:
    doc = (cls.__doc__ or "").strip()
    return plain_text(doc.splitlines()[0].rstrip(".")) if doc else cls.__name__


def catalogue() -> list[dict[str, str]]:
    """One entry per built-in name and preset: ``label``, ``uses``, ``summary`` (or ``error``)."""
    from analysis.run.estimators import BUILTIN, load_family

    rows: list[dict[str, str]] = []
    for name, path in BUILTIN.items():
        try:
            cls = load_family(path)
        except Exception as exc:  # another engineer's estimator may be mid-work: list, don't crash
            rows.append({"label": name, "uses": "?", "summary": "", "error": " ".join(str(exc).split())})
            continue
        uses = ", ".join(sorted(s.value for s in cls.uses)) or "nothing"
        presets: Mapping[str, Any] = cls.presets or {}
        rows.append({"label": name, "uses": uses, "summary": _summary(cls), "error": ""})
        default = presets.get("default")
        for preset, config in presets.items():
            if preset in ("default", name):  # NAME:NAME would only repeat NAME's line
                continue
            try:
                diff = preset_differences(default, config) if default is not None else {}
                detail = ", ".join(f"{k}={v}" for k, v in diff.items()) or "same as default"
            except Exception as exc:
                detail = f"(cannot compare with default: {exc})"
            if len(detail) > 70:
                detail = detail[:67] + "..."
            try:  # an instance's uses can follow its configuration (e.g. anonymous landmarks)
                preset_uses = ", ".join(sorted(s.value for s in cls(config).uses)) or "nothing"
            except Exception:
                preset_uses = uses
            rows.append({"label": f"{name}:{preset}", "uses": preset_uses, "summary": detail, "error": ""})
    return rows


def _show(text: str) -> str:
    import tomli_w

    from analysis.run.estimators import parse_estimator

    spec = parse_estimator(text)
    d = spec.to_dict()

    def drop_none(v):
        if isinstance(v, dict):
            return {k: drop_none(x) for k, x in v.items() if x is not None}
        return v

    doc = {"estimator": spec.estimator}
    if spec.preset is not None:
        doc["preset"] = spec.preset
    doc["label"] = spec.label
    if d["config"] is not None:
        doc["params"] = drop_none(d["config"])
    header = f"# {d['class']}: save as my-estimator.toml, edit, run `ratslam2 compare --estimators my-estimator.toml`\n"
    return header + tomli_w.dumps(doc)


def run(args: argparse.Namespace) -> int:
    if args.action == "show":
        if not args.name:
            raise ValueError("estimators show needs NAME or NAME:PRESET (see `ratslam2 estimators list`)")
        print(_show(args.name), end="")
        return 0
    if args.name:
        raise ValueError("estimators list takes no name")
    from analysis.run.estimators import DEFAULT_ESTIMATORS, RANGE_ESTIMATORS

    rows = catalogue()
    width = max(len(r["label"]) for r in rows) + 2
    uses_width = max(len(r["uses"]) for r in rows) + 2
    print(f"{'estimator':{width}s}{'default':9s}{'uses':{uses_width}s}description")
    for r in rows:
        text = f"unavailable: {r['error']}" if r["error"] else r["summary"]
        default = ("yes" if r["label"] in DEFAULT_ESTIMATORS
                   else "logs" if r["label"] in RANGE_ESTIMATORS else "-")
        print(f"{r['label']:{width}s}{default:9s}{r['uses']:{uses_width}s}{text}")
    print("default: yes = `ratslam2 compare` runs it when --estimators is not given (on the "
          "scenarios with the sensors it uses); logs = on range logs (plaza1, plaza2) only")
    return 0
