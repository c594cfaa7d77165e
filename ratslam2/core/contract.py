"""The contract every estimator must honour, as a function users can call on their own estimator.

:func:`check_estimator` plays the role of scikit-learn's ``check_estimator`` or Gymnasium's
``check_env``: it resets an estimator on a small synthetic world and steps it with every kind of
:class:`~ratslam2.core.interface.Step` (odometry only, landmarks, an image, no landmarks, a landmark
that is not on the map), handing each step over as the runner does: restricted to the sensors in
the estimator's ``uses`` (:func:`~ratslam2.core.interface.restrict_step`). It checks that

- ``name`` is a non-empty string and ``uses`` a frozenset of :class:`~ratslam2.core.interface.Sensor`;
- the optional attributes the framework reads have the declared form where present:
  ``association_ids`` one of :data:`~ratslam2.core.interface.ASSOCIATION_IDS`; ``belief``,
  ``beacon_estimates`` and ``final_trajectory`` callables (after the steps, ``beacon_estimates()``
  a mapping of int to a finite ``[x, y]``, ``belief()`` one of
  :data:`~ratslam2.core.readouts.BELIEF_KINDS` or None, ``final_trajectory()`` a finite
  ``(n_steps, 3)`` array with wrapped headings);
- ``step`` before the first ``reset`` raises :class:`~ratslam2.core.interface.NotResetError`;
- every step returns an :class:`~ratslam2.core.interface.Estimate` with a finite pose, a heading in
  (-pi, pi], a covariance that is None or a finite, symmetric, positive semi-definite 3×3 matrix,
  ``info`` values that are finite numbers (a key of :data:`~ratslam2.core.interface.INFO_KEYS` with
  the declared values: ``relocalised`` 0 or 1), and ``associations`` (where given) one per
  landmark reading the estimator was handed;
- the same seed gives the same estimates bit for bit (on a reset of the same instance, a fresh
  instance, and with an ``int`` or a :class:`numpy.random.SeedSequence`).

Malformed steps never reach an estimator (a :class:`~ratslam2.core.interface.Step` validates itself
when built), so an estimator need not check its input.

:func:`family_problems` checks a registered class against
:class:`~ratslam2.core.interface.EstimatorFamily` (``name``, ``uses``, ``config_class``, ``presets``);
the registry calls it when it loads a class.

:func:`~ratslam2.core.synthetic.synthetic_episode` (re-exported here) makes the synthetic world the
checks run in (:mod:`ratslam2.core.synthetic`).

This module imports only numpy and :mod:`ratslam2.core`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping

import numpy as np

from ratslam2.core.interface import (
    ASSOCIATION_IDS,
    INFO_KEYS,
    Estimate,
    Estimator,
    LandmarkObservation,
    NotResetError,
    Pose2,
    Sensor,
    Step,
    restrict_step,
)
from ratslam2.core.readouts import BELIEF_KINDS, trajectory_problem
from ratslam2.core.synthetic import SyntheticEpisode, synthetic_episode

__all__ = [
    "ContractError",
    "SyntheticEpisode",
    "synthetic_episode",
    "check_estimator",
    "feed",
    "family_problems",
]


class ContractError(AssertionError):
    """An estimator broke the contract; the message names the check and what was seen."""


def _contract_steps(episode: SyntheticEpisode, rng: np.random.Generator) -> list[Step]:
    """The synthetic steps re-dressed so every kind of step occurs at least once."""
    cam = episode.setup.camera
    out = []
    for k, s in enumerate(episode.steps):
        kind = k % 5
        if kind == 0:  # odometry only
            out.append(Step(s.t, s.odometry))
        elif kind == 1:  # landmarks
            out.append(Step(s.t, s.odometry, None, s.landmarks))
        elif kind == 2:  # an image and landmarks
            img = rng.integers(0, 256, size=(cam.height, cam.width, 3), dtype=np.uint8)
            out.append(Step(s.t, s.odometry, img, s.landmarks))
        elif kind == 3:  # explicitly empty landmarks
            out.append(Step(s.t, s.odometry, None, ()))
        else:  # a landmark that is not on the map, next to the real ones
            extra = LandmarkObservation(10_000 + k, 2.0, 0.1)
            out.append(Step(s.t, s.odometry, None, s.landmarks + (extra,)))
    return out


def _check_estimate(est: object, where: str) -> None:
    if not isinstance(est, Estimate):
        raise ContractError(f"{where}: step must return an Estimate, got {type(est).__name__}")
    p = est.pose
    if not isinstance(p, Pose2):
        raise ContractError(f"{where}: Estimate.pose must be a Pose2, got {type(p).__name__}")
    if not all(math.isfinite(v) for v in (p.x, p.y, p.theta)):
        raise ContractError(f"{where}: pose not finite: {p}")
    if not -math.pi < p.theta <= math.pi:
        raise ContractError(f"{where}: heading {p.theta} not wrapped to (-pi, pi]")
    if est.covariance is not None:
        c = np.asarray(est.covariance, dtype=float)
        if c.shape != (3, 3) or not np.all(np.isfinite(c)):
            raise ContractError(f"{where}: covariance must be a finite 3x3 matrix, got {c!r}")
        scale = max(1.0, float(np.max(np.abs(c))))
        if not np.allclose(c, c.T, rtol=0.0, atol=1e-9 * scale):
            raise ContractError(f"{where}: covariance not symmetric: {c!r}")
        if np.min(np.linalg.eigvalsh(0.5 * (c + c.T))) < -1e-9 * scale:
            raise ContractError(f"{where}: covariance not positive semi-definite: {c!r}")
    for key, value in est.info.items():
        if not isinstance(key, str):
            raise ContractError(f"{where}: info keys must be strings, got {key!r}")
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ContractError(f"{where}: info[{key!r}] must be a number, got {value!r}")
        if not math.isfinite(float(value)):
            raise ContractError(f"{where}: info[{key!r}] is not finite: {value!r}")
        declared = INFO_KEYS.get(key)
        problem = None if declared is None else declared.problem(value)
        if problem is not None:
            raise ContractError(f"{where}: {problem} (ratslam2.core.interface.INFO_KEYS)")


def _check_optional_attributes(est: Estimator) -> None:
    """The optional attributes the framework reads, where ``est`` has them, in their declared form."""
    if hasattr(est, "association_ids"):
        ids = est.association_ids
        if not isinstance(ids, str) or ids not in ASSOCIATION_IDS:
            raise ContractError(f"association_ids must be one of {', '.join(sorted(ASSOCIATION_IDS))}, "
                                f"got {ids!r} (ratslam2.core.interface.ASSOCIATION_IDS)")
    for method in ("belief", "beacon_estimates", "final_trajectory"):
        if hasattr(est, method) and not callable(getattr(est, method)):
            raise ContractError(f"{method} must be a method, got {type(getattr(est, method)).__name__}")


def _check_readouts(est: Estimator, where: str, n_steps: int) -> None:
    """The optional read-outs after ``n_steps`` steps: a belief of a declared kind, finite beacon
    positions, a finite trajectory of one wrapped pose per step."""
    if hasattr(est, "belief"):
        belief = est.belief()
        if belief is not None and not isinstance(belief, BELIEF_KINDS):
            raise ContractError(f"{where}: belief() must return one of "
                                f"{', '.join(k.__name__ for k in BELIEF_KINDS)} or None, got {type(belief).__name__}")
    if hasattr(est, "beacon_estimates"):
        beacons = est.beacon_estimates()
        if not isinstance(beacons, Mapping):
            raise ContractError(f"{where}: beacon_estimates() must return a mapping of beacon id to [x, y], "
                                f"got {type(beacons).__name__}")
        for key, value in beacons.items():
            xy = np.asarray(value, dtype=float)
            if isinstance(key, bool) or not isinstance(key, (int, np.integer)) or xy.shape != (2,) \
                    or not np.all(np.isfinite(xy)):
                raise ContractError(f"{where}: beacon_estimates() must map int ids to finite [x, y], "
                                    f"got {key!r}: {value!r}")
    if hasattr(est, "final_trajectory"):
        traj = np.asarray(est.final_trajectory(), dtype=float)
        problem = trajectory_problem(traj, n_steps)
        if problem is not None:
            raise ContractError(f"{where}: final_trajectory() {problem}")
        if not np.all((traj[:, 2] > -math.pi) & (traj[:, 2] <= math.pi)):
            raise ContractError(f"{where}: final_trajectory() headings not wrapped to (-pi, pi]")


def feed(estimator: Estimator, step: Step) -> Estimate:
    """Hand ``step`` to ``estimator`` as the runner does: restricted to its ``uses``.

    Raises ``ValueError`` for anything but a :class:`~ratslam2.core.interface.Step` (a step validated
    itself when it was built) before the estimator sees it.
    """
    if not isinstance(step, Step):
        raise ValueError(f"step must be a ratslam2.core.interface.Step, got {type(step).__name__}")
    return estimator.step(restrict_step(step, estimator.uses))


def _trace(est: Estimator, episode: SyntheticEpisode, steps: list[Step], seed) -> np.ndarray:
    est.reset(episode.initial_pose, seed, episode.setup)
    rows = []
    for k, s in enumerate(steps):
        e = feed(est, s)
        _check_estimate(e, f"step {k}")
        given = len(restrict_step(s, est.uses).landmarks)
        if e.associations is not None and len(e.associations) != given:
            raise ContractError(
                f"step {k}: Estimate.associations has {len(e.associations)} entries for {given} readings"
            )
        cov = np.full(9, np.nan) if e.covariance is None else np.asarray(e.covariance).reshape(9)
        rows.append(np.concatenate([e.pose.as_array(), cov]))
    return np.array(rows)


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool(np.all((a == b) | (np.isnan(a) & np.isnan(b))))


def _expect_not_reset(est: Estimator, step: Step) -> None:
    try:
        est.step(step)
    except NotResetError:
        return
    except Exception as exc:  # noqa: BLE001 - any other error type breaks the contract
        raise ContractError(
            f"step before reset: expected ratslam2.core.interface.NotResetError, got {type(exc).__name__}: {exc}"
        ) from exc
    raise ContractError("step before reset: expected ratslam2.core.interface.NotResetError, the step was accepted")


def check_estimator(
    estimator_or_factory: Estimator | Callable[[], Estimator],
    *,
    n_steps: int = 25,
    seed: int = 0,
    episode: SyntheticEpisode | None = None,
) -> list[str]:
    """Run the contract checks on an estimator; raise :class:`ContractError` on the first failure.

    Parameters
    ----------
    estimator_or_factory : Estimator or callable
        An estimator instance that has not been reset yet, or a zero-argument callable returning a
        fresh (unreset) one. With a factory, determinism is also checked across separate
        instances.
    n_steps : int
        Length of the synthetic run (>= 5, so every kind of step occurs).
    seed : int
        Seeds the synthetic world and the estimator.
    episode : SyntheticEpisode, optional
        The world to run in (default: ``synthetic_episode(n_steps, seed)``).

    Returns
    -------
    list of str
        The names of the checks that passed.
    """
    if n_steps < 5:
        raise ValueError(f"n_steps must be >= 5 so every kind of step occurs, got {n_steps}")
    # A class passes the runtime Protocol check through its class attributes: treat it as a factory.
    is_instance = isinstance(estimator_or_factory, Estimator) and not isinstance(estimator_or_factory, type)
    factory = None if is_instance else estimator_or_factory
    est = estimator_or_factory if factory is None else factory()
    passed: list[str] = []
    if not isinstance(est, Estimator):
        raise ContractError(
            f"{type(est).__name__} does not implement ratslam2.core.interface.Estimator (name, uses, reset, step)"
        )
    if not isinstance(est.name, str) or not est.name:
        raise ContractError(f"name must be a non-empty str, got {est.name!r}")
    if not isinstance(est.uses, frozenset) or not all(isinstance(u, Sensor) for u in est.uses):
        raise ContractError(f"uses must be a frozenset of Sensor, got {est.uses!r}")
    _check_optional_attributes(est)
    passed.append("attributes")

    episode = episode or synthetic_episode(n_steps, seed)
    steps = _contract_steps(episode, np.random.default_rng(seed + 1))
    _expect_not_reset(est, restrict_step(steps[0], est.uses))
    passed.append("step before reset raises NotResetError")
    first = _trace(est, episode, steps, seed)
    _check_readouts(est, f"after step {len(steps) - 1}", len(steps))
    passed.append("every kind of step gives a valid estimate")

    again = _trace(est, episode, steps, seed)
    if not _same(first, again):
        raise ContractError("a second reset with the same seed gave different estimates")
    # With a factory, the SeedSequence pair also compares a fresh instance with the used one.
    sequence = _trace(est if factory is None else factory(), episode, steps, np.random.SeedSequence(seed))
    again = _trace(est, episode, steps, np.random.SeedSequence(seed))
    if not _same(sequence, again):
        what = "two resets" if factory is None else "a fresh instance and a used one"
        raise ContractError(f"{what} with the same SeedSequence gave different estimates")
    passed.append("deterministic for a seed")

    return passed


def family_problems(cls: object) -> list[str]:
    """What ``cls`` lacks to be an :class:`EstimatorFamily`, as short phrases (empty when none).

    Checks that it is a class with a non-empty ``str`` ``name``, a ``frozenset`` of
    :class:`Sensor` as ``uses``, a ``config_class`` that is a dataclass or None, a ``presets``
    mapping (with ``"default"`` unless empty, whose values are instances of ``config_class``), and
    ``reset`` and ``step`` methods.
    """
    if not isinstance(cls, type):
        return [f"it is not a class but a {type(cls).__name__}"]
    problems: list[str] = []
    missing = [a for a in ("name", "uses", "config_class", "presets", "reset", "step") if not hasattr(cls, a)]
    if missing:
        problems.append("missing " + ", ".join(missing))
    name = getattr(cls, "name", "")
    if "name" not in missing and not (isinstance(name, str) and name):
        problems.append(f"name must be a non-empty str, got {name!r}")
    uses = getattr(cls, "uses", frozenset())
    if "uses" not in missing and not (
        isinstance(uses, frozenset) and all(isinstance(u, Sensor) for u in uses)
    ):
        problems.append(f"uses must be a frozenset of ratslam2.core.interface.Sensor, got {uses!r}")
    config_class = getattr(cls, "config_class", None)
    if "config_class" not in missing and config_class is not None and not (
            isinstance(config_class, type) and dataclasses.is_dataclass(config_class)):
        problems.append(f"config_class must be a dataclass or None, got {config_class!r}")
    presets = getattr(cls, "presets", {})
    if "presets" not in missing:
        if not isinstance(presets, Mapping):
            problems.append(f"presets must be a mapping of name to configuration, got {type(presets).__name__}")
        else:
            if presets and "default" not in presets:
                problems.append(f"presets must include 'default', got {', '.join(map(repr, presets))}")
            if isinstance(config_class, type):
                wrong = [k for k, v in presets.items() if not isinstance(v, config_class)]
                if wrong:
                    problems.append(
                        f"presets {', '.join(map(repr, wrong))} are not {config_class.__name__} instances"
                    )
    return problems
