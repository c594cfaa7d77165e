"""``front-end``: RatSLAM 2.0's camera front end chosen on ``tune`` by the place-recognition benchmark.

Every candidate senses configuration (:class:`ratslam2.model.senses.SensesConfig`) of a grid
fixed before any score was seen -- the view's size, the band of rows it describes and whether
each row is made zero-mean across the columns (the preset's and ``visual-graph``'s choices, and
a panorama's finer columns) -- is scored by the benchmark (:mod:`analysis.placerec`) as the
``ratslam2`` descriptor scores the preset's: the sensory vector less the episode's mean view, by
cosine (at every column shift for a panorama). The chosen candidate has the highest recall at
0.1 % false matches averaged over every (family, appearance, camera) of the slice, ties to the
earlier candidate of the grid (the preset's first). Beside it, the recognition threshold the
benchmark's operating point gives it and the preset's senses: the median over the slice's worlds
of the similarity at 0.1 % false matches (``threshold_fm`` of
:func:`analysis.placerec.scoring.world_measures`); it is reported, not written into the
estimator file, since on the kidnap curves' ``tune`` worlds it did worse than the preset's 0.9
(``docs/findings.md``, place recognition).

Options (``--set KEY=VALUE``): ``families`` (comma-separated, default ``rooms,aliased``),
``split`` (default ``tune``), ``worlds`` (default 5), ``appearances`` (default
``plain,textured``), ``cameras`` (default ``forward,panoramic``); ``--seed`` the episodes' seed.

Writes ``worlds/`` (the benchmark's per-world results; a rerun resumes), ``worlds.csv``,
``candidates.csv`` (each candidate's mean per slice), ``chosen.csv`` (with the thresholds), ``chosen.toml`` (the
``ratslam2`` preset with the chosen senses, an estimator file ``compare --estimators`` and
``kidnap-curve`` take, labelled ``ratslam2-front-end``), ``table.md`` and ``front_end.png``
(recall at 0.1 % false matches of each candidate per slice).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from analysis.experiments import Experiment, ExperimentArgs

#: The candidates: (rows, cols), crop (fractions of the height), centre. The preset's first.
SIZES = ((8, 12), (6, 16), (8, 24))
CROPS = ((0.0, 1.0), (0.0, 0.6))
CENTRES = ("vector", "rows")


def candidates() -> list[tuple[str, object]]:
    """``(label, SensesConfig)`` of every candidate, the preset's own first."""
    from ratslam2.model.presets import PRESETS

    # each candidate describes every camera alike (no panoramic_* of the preset's)
    base = replace(PRESETS["default"].senses, panoramic_rows=None, panoramic_cols=None, panoramic_crop=None)
    out = []
    for rows, cols in SIZES:
        for crop in CROPS:
            for centre in CENTRES:
                cfg = replace(base, rows=rows, cols=cols, crop=crop, centre=centre)
                out.append((f"{rows}x{cols} crop {crop[0]:g}-{crop[1]:g} centre {centre}", cfg))
    return out


def choose(worlds):
    """The candidate with the highest recall at 0.1 % false matches averaged over the slices
    (family, appearance, camera; each slice's mean over its worlds; a slice without same-place
    pairs counts as 0), ties to the earlier one: ``(label, per-candidate DataFrame)``."""
    slices = ["family", "appearance", "camera"]
    per = worlds.groupby(["descriptor"] + slices, sort=False)[["recall_fm", "ap"]].mean().reset_index()
    overall = per.fillna({"recall_fm": 0.0}).groupby("descriptor", sort=False)[["recall_fm", "ap"]].mean()
    order = [label for label, _ in candidates() if label in overall.index]
    best = max(order, key=lambda k: (overall.loc[k, "recall_fm"], -order.index(k)))
    return best, per


def threshold(worlds, label: str) -> float:
    """The recognition threshold the benchmark's operating point gives candidate ``label``: the
    median over its worlds of the similarity at 0.1 % false matches (worlds without
    different-place pairs left out), to 3 decimals."""
    values = worlds.loc[worlds["descriptor"] == label, "threshold_fm"].dropna()
    if values.empty:
        raise ValueError(f"front-end: candidate {label!r} has no world with different-place pairs "
                         "to calibrate its threshold on")
    return round(float(values.median()), 3)


def estimator_toml(label: str, cfg, about: str) -> str:
    """An estimator file (``compare --estimators FILE.toml``): the ``ratslam2`` preset with the
    senses ``cfg`` chosen as ``label``, for every camera (the preset's ``panoramic_*`` set to the
    same); ``about`` is written as its first comment."""
    crop = f"[{cfg.crop[0]!r}, {cfg.crop[1]!r}]"
    return (f"# {about}\n# chosen: {label}\n"
            'estimator = "ratslam2"\nlabel = "ratslam2-front-end"\n\n[params.senses]\n'
            f"rows = {cfg.rows}\ncols = {cfg.cols}\ncrop = {crop}\n"
            f'centre = "{cfg.centre}"\n'
            f"panoramic_rows = {cfg.rows}\npanoramic_cols = {cfg.cols}\npanoramic_crop = {crop}\n")


def _options(o: dict, quick: bool) -> dict:
    def names(key, default):
        return tuple(v.strip() for v in str(o.get(key, default)).split(",") if v.strip())

    raw = o.get("worlds", 1 if quick else 5)
    try:
        worlds = int(raw)
    except (TypeError, ValueError):
        raise ValueError(f"front-end: --set worlds must be an integer, got {raw!r}") from None
    return {"families": names("families", "rooms,aliased"), "split": str(o.get("split", "tune")),
            "worlds": worlds, "appearances": names("appearances", "plain,textured"),
            "cameras": names("cameras", "forward,panoramic")}


def run_front_end(args: ExperimentArgs) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    import pandas as pd

    from analysis.placerec.benchmark import BenchmarkPlan, run_benchmark
    from analysis.placerec.descriptors import ratslam2_senses
    from analysis.run.io import atomic_write_text, save_figure

    cands = candidates()
    classes = {label: ratslam2_senses(cfg, label) for label, cfg in cands}
    plan = BenchmarkPlan(descriptors=tuple(classes), seed=args.seed, **_options(args.options, args.quick))
    out = Path(args.out)
    worlds = run_benchmark(plan, out, classes=classes)
    best, per = choose(worlds)
    cfg = dict(cands)[best]
    match = threshold(worlds, best)
    paths = [atomic_write_text(out / "worlds.csv", worlds.drop(columns=["precision"]).to_csv(index=False)),
             atomic_write_text(out / "candidates.csv", per.to_csv(index=False)),
             atomic_write_text(out / "chosen.csv", pd.DataFrame([{
                 "candidate": best, "rows": cfg.rows, "cols": cfg.cols, "crop_top": cfg.crop[0],
                 "crop_bottom": cfg.crop[1], "centre": cfg.centre, "threshold_fm": match,
                 "preset_threshold_fm": threshold(worlds, cands[0][0])}]).to_csv(index=False)),
             atomic_write_text(out / "chosen.toml", estimator_toml(
                 best, cfg, f"RatSLAM 2.0's front end chosen by `ratslam2 experiment front-end` on "
                            f"{plan.split} worlds 0-{plan.worlds - 1} of {', '.join(plan.families)} "
                            f"({', '.join(plan.appearances)}; {', '.join(plan.cameras)})"))]
    family = per["family"].map(lambda f: Path(f).stem if str(f).endswith(".toml") else f)
    wide = per.assign(slice=family + " " + per["appearance"] + " " + per["camera"]).pivot(
        index="descriptor", columns="slice", values="recall_fm").reindex([k for k, _ in cands])
    wide["mean"] = wide.mean(axis=1)
    about = (f"Candidates of RatSLAM 2.0's senses on {plan.split} worlds 0-{plan.worlds - 1} of "
             f"{', '.join(plan.families)}, seed {plan.seed}: recall (%) of same-place pairs at 0.1 % "
             f"false matches, mean over worlds. Chosen: **{best}**.")
    lines = [about, "",
             "| candidate | " + " | ".join(wide.columns) + " |", "|---" * (len(wide.columns) + 1) + "|"]
    for label, row in wide.iterrows():
        cells = " | ".join(f"{100 * v:.1f}" for v in row.to_numpy(dtype=float))
        lines.append(f"| {'**' + label + '**' if label == best else label} | {cells} |")
    paths.append(atomic_write_text(out / "table.md", "\n".join(lines) + "\n"))
    fig, ax = plt.subplots(figsize=(max(6.0, 0.9 * len(wide.columns) + 3), 0.32 * len(wide) + 1.8))
    data = 100 * wide.to_numpy(dtype=float)
    im = ax.imshow(data, cmap="viridis", aspect="auto", vmin=0, vmax=100)
    ax.set_xticks(range(len(wide.columns)), wide.columns, rotation=30, ha="right", fontsize=8)
    ax.set_yticks(range(len(wide)), [("-> " if k == best else "") + k for k in wide.index], fontsize=8)
    for (r, c), v in np.ndenumerate(data):
        ax.text(c, r, f"{v:.0f}", ha="center", va="center", fontsize=7, color="w" if v < 60 else "k")
    fig.colorbar(im, ax=ax, label="recall at 0.1 % false matches (%)")
    ax.set_title(f"RatSLAM 2.0 front-end candidates ({plan.split} split)", fontsize=10)
    fig.tight_layout()
    paths.append(save_figure(fig, out / "front_end.png"))
    plt.close(fig)
    return paths


EXPERIMENTS = (
    Experiment("front-end", "RatSLAM 2.0's camera front end: candidate senses scored by the "
                            "place-recognition benchmark on tune, the best chosen",
               run_front_end, frozenset({"families", "split", "worlds", "appearances", "cameras"})),
)
