"""A paper-style report of a results folder: HTML (self-contained) and Markdown.

:func:`build_report` writes into ``OUT``::

    report.html          tables, figures (PNG embedded as base64), configurations, provenance
    report.md            the same text; figures referenced from figures/
    table.md/.tex/.csv   the comparison table (analysis.tables)
    table-families*.*    the family and paired tables, where runs are on drawn worlds
    figures/*.png        ATE bars; per scenario the x, y, theta error over time; trajectories
                         over the arena; belief heat maps where runs saved one
    estimators/*.toml    one estimator file per table row: ``parse_estimator`` rebuilds it exactly

Everything a reader needs to rerun any row is on the page: the estimator's class, preset, params
and fully resolved configuration, the scenario and its spec hash, the seeds, the git commit (and
whether the tree was dirty) and the package versions the runs recorded.

The comparison has a section per sensing group (:mod:`analysis.groups`, what the estimators
sense), dead reckoning repeated as the floor row of each; in it the group's table over the
fixed scenarios, its family table and its paired comparisons (:mod:`analysis.family_tables`),
each followed by a sentence saying which group its claims are about. Estimators keep the order
of ``runs.csv`` (the order ``compare`` was given). Every heading is unique.

Belief figures: a run folder may hold ``belief.npz`` with ``steps (k,)``, ``marginals (k, ny, nx)``
and ``bounds (4,)`` (what RatSLAM 2.0 decodes as its x-y marginal); the report draws them.
Figures are made on :class:`matplotlib.figure.Figure` objects directly, so no pyplot state or GUI
backend is touched.

The report is built in a temporary folder beside ``OUT`` and renamed over it when complete, so a
failure leaves the previous report (or nothing) and never a partial one. Text that comes from
labels and names is escaped in the Markdown as in the HTML.
"""

from __future__ import annotations

import base64
import html
import json
import os
import shutil
import uuid
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis import family_tables, tables
from analysis import groups as sensing
from analysis.io import atomic_write_text, save_figure
from ratslam2.paths import slug
from scenarios.episode import load_arrays

__all__ = ["build_report"]

def _figure(width: float, height: float):
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), layout="constrained")


def _scenario_title(scenario: str) -> str:
    return Path(scenario).stem if scenario.endswith(".npz") else scenario


def _error_figure(results: Path, scenario: str, path: Path, colors: Mapping[str, str]) -> Path:
    from analysis.plots.errors import error_curves, kidnap_steps, plot_axis_error

    fig = _figure(9, 8)
    axes = fig.subplots(3, 1, sharex=True)
    kid = kidnap_steps(results, scenario)
    for ax, axis in zip(axes, ("x", "y", "theta")):
        curves = error_curves(results, scenario, axis)
        rank = {k: i for i, k in enumerate(colors)}  # the tables' order
        curves = {k: curves[k] for k in sorted(curves, key=lambda k: (rank.get(k, len(rank)), k))}
        plot_axis_error(ax, curves, axis=axis, kidnaps=kid, colors=colors, legend=axis == "x")
        if axis != "theta":
            ax.set_xlabel("")
    fig.suptitle(f"{_scenario_title(scenario)}: error per axis, mean ± 1 std over seeds")
    return save_figure(fig, path)


def _episode(scenario: str, seed: int):
    from analysis.runner import load_episode

    return load_episode(scenario, seed)


def _trajectory_figure(
    results: Path, runs: pd.DataFrame, scenario: str, path: Path, colors: Mapping[str, str]
) -> tuple[Path | None, str]:
    """Estimated trajectories (lowest seed of each estimator) over the arena and landmarks."""
    from analysis.results import load_trajectory

    try:
        from analysis.plots.arena import plot_arena, plot_kidnaps, plot_trajectory
    except ImportError as exc:
        return None, f"trajectory figure skipped: analysis.plots.arena is not available ({exc})"
    sel = runs[runs["scenario"] == scenario]
    seed = int(sel["seed"].min())
    try:
        episode = _episode(scenario, seed)
    except Exception as exc:  # a scenario that cannot be loaded here still gets its other figures
        return (
            None,
            f"trajectory figure skipped: cannot load the episode ({' '.join(str(exc).split())})",
        )
    fig = _figure(8.5, 7)
    ax = fig.subplots()
    plot_arena(ax, episode)
    breaks = [k.step for k in episode.kidnaps]
    first = sel[sel["seed"] == seed]  # runs.csv order: the order the estimators were given
    for i, (label, run_id) in enumerate(zip(first["estimator"], first["run_id"])):
        traj = load_trajectory(results, run_id)
        plot_trajectory(
            ax,
            traj[["x", "y"]].to_numpy(),
            label=label,
            breaks=breaks,
            color=colors.get(label, f"C{i % 10}"),
        )
    # truth last and dashed, so it stays visible where an estimate lies on it
    plot_trajectory(
        ax,
        np.asarray(episode.truth)[:, :2],
        label="truth",
        breaks=breaks,
        color="k",
        lw=1.6,
        ls="--",
        zorder=4,
    )
    plot_kidnaps(ax, episode)
    ax.set_title(f"{_scenario_title(scenario)}: trajectories, seed {seed}")
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return save_figure(fig, path), ""


def _belief_figures(results: Path, runs: pd.DataFrame, figures: Path) -> list[tuple[str, Path]]:
    from analysis.plots.summary import plot_belief
    from analysis.results import load_trajectory

    out = []
    for run_id, label, scenario in zip(runs["run_id"], runs["estimator"], runs["scenario"]):
        source = results / "runs" / str(run_id) / "belief.npz"
        if not source.is_file():
            continue
        data = load_arrays(source, required=("steps", "marginals", "bounds"))
        steps, marginals, bounds = data["steps"], data["marginals"], data["bounds"]
        traj = load_trajectory(results, run_id).set_index("step")
        k = len(steps)
        fig = _figure(4.2 * k, 4.2)
        axes = np.atleast_1d(fig.subplots(1, k))
        for ax, step, marginal in zip(axes, steps, marginals):
            row = traj.loc[int(step)] if int(step) in traj.index else None
            plot_belief(
                ax,
                marginal,
                bounds,
                step=int(step),
                truth=None if row is None else (row["true_x"], row["true_y"]),
                estimate=None if row is None else (row["x"], row["y"]),
            )
        fig.suptitle(f"{label} on {_scenario_title(scenario)}: decoded x-y belief")
        out.append(
            (
                f"{label} on {scenario}",
                save_figure(fig, figures / f"belief_{slug(str(run_id))}.png"),
            )
        )
    return out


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


def _md_text(text: object) -> str:
    """Text safe inside Markdown: HTML's special characters as entities, pipes escaped."""
    return html.escape(str(text), quote=False).replace("|", "\\|")


def _md_table(headers: list[str], rows: list[list[str]]) -> str:
    esc = [[_md_text(c) for c in row] for row in rows]
    lines = ["| " + " | ".join(map(_md_text, headers)) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(r) + " |" for r in esc]
    return "\n".join(lines) + "\n"


def _html_table(headers: list[str], rows: list[list[str]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>" for r in rows
    )
    return f'<table class="plain"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;max-width:1100px;
  margin:2em auto;padding:0 1em;color:#222}
h1,h2,h3{font-weight:600} code,pre{font-family:ui-monospace,Menlo,Consolas,monospace;font-size:90%}
pre{background:#f6f8fa;padding:.8em;overflow-x:auto;border-radius:4px}
table{border-collapse:collapse;margin:1em 0;font-size:92%}
table.results{border-top:2px solid #222;border-bottom:2px solid #222}
table.results th,table.results td{padding:.25em .7em;text-align:right}
table.results td.name{text-align:left}
table.results thead th{border-bottom:1px solid #222}
table.results tr.group th{text-align:left;font-style:italic;border-top:1px solid #888;
  padding-top:.5em}
table.plain th,table.plain td{border:1px solid #ddd;padding:.2em .6em;text-align:left}
img{max-width:100%;height:auto;border:1px solid #eee}
.note{color:#666;font-size:90%}
"""


_TABLE_NOTE = (
    "Mean ± sample standard deviation over seeds; bold: the best of the column within a "
    "scenario of the group; kidnaps recovered counts events over all seeds; steps to recover "
    "averages the recovered events (n = runs with one)."
)
_GROUPS_NOTE = (
    "Estimators are grouped by what they sense (their uses): odometry; odometry + camera; "
    "odometry + landmarks without ids; odometry + landmarks with ids. Dead reckoning (odometry "
    "alone) is repeated as the floor row of every group, so each group is read against it; "
    "best values and verdicts are within a group, never across groups."
)
_FAMILY_NOTE = (
    "Mean over worlds [95 % nested bootstrap interval: worlds, then seeds inside them]; kidnaps "
    "recovered with the Wilson interval of the rate; counts are the total in runs-with-any/runs; "
    "bold: the best of the column within a family and group."
)
_PAIRED_NOTE = (
    "A − B per world on the same episodes; 95 % nested bootstrap interval; Wilcoxon signed-rank "
    "p-value, Holm-corrected over the pairs of one family, group and metric; a winner is called "
    "only where the interval excludes zero and p (Holm) < 0.05. Recovery rate: recovered kidnaps "
    "per kidnap of each run, higher is better."
)
_RERUN = (
    "from analysis.estimators import parse_estimator\n"
    "from analysis.runner import RunSpec, run_one\n"
    'spec = RunSpec(parse_estimator("estimators/<label>.toml"), "<scenario>", <seed>)\n'
    'run_one(spec, "rerun")'
)


def _page(
    *, heading, results, out, runs, records, summary, figures, notes, estimators, est_files, prov
) -> list[tuple[str, Any]]:
    """The report as a list of blocks ``(kind, payload)``, rendered to Markdown and to HTML."""
    created = prov["created"]
    when = f"; runs made {created[0]} – {created[1]}" if created else ""
    n_est, n_scn = runs["estimator"].nunique(), runs["scenario"].nunique()
    blocks: list[tuple[str, Any]] = [
        ("h1", heading),
        (
            "p",
            f"{len(runs)} runs: {n_est} estimators × {n_scn} scenarios; results folder "
            f"{results}{when}.",
        ),
        ("h2", "Comparison by sensing group"),
        ("p", _GROUPS_NOTE),
    ]
    blocks += _comparison_blocks(summary)
    blocks += [
        ("p", "Also as table.tex (LaTeX, booktabs) and table.csv beside this page"
              + (", and table-families.{md,tex,csv} and table-families-paired.{md,tex,csv}"
                 if summary["families"] is not None else "") + "."),
        ("h2", "Figures"),
    ]
    for section, caption, path in figures:
        blocks += [("h3", section), ("figure", (path, caption))]
    if notes:
        blocks += [("h2", "Notes"), ("list", notes)]
    blocks.append(("h2", "Configurations"))
    for label, est in estimators.items():
        uses = est.get("uses")
        group = sensing.group_name("+".join(uses)) if uses else sensing.UNKNOWN
        blocks.append(("h3", label))
        blocks.append(
            (
                "p",
                f"class {est.get('class')}, preset {est.get('preset')}, "
                f"params {json.dumps(est.get('params'), sort_keys=True)}; "
                f"uses {', '.join(uses) if uses else 'unknown (not recorded)'} "
                f"(sensing group {group})",
            )
        )
        if label in est_files:
            rel = est_files[label].relative_to(out).as_posix()
            blocks += [
                ("p", f"estimator file {rel}:"),
                ("code", ("toml", est_files[label].read_text())),
            ]
        blocks += [
            ("p", "resolved configuration:"),
            ("code", ("json", json.dumps(est.get("config"), indent=2, sort_keys=True))),
        ]
    scen_rows = [
        [
            str(scenario),
            ", ".join(sorted(set(map(str, group["spec_hash"])))),
            " ".join(str(s) for s in sorted(int(s) for s in group["seed"].unique())),
        ]
        for scenario, group in runs.groupby("scenario", sort=True)
    ]
    blocks += [
        ("h2", "Scenarios and seeds"),
        ("table", (["scenario", "spec hash", "seeds"], scen_rows)),
    ]
    commits = ", ".join(f"{c} ({n} runs)" for c, n in prov["commits"].items())
    dirty = {frozenset({False}): "clean", frozenset({True}): "DIRTY (uncommitted changes)"}.get(
        frozenset(prov["dirty"]), "mixed / unknown"
    )
    blocks += [
        ("h2", "Provenance"),
        (
            "p",
            f"git commit: {commits}; working tree: {dirty}; "
            f"platform: {', '.join(prov['platforms'])}.",
        ),
        (
            "table",
            (["package", "version"], [[k, ", ".join(v)] for k, v in prov["versions"].items()]),
        ),
    ]
    run_rows = []
    for r in runs.sort_values(["scenario", "estimator", "seed"]).itertuples():
        p = records[str(r.run_id)]["provenance"]
        commit = str(p.get("git_commit", ""))[:12] + (" (dirty)" if p.get("git_dirty") else "")
        run_rows.append([r.run_id, r.estimator, r.scenario, str(r.seed), str(r.spec_hash), commit])
    blocks += [
        ("h2", "Rerunning a row"),
        ("p", "Each run below is (estimator file, scenario, seed); check out its commit and run:"),
        ("code", ("python", _RERUN)),
        ("table", (["run", "estimator", "scenario", "seed", "spec hash", "git commit"], run_rows)),
    ]
    return _unique_headings(blocks)


def _unique_headings(blocks: list[tuple[str, Any]]) -> list[tuple[str, Any]]:
    """``blocks`` with a repeated heading text numbered (`` (2)``, `` (3)``…), so none repeats."""
    seen: dict[str, int] = {}
    out = []
    for kind, payload in blocks:
        if kind in ("h1", "h2", "h3", "h4"):
            text = str(payload)
            seen[text] = seen.get(text, 0) + 1
            while seen[text] > 1 and f"{text} ({seen[text]})" in seen:
                seen[text] += 1
            if seen[text] > 1:
                payload = f"{text} ({seen[text]})"
                seen[payload] = 1
        out.append((kind, payload))
    return out


def _comparison_blocks(summary: Mapping[str, Any]) -> list[tuple[str, Any]]:
    """Per sensing group: its fixed-scenario table, family table and paired comparisons."""
    fixed, families, paired = summary["fixed"], summary["families"], summary["paired"]
    blocks: list[tuple[str, Any]] = []
    for group, _members, floor in sensing.group_layout(summary["groups"]):
        blocks.append(("h3", f"Sensing group: {group}"))
        sentence = sensing.group_sentence(group, floor)
        if fixed is not None and (fixed["group"] == group).any():
            rows = fixed[fixed["group"] == group].drop(columns="group")
            blocks += [
                ("h4", f"{group}: fixed scenarios"),
                ("note", _TABLE_NOTE),
                ("cells", (*tables.display_table(rows.reset_index(drop=True)), "Scenario")),
                ("p", sentence),
            ]
        if families is not None and (families["group"] == group).any():
            rows = families[families["group"] == group].drop(columns="group")
            blocks += [
                ("h4", f"{group}: scenario families"),
                ("note", _FAMILY_NOTE),
                ("cells", (*family_tables.family_display_table(rows), "Family")),
                ("p", sentence),
            ]
        if paired is not None and (paired["group"] == group).any():
            rows = paired[paired["group"] == group].drop(columns="group")
            blocks += [
                ("h4", f"{group}: paired comparisons"),
                ("note", _PAIRED_NOTE),
                ("cells", (*family_tables.paired_display_table(rows), "Family")),
                ("p", f"Every verdict here compares two estimators of the group {group}"
                      + (" or one of them with dead reckoning" if floor else "")
                      + "; none crosses groups."),
            ]
    return blocks


def _render_markdown(blocks: list[tuple[str, Any]], out: Path) -> str:
    parts = []
    for kind, payload in blocks:
        if kind in ("h1", "h2", "h3", "h4"):
            parts.append("#" * int(kind[1]) + " " + _md_text(payload) + "\n")
        elif kind in ("p", "note"):
            text = _md_text(payload)
            parts.append(f"*{text}*\n" if kind == "note" else text + "\n")
        elif kind == "cells":
            parts.append(tables.markdown_table(*payload))
        elif kind == "figure":
            path, caption = payload
            caption = _md_text(caption)
            parts.append(f"![{caption}]({path.relative_to(out).as_posix()})\n\n{caption}\n")
        elif kind == "list":
            parts.append("\n".join(f"- {_md_text(item)}" for item in payload) + "\n")
        elif kind == "code":
            lang, text = payload
            parts.append(f"```{lang}\n{text.rstrip()}\n```\n")
        elif kind == "table":
            parts.append(_md_table(*payload))
    return "\n".join(parts)


def _render_html(blocks: list[tuple[str, Any]], out: Path) -> str:
    esc = html.escape
    title = next(payload for kind, payload in blocks if kind == "h1")
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{esc(title)}</title><style>{_CSS}</style></head><body>",
    ]
    for kind, payload in blocks:
        if kind in ("h1", "h2", "h3", "h4"):
            parts.append(f"<{kind}>{esc(payload)}</{kind}>")
        elif kind == "p":
            parts.append(f"<p>{esc(payload)}</p>")
        elif kind == "note":
            parts.append(f"<p class='note'>{esc(payload)}</p>")
        elif kind == "cells":
            parts.append(tables.html_table(*payload))
        elif kind == "figure":
            path, caption = payload
            data = base64.b64encode(path.read_bytes()).decode("ascii")
            parts.append(
                f'<figure><img alt="{esc(caption)}" src="data:image/png;base64,{data}">'
                f"<figcaption>{esc(caption)}</figcaption></figure>"
            )
        elif kind == "list":
            parts.append("<ul>" + "".join(f"<li>{esc(item)}</li>" for item in payload) + "</ul>")
        elif kind == "code":
            parts.append(f"<pre>{esc(payload[1].rstrip())}</pre>")
        elif kind == "table":
            parts.append(_html_table(*payload))
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def build_report(
    results_dir: str | os.PathLike,
    out_dir: str | os.PathLike | None = None,
    *,
    title: str | None = None,
) -> dict[str, Path]:
    """Write the report of ``results_dir`` into ``out_dir`` (default ``RESULTS/report``).

    Returns
    -------
    dict
        ``html``, ``markdown``, the table files (``table_markdown``, ``table_latex``,
        ``table_csv``) and ``figures`` (a list of paths).
    """
    from analysis.results import load_runs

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
        paths = _build(results, out, runs, title)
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


def _build(results: Path, out: Path, runs: pd.DataFrame, title: str | None) -> dict[str, Any]:
    from analysis.plots.summary import plot_metric_bars
    from analysis.results import load_run

    records = {str(r): load_run(results, str(r)) for r in runs["run_id"]}
    figures_dir = out / "figures"
    order = list(dict.fromkeys(map(str, runs["estimator"])))  # the order compare was given
    summary = tables.summarise(runs, order)
    table_paths = tables.write_tables(
        runs, out, caption=title or f"Results of {results.name}", estimators=order
    )
    comparison = _comparison(runs, order)

    # ------------------------------------------------------------------ figures
    figures: list[tuple[str, str, Path]] = []  # (section, caption, path)
    # one colour per estimator across every figure, in the tables' order
    colors = {label: f"C{i % 10}" for i, label in enumerate(order)}
    notes: list[str] = []
    # wide enough for the bars, but capped so the page shows it at a readable aspect ratio
    n_bars = summary["scenario"].nunique() * max(1, summary["estimator"].nunique())
    fig = _figure(min(14.0, max(6.0, 0.3 * n_bars)), 5.0)
    plot_metric_bars(
        fig.subplots(), summary, "ate_m", title="Absolute trajectory error", colors=colors
    )
    figures.append(
        (
            "Summary: ATE per scenario",
            "ATE per scenario and estimator (mean ± 1 std over seeds).",
            save_figure(fig, figures_dir / "ate.png"),
        )
    )
    for scenario in dict.fromkeys(summary["scenario"]):
        stem = slug(_scenario_title(scenario))
        figures.append(
            (
                f"{_scenario_title(scenario)}: error per axis",
                "Absolute error in x, y (m) and θ (°) per step; dashed: kidnapping.",
                _error_figure(results, scenario, figures_dir / f"errors_{stem}.png", colors),
            )
        )
        path, note = _trajectory_figure(
            results, runs, scenario, figures_dir / f"trajectories_{stem}.png", colors
        )
        if path is not None:
            figures.append(
                (
                    f"{_scenario_title(scenario)}: trajectories",
                    "Estimated and true trajectories over the arena (landmarks as markers).",
                    path,
                )
            )
        elif note:
            notes.append(f"{scenario}: {note}")
    for caption, path in _belief_figures(results, runs, figures_dir):
        figures.append(
            (f"Belief: {caption}", f"Decoded x-y belief of {caption} (+ truth, x estimate).", path)
        )

    # ------------------------------------------------------------------ configurations
    estimators: dict[str, Mapping] = {}
    config_keys: dict[str, set] = {}
    for rec in records.values():
        label = rec["estimator"]["label"]
        estimators.setdefault(label, rec["estimator"])
        config_keys.setdefault(label, set()).add(
            json.dumps(rec["estimator"].get("config"), sort_keys=True)
        )
    est_files: dict[str, Path] = {}
    for label, est in estimators.items():
        text = _estimator_toml(est)
        if text is not None:
            est_files[label] = atomic_write_text(out / "estimators" / f"{slug(label)}.toml", text)
        if len(config_keys[label]) > 1:
            notes.append(
                f"estimator label {label!r} covers {len(config_keys[label])} different "
                "configurations "
                "in this folder: its table row mixes them"
            )
    prov = _provenance(records)
    page = _page(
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
        prov=prov,
    )
    paths = {
        "html": atomic_write_text(out / "report.html", _render_html(page, out)),
        "markdown": atomic_write_text(out / "report.md", _render_markdown(page, out)),
        "table_markdown": table_paths["markdown"],
        "table_latex": table_paths["latex"],
        "table_csv": table_paths["csv"],
    }
    paths["figures"] = [p for _, _, p in figures]  # type: ignore[assignment]
    return paths
