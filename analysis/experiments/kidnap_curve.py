"""``kidnap-curve``: each camera-only estimator's relocalisation knob swept on ``tune``, chosen
there, and every swept value scored on ``test`` (:mod:`analysis.evaluate.kidnap_curve`).

Options (``--set KEY=VALUE``, lists comma-separated):

- ``estimators``: default ``ratslam,visual-graph,ratslam2,ratslam2:report`` (any spelling
  ``compare --estimators`` takes whose configuration declares a knob);
- ``kidnap_families``: the families (or world-ref prefixes, ``FAMILY`` of ``FAMILY:SPLIT:N``)
  whose worlds hold kidnaps, default ``kidnap``; ``clean_families``: those without, for the
  false relocalisations, default ``rooms,aliased``;
- ``worlds`` (default 20) worlds of each, from 0; ``tune_worlds`` / ``test_worlds`` set the
  splits apart, ``clean_worlds`` the families without kidnaps apart (in both splits);
  ``--runs`` seeds per world (default 2); ``skip``: world refs to leave out (a world whose
  route the robot cannot drive is reported when it is recorded);
- ``splits``: default ``tune,test`` (``tune`` alone chooses without scoring);
- ``budget``: false relocalisations per 100 no-kidnap runs the choice may spend (default: as
  many as the preset's own value on ``tune``);
- ``workers``: processes for the runs (default 1);
- ``values``: the values to sweep, for every estimator (``4.0,2.0``) or per estimator
  (``ratslam2:4.0,2.0;visual-graph:12,6``; default each knob's own).

Writes ``runs/`` (an ordinary results folder; a rerun resumes it), ``curve.csv`` (every point),
``chosen.csv``, ``table.md`` and ``kidnap_curve.png``.
"""

from __future__ import annotations

from pathlib import Path

from analysis.experiments import Experiment, ExperimentArgs

DEFAULT_ESTIMATORS = "ratslam,visual-graph,ratslam2,ratslam2:report"


def _ints(options: dict, key: str, default: int) -> int:
    raw = options.get(key, default)
    try:
        value = int(raw)
    except (TypeError, ValueError):
        raise ValueError(f"kidnap-curve: --set {key} must be an integer, got {raw!r}") from None
    if value < 0:
        raise ValueError(f"kidnap-curve: --set {key} must be >= 0, got {value}")
    return value


def _list(options: dict, key: str, default: str) -> list[str]:
    return [v.strip() for v in str(options.get(key, default)).split(",") if v.strip()]


def _values(raw: str, labels: list[str]) -> dict[str, list]:
    """The swept values per estimator from ``--set values``: one comma-separated list for every
    estimator (``4.0,2.0``), or ``;``-separated lists each named by its estimator
    (``ratslam2:4.0,2.0;visual-graph:12,6``; an estimator not named keeps its knob's own)."""
    def numbers(text: str) -> list:
        try:
            vals = [float(v) if "." in v else int(v) for v in (t.strip() for t in text.split(",")) if v]
        except ValueError:
            raise ValueError(f"kidnap-curve: --set values must be numbers, got {raw!r}") from None
        if not vals:
            raise ValueError(f"kidnap-curve: --set values lists no value in {raw!r}")
        return vals

    parts = [p.strip() for p in str(raw).split(";") if p.strip()]
    if len(parts) == 1 and ":" not in parts[0]:
        vals = numbers(parts[0])
        return {label: vals for label in labels}
    out = {}
    for part in parts:
        label, sep, text = part.rpartition(":")
        if not sep or label not in labels:
            raise ValueError(f"kidnap-curve: --set values names {label or part!r}, not one of the "
                             f"estimators ({', '.join(labels)}); write ESTIMATOR:V1,V2;...")
        out[label] = numbers(text)
    return out


def run_kidnap_curve(args: ExperimentArgs) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    from analysis.evaluate import kidnap_curve as kc
    from analysis.report.kidnap_curve import curve_table_markdown, draw_curves
    from analysis.run.estimators import parse_estimator
    from analysis.run.io import atomic_write_text, save_figure
    from analysis.run.runner import load_episode, run_many
    from scenarios.family import world_ref

    o = args.options
    estimators = kc.curve_estimators([parse_estimator(e) for e in _list(o, "estimators", DEFAULT_ESTIMATORS)])
    kidnap_fams = _list(o, "kidnap_families", "kidnap")
    clean_fams = _list(o, "clean_families", "rooms,aliased")
    splits = _list(o, "splits", "tune,test")
    for s in splits:
        if s not in ("tune", "test"):
            raise ValueError(f"kidnap-curve: --set splits must list tune and/or test, got {s!r}")
    worlds = _ints(o, "worlds", 2 if args.quick else 20)
    n_worlds = {s: _ints(o, f"{s}_worlds", worlds) for s in ("tune", "test")}
    skip = set(_list(o, "skip", ""))
    budget = o.get("budget")
    budget = None if budget is None else float(budget)
    workers = _ints(o, "workers", 1) or 1
    values = _values(o["values"], [e.label for e in estimators]) if "values" in o else None
    seeds = list(range(args.seed, args.seed + (args.runs or (1 if args.quick else 2))))
    out = Path(args.out)
    points = []
    for split in splits:
        n_clean = _ints(o, "clean_worlds", n_worlds[split])
        scenarios = [world_ref(f, split, w) for f in kidnap_fams for w in range(n_worlds[split])]
        scenarios += [world_ref(f, split, w) for f in clean_fams for w in range(n_clean)]
        scenarios = [sc for sc in scenarios if sc not in skip]
        runs = run_many(kc.curve_runs(estimators, scenarios, seeds, values), out / "runs",
                        workers=workers, progress=False)
        km = {(sc, s): kc.path_length_km(load_episode(sc, s).truth) for sc in scenarios for s in seeds}
        points.append(kc.curve_points(runs, estimators, split, km, values))
    table = pd.concat(points, ignore_index=True)
    tune = table[table["split"] == "tune"]
    chosen = kc.choose(tune, budget) if len(tune) else {e.label: e.preset_value for e in estimators}
    paths = [atomic_write_text(out / "curve.csv", table.to_csv(index=False)),
             atomic_write_text(out / "chosen.csv", pd.DataFrame(
                 [{"estimator": k, "knob": e.knob.path, "value": v, "preset_value": e.preset_value}
                  for e in estimators for k, v in chosen.items() if k == e.label]).to_csv(index=False))]
    about = (f"Worlds: {', '.join(kidnap_fams)} (kidnaps) and {', '.join(clean_fams)} (none), "
             + ", ".join(f"{s} 0-{n_worlds[s] - 1}" for s in splits)
             + (f" (clean 0-{_ints(o, 'clean_worlds', 0) - 1})" if "clean_worlds" in o else "")
             + (f", without {', '.join(sorted(skip))}" if skip else "")
             + f", seeds {seeds[0]}-{seeds[-1]}; chosen on tune with a budget of "
             + ("the preset's own false relocalisations" if budget is None else f"{budget:g} per 100")
             + ".\n\n")
    paths.append(atomic_write_text(out / "table.md", about + curve_table_markdown(table, chosen)))
    fig = draw_curves(table, chosen)
    paths.append(save_figure(fig, out / "kidnap_curve.png"))
    plt.close(fig)
    return paths


EXPERIMENTS = (
    Experiment("kidnap-curve", "each camera-only estimator's relocalisation knob swept: recovery of "
                               "kidnaps vs false relocalisations (chosen on tune, scored on test)",
               run_kidnap_curve, frozenset({
                   "estimators", "kidnap_families", "clean_families", "worlds", "tune_worlds",
                   "test_worlds", "clean_worlds", "skip", "splits", "budget", "workers", "values"})),
)
