"""``ratslam2 compare``: run estimators on scenarios over seeds and print the comparison table.

Runs every (estimator, scenario, seed) with :func:`analysis.run.runner.run_many` (resuming runs
finished with the same configuration and code, and saying in one line how many; ``--rerun``
runs them all again), writes the results folder (``OUT/runs.csv`` and ``OUT/runs/<run_id>/``), and prints, per
sensing group (:mod:`analysis.evaluate.groups`: what the estimators sense; dead reckoning repeated as
each group's floor row) and scenario, the mean ± std over seeds of ATE, heading RMSE, final
error, kidnaps recovered (k/n), steps to recover and ms per step, estimators in the order given.

``--family NAME ... --split test --worlds N`` adds the worlds ``0..N-1`` of each scenario family
(:func:`scenarios.family.world_ref`, e.g. ``rooms:test:7``), run like any scenario, under each
``--appearance`` (plain, textured) and ``--camera`` (forward, panoramic) given (their product:
``rooms+textured+panoramic:test:7``, tabled as family ``rooms+textured+panoramic``); their results
are printed per family (:mod:`analysis.report.family_tables`: means over worlds with 95 % bootstrap
intervals, recovery rates, robustness counts, paired comparisons within each sensing group on
ATE and, where the family has kidnaps, the recovery rate) and written to
``OUT/families.{md,tex,csv}`` and ``OUT/families-paired.{md,tex,csv}``. Fixed scenarios and
families can be mixed; the fixed ones keep the per-scenario tables. The printed tables are
:mod:`analysis.commands.compare.tables`'s.
"""

from __future__ import annotations

import argparse
import importlib
from dataclasses import dataclass
from pathlib import Path

from analysis.commands.compare.tables import (  # noqa: F401  (the command's names, as before)
    TERMINAL_LEFT_OUT,
    format_family_tables,
    format_tables,
    table_width,
)

__all__ = ["register", "run", "format_tables", "format_family_tables", "check_scenario",
           "expand_families", "table_width", "plan", "Plan", "SPLITS"]

#: The splits of a scenario family (``--split``).
SPLITS = ("tune", "test")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "compare",
        help="run estimators on scenarios over seeds and print the comparison table",
        description="Runs every (estimator, scenario, seed), resuming finished runs; writes OUT/runs.csv "
        "and OUT/runs/<run_id>/; prints per sensing group (what the estimators sense; dead reckoning "
        "as each group's floor row) and scenario the mean ± std over seeds of ATE, heading RMSE, "
        "final error, kidnaps recovered (k/n), steps to recover and ms per step.",
    )
    p.add_argument(
        "--scenarios", nargs="+", metavar="SCENARIO", default=None,
        help="shipped scenario names, paths to spec files (.toml) or recorded episodes (.npz) "
        "(default: the default scenarios)",
    )
    p.add_argument(
        "--estimators", nargs="+", metavar="ESTIMATOR", default=None,
        help="built-in names with an optional preset (odometry, name:preset), estimator TOML "
        "files, or package.module:Class (default: the default estimators, each on the scenarios "
        "with the sensors it uses, and the range-only ones on range logs; see `ratslam2 estimators list`)",
    )
    p.add_argument(
        "--family", nargs="+", metavar="FAMILY", default=None,
        help="scenario families whose drawn worlds to run as well (see `ratslam2 scenarios`); "
        "without --scenarios, only the families run",
    )
    p.add_argument(
        "--appearance", nargs="+", metavar="APPEARANCE", default=None,
        help="the families' appearances: plain and/or textured (default plain); each world runs "
        "under each (same geometry, route and noise)",
    )
    p.add_argument(
        "--camera", nargs="+", metavar="CAMERA", default=None,
        help="the families' cameras: forward and/or panoramic (default forward); each world runs "
        "with each",
    )
    p.add_argument("--split", default="test", help="the families' split: tune or test (default test)")
    p.add_argument("--worlds", type=int, default=20, help="worlds 0..N-1 of each family (default 20)")
    p.add_argument("--seeds", type=int, default=2, help="number of seeds, 0..N-1 (default 2)")
    p.add_argument("--out", type=Path, default=None,
                   help="results folder (default results/compare; results/logs when every "
                   "scenario is a recorded log: plaza1, plaza2 or an episode .npz)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: one per core, at most one per run)")
    p.add_argument("--cache", type=Path, default=None, help="episode cache folder (default: the scenarios' own)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--record-belief", action="store_true",
        help="also write each run's belief per step (OUT/runs/<run_id>/belief.npz: grid, particles "
        "or covariance, for `ratslam2 animate`); finished runs without one are run again",
    )
    p.add_argument(
        "--rerun", action="store_true",
        help="run every run again, even those finished with the same configuration and code",
    )
    p.set_defaults(func=run)


def is_recorded(scenario: str) -> bool:
    """Whether ``scenario`` is recorded data (a robot log or an episode file): the same for
    every seed."""
    from scenarios.plaza import is_log

    return scenario.endswith(".npz") or is_log(scenario)


def check_scenario(scenario: str) -> None:
    """Fail early (``ValueError``) on an unknown scenario, a malformed spec or a missing episode."""
    if scenario.endswith(".npz"):
        if not Path(scenario).is_file():
            raise ValueError(f"scenario {scenario!r}: no such episode file")
        return
    from scenarios.plaza import is_log
    from scenarios.spec_io import load_spec

    if not is_log(scenario):
        load_spec(scenario)


def scenario_setup(scenario: str):
    """The :class:`ratslam2.core.setup.SensorSetup` of a scenario (a spec, a world ref, a log or an
    episode file), without recording it."""
    if scenario.endswith(".npz"):
        from scenarios.episode import Episode

        return Episode.load(scenario).setup
    from scenarios.plaza import is_log, load_log

    if is_log(scenario):
        return load_log(scenario).setup
    from scenarios.record import setup_for
    from scenarios.spec_io import load_spec

    return setup_for(load_spec(scenario))


def check_sensors(estimators, scenarios: list[str]) -> None:
    """Build every named estimator and refuse (``ValueError``, one line) one that uses a sensor a
    scenario lacks, before anything runs or is written."""
    from analysis.run.estimators import runs_on, setup_sensors

    built = []
    for spec in estimators:
        try:
            built.append(spec.build())
        except (Exception, SystemExit, GeneratorExit) as exc:  # a user's constructor
            raise ValueError(f"estimator {spec.label!r}: building it: {type(exc).__name__}: {exc}") from None
    for scenario in scenarios:
        setup = scenario_setup(scenario)
        for spec, est in zip(estimators, built):
            if not runs_on(est, setup):
                lacks = sorted(str(getattr(u, "value", u)) for u in set(est.uses) - setup_sensors(setup))
                has = sorted(str(getattr(u, "value", u)) for u in setup_sensors(setup))
                raise ValueError(f"estimator {spec.label!r} uses {', '.join(lacks)}, which scenario "
                                 f"{scenario!r} lacks (it has {', '.join(has)})")


def default_runs(scenarios: list[str]):
    """The default estimators (:data:`~analysis.run.estimators.DEFAULT_ESTIMATORS`, and the range
    ones) that run on each scenario, the sensors it has deciding (:func:`runs_on`).

    Returns ``(estimators, runs)``: the specs that run somewhere, in order, and per scenario the
    labels of those that run on it.
    """
    from analysis.run.estimators import (
        DEFAULT_ESTIMATORS,
        RANGE_ESTIMATORS,
        parse_estimator,
        runs_on,
    )

    candidates = [parse_estimator(text) for text in DEFAULT_ESTIMATORS + RANGE_ESTIMATORS]
    built = [spec.build() for spec in candidates]
    runs = {}
    for scenario in scenarios:
        setup = scenario_setup(scenario)
        runs[scenario] = {spec.label for spec, est in zip(candidates, built) if runs_on(est, setup)}
    return [spec for spec in candidates if any(spec.label in r for r in runs.values())], runs


def _left_out(scenarios: list[str], runs: dict[str, set[str]]) -> list[str]:
    """One line per set of scenarios that leaves the same default estimators out."""
    from analysis.run.estimators import DEFAULT_ESTIMATORS

    groups: dict[tuple[str, ...], list[str]] = {}
    for scenario in scenarios:
        missing = tuple(t for t in DEFAULT_ESTIMATORS if t not in runs[scenario])
        if missing:
            groups.setdefault(missing, []).append(scenario)
    return [f"left out on {', '.join(names)} (without the sensors they use): {', '.join(missing)}"
            for missing, names in groups.items()]


#: Bounds on the request sizes (a typo such as --seeds 100000000000 fails at once).
MAX_SEEDS = 1000
MAX_WORLDS = 10_000


def expand_families(families: list[str], split: str, worlds: int,
                    appearances: list[str] | None = None,
                    cameras: list[str] | None = None) -> list[str]:
    """The world refs of each family for ``i`` in ``range(worlds)``, under every appearance and
    camera (their product; in the order family, appearance, camera, world): ``FAMILY:SPLIT:i``
    for a plain world seen by the forward camera, else with the axes as suffixes
    (``rooms+textured+panoramic:test:7``, :func:`scenarios.family.world_ref`).

    Raises ``ValueError`` (one line) for a split other than tune/test, ``worlds < 1``, an unknown
    family, appearance or camera, or a build without :mod:`scenarios.family`.
    """
    appearances = list(dict.fromkeys(appearances or ["plain"]))
    cameras = list(dict.fromkeys(cameras or ["forward"]))
    for flag, values, allowed in (("--appearance", appearances, ("plain", "textured")),
                                  ("--camera", cameras, ("forward", "panoramic"))):
        for v in values:
            if v not in allowed:
                raise ValueError(f"{flag} must be one or more of {', '.join(allowed)}, got {v!r}")
    if split not in SPLITS:
        raise ValueError(f"--split must be one of {', '.join(SPLITS)}, got {split!r}")
    if isinstance(worlds, bool) or not isinstance(worlds, int) or not 1 <= worlds <= MAX_WORLDS:
        raise ValueError(f"--worlds must be an integer in 1..{MAX_WORLDS}, got {worlds!r}")
    if not families:
        return []
    try:
        families_module = importlib.import_module("scenarios.family")
    except ImportError as exc:
        raise ValueError(f"--family: scenario families are not available here ({exc})") from None
    refs = []
    for name in dict.fromkeys(families):
        try:
            families_module.load_family(name)
        except (ValueError, OSError, KeyError) as exc:
            raise ValueError(f"--family {name!r}: {exc}") from None
        for appearance in appearances:
            for camera in cameras:
                axes = () if (appearance, camera) == ("plain", "forward") else (appearance, camera)
                refs += [families_module.world_ref(name, split, i, *axes) for i in range(worlds)]
    return refs


@dataclass(frozen=True)
class Plan:
    """What a comparison runs: the run specs, the estimator labels and scenarios in the order
    given, the default results folder, and lines to tell the user (defaults left out, seeds
    saved)."""

    specs: tuple
    labels: tuple[str, ...]
    scenarios: tuple[str, ...]
    out: Path
    notes: tuple[str, ...]


def plan(scenarios=None, estimators=None, *, families=None, split: str = "test", worlds: int = 20,
         seeds: int = 2, appearances=None, cameras=None) -> Plan:
    """The runs of ``ratslam2 compare`` with these arguments; every input checked (one-line
    ``ValueError``) before anything runs or is written.

    ``scenarios`` None (and no ``families``): the default scenarios; ``estimators`` None: the
    default estimators, each on the scenarios with the sensors it uses
    (:func:`default_runs`); named estimators are built and checked against every scenario's
    sensors first (:func:`check_sensors`). ``appearances`` and ``cameras`` (None: plain,
    forward) expand each family world over those axes (:func:`expand_families`). An estimator
    of :data:`analysis.run.estimators.SEED_FREE` runs seed 0 only on a robot log (plaza1, plaza2:
    the same data for every seed). The default results folder is ``results/logs`` when every
    scenario is recorded data (a log or an episode file), else ``results/compare``.
    """
    from analysis.run.estimators import BUILTIN, SEED_FREE, parse_estimator
    from analysis.run.runner import RunSpec
    from scenarios.plaza import is_log

    if isinstance(seeds, bool) or not isinstance(seeds, int) or not 1 <= seeds <= MAX_SEEDS:
        raise ValueError(f"--seeds must be in 1..{MAX_SEEDS}, got {seeds}")
    refs = expand_families(list(families or []), split, worlds, appearances, cameras)
    if scenarios is None and not refs:
        from scenarios.spec import DEFAULT_SCENARIOS

        fixed = list(DEFAULT_SCENARIOS)
    else:
        fixed = list(dict.fromkeys(scenarios or []))
    scenarios = list(dict.fromkeys(fixed + refs))
    named = [parse_estimator(text) for text in estimators or ()]
    for scenario in scenarios:  # every input checked before anything runs or is written
        check_scenario(scenario)
    notes: list[str] = []
    if named:
        check_sensors(named, scenarios)
        chosen, runs = named, {scenario: {est.label for est in named} for scenario in scenarios}
    else:  # the defaults, each where the scenario has the sensors it uses
        chosen, runs = default_runs(scenarios)
        notes += _left_out(scenarios, runs)

    def seeds_of(est, scenario: str) -> range:
        """Seed 0 only for an estimator without randomness on a robot log."""
        one = (est.label in SEED_FREE and est.estimator in BUILTIN and not est.params
               and is_log(scenario))
        return range(1 if one else seeds)

    specs = [
        RunSpec(est, scenario, seed)
        for scenario in scenarios
        for est in chosen
        if est.label in runs[scenario]
        for seed in seeds_of(est, scenario)
    ]
    once = sorted({s.estimator.label for s in specs if len(seeds_of(s.estimator, s.scenario)) < seeds})
    if once:
        notes.append(f"on a robot log every seed gives the same numbers for {', '.join(once)}: "
                     "seed 0 only there")
    out = Path("results") / ("logs" if all(map(is_recorded, scenarios)) else "compare")
    return Plan(tuple(specs), tuple(e.label for e in chosen), tuple(scenarios), out, tuple(notes))


def run(args: argparse.Namespace) -> int:
    from analysis.run.runner import run_many

    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    todo = plan(args.scenarios, args.estimators, families=args.family, split=args.split,
                worlds=args.worlds, seeds=args.seeds, appearances=args.appearance,
                cameras=args.camera)
    for line in todo.notes:
        print(line)
    if args.out is None:
        args.out = todo.out
    specs, labels, scenarios = list(todo.specs), list(todo.labels), list(todo.scenarios)
    table = run_many(
        specs, args.out, workers=args.workers, progress=not args.no_progress, cache_dir=args.cache,
        record_belief=args.record_belief, rerun=args.rerun, report=print,
    )
    from analysis.report.document import record_order

    record_order(args.out, labels, scenarios)  # the report keeps the order given here
    from analysis.report.family_tables import family_runs, write_family_tables

    on_worlds = set(family_runs(table)["scenario"])
    fixed_shown = [s for s in scenarios if s not in on_worlds]
    if fixed_shown:
        print(format_tables(table[table["scenario"].isin(fixed_shown)], fixed_shown, labels))
    if on_worlds:
        if fixed_shown:
            print()
        print(format_family_tables(table, labels))
        paths = write_family_tables(table, args.out, estimators=labels)
        print(f"\nfamily tables in {paths['family_markdown']} and {paths['paired_markdown']} (.tex, .csv beside)")
        from analysis.report.axis_tables import write_axis_tables
        from analysis.report.family_tables import BOOTSTRAP_SEED

        axes = write_axis_tables(table, args.out, seed=BOOTSTRAP_SEED)
        if axes:
            print(f"each estimator's change between appearances or cameras in {axes['axes_markdown']} "
                  "(.csv beside)")
    print(f"\n{len(table)} run{'' if len(table) == 1 else 's'} in {args.out / 'runs.csv'}")
    return 0
