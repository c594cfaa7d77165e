"""A paper-style report of a results folder: HTML (self-contained) and Markdown.

:func:`build_report` writes into ``OUT``::

    report.html          tables, figures (PNG embedded as base64), configurations, provenance
    report.md            the same text; figures referenced from figures/
    table.md/.tex/.csv   the comparison table (analysis.report.tables)
    table-families*.*    the family and paired tables, where runs are on drawn worlds
    figures/*.png        the figures of analysis.report.figures: every run's ATE and final
                         error; per family the distribution over worlds; per scenario the x, y,
                         theta error over time and the trajectories as small multiples; belief
                         heat maps where runs saved one
    estimators/*.toml    one estimator file per table row: ``parse_estimator`` rebuilds it exactly

Everything a reader needs to rerun any row is on the page: the estimator's class, preset, params
and fully resolved configuration, the scenario and its spec hash, the seeds, the git commit (and
whether the tree was dirty) and the package versions the runs recorded.

The comparison has a section per sensing group (:mod:`analysis.evaluate.groups`, what the estimators
sense), dead reckoning repeated as the floor row of each; in it the group's table over the
fixed scenarios, its family table and its paired comparisons (:mod:`analysis.report.family_tables`),
each followed by a sentence saying which group its claims are about. Estimators keep the order
``compare`` was given (:func:`estimator_order`); scenarios given as files are named by their
spec's ``name``. Every heading is unique. The page is laid out and rendered by
:mod:`analysis.report.markdown`, the figures made by :mod:`analysis.report.figures`.

Belief figures: a run folder may hold ``belief.npz`` with ``steps (k,)``, ``marginals (k, ny, nx)``
and ``bounds (4,)`` (what RatSLAM 2.0 decodes as its x-y marginal); the report draws them.

The page reads top to bottom: verdicts and tables first, then the extra sections of
:data:`REPORT_SECTIONS`, then the figures, then a folded appendix (configurations, scenarios,
provenance, the run list). A new section is a function added to :data:`REPORT_SECTIONS`.
A results folder with a ``place-recognition/`` folder written by ``ratslam2 place-recognition``
gets that benchmark's table and figure as one of them
(:func:`analysis.placerec.report.report_blocks`), and one with a ``kidnap-curve/`` folder written
by ``ratslam2 experiment kidnap-curve --out RESULTS/kidnap-curve`` the operating curve
(:func:`analysis.report.kidnap_curve.report_blocks`).

The report is built in a temporary folder beside ``OUT`` and renamed over it when complete, so a
failure leaves the previous report (or nothing) and never a partial one. Text that comes from
labels and names is escaped in the Markdown as in the HTML.
"""

from __future__ import annotations

import json
import os
import shutil
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis.evaluate import groups as sensing
from analysis.placerec.report import report_blocks as place_recognition_blocks
from analysis.report import family_tables, tables
from analysis.report.axis_tables import axis_display_table, axis_table
from analysis.report.figures import report_figures, scenario_labels
from analysis.report.kidnap_curve import report_blocks as kidnap_curve_blocks
from analysis.report.markdown import page_blocks, render_html, render_markdown, unique_headings
from analysis.run.io import atomic_write_text
from ratslam2.core.paths import slug

__all__ = ["ORDER_FILE", "REPORT_SECTIONS", "SectionInput", "build_report", "estimator_order",
           "record_order"]

_unique_headings = unique_headings  # the name tests and other modules import


#: The file in a results folder where ``ratslam2 compare`` records the order it was given.
ORDER_FILE = "comparison.json"


@dataclass(frozen=True)
class SectionInput:
    """What an extra report section gets: the results folder, its runs (``runs.csv`` as a
    DataFrame), the estimators in the comparison's order, and the report's folder being built
    (figures go under ``out / "figures"``; a block ``("figure", (path, caption))`` embeds one)."""

    results: Path
    runs: pd.DataFrame
    order: tuple[str, ...]
    out: Path


def _place_recognition_section(given: SectionInput) -> list[tuple[str, Any]]:
    """The benchmark of ``RESULTS/place-recognition/`` (``ratslam2 place-recognition --out``)."""
    return place_recognition_blocks(given.results / "place-recognition", given.out)


def _kidnap_curve_section(given: SectionInput) -> list[tuple[str, Any]]:
    """The operating curve of ``RESULTS/kidnap-curve/`` (``ratslam2 experiment kidnap-curve``)."""
    return kidnap_curve_blocks(given.results / "kidnap-curve", given.out)


def _axis_section(given: SectionInput) -> list[tuple[str, Any]]:
    """Each estimator's paired change between the two appearances or cameras of a family
    (:mod:`analysis.report.axis_tables`), on ATE (and final ATE); none without both values."""
    table = axis_table(given.runs, np.random.default_rng(family_tables.BOOTSTRAP_SEED))
    shown = table[table["metric"].isin(["ate_m", "final_ate_m"])]
    if shown.empty:
        return []
    unmoved = (shown["ci_low"] == 0) & (shown["ci_high"] == 0)  # the axis cannot move them
    still = sorted(set(shown.loc[unmoved, "estimator"]) - set(shown.loc[~unmoved, "estimator"]))
    shown = shown[~unmoved]
    return [
        ("h2", "What the appearance and the camera change"),
        ("p", "Each world index is drawn with the same geometry, route, odometry noise and "
              "kidnaps under either appearance and either camera, so each row compares one "
              "estimator with itself over the worlds: the mean per-world difference B − A "
              "(in brackets the other axis's value, held fixed), its 95 % bootstrap interval, "
              "and the Wilcoxon p-value Holm-corrected over the estimators of the block. "
              "`ratslam2 compare` writes every paired metric's rows to "
              "RESULTS/families-axes.csv."
              + (f" Left out: {', '.join(still)}, whose every per-world difference is 0 (the "
                 "axis does not reach what they sense)." if still else "")),
        ("cells", (*axis_display_table(shown), "Family")),
    ]


#: Extra sections of the report, in page order, after the comparison and before the figures.
#: Each is a function ``section(SectionInput) -> blocks``: a list of
#: :mod:`analysis.report.markdown` blocks starting with its ``("h2", title)``, verdicts and
#: tables first, or ``[]`` when the results hold nothing for it (the section is then left out).
REPORT_SECTIONS: list[Callable[[SectionInput], list[tuple[str, Any]]]] = [
    _axis_section, _place_recognition_section, _kidnap_curve_section]


def record_order(
    results_dir: str | os.PathLike, estimators: Sequence[str], scenarios: Sequence[str]
) -> Path:
    """Write ``RESULTS/comparison.json``: the estimators and scenarios in the order given.

    Labels an earlier comparison into the same folder recorded, and this one lacks, follow.
    """
    path = Path(results_dir) / ORDER_FILE
    old = _read_order(path)
    data = {
        key: list(dict.fromkeys([*map(str, new), *old.get(key, [])]))
        for key, new in (("estimators", estimators), ("scenarios", scenarios))
    }
    return atomic_write_text(path, json.dumps(data, indent=2) + "\n")


def _read_order(path: Path) -> dict[str, list[str]]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict):
        return {}
    return {k: [str(x) for x in v] for k, v in data.items() if isinstance(v, list)}


def estimator_order(runs: pd.DataFrame, results_dir: str | os.PathLike | None = None) -> list[str]:
    """The estimators of ``runs`` in the order the comparison was given.

    That is the order ``ratslam2 compare`` recorded in ``RESULTS/comparison.json``
    (:func:`record_order`); estimators it does not name (or every one, without the file) follow
    in their order of first appearance in ``runs.csv``.
    """
    present = list(dict.fromkeys(map(str, runs["estimator"])))
    given = _read_order(Path(results_dir) / ORDER_FILE).get("estimators", []) if results_dir else []
    return [e for e in given if e in set(present)] + [e for e in present if e not in set(given)]


def _estimator_toml(estimator: Mapping[str, Any]) -> str | None:
    import tomli_w

    data: dict[str, Any] = {"estimator": estimator["estimator"]}
    if estimator.get("preset") not in (None, "default"):
        data["preset"] = estimator["preset"]
    data["label"] = estimator["label"]
    if estimator.get("params"):
        data["params"] = estimator["params"]
    try:
        return tomli_w.dumps(data)
    except (TypeError, ValueError):
        return None


def _provenance(records: Mapping[str, Mapping]) -> dict[str, Any]:
    commits: dict[str, int] = {}
    dirty = set()
    versions: dict[str, set[str]] = {}
    platforms = set()
    created = []
    for rec in records.values():
        prov = rec.get("provenance", {})
        commits[str(prov.get("git_commit"))] = commits.get(str(prov.get("git_commit")), 0) + 1
        dirty.add(prov.get("git_dirty"))
        for name, version in prov.get("versions", {}).items():
            versions.setdefault(name, set()).add(str(version))
        platforms.add(str(prov.get("platform")))
        if prov.get("created_utc"):
            created.append(str(prov["created_utc"]))
    return {
        "commits": commits,
        "dirty": dirty,
        "versions": {k: sorted(v) for k, v in sorted(versions.items())},
        "platforms": sorted(platforms),
        "created": (min(created), max(created)) if created else None,
    }



def build_report(
    results_dir: str | os.PathLike,
    out_dir: str | os.PathLike | None = None,
    *,
    title: str | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Path]:
    """Write the report of ``results_dir`` into ``out_dir`` (default ``RESULTS/report``).

    ``progress``, when given, is called with a short description as each part (the tables,
    each figure, the page) is done.

    Returns
    -------
    dict
        ``html``, ``markdown``, the table files (``table_markdown``, ``table_latex``,
        ``table_csv``) and ``figures`` (a list of paths).
    """
    from analysis.run.results import load_runs

    results = Path(results_dir)
    final = Path(out_dir) if out_dir is not None else results / "report"
    if final.exists() and not final.is_dir():
        raise ValueError(f"report --out {final}: exists and is not a folder")
    runs = load_runs(results)
    if runs.empty:
        raise ValueError(f"{results}: runs.csv holds no runs")
    final.parent.mkdir(parents=True, exist_ok=True)
    out = final.parent / f".{final.name}.tmp-{uuid.uuid4().hex[:12]}"
    out.mkdir()
    try:
        paths = _build(results, out, runs, title, progress or (lambda what: None))
        _replace_folder(out, final)
    except BaseException:
        shutil.rmtree(out, ignore_errors=True)
        raise
    moved = {k: final / v.relative_to(out) for k, v in paths.items() if k != "figures"}
    moved["figures"] = [final / p.relative_to(out) for p in paths["figures"]]
    return moved


def _replace_folder(new: Path, final: Path) -> None:
    """Put the finished folder ``new`` at ``final``, moving an older one aside first."""
    old = None
    if final.exists():
        old = final.parent / f".{final.name}.old-{uuid.uuid4().hex[:12]}"
        final.rename(old)
    try:
        new.rename(final)
    except BaseException:
        if old is not None:
            old.rename(final)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _comparison(runs: pd.DataFrame, order: list[str]) -> dict[str, Any]:
    """The grouped tables of the report: fixed scenarios, families, paired comparisons.

    ``groups`` maps each estimator to its sensing group; ``fixed`` is the grouped summary of
    the runs not on drawn worlds (None when there are none), ``families`` and ``paired`` the
    family tables (None without runs on drawn worlds), seeded as the written tables are.
    """
    on_worlds = family_tables.family_runs(runs)
    fixed_runs = runs[~runs["scenario"].isin(set(on_worlds["scenario"]))]
    families = paired = None
    if len(on_worlds):
        rng = np.random.default_rng(family_tables.BOOTSTRAP_SEED)
        families = family_tables.summarise_families(runs, rng, order)
        paired = family_tables.paired_table(runs, rng, order)
    return {
        "groups": sensing.estimator_groups(runs, order),
        "fixed": tables.group_summary(fixed_runs, order) if len(fixed_runs) else None,
        "families": families,
        "paired": paired,
    }


def _log_notes(scenarios, names: Mapping[str, str]) -> list[str]:
    """A line for each robot log whose ground-truth heading is not independent of its odometry."""
    from scenarios.plaza import LOGS

    lines = []
    for scenario in dict.fromkeys(map(str, scenarios)):
        log = LOGS.get(scenario)
        if log is not None and log.heading_from_odometry:
            lines.append(
                f"{names.get(scenario, scenario)}: the log's ground-truth heading is the heading "
                "integrated from its odometry, so its heading RMSE measures departure from the "
                "odometry's heading (dead reckoning scores 0), not heading error."
            )
    return lines


def _build(results: Path, out: Path, runs: pd.DataFrame, title: str | None, progress) -> dict[str, Any]:
    from analysis.run.results import load_run

    records = {str(r): load_run(results, str(r)) for r in runs["run_id"]}
    order = estimator_order(runs, results)
    names = scenario_labels(runs["scenario"])
    # the tables name scenarios by their spec's name; figures and files keep the runs' scenario
    shown = runs.assign(scenario=runs["scenario"].map(lambda s: names.get(str(s), str(s))))
    table_paths = tables.write_tables(
        shown, out, caption=title or f"Results of {results.name}", estimators=order
    )
    comparison = _comparison(shown, order)
    progress("tables")
    section_input = SectionInput(results, runs, tuple(order), out)
    sections = [blocks for blocks in (section(section_input) for section in REPORT_SECTIONS)
                if blocks]
    figures, notes = report_figures(
        results, runs, order, comparison["groups"], comparison["families"], out / "figures",
        progress=progress,
    )

    records_by_label: dict[str, Mapping] = {}
    config_keys: dict[str, set] = {}
    for rec in records.values():
        label = rec["estimator"]["label"]
        records_by_label.setdefault(label, rec["estimator"])
        config_keys.setdefault(label, set()).add(
            json.dumps(rec["estimator"].get("config"), sort_keys=True)
        )
    estimators = {k: records_by_label[k] for k in order if k in records_by_label}
    estimators.update({k: v for k, v in records_by_label.items() if k not in estimators})
    est_files: dict[str, Path] = {}
    for label, est in estimators.items():
        text = _estimator_toml(est)
        if text is not None:
            est_files[label] = atomic_write_text(out / "estimators" / f"{slug(label)}.toml", text)
        if len(config_keys[label]) > 1:
            notes.append(
                f"estimator label {label!r} covers {len(config_keys[label])} different "
                "configurations in this folder: its table row mixes them"
            )
    page = page_blocks(
        heading=title or f"Results: {results.name}",
        results=results,
        out=out,
        runs=runs,
        records=records,
        summary=comparison,
        figures=figures,
        notes=notes,
        estimators=estimators,
        est_files=est_files,
        prov=_provenance(records),
        names=names,
        sections=sections,
        log_notes=_log_notes(runs["scenario"], names),
    )
    paths = {
        "html": atomic_write_text(out / "report.html", render_html(page, out)),
        "markdown": atomic_write_text(out / "report.md", render_markdown(page, out)),
        "table_markdown": table_paths["markdown"],
        "table_latex": table_paths["latex"],
        "table_csv": table_paths["csv"],
    }
    paths["figures"] = [f.path for f in figures]  # type: ignore[assignment]
    progress("page")
    return paths
