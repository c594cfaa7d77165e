"""The report's page as blocks, rendered to Markdown and to HTML (:mod:`analysis.report.document`).

:func:`page_blocks` lays the page out, to be read top to bottom: the comparison (verdicts and
tables by sensing group), then any extra sections (:data:`analysis.report.document.REPORT_SECTIONS`),
then the figures, then an appendix whose parts (configurations, scenarios and seeds,
provenance, the run list) are folded away (``<details>``, open on a click).

A page is a list of ``(kind, payload)`` blocks. Kinds: ``h1``–``h4`` (text; made unique by
:func:`unique_headings`), ``p`` and ``note`` (text), ``list`` (texts), ``cells`` (a result
table: ``(cells, best, group_column)`` of :mod:`analysis.report.tables`), ``table`` (``(headers,
rows)``), ``figure`` (``(png_path, caption)``), ``code`` (``(language, text)``), and
``fold`` / ``endfold`` (a folded part: its one-line summary / None) around other blocks. :func:`render_markdown` and :func:`render_html` turn the
blocks into the two pages; the HTML heading ids (anchors) are the slugs of the unique heading
texts, so they are unique as well, and figures are embedded as base64 PNG. Text from labels and
names is escaped in the Markdown as in the HTML.
"""

from __future__ import annotations

import base64
import html
import json
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from analysis.evaluate import groups as sensing
from analysis.report import family_tables, render, tables

__all__ = ["heading_ids", "page_blocks", "render_html", "render_markdown", "unique_headings"]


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
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;max-width:1280px;
  margin:2em auto;padding:0 1em;color:#222}
h1,h2,h3{font-weight:600} code,pre{font-family:ui-monospace,Menlo,Consolas,monospace;font-size:90%}
pre{background:#f6f8fa;padding:.8em;overflow-x:auto;border-radius:4px}
table{border-collapse:collapse;margin:1em 0;font-size:92%}
table.results{font-size:84%}
table.results{border-top:2px solid #222;border-bottom:2px solid #222}
table.results th,table.results td{padding:.25em .5em;text-align:right}
table.results td{white-space:nowrap}
table.results td.name{text-align:left;white-space:normal}
table.results thead th{border-bottom:1px solid #222}
table.results tr.group th{text-align:left;font-style:italic;border-top:1px solid #888;
  padding-top:.5em}
table.plain th,table.plain td{border:1px solid #ddd;padding:.2em .6em;text-align:left}
img{max-width:100%;height:auto;border:1px solid #eee}
figure{margin:1em 0} figcaption{font-size:92%;margin-top:.3em}
div.scroll{overflow-x:auto;max-width:100%}
nav.toc ul{columns:2;font-size:92%}
.note{color:#666;font-size:90%}
details{margin:.6em 0;border:1px solid #ddd;border-radius:4px;padding:.3em .8em}
summary{cursor:pointer;font-weight:600}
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
_STATS_NOTE = (
    "Statistics: on the fixed scenarios, the mean ± sample standard deviation over seeds; on "
    "scenario families, the mean over worlds with a 95 % nested bootstrap interval (worlds "
    "resampled, then seeds inside them), the Wilson interval of kidnap recovery rates, and "
    "paired comparisons by the Wilcoxon signed-rank test, Holm-corrected."
)
_RERUN = (
    "from analysis.run.estimators import parse_estimator\n"
    "from analysis.run.runner import RunSpec, run_one\n"
    'spec = RunSpec(parse_estimator("estimators/<label>.toml"), "<scenario>", <seed>)\n'
    'run_one(spec, "rerun")'
)


def page_blocks(
    *, heading, results, out, runs, records, summary, figures, notes, estimators, est_files, prov,
    names=None, sections=(), log_notes=(),
) -> list[tuple[str, Any]]:
    """The report as a list of blocks ``(kind, payload)``, rendered to Markdown and to HTML.

    ``estimators`` maps each label to its record's estimator entry, in the comparison's order;
    ``names`` maps a scenario to the name shown (its spec's); ``figures`` are
    :class:`analysis.report.figures.ReportFigure`; ``sections`` are block lists of extra
    sections (each starting with its ``h2``), placed after the comparison and before the
    figures; ``log_notes`` are lines about the scenarios' ground truth (under the comparison).
    """
    names = dict(names or {})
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
        ("p", "Sensing groups in this comparison (estimators in the order the comparison was "
              "given):"),
        ("list", [f"{group}: {', '.join(members)}"
                  for group, members, _ in sensing.group_layout(summary["groups"])]),
        ("p", _STATS_NOTE),
    ]
    if summary["paired"] is not None:
        blocks += [("note", line) for line in family_tables.power_notes(summary["paired"])]
    blocks += _comparison_blocks(summary)
    blocks += [("note", line) for line in log_notes]
    blocks += [
        ("p", "Also as table.tex (LaTeX, booktabs) and table.csv beside this page"
              + (", and table-families.{md,tex,csv} and table-families-paired.{md,tex,csv}"
                 if summary["families"] is not None else "") + "."),
    ]
    for section in sections:
        blocks += list(section)
    blocks.append(("h2", "Figures"))
    for fig in figures:
        blocks += [("h3", fig.section), ("figure", (fig.path, fig.caption)),
                   ("note", fig.how_to_read)]
    if notes:
        blocks += [("h2", "Notes"), ("list", notes)]
    blocks += [("h2", "Appendix: configurations, scenarios, provenance, runs"),
               ("p", "Each part is folded: click its line to open it."),
               ("fold", f"Configurations: {len(estimators)} estimators (estimator files and "
                        "resolved configurations)"),
               ("h3", "Configurations")]
    for label, est in estimators.items():
        uses = est.get("uses")
        group = sensing.group_name("+".join(uses)) if uses else sensing.UNKNOWN
        blocks.append(("h4", label))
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
            names.get(str(scenario), str(scenario)),
            str(scenario),
            ", ".join(sorted(set(map(str, group["spec_hash"])))),
            " ".join(str(s) for s in sorted(int(s) for s in group["seed"].unique())),
        ]
        for scenario, group in runs.groupby("scenario", sort=False)
    ]
    blocks += [
        ("endfold", None),
        ("fold", f"Scenarios and seeds: {len(scen_rows)} scenarios"),
        ("h3", "Scenarios and seeds"),
        ("table", (["scenario", "given as", "spec hash", "seeds"], scen_rows)),
        ("endfold", None),
    ]
    commits = ", ".join(f"{c} ({n} runs)" for c, n in prov["commits"].items())
    dirty = {frozenset({False}): "clean", frozenset({True}): "DIRTY (uncommitted changes)"}.get(
        frozenset(prov["dirty"]), "mixed / unknown"
    )
    blocks += [
        ("fold", f"Provenance: git commit, working tree, platform, {len(prov['versions'])} "
                 "package versions"),
        ("h3", "Provenance"),
        (
            "p",
            f"git commit: {commits}; working tree: {dirty}; "
            f"platform: {', '.join(prov['platforms'])}.",
        ),
        (
            "table",
            (["package", "version"], [[k, ", ".join(v)] for k, v in prov["versions"].items()]),
        ),
        ("endfold", None),
    ]
    run_rows = []
    rank = {e: i for i, e in enumerate(estimators)}
    scen_rank = {sc: i for i, sc in enumerate(dict.fromkeys(runs["scenario"]))}
    ordered = runs.assign(
        _s=runs["scenario"].map(scen_rank), _e=runs["estimator"].map(rank).fillna(len(rank))
    ).sort_values(["_s", "_e", "seed"], kind="stable")
    for r in ordered.itertuples():
        p = records[str(r.run_id)]["provenance"]
        commit = str(p.get("git_commit", ""))[:12] + (" (dirty)" if p.get("git_dirty") else "")
        run_rows.append([r.run_id, r.estimator, r.scenario, str(r.seed), str(r.spec_hash), commit])
    blocks += [
        ("fold", f"Rerunning a row: the {len(run_rows)} runs"),
        ("h3", "Rerunning a row"),
        ("p", "Each run below is (estimator file, scenario, seed); check out its commit and run:"),
        ("code", ("python", _RERUN)),
        ("table", (["run", "estimator", "scenario", "seed", "spec hash", "git commit"], run_rows)),
        ("endfold", None),
    ]
    return unique_headings(blocks)


def unique_headings(blocks: list[tuple[str, Any]]) -> list[tuple[str, Any]]:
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
                ("cells", (*tables.display_table(rows.reset_index(drop=True), group), "Scenario")),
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
        if paired is not None and "decidable" in paired.columns:
            paired = paired[paired["decidable"].astype(bool)]  # the rest: one power note above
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


def render_markdown(blocks: list[tuple[str, Any]], out: Path) -> str:
    parts = []
    for kind, payload in blocks:
        if kind in ("h1", "h2", "h3", "h4"):
            parts.append("#" * int(kind[1]) + " " + _md_text(payload) + "\n")
        elif kind in ("p", "note"):
            text = _md_text(payload)
            parts.append(f"*{text}*\n" if kind == "note" else text + "\n")
        elif kind == "cells":
            parts.append(render.markdown_table(*payload))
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
        elif kind == "fold":
            parts.append(f"<details><summary>{html.escape(str(payload))}</summary>\n")
        elif kind == "endfold":
            parts.append("</details>\n")
    return "\n".join(parts)


def heading_ids(blocks: list[tuple[str, Any]]) -> dict[int, str]:
    """Block index -> a unique HTML id (the slug of the heading text, numbered if it repeats)."""
    ids: dict[int, str] = {}
    used: set[str] = set()
    for i, (kind, payload) in enumerate(blocks):
        if kind not in ("h1", "h2", "h3", "h4"):
            continue
        base = re.sub(r"[^a-z0-9]+", "-", str(payload).lower()).strip("-") or "section"
        anchor, n = base, 1
        while anchor in used:
            n += 1
            anchor = f"{base}-{n}"
        used.add(anchor)
        ids[i] = anchor
    return ids


def render_html(blocks: list[tuple[str, Any]], out: Path) -> str:
    esc = html.escape
    title = next(payload for kind, payload in blocks if kind == "h1")
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        "<meta name='viewport' content='width=device-width, initial-scale=1'>",
        f"<title>{esc(title)}</title><style>{_CSS}</style></head><body>",
    ]
    ids = heading_ids(blocks)
    contents = [(ids[i], payload) for i, (kind, payload) in enumerate(blocks) if kind == "h2"]
    for i, (kind, payload) in enumerate(blocks):
        if kind in ("h1", "h2", "h3", "h4"):
            parts.append(f"<{kind} id='{ids[i]}'>{esc(payload)}</{kind}>")

        elif kind == "p":
            parts.append(f"<p>{esc(payload)}</p>")
            if i == 1 and contents:  # the contents after the page's first paragraph
                links = "".join(f"<li><a href='#{a}'>{esc(t)}</a></li>" for a, t in contents)
                parts.append(f"<nav class='toc'><ul>{links}</ul></nav>")
        elif kind == "note":
            parts.append(f"<p class='note'>{esc(payload)}</p>")
        elif kind == "cells":
            parts.append(f"<div class='scroll'>{render.html_table(*payload)}</div>")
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
            parts.append(f"<div class='scroll'>{_html_table(*payload)}</div>")
        elif kind == "fold":
            parts.append(f"<details><summary>{esc(str(payload))}</summary>")
        elif kind == "endfold":
            parts.append("</details>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


