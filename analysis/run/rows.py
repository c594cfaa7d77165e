"""The ``runs.csv`` row of a run: its columns, in order, and their values from the run record.

A row is the run's identity (``run_id, estimator, scenario, seed``), the ``result`` metrics of
the registry (:mod:`analysis.evaluate.registry`), the scenario spec's hash and the git commit,
the ``robustness`` metrics, the drawn world (``family, split, world``), the estimator's sensing
(``sensors``), and after them the ``extra`` metrics. A metric's value is the run record's
``metrics`` entry of its column, or, for the kidnap columns, computed from the record's
``kidnap_events`` (:func:`event_columns`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from analysis.evaluate import registry

__all__ = [
    "RUNS_COLUMNS",
    "WORLD_COLUMNS",
    "TRAJECTORY_COLUMNS",
    "runs_columns",
    "world_fields",
    "event_columns",
    "row_from_record",
    "with_world_columns",
    "family_runs",
    "numbers",
]

_IDENTITY = ("run_id", "estimator", "scenario", "seed")
_PROVENANCE = ("spec_hash", "git_commit")

#: The ``runs.csv`` columns naming a drawn world of a scenario family (empty for other scenarios).
WORLD_COLUMNS = ("family", "split", "world")

#: The leading columns of ``trajectory.csv`` (``info_<key>`` columns follow).
TRAJECTORY_COLUMNS = (
    "step", "t", "x", "y", "theta", "true_x", "true_y", "true_theta", "err_x", "err_y", "err_theta",
)


def runs_columns() -> tuple[str, ...]:
    """The named columns of ``runs.csv``, in order (the registry's ``extra`` metrics follow)."""
    return (*_IDENTITY, *registry.columns("result"), *_PROVENANCE, *registry.columns("robustness"),
            *WORLD_COLUMNS, "sensors")


#: The named columns of ``runs.csv`` of the shipped registry, in order. Scripts and the
#: regression gate read these names.
RUNS_COLUMNS = runs_columns()


def world_fields(scenario: str) -> dict[str, Any]:
    """``family``, ``split`` and ``world`` of a world ref such as ``"rooms:test:7"``; the family
    carries the world's non-default axes (``"rooms+textured+panoramic"``), so tables keep each
    appearance and camera apart.

    Parsed by ``scenarios.family.parse_world_ref`` (imported here, so this module works where the
    families are not installed); for any other scenario, or without that module, the family and
    split are empty strings and the world NaN.
    """
    try:
        from scenarios.family import parse_world_ref
    except ImportError:
        ref = None
    else:
        ref = parse_world_ref(str(scenario))
    if ref is None:
        return {"family": "", "split": "", "world": float("nan")}
    return {"family": str(getattr(ref, "label", ref.family)), "split": str(ref.split),
            "world": int(ref.world)}


def _num(value: Any) -> float:
    return float("nan") if value is None else float(value)  # "inf" / "-inf" as written to JSON


def event_columns(events: list) -> dict[str, float]:
    """The kidnap columns of a run's ``kidnap_events`` (:mod:`analysis.evaluate.kidnaps`).

    ``kidnaps`` and ``kidnaps_recovered`` count them, ``steps_to_recover`` is the mean over the
    recovered ones, ``kidnaps_map_form`` counts the recovered ones that relocalised in map form;
    by landing kind: the counts, the recoveries from the first familiar step, the mean of
    ``steps_after_familiar`` over the kidnaps recovered so (of both kinds, and of the visited
    landings alone), and the relocalisation flags and false jumps in unvisited ground (NaN where
    an event was scored without them, as in a record made before they were).
    """
    nan = float("nan")
    recovered = [e["steps_to_recover"] for e in events if e["recovered"]]
    out: dict[str, float] = {
        "kidnaps": len(events),
        "kidnaps_recovered": len(recovered),
        "steps_to_recover": float(np.mean(recovered)) if recovered else nan,
        "kidnaps_map_form": sum(bool(e.get("map_form", False)) for e in events if e["recovered"]),
    }
    kinds = [e.get("landing") for e in events]
    if any(kind is None for kind in kinds):
        return {**out, "kidnaps_visited": nan, "kidnaps_visited_recovered": nan,
                "kidnaps_unvisited": nan, "kidnaps_unvisited_recovered": nan,
                "steps_after_familiar": nan, "steps_after_familiar_visited": nan,
                "unvisited_relocalisations": nan, "unvisited_false_jumps": nan}
    after = [e.get("steps_after_familiar") for e in events]
    for kind in ("visited", "unvisited"):
        out[f"kidnaps_{kind}"] = sum(k == kind for k in kinds)
        out[f"kidnaps_{kind}_recovered"] = sum(k == kind and a is not None for k, a in zip(kinds, after))
    done = [a for a in after if a is not None]
    out["steps_after_familiar"] = float(np.mean(done)) if done else nan
    visited = [a for k, a in zip(kinds, after) if a is not None and k == "visited"]
    out["steps_after_familiar_visited"] = float(np.mean(visited)) if visited else nan
    for key in ("unvisited_relocalisations", "unvisited_false_jumps"):
        values = [e.get(key) for e in events]
        out[key] = nan if any(v is None for v in values) else float(sum(values))
    return out


def _metric_values(record: Mapping[str, Any], block: str, events: dict[str, float]) -> dict:
    """The values of one block's metrics (:data:`analysis.evaluate.registry.BLOCKS`)."""
    m = record["metrics"]
    out: dict[str, Any] = {}
    for metric in registry.METRICS:
        if metric.block != block or metric.source == "ratio":
            continue
        if metric.source == "events":
            out[metric.column] = events[metric.column]
        elif metric.integer:
            out[metric.column] = int(m[metric.column])
        elif metric.always_finite:  # every run record has it
            out[metric.column] = _num(m[metric.column])
        else:
            out[metric.column] = _num(m.get(metric.column))
    return out


def row_from_record(record: Mapping[str, Any]) -> dict[str, Any]:
    """The ``runs.csv`` row of a run record (the content of ``run.json``)."""
    events = event_columns(record.get("kidnap_events", []))
    return {
        "run_id": record["run_id"],
        "estimator": record["estimator"]["label"],
        "scenario": record["scenario"],
        "seed": int(record["seed"]),
        **_metric_values(record, "result", events),
        "spec_hash": record["spec_hash"],
        "git_commit": record["provenance"]["git_commit"],
        **_metric_values(record, "robustness", events),
        **world_fields(record["scenario"]),
        # the estimator's uses joined by "+" (analysis.evaluate.groups); "" for runs recorded without them
        "sensors": "+".join(sorted(map(str, record["estimator"].get("uses") or []))),
        **_metric_values(record, "extra", events),
    }


def with_world_columns(runs: pd.DataFrame) -> pd.DataFrame:
    """``runs`` with ``family``, ``split`` and ``world`` (derived from ``scenario`` if missing)."""
    if all(c in runs.columns for c in WORLD_COLUMNS):
        out = runs.copy()
    else:
        derived = pd.DataFrame([world_fields(s) for s in runs["scenario"]], index=runs.index)
        out = runs.drop(columns=[c for c in derived.columns if c in runs.columns]).join(derived)
    for column in ("family", "split"):
        out[column] = ["" if pd.isna(v) else str(v) for v in out[column]]
    return out


def family_runs(runs: pd.DataFrame) -> pd.DataFrame:
    """The rows of ``runs`` on drawn worlds (a non-empty ``family``), with the world columns."""
    out = with_world_columns(runs)
    return out[out["family"] != ""].reset_index(drop=True)


def numbers(frame: pd.DataFrame, column: str) -> pd.Series:
    """``frame[column]`` as floats (NaN where missing or not a number, all NaN without the column)."""
    if column not in frame.columns:
        return pd.Series(np.nan, index=frame.index, dtype=float)
    return pd.to_numeric(frame[column], errors="coerce").astype(float)
