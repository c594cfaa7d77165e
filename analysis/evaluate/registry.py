"""The metrics of a run, one entry each: what every writer, table, figure and the gate knows of one.

:data:`METRICS` holds a :class:`Metric` per metric, in the order of the ``runs.csv`` columns.
The results writer (:func:`analysis.run.rows.row_from_record`), the per-scenario and family
tables (:mod:`analysis.report.tables`, :mod:`analysis.report.family_tables`,
:mod:`analysis.report.paired_tables`), the report's figures and the regression gate
(:mod:`analysis.gate.regress`) all read it, so adding a metric is one entry here (and its
value in the run record's ``metrics``, from :func:`analysis.evaluate.scoring.score_run`).

Where a metric is shown (:attr:`Metric.shown`):

- ``"table"``: a column of the per-scenario table (mean ± std over seeds), of every sensing
  group's or only of those in :attr:`Metric.groups` (the camera group's loop closures and
  relocalisations per run, which tell why a camera estimator equals dead reckoning);
- ``"family"``: a column of the family table, with a 95 % nested bootstrap interval over worlds;
- ``"count"``: a robustness count of the family table (total, runs with one or more);
- ``"paired"``: compared per world in the paired table (a ratio metric only where there are
  kidnaps);
- ``"figure"``: a panel of the report's summary and family figures.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "BETTER",
    "BLOCKS",
    "PLACES",
    "SOURCES",
    "SUMMARIES",
    "Metric",
    "METRICS",
    "RECOVERY_RATE",
    "by_column",
    "columns",
    "shown",
    "gated",
    "always_finite",
    "summarised",
    "counted",
]

#: Directions a metric improves in.
BETTER = ("lower", "higher")
#: Where a metric is shown (see the module docstring).
PLACES = frozenset({"table", "family", "count", "paired", "figure"})
#: Where a metric's ``runs.csv`` value comes from: the run record's ``metrics`` mapping, or its
#: ``kidnap_events`` (:func:`analysis.run.rows.event_columns`); a ``ratio`` metric has no column
#: and is computed from its :attr:`Metric.ratio_of` counts.
SOURCES = ("metrics", "events", "ratio")
#: How a metric is aggregated over the seeds of an (estimator, scenario) pair in
#: :func:`analysis.report.tables.summarise`: ``mean`` (mean, std, how many runs had a value),
#: ``sum`` (a count summed, a missing value as 0), ``sum_or_nan`` (summed over the runs that have
#: it; NaN where none has).
SUMMARIES = ("mean", "sum", "sum_or_nan")
#: Where a metric's column sits in ``runs.csv``: after the run's identity (``result``), after its
#: provenance (``robustness``), or after every named column (``extra``).
BLOCKS = ("result", "robustness", "extra")


@dataclass(frozen=True)
class Metric:
    """What the analysis knows of one metric.

    Attributes
    ----------
    column : str
        The ``runs.csv`` column (and the key in the run record's ``metrics``); for a ``ratio``
        metric, its name in the gate and the paired table.
    label : str
        Header of its table column, with the unit (``"ATE (m)"``).
    unit : str
        Its unit (``m``, ``deg``, ``ms``, ``steps``, ``kidnaps``, ``runs``, ``fraction``).
    better : str or None
        ``"lower"`` or ``"higher"``; None for a value with no better direction (``n_steps``).
    name : str
        Short name in the paired table's verdicts (default: the label without its unit).
    axis : str
        Axis label of its figure panels, with the unit (default: the label).
    gate : float or None
        The regression gate's default absolute tolerance, in :attr:`unit`; None: not gated.
    always_finite : bool
        Every finished run has a finite value (the gate fails a pair where one has not, and
        refuses a baseline without one).
    summary : str or None
        How :func:`analysis.report.tables.summarise` aggregates it over seeds (:data:`SUMMARIES`);
        None: not summarised.
    shown : frozenset of str
        Where it is shown (:data:`PLACES`).
    source : str
        Where its value comes from (:data:`SOURCES`).
    ratio_of : tuple of str, optional
        ``(numerator, denominator)`` count columns: a ``ratio`` metric's value, and for a count
        shown in the per-scenario table, its ``k/n`` cell and the rate it is ranked by.
    groups : frozenset of str
        The sensing groups (:mod:`analysis.evaluate.groups`) whose per-scenario tables show it;
        empty: every group's.
    integer : bool
        Written to ``runs.csv`` as a whole number.
    block : str
        Its place in ``runs.csv`` (:data:`BLOCKS`); ignored for a ``ratio`` metric.
    """

    column: str
    label: str
    unit: str
    better: str | None = "lower"
    name: str = ""
    axis: str = ""
    gate: float | None = None
    always_finite: bool = False
    summary: str | None = None
    shown: frozenset[str] = frozenset()
    source: str = "metrics"
    ratio_of: tuple[str, str] | None = None
    groups: frozenset[str] = frozenset()
    integer: bool = False
    block: str = "extra"

    def __post_init__(self) -> None:
        object.__setattr__(self, "shown", frozenset(self.shown))
        object.__setattr__(self, "groups", frozenset(self.groups))
        if not self.column or not self.column.isidentifier():
            raise ValueError(f"Metric.column must be a Python identifier, got {self.column!r}")
        if self.better is not None and self.better not in BETTER:
            raise ValueError(f"Metric.better must be 'lower', 'higher' or None, got {self.better!r}")
        if self.summary is not None and self.summary not in SUMMARIES:
            raise ValueError(f"Metric.summary must be one of {', '.join(SUMMARIES)} or None, "
                             f"got {self.summary!r}")
        if not self.shown <= PLACES:
            raise ValueError(f"Metric.shown: unknown place {sorted(self.shown - PLACES)[0]!r}; "
                             f"places: {', '.join(sorted(PLACES))}")
        if self.source not in SOURCES:
            raise ValueError(f"Metric.source must be one of {', '.join(SOURCES)}, got {self.source!r}")
        if self.block not in BLOCKS:
            raise ValueError(f"Metric.block must be one of {', '.join(BLOCKS)}, got {self.block!r}")
        if self.source == "ratio" and (self.ratio_of is None or self.summary is not None):
            raise ValueError(f"Metric {self.column!r}: a ratio metric needs ratio_of and no summary")
        if self.source != "ratio" and self.ratio_of is not None and self.summary != "sum":
            raise ValueError(f"Metric {self.column!r}: ratio_of is shown only on a summed count "
                             "(summary='sum')")
        if self.gate is not None and (self.better is None or not self.gate >= 0):
            raise ValueError(f"Metric {self.column!r}: a gated metric needs a better direction "
                             f"and a tolerance >= 0, got better={self.better!r}, gate={self.gate!r}")
        if self.gate is not None and self.summary != "mean" and self.source != "ratio":
            raise ValueError(f"Metric {self.column!r}: the gate compares means or ratios; "
                             "give it summary='mean'")
        if not self.name:
            object.__setattr__(self, "name", self.label.split(" (")[0])
        if not self.axis:
            object.__setattr__(self, "axis", self.label)


_KIDNAP = ("kidnaps_recovered", "kidnaps")
_CAMERA = frozenset({"odometry + camera"})  # analysis.evaluate.groups.GROUP_ORDER

#: The kidnap recovery rate: kidnaps recovered / kidnaps (a ratio metric, no runs.csv column).
RECOVERY_RATE = "recovery_rate"

#: Every metric, in the order of the ``runs.csv`` columns (ratio metrics, which have none, where
#: they are listed in the gate).
METRICS: tuple[Metric, ...] = (
    Metric("ate_m", "ATE (m)", "m", gate=1e-3, always_finite=True, summary="mean",
           shown={"table", "family", "paired", "figure"}, block="result"),
    # the ATE of the final trajectory (analysis.evaluate.scoring.score_run); not gated until the
    # shipped baseline has it (docs/gate.md)
    Metric("final_ate_m", "Final ATE (m)", "m", summary="mean", shown={"table", "family", "paired"},
           block="result"),
    Metric("heading_rmse_deg", "Heading RMSE (°)", "deg", axis="heading RMSE (°)", gate=0.05,
           always_finite=True, summary="mean", shown={"table", "family"}, block="result"),
    Metric("final_error_m", "Final error (m)", "m", axis="final error (m)", gate=2e-3,
           always_finite=True, summary="mean", shown={"table", "family", "paired", "figure"},
           block="result"),
    Metric("rpe_m", "RPE (m)", "m", gate=1e-4, always_finite=True, summary="mean",
           block="result"),
    Metric("kidnaps", "Kidnaps recovered (k/n)", "kidnaps", better="higher", summary="sum",
           shown={"table"}, source="events", ratio_of=_KIDNAP, integer=True, block="result"),
    Metric("kidnaps_recovered", "Kidnaps recovered", "kidnaps", better="higher", summary="sum",
           source="events", integer=True, block="result"),
    Metric(RECOVERY_RATE, "Recovery rate", "fraction", better="higher", gate=1e-9,
           shown={"paired"}, source="ratio", ratio_of=_KIDNAP),
    Metric("steps_to_recover", "Steps to recover", "steps", gate=0.5, summary="mean",
           shown={"table"}, source="events", block="result"),
    Metric("kidnaps_map_form", "Kidnaps recovered in map form", "kidnaps", better="higher",
           source="events", integer=True, block="result"),
    Metric("kidnaps_visited", "Visited kidnaps", "kidnaps", better=None, summary="sum_or_nan",
           source="events", block="result"),
    Metric("kidnaps_visited_recovered", "Visited recovered", "kidnaps", better="higher",
           summary="sum_or_nan", source="events", block="result"),
    Metric("kidnaps_unvisited", "Unvisited kidnaps", "kidnaps", better=None,
           summary="sum_or_nan", source="events", block="result"),
    Metric("kidnaps_unvisited_recovered", "Unvisited recovered", "kidnaps", better="higher",
           summary="sum_or_nan", source="events", block="result"),
    Metric("steps_after_familiar", "Steps after familiar", "steps", source="events",
           block="result"),
    Metric("steps_after_familiar_visited", "Visited: steps after familiar (median)", "steps",
           source="events", block="result"),
    Metric("unvisited_relocalisations", "Wrong relocalisations (unvisited)", "flags",
           source="events", block="result"),
    Metric("unvisited_false_jumps", "False jumps (unvisited)", "jumps", source="events",
           block="result"),
    Metric("ms_per_step", "Time (ms/step)", "ms", axis="time (ms/step)", summary="mean",
           shown={"table"}, block="result"),
    Metric("n_steps", "Steps", "steps", better=None, integer=True, block="result"),
    Metric("false_jumps", "False jumps", "jumps", shown={"count"}, block="robustness"),
    Metric("false_relocalisations", "False relocalisations", "flags", shown={"count"},
           block="robustness"),
    Metric("relocalisations", "Relocalisations (per run)", "flags", better=None, summary="mean",
           shown={"table"}, groups=_CAMERA, block="robustness"),
    Metric("divergences", "Divergences", "divergences", shown={"count"}, block="robustness"),
    Metric("association_correct", "Associations correct", "fraction", better="higher"),
    Metric("loop_closures", "Loop closures (per run)", "closures", better=None, summary="mean",
           shown={"table"}, groups=_CAMERA),
)


def by_column(metrics: tuple[Metric, ...] | None = None) -> dict[str, Metric]:
    """The metrics keyed by column."""
    return {m.column: m for m in (METRICS if metrics is None else metrics)}


def columns(block: str) -> tuple[str, ...]:
    """The ``runs.csv`` columns of one block (:data:`BLOCKS`), in order."""
    return tuple(m.column for m in METRICS if m.block == block and m.source != "ratio")


def shown(place: str) -> tuple[Metric, ...]:
    """The metrics shown in ``place`` (:data:`PLACES`), in order."""
    if place not in PLACES:
        raise ValueError(f"unknown place {place!r}; places: {', '.join(sorted(PLACES))}")
    return tuple(m for m in METRICS if place in m.shown)


def gated() -> tuple[Metric, ...]:
    """The metrics the regression gate compares, in order."""
    return tuple(m for m in METRICS if m.gate is not None)


def always_finite() -> tuple[str, ...]:
    """The columns every finished run has a finite value of."""
    return tuple(m.column for m in METRICS if m.always_finite)


def summarised(summary: str) -> tuple[str, ...]:
    """The columns aggregated over seeds as ``summary`` (:data:`SUMMARIES`), in order."""
    return tuple(m.column for m in METRICS if m.summary == summary)


def counted() -> tuple[str, ...]:
    """The count columns summed over seeds (``sum`` and ``sum_or_nan``), in order."""
    return tuple(m.column for m in METRICS if m.summary in ("sum", "sum_or_nan"))
