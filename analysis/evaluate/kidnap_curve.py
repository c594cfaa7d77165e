"""The operating curve of kidnap recovery: how readily an estimator relocalises, swept.

Each camera-only estimator's configuration declares the one setting that makes it relocalise
more or less readily (``relocalisation_knob()``, a :class:`ratslam2.core.config.RelocalisationKnob`).
:func:`curve_runs` makes the runs of every swept value on the given worlds; :func:`curve_points`
scores each value from the ``runs.csv`` rows:

- *recovery*: kidnaps to visited places recovered from the first familiar step
  (``kidnaps_visited_recovered`` of ``kidnaps_visited``, :mod:`analysis.evaluate.kidnaps`), with a
  Wilson interval, and the median over those runs of the steps from the first familiar view to
  recovery (``steps_after_familiar_visited``);
- *false relocalisations*: of the runs without a kidnap, the share with at least one false
  relocalisation (a ``relocalised`` flag, or a false jump for estimators that flag none, with no
  kidnap in the window: :func:`analysis.evaluate.robustness.robustness`), per 100 runs with a Wilson
  interval, beside the flags per 100 runs and the false jumps per km driven.

:func:`choose` picks one value per estimator by a rule fixed in advance, from points scored on
``tune`` only; the ``test`` points are then the claim.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from analysis.evaluate.stats import wilson_interval
from analysis.run.estimators import EstimatorSpec
from analysis.run.runner import RunSpec

__all__ = ["CurveEstimator", "POINT_COLUMNS", "curve_estimators", "curve_runs", "curve_points",
           "choose", "path_length_km"]

#: The columns of :func:`curve_points`' table, in order.
POINT_COLUMNS = (
    "estimator", "knob", "readier", "value", "preset_value", "split", "kidnap_runs", "visited", "recovered",
    "recovery", "recovery_lo", "recovery_hi", "median_steps_after_familiar", "clean_runs",
    "false_runs", "false_per_100", "false_per_100_lo", "false_per_100_hi",
    "flags_per_100", "false_jumps_per_km",
)


@dataclass(frozen=True)
class CurveEstimator:
    """One estimator of a curve: its spec (the preset), its knob and the preset's own value."""

    spec: EstimatorSpec
    knob: object  # ratslam2.core.config.RelocalisationKnob
    preset_value: object

    @property
    def label(self) -> str:
        return self.spec.label

    def point(self, value) -> EstimatorSpec:
        """The spec of the swept point ``value`` (labelled ``LABEL@VALUE``)."""
        return EstimatorSpec(self.spec.estimator, self.spec.preset,
                             params={**self.spec.params, **self.knob.params(value)},
                             label=f"{self.label}@{value:g}")


def _lookup(config, path: str):
    value = config
    for part in path.split("."):
        value = getattr(value, part)
    return value


def curve_estimators(specs: Sequence[EstimatorSpec]) -> list[CurveEstimator]:
    """Each spec with its configuration's knob; a spec whose configuration declares none is
    refused, naming it."""
    out = []
    for spec in specs:
        config = spec.config()
        knob_of = getattr(config, "relocalisation_knob", None)
        if knob_of is None:
            raise ValueError(f"kidnap-curve: estimator {spec.label!r} declares no relocalisation "
                             "knob (its configuration has no relocalisation_knob())")
        knob = knob_of()
        out.append(CurveEstimator(spec, knob, _lookup(config, knob.path)))
    return out


def curve_runs(estimators: Sequence[CurveEstimator], scenarios: Sequence[str],
               seeds: Sequence[int], values: dict | None = None) -> list[RunSpec]:
    """The runs of every swept value (``values[label]``, default the knob's own) of every
    estimator on every scenario and seed."""
    runs = []
    for est in estimators:
        for v in (values or {}).get(est.label, est.knob.values):
            point = est.point(v)
            runs += [RunSpec(point, sc, int(s)) for sc in scenarios for s in seeds]
    return runs


def _rate_row(k: int, n: int, scale: float = 1.0) -> tuple[float, float, float]:
    iv = wilson_interval(int(k), int(n))
    return scale * iv.value, scale * iv.low, scale * iv.high


def curve_points(runs: pd.DataFrame, estimators: Sequence[CurveEstimator], split: str,
                 path_km: dict | None = None, values: dict | None = None) -> pd.DataFrame:
    """One row per (estimator, swept value) of ``runs`` (``runs.csv`` rows, with the estimator
    column holding :meth:`CurveEstimator.point`'s labels), scored as the module docstring says.

    ``path_km`` maps ``(scenario, seed)`` to the kilometres driven (for the false jumps per km;
    NaN without it)."""
    rows = []
    for est in estimators:
        for v in (values or {}).get(est.label, est.knob.values):
            d = runs[runs["estimator"] == est.point(v).label]
            kid = d[d["kidnaps"].fillna(0) > 0]
            clean = d[d["kidnaps"].fillna(0) == 0]
            visited = int(kid["kidnaps_visited"].fillna(0).sum())
            recovered = int(kid["kidnaps_visited_recovered"].fillna(0).sum())
            flags = clean["false_relocalisations"]
            jumps = clean["false_jumps"].fillna(0)
            # an estimator that flags none: its false jumps are its false relocalisations
            false_run = (flags.fillna(0) > 0) if flags.notna().any() else pd.Series(False, index=clean.index)
            false_run = false_run | (flags.isna() & (jumps > 0))
            km = (sum(path_km.get((r.scenario, int(r.seed)), np.nan) for r in clean.itertuples())
                  if path_km is not None else np.nan)
            rec = _rate_row(recovered, visited)
            fr = _rate_row(int(false_run.sum()), len(clean), 100.0)
            steps = kid["steps_after_familiar_visited"].dropna()
            rows.append({
                "estimator": est.label, "knob": est.knob.path, "readier": est.knob.readier, "value": v,
                "preset_value": est.preset_value, "split": split,
                "kidnap_runs": len(kid), "visited": visited, "recovered": recovered,
                "recovery": rec[0], "recovery_lo": rec[1], "recovery_hi": rec[2],
                "median_steps_after_familiar": float(steps.median()) if len(steps) else np.nan,
                "clean_runs": len(clean), "false_runs": int(false_run.sum()),
                "false_per_100": fr[0], "false_per_100_lo": fr[1], "false_per_100_hi": fr[2],
                "flags_per_100": (100.0 * float(flags.sum()) / len(clean)
                                  if len(clean) and flags.notna().any() else np.nan),
                "false_jumps_per_km": float(jumps.sum()) / km if km and km > 0 else np.nan,
            })
    return pd.DataFrame(rows, columns=list(POINT_COLUMNS))


def choose(points: pd.DataFrame, budget_per_100: float | None = None) -> dict:
    """The chosen value of each estimator from its (``tune``) points: the most recovery among
    the values whose false relocalisations per 100 clean runs are at most ``budget_per_100``
    (default: the preset's own value's); of equal recovery, the fewest false relocalisations
    (a point the curve dominates is never chosen), then the preset's value, then the most
    reluctant value (by the knob's ``readier`` column). Returns ``{label: value}``."""
    out = {}
    for label, d in points.groupby("estimator", sort=False):
        d = d.reset_index(drop=True)
        preset = d["preset_value"].iloc[0]
        own = d[np.isclose(d["value"].astype(float), float(preset))]
        budget = budget_per_100
        if budget is None:
            budget = float(own["false_per_100"].iloc[0]) if len(own) else 0.0
        ok = d[(d["false_per_100"] <= budget + 1e-9) & d["recovery"].notna()]
        if ok.empty:
            out[label] = preset
            continue
        best = ok["recovery"].max()
        top = ok[np.isclose(ok["recovery"], best)]
        top = top[np.isclose(top["false_per_100"], top["false_per_100"].min())]
        is_preset = np.isclose(top["value"].astype(float), float(preset))
        if is_preset.any():
            pick = top[is_preset].iloc[0]
        else:  # the most reluctant of the ties
            order = top["value"].astype(float)
            pick = top.loc[order.idxmax() if d["readier"].iloc[0] == "lower" else order.idxmin()]
        out[label] = pick["value"].item() if hasattr(pick["value"], "item") else pick["value"]
    return out


def path_length_km(truth: np.ndarray) -> float:
    """Kilometres driven along the true positions ``(n, >=2)``."""
    xy = np.asarray(truth, dtype=float)[:, :2]
    return float(np.hypot(*np.diff(xy, axis=0).T).sum()) / 1e3 if len(xy) > 1 else 0.0
