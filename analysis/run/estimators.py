"""Naming, configuring and building estimators: built-in names with presets, TOML files, user classes.

An estimator is described by an :class:`EstimatorSpec`: which class, which preset, and parameter
overrides. Three spellings reach one:

- a built-in name with an optional preset, ``ekf`` or ``ekf:map`` or ``ratslam2:report``;
- a TOML file (``path/to/my.toml``)::

      estimator = "ekf"          # a built-in name, or "mypkg.mymodule:MyEstimator"
      preset = "map"             # optional
      label = "ekf-tight"        # optional: the row name in tables
      [params]                   # optional: overrides of the preset's configuration fields
      range_sigma = 0.05

- a user's class, ``mypkg.mymodule:MyEstimator``: importable from the search path, or from the
  current directory (tried when the module is not found elsewhere, as ``python -m`` would).

Every estimator class (built-in or a user's) satisfies
:class:`ratslam2.core.interface.EstimatorFamily`, checked when it is loaded (:func:`load_family`, a
one-line error naming what is missing): ``name`` (labels its rows in tables unless a label is
given), ``uses``, ``config_class`` (the configuration dataclass its constructor takes, or None:
then it is built with no arguments and takes no params) and ``presets`` (preset name to
configuration, ``"default"`` among them when there are any).
"""

from __future__ import annotations

import importlib
import json
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ratslam2.core.config import from_mapping, load_toml, to_mapping
from ratslam2.core.contract import family_problems
from ratslam2.core.interface import Estimator, Sensor

__all__ = [
    "BUILTIN",
    "DEFAULT_ESTIMATORS",
    "RANGE_ESTIMATORS",
    "SEED_FREE",
    "setup_sensors",
    "runs_on",
    "EstimatorSpec",
    "parse_estimator",
    "load_class",
    "load_family",
]

#: Built-in estimator names and the classes that implement them.
BUILTIN: dict[str, str] = {
    "odometry": "baselines.odometry:DeadReckoning",
    "ekf": "baselines.ekf:EKF",
    "mcl": "baselines.mcl:MCL",
    "factor-graph": "baselines.factor_graph:FactorGraph",
    "visual-graph": "baselines.visual_graph:VisualGraph",
    "ratslam2": "ratslam2.model.slam:RatSLAM2",
    "ratslam": "baselines.ratslam:RatSLAM",
    "ekf-ranges": "baselines.range_ekf:RangeEKF",
    "mcl-ranges": "baselines.range_mcl:RangeMCL",
    "range-graph": "baselines.range_graph:RangeGraph",
    "ratslam2-ranges": "ratslam2.model.range_slam:RangeRatSLAM2",
}

#: What ``ratslam2 compare`` runs when no ``--estimators`` are given (on a scenario with the
#: sensors each uses; see :func:`runs_on`).
DEFAULT_ESTIMATORS: tuple[str, ...] = (
    "odometry", "ekf", "ekf:map", "mcl", "mcl:augmented", "factor-graph", "factor-graph:robust",
    "ekf:nn", "ekf:map-nn", "mcl:nn", "mcl:augmented-nn", "factor-graph:nn",
    "ratslam", "ratslam2:report", "ratslam2",
)

#: Run by default as well, where a scenario has range-only beacons (the Plaza logs).
RANGE_ESTIMATORS: tuple[str, ...] = (
    "ekf-ranges", "mcl-ranges", "range-graph", "ekf-ranges:slam", "range-graph:reference",
    "ratslam2-ranges",
)


#: Built-in labels that make no random choice: on a robot log (the same data for every seed)
#: every seed gives the same numbers, so ``compare`` runs them on seed 0 only there.
SEED_FREE: frozenset[str] = frozenset({
    "odometry", "odometry:no-covariance", "ekf", "ekf:map", "ekf:nominal", "ekf:nn", "ekf:jcbb",
    "ekf:map-nn", "ekf:map-jcbb", "factor-graph", "factor-graph:robust", "factor-graph:nn",
    "ekf-ranges", "ekf-ranges:slam", "range-graph",
})


def setup_sensors(setup) -> frozenset[Sensor]:
    """The kinds of data a robot with this :class:`ratslam2.core.setup.SensorSetup` gives."""
    have = {Sensor.ODOMETRY}
    if setup.camera is not None:
        have.add(Sensor.CAMERA)
    if setup.landmark_sensor is not None:
        have |= {Sensor.LANDMARKS, Sensor.ANONYMOUS_LANDMARKS}
    if setup.range_sensor is not None:
        have.add(Sensor.RANGES)
    return frozenset(have)


def runs_on(estimator: Estimator, setup) -> bool:
    """Whether every sensor the (built) ``estimator`` uses is on a robot with ``setup``."""
    return frozenset(estimator.uses) <= setup_sensors(setup)


def _import_module(module_name: str):
    """Import ``module_name``; if its top-level package is not found, retry from the cwd.

    As ``python -m`` does, the current working directory is then put first on ``sys.path``, so
    ``ratslam2 compare --estimators mymodule:MyEstimator`` run beside ``mymodule.py`` (or a
    package folder ``mymodule/``) imports it; worker processes inherit the search path. A module
    found elsewhere (installed, or on ``PYTHONPATH``) is imported as it is.
    """
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        top = module_name.split(".", 1)[0]
        cwd = os.getcwd()
        if exc.name != top or cwd in sys.path or "" in sys.path:
            raise
        sys.path.insert(0, cwd)
        importlib.invalidate_caches()
        return importlib.import_module(module_name)


def load_class(path: str) -> type:
    """Import ``"package.module:ClassName"``; a failure is a ``ValueError`` naming the path.

    A module not found on the search path is looked for in the current directory
    (:func:`_import_module`). It is imported without writing bytecode (no ``__pycache__``
    beside a user's module: the commands write only into their output folders).
    """
    module_name, sep, attr = path.partition(":")
    if not sep or not module_name or not attr:
        raise ValueError(f"estimator class path {path!r} must look like 'package.module:ClassName'")
    writes = sys.dont_write_bytecode
    sys.dont_write_bytecode = True
    try:
        module = _import_module(module_name)
    except (Exception, SystemExit, KeyboardInterrupt) as exc:  # at import time: the user's failure
        # (a module that calls sys.exit() or raises KeyboardInterrupt on import does not end the
        # command with its own exit code, silently)
        raise ValueError(
            f"estimator {path!r}: cannot import module {module_name!r} "
            f"({type(exc).__name__}: {exc})"
        ) from exc
    finally:
        sys.dont_write_bytecode = writes
    try:
        return getattr(module, attr)
    except AttributeError:
        raise ValueError(f"estimator {path!r}: module {module_name!r} has no {attr!r}") from None


def load_family(path: str) -> type:
    """:func:`load_class`, then check the class against :class:`ratslam2.core.interface.EstimatorFamily`.

    Raises
    ------
    ValueError
        One line naming the class and what it lacks, e.g.
        ``estimator 'pkg.mod:Cls' is not an estimator class (ratslam2.core.interface.EstimatorFamily):
        missing config_class, presets``.
    """
    cls = load_class(path)
    problems = family_problems(cls)
    if problems:
        raise ValueError(
            f"estimator {path!r} is not an estimator class (ratslam2.core.interface.EstimatorFamily): "
            + "; ".join(problems)
        )
    return cls


def _default_label(estimator: str, preset: str | None) -> str:
    """``NAME`` or ``NAME:PRESET``; a user's class is named by its ``name`` attribute."""
    name = estimator
    if estimator not in BUILTIN:
        try:
            candidate = getattr(load_class(estimator), "name", None)
        except ValueError:
            candidate = None  # the error is reported when the class is needed
        if isinstance(candidate, str) and candidate:
            name = candidate
    return name if preset in (None, "default") else f"{name}:{preset}"


@dataclass(frozen=True)
class EstimatorSpec:
    """A fully described estimator: class, preset and overrides, and the label used in tables."""

    estimator: str  # a built-in name or "package.module:ClassName"
    preset: str | None = None
    params: Mapping[str, Any] = field(default_factory=dict)
    label: str = ""  # default: the built-in name, or a user class's ``name``, with ":PRESET"

    def __post_init__(self) -> None:
        if not self.label:
            object.__setattr__(self, "label", _default_label(self.estimator, self.preset))
        object.__setattr__(self, "params", dict(self.params))

    @property
    def class_path(self) -> str:
        return BUILTIN.get(self.estimator, self.estimator)

    def estimator_class(self) -> type:
        """The class, checked against :class:`ratslam2.core.interface.EstimatorFamily`."""
        return load_family(self.class_path)

    def config(self) -> Any:
        """The validated configuration (None for a class without ``config_class``)."""
        cls = self.estimator_class()
        config_class = cls.config_class
        presets: Mapping[str, Any] = cls.presets or {}
        if config_class is None:
            if self.preset not in (None, "default") or self.params:
                raise ValueError(
                    f"estimator {self.estimator!r} has no config_class, so it takes no preset or params"
                )
            return None
        if self.preset not in (None, "default") and self.preset not in presets:
            raise ValueError(
                f"estimator {self.estimator!r} has no preset {self.preset!r}; "
                f"presets: {', '.join(presets) or 'none'}"
            )
        base = presets.get(self.preset or "default", None)
        if base is None:
            base = config_class()
        config_class = type(base)  # a preset may be of a subclass (RatSLAM 2.0's loops)
        check_keys = getattr(config_class, "check_keys", None)
        if check_keys is not None:  # a key the class knows moved, or does nothing in it
            check_keys(self.params, path="params")
        return from_mapping(config_class, self.params, base=base, path="params")

    def build(self) -> Estimator:
        """A new, unreset estimator instance."""
        cls = self.estimator_class()
        config = self.config()
        est = cls() if config is None else cls(config)
        if not isinstance(est, Estimator):
            raise ValueError(
                f"estimator {self.class_path!r} does not implement ratslam2.core.interface.Estimator "
                "(name, uses, reset, step)"
            )
        return est

    def to_dict(self) -> dict[str, Any]:
        """Everything needed to rebuild the estimator, with the resolved configuration."""
        config = self.config()
        return {
            "estimator": self.estimator,
            "class": self.class_path,
            "preset": self.preset,
            "params": dict(self.params),
            "label": self.label,
            "config": None if config is None else to_mapping(config),
        }

    def key(self) -> str:
        """A stable string identifying the resolved configuration (for resuming runs)."""
        return json.dumps(self.to_dict(), sort_keys=True, default=str)


def parse_estimator(text: str) -> EstimatorSpec:
    """Turn a command-line spelling (name, name:preset, TOML path, module:Class) into a spec."""
    text = text.strip()
    if text.endswith(".toml"):
        return _from_toml(Path(text))
    name, sep, rest = text.partition(":")
    if name in BUILTIN:
        spec = EstimatorSpec(name, rest if sep else None)
    elif sep and rest and ("." in name or rest[:1].isupper()):
        spec = EstimatorSpec(text)
    else:
        raise ValueError(
            f"unknown estimator {text!r}; built-in: {', '.join(BUILTIN)} "
            "(or a TOML file, or 'package.module:ClassName')"
        )
    spec.config()  # validate now: a bad preset or a class that does not import fails here
    return spec


def _from_toml(path: Path) -> EstimatorSpec:
    data = load_toml(path)
    allowed = {"estimator", "preset", "label", "params"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ValueError(f"{path}: unknown key {unknown[0]!r}; allowed: {', '.join(sorted(allowed))}")
    if "estimator" not in data:
        raise ValueError(f"{path}: missing key 'estimator' (a built-in name or 'package.module:Class')")
    params = data.get("params", {})
    if not isinstance(params, Mapping):
        raise ValueError(f"{path}: 'params' must be a table")
    spec = EstimatorSpec(
        estimator=str(data["estimator"]),
        preset=data.get("preset"),
        params=params,
        label=str(data.get("label", "")),
    )
    try:
        spec.config()
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    return spec

