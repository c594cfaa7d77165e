"""Parameter sweeps: a grid of estimator parameters × scenarios × seeds, run locally or on Dask.

A grid file (TOML)::

    scenarios = ["kidnap-square", "episodes/tiny.npz"]   # names, or saved episodes (.npz)
    seeds = [0, 1, 2]                                    # a list, or a count n meaning 0..n-1

    [[estimators]]                  # one block a family; the grid of a block is a product
    estimator = "ratslam2"          # a built-in name or "package.module:Class"
    preset = "report"               # optional
    label = "softmax T={temperature} {merge}"   # optional; {param} placeholders are filled in
    params = { belief.smoothing = "softmax" }   # optional: fixed overrides
    [estimators.grid]               # optional: each key a list of values
    "belief.temperature" = [0.1, 0.5]
    "policy.merge" = ["additive", "multiplicative"]

A parameter of a nested configuration section is named by its dotted path, in ``params`` and in
the grid alike: ``params = { belief.smoothing = "softmax" }`` (a TOML dotted key, i.e. a nested
table) or ``"belief.temperature" = [0.1, 0.5]`` (a quoted key) in ``[estimators.grid]``. A label
placeholder may use the last part of the path, ``{temperature}``.

Each combination is validated through :meth:`analysis.run.estimators.EstimatorSpec.config` when the
grid is loaded, so a misspelt parameter or a value out of range fails before anything runs. A
label without placeholders gets the grid values appended, ``name[k=v,...]``, so every
configuration has its own row in the tables. Relative ``.npz`` paths are taken relative to the
grid file.

Runs go through :func:`analysis.run.runner.run_many`, which skips runs already finished in the results
folder; the executor only decides where they run: a local process pool (default) or a Dask
cluster's ``Client.get_executor()``. Every run is seeded from its own spec, so the results are
identical either way. Dask workers must see the results folder (a shared filesystem) because
each run writes its own folder.
"""

from __future__ import annotations

import itertools
import math
import os
import string
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from analysis.run.estimators import BUILTIN, EstimatorSpec
from ratslam2.core.config import load_toml

__all__ = ["Grid", "load_grid", "expand_grid", "run_sweep", "EXECUTORS"]

EXECUTORS = ("local", "dask")
_TOP_KEYS = {"name", "description", "scenarios", "seeds", "estimators"}
_BLOCK_KEYS = {"estimator", "preset", "label", "params", "grid"}


@dataclass(frozen=True)
class Grid:
    """An expanded sweep: the estimator configurations, scenarios and seeds, and their product."""

    name: str
    estimators: tuple[EstimatorSpec, ...]
    scenarios: tuple[str, ...]
    seeds: tuple[int, ...]

    def run_specs(self) -> list:
        """Every :class:`analysis.run.runner.RunSpec` of the grid (estimator-major order)."""
        from analysis.run.runner import RunSpec

        return [
            RunSpec(estimator=est, scenario=scn, seed=seed)
            for est in self.estimators
            for scn in self.scenarios
            for seed in self.seeds
        ]

    def __len__(self) -> int:
        return len(self.estimators) * len(self.scenarios) * len(self.seeds)


#: The most runs one grid may expand to (a guard against a typo that would fill the disk).
MAX_RUNS = 100_000


def _flatten(mapping: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables to dotted keys: ``{"belief": {"smoothing": 1}}`` -> ``{"belief.smoothing": 1}``."""
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        if isinstance(value, Mapping):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _nest(flat: Mapping[str, Any]) -> dict[str, Any]:
    """Inverse of :func:`_flatten`: dotted keys name fields of nested configuration sections."""
    out: dict[str, Any] = {}
    for key, value in flat.items():
        *parents, leaf = key.split(".")
        table = out
        for part in parents:
            table = table.setdefault(part, {})
        table[leaf] = value
    return out


def _label(base: str, combo: Mapping[str, Any], params: Mapping[str, Any]) -> str:
    if "{" in base:
        values = {**params, **combo}
        # a placeholder names a field by its last part: {temperature} for belief.temperature
        values = {**{k.rsplit(".", 1)[-1]: v for k, v in values.items()}, **values}
        try:
            fields = [f for _, f, _, _ in string.Formatter().parse(base) if f is not None]
        except ValueError as exc:
            raise ValueError(f"label {base!r}: {exc}") from None
        for field_name in fields:
            if field_name not in values or any(c in field_name for c in ".[]"):
                raise ValueError(
                    f"label {base!r}: placeholder {{{field_name}}} must be the plain name of one "
                    f"of the block's params or grid keys ({', '.join(values) or 'none'})"
                )
        try:
            return base.format(**values)
        except (KeyError, IndexError, ValueError) as exc:
            raise ValueError(f"label {base!r}: cannot fill in placeholders ({exc!r})") from None
    if not combo:
        return base
    return base + "[" + ",".join(f"{k}={v}" for k, v in combo.items()) + "]"


def _seeds(value: Any, where: str) -> tuple[int, ...]:
    if isinstance(value, bool):
        raise ValueError(f"{where}: seeds must be a count or a list of integers, got {value!r}")
    if isinstance(value, int):
        if not 1 <= value <= MAX_RUNS:
            raise ValueError(f"{where}: seeds as a count must be in 1..{MAX_RUNS}, got {value}")
        return tuple(range(value))
    if (
        isinstance(value, Sequence)
        and value
        and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in value)
    ):
        if len(set(value)) != len(value):
            raise ValueError(f"{where}: seeds must not repeat, got {list(value)}")
        return tuple(int(s) for s in value)
    raise ValueError(
        f"{where}: seeds must be a count >= 1 or a non-empty list of integers >= 0, got {value!r}"
    )


def _scenario(name: Any, base_dir: Path | None, where: str) -> str:
    if not isinstance(name, str) or not name:
        raise ValueError(f"{where}: each scenario must be a non-empty string, got {name!r}")
    if name.endswith(".npz"):
        path = Path(name)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        if not path.is_file():
            raise ValueError(f"{where}: saved episode {name!r} not found (looked at {path})")
        return str(path.resolve())
    return name


def expand_grid(
    data: Mapping[str, Any], base_dir: str | os.PathLike | None = None, where: str = "grid"
) -> Grid:
    """Expand a grid mapping (as read from TOML) into a :class:`Grid`, validating every config."""
    base = None if base_dir is None else Path(base_dir)
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise ValueError(
            f"{where}: unknown key {unknown[0]!r}; allowed: {', '.join(sorted(_TOP_KEYS))}"
        )
    for key in ("scenarios", "seeds", "estimators"):
        if key not in data:
            raise ValueError(f"{where}: missing key {key!r}")
    scenarios = data["scenarios"]
    if isinstance(scenarios, str) or not isinstance(scenarios, Sequence) or not scenarios:
        raise ValueError(f"{where}: scenarios must be a non-empty list of names or .npz paths")
    scenarios = tuple(_scenario(s, base, where) for s in scenarios)
    if len(set(scenarios)) != len(scenarios):
        raise ValueError(f"{where}: scenarios must not repeat")
    seeds = _seeds(data["seeds"], where)
    blocks = data["estimators"]
    if not isinstance(blocks, Sequence) or not blocks:
        raise ValueError(
            f"{where}: estimators must be a non-empty array of tables ([[estimators]])"
        )
    specs: list[EstimatorSpec] = []
    for i, block in enumerate(blocks):
        at = f"{where}: estimators[{i}]"
        if not isinstance(block, Mapping):
            raise ValueError(f"{at} must be a table")
        bad = sorted(set(block) - _BLOCK_KEYS)
        if bad:
            raise ValueError(
                f"{at}: unknown key {bad[0]!r}; allowed: {', '.join(sorted(_BLOCK_KEYS))}"
            )
        if "estimator" not in block:
            raise ValueError(f"{at}: missing key 'estimator'")
        if str(block["estimator"]) not in BUILTIN and ":" not in str(block["estimator"]):
            raise ValueError(
                f"{at}: unknown estimator {block['estimator']!r}; built-in: {', '.join(BUILTIN)} "
                "(or 'package.module:ClassName')"
            )
        for key in ("params", "grid"):
            if not isinstance(block.get(key, {}), Mapping):
                raise ValueError(f"{at}.{key} must be a table of name = value, got {block[key]!r}")
        params = _flatten(dict(block.get("params", {})))
        grid = _flatten(dict(block.get("grid", {})))
        for key, values in grid.items():
            if isinstance(values, str) or not isinstance(values, Sequence) or not values:
                raise ValueError(
                    f"{at}.grid.{key} must be a non-empty list of values, got {values!r}"
                )
            if key in params:
                raise ValueError(f"{at}: {key!r} is both in params and in grid")
        keys = list(grid)
        n_runs = (len(specs) + math.prod(len(v) for v in grid.values())) * len(scenarios) * len(seeds)
        if n_runs > MAX_RUNS:
            raise ValueError(f"{where}: the grid expands to {n_runs} runs, more than {MAX_RUNS}")
        for values in itertools.product(*(grid[k] for k in keys)):
            combo = dict(zip(keys, values))
            probe = EstimatorSpec(str(block["estimator"]), block.get("preset"))
            label = _label(str(block.get("label") or probe.label), combo, params)
            spec = EstimatorSpec(
                estimator=str(block["estimator"]),
                preset=block.get("preset"),
                params=_nest({**params, **combo}),
                label=label,
            )
            try:
                spec.config()  # a wrong name or a value out of range fails here, before any run
            except ValueError as exc:
                shown = ", ".join(f"{k}={v!r}" for k, v in combo.items()) or "no grid values"
                raise ValueError(f"{at} ({shown}): {exc}") from None
            specs.append(spec)
    labels = [s.label for s in specs]
    dupes = sorted({x for x in labels if labels.count(x) > 1})
    if dupes:
        raise ValueError(
            f"{where}: label {dupes[0]!r} names more than one configuration; "
            "give blocks distinct labels"
        )
    name = str(data.get("name", where))
    return Grid(name=name, estimators=tuple(specs), scenarios=scenarios, seeds=seeds)


def load_grid(path: str | os.PathLike) -> Grid:
    """Read and expand a grid TOML file (see the module docstring for the format)."""
    path = Path(path)
    data = load_toml(path)
    data.setdefault("name", path.stem)
    return expand_grid(data, base_dir=path.parent, where=str(path))


def run_sweep(
    grid: Grid | str | os.PathLike,
    out_dir: str | os.PathLike,
    *,
    executor: str | Any = "local",
    address: str | None = None,
    workers: int | None = None,
    progress: bool = True,
    cache_dir: str | os.PathLike | None = None,
    dashboard_address: str = "127.0.0.1:0",
) -> pd.DataFrame:
    """Run every run of ``grid`` not yet finished in ``out_dir``; return the runs table.

    Parameters
    ----------
    grid : Grid or path
        The sweep, or a grid TOML file.
    out_dir : path
        The results folder (shared with earlier sweeps: finished runs are skipped).
    executor : {"local", "dask"} or concurrent.futures.Executor
        ``"local"``: a process pool of ``workers`` processes on this machine. ``"dask"``: a Dask
        distributed cluster, at ``address`` (``tcp://host:8786``) or, without one, a
        ``LocalCluster`` of ``workers`` processes started for this sweep, whose scheduler and
        dashboard listen on ``127.0.0.1`` only unless ``dashboard_address`` names another
        (``"0.0.0.0:8787"`` to serve it to the network on purpose). Any Executor object is used as
        it is (and not shut down).
    """
    from analysis.run.runner import run_many

    if not isinstance(grid, Grid):
        grid = load_grid(grid)
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    specs = grid.run_specs()
    if not isinstance(executor, str):
        return run_many(specs, out_dir, executor=executor, progress=progress, cache_dir=cache_dir)
    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    if executor == "local":
        if address is not None:
            raise ValueError("--address needs --executor dask")
        if dashboard_address != "127.0.0.1:0":
            raise ValueError("--dashboard needs --executor dask")
        return run_many(specs, out_dir, workers=workers, progress=progress, cache_dir=cache_dir)
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ImportError(
            "the Dask executor needs dask[distributed]: pip install 'ratslam2[dask]'"
        ) from None
    cluster = None
    if address is None:
        cluster = LocalCluster(
            n_workers=workers or 1,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=dashboard_address,
        )
        client = Client(cluster)
    else:
        client = Client(address)
    try:
        return run_many(
            specs, out_dir, executor=client.get_executor(), progress=progress, cache_dir=cache_dir
        )
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
