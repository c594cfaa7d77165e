"""Sensing groups: estimators grouped by the sensors they use, dead reckoning as each one's floor.

An estimator's group is named from its ``uses`` (recorded by the runner as ``run.json``
``estimator.uses`` and as the ``sensors`` column of ``runs.csv``, the sensor values sorted and
joined by ``"+"``): ``odometry`` first, then the other sensors in alphabetical order, with
``landmarks`` shown as ``landmarks (ids)`` and ``anonymous-landmarks`` as ``landmarks (no ids)``::

    odometry                          -> "odometry"
    camera+odometry                   -> "odometry + camera"
    anonymous-landmarks+odometry      -> "odometry + landmarks (no ids)"
    landmarks+odometry                -> "odometry + landmarks (ids)"

The groups are shown in the order of :data:`GROUP_ORDER`, any other set of sensors after them
(alphabetically), and :data:`UNKNOWN` (runs recorded before ``sensors`` existed: nothing is
derived for them) last. The estimators of the ``odometry`` group (dead reckoning and its presets)
are the floor: their rows are repeated in every other group, after its members, so that each
group is read against the estimate that uses odometry alone. Within a group the estimators keep
the order the user gave.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

import pandas as pd

__all__ = [
    "FLOOR_GROUP",
    "GROUP_ORDER",
    "UNKNOWN",
    "sensors_text",
    "group_name",
    "group_key",
    "estimator_groups",
    "group_layout",
    "expand_groups",
    "group_sentence",
]

#: The group of the estimators that use odometry alone: the floor of every group.
FLOOR_GROUP = "odometry"
#: The named groups, in display order.
GROUP_ORDER: tuple[str, ...] = (
    "odometry",
    "odometry + camera",
    "odometry + landmarks (no ids)",
    "odometry + landmarks (ids)",
)
#: The group of runs without a recorded ``sensors`` value.
UNKNOWN = "unknown"

_SHOWN = {"landmarks": "landmarks (ids)", "anonymous-landmarks": "landmarks (no ids)"}


def sensors_text(uses: Iterable) -> str:
    """The ``runs.csv`` ``sensors`` value of an estimator's ``uses``: sorted, joined by "+"."""
    return "+".join(sorted(str(getattr(u, "value", u)) for u in uses))


def group_name(sensors: object) -> str:
    """The sensing group of a ``sensors`` value (:data:`UNKNOWN` when empty or missing)."""
    if sensors is None or (isinstance(sensors, float) and math.isnan(sensors)):
        return UNKNOWN
    names = {s.strip() for s in str(sensors).split("+") if s.strip()}
    if not names:
        return UNKNOWN
    first = ["odometry"] if "odometry" in names else []
    rest = sorted(names - {"odometry"})
    return " + ".join(first + [_SHOWN.get(s, s) for s in rest])


def group_key(group: str) -> tuple[int, str]:
    """Sort key of a group name: :data:`GROUP_ORDER`, then others alphabetically, then unknown."""
    if group in GROUP_ORDER:
        return (GROUP_ORDER.index(group), "")
    return (len(GROUP_ORDER) + (group == UNKNOWN), group)


def estimator_groups(runs: pd.DataFrame, estimators: Sequence[str] | None = None) -> dict[str, str]:
    """Label -> sensing group of every estimator in ``runs``, in the given order.

    Parameters
    ----------
    runs : pandas.DataFrame
        Rows with ``estimator`` and (optionally) ``sensors``; an estimator's first non-empty
        ``sensors`` value names its group; without one its group is :data:`UNKNOWN`.
    estimators : sequence of str, optional
        The order (default: first appearance in ``runs``); estimators of ``runs`` not in it
        follow in order of first appearance.
    """
    labels = [str(e) for e in runs["estimator"]]
    order = list(dict.fromkeys([*(estimators or []), *labels]))
    present = set(labels)
    sensors: dict[str, str] = {}
    if "sensors" in runs.columns:
        for label, value in zip(labels, runs["sensors"]):
            if label not in sensors and group_name(value) != UNKNOWN:
                sensors[label] = group_name(value)
    return {e: sensors.get(e, UNKNOWN) for e in order if e in present}


def group_layout(groups: Mapping[str, str]) -> list[tuple[str, list[str], list[str]]]:
    """``(group, members, floor)`` per group in display order.

    ``members`` are the group's estimators in the order of ``groups``; ``floor`` the estimators
    of :data:`FLOOR_GROUP` repeated under a group (empty for the floor group itself and for
    :data:`UNKNOWN`, whose sensors are not known).
    """
    floor = [e for e, g in groups.items() if g == FLOOR_GROUP]
    names = sorted(set(groups.values()), key=group_key)
    return [
        (
            name,
            [e for e, g in groups.items() if g == name],
            [] if name in (FLOOR_GROUP, UNKNOWN) else list(floor),
        )
        for name in names
    ]


def expand_groups(
    frame: pd.DataFrame, groups: Mapping[str, str], by: Sequence[str]
) -> pd.DataFrame:
    """Rows of ``frame`` (one per estimator and ``by`` block) laid out by sensing group.

    Every row gets a ``group`` column and a ``floor`` flag; the floor estimators' rows are
    repeated in every other group (``floor`` True there). Rows are ordered by group, then by the
    ``by`` columns in their order of first appearance, then members in the order of ``groups``,
    then the floor rows. An estimator missing from ``groups`` is put in :data:`UNKNOWN`.
    """
    groups = dict(groups)
    for e in dict.fromkeys(map(str, frame["estimator"])):
        groups.setdefault(e, UNKNOWN)
    rank = {e: i for i, e in enumerate(groups)}
    block_rank = {key: i for i, key in enumerate(dict.fromkeys(
        tuple(row) for row in frame[list(by)].itertuples(index=False)))}
    parts = []
    for g, (name, members, floor) in enumerate(group_layout(groups)):
        for estimators, is_floor in ((members, False), (floor, True)):
            rows = frame[frame["estimator"].astype(str).isin(estimators)]
            parts.append(rows.assign(group=name, floor=is_floor, _g=g, _f=int(is_floor),
                                     _e=rows["estimator"].astype(str).map(rank)))
    if not parts:
        return frame.assign(group=pd.Series(dtype=str), floor=pd.Series(dtype=bool))
    out = pd.concat(parts, ignore_index=True)
    out["_b"] = [block_rank[tuple(r)] for r in out[list(by)].itertuples(index=False)]
    out = out.sort_values(["_g", "_b", "_f", "_e"], kind="stable")
    return out.drop(columns=["_g", "_b", "_f", "_e"]).reset_index(drop=True)


def group_sentence(group: str, floor: Sequence[str] = ()) -> str:
    """The sentence under a group's table: which estimators its claims are about."""
    if group == UNKNOWN:
        return ("These runs were recorded without the sensors their estimators use, so they are "
                "not grouped: a comparison here may set estimators that sense different things "
                "side by side.")
    text = f"Claims from this table are about the estimators that sense {group} only"
    if floor:
        names = ", ".join(floor)
        verb = "is" if len(floor) == 1 else "are"
        text += (f"; {names} (dead reckoning, odometry alone) {verb} repeated as the floor, and "
                 "no claim here compares an estimator with one of another group")
    return text + "."
