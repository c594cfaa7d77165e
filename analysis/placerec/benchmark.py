"""The place-recognition benchmark: every camera front end on recorded worlds, pairs with known answers.

For each world of each (family, appearance, camera) and each descriptor
(:mod:`analysis.placerec.descriptors`): the views of every ``stride``-th step are described,
their similarity matrix is computed at once, the pairs of :func:`analysis.placerec.scoring.label_pairs`
are read off it (the later view as the query), and the world's measures
(:func:`analysis.placerec.scoring.world_measures`) are written to ``OUT/worlds/`` (one JSON file
per world and descriptor, written atomically; a rerun with the same episode, descriptor and rules
reuses it). The summary gives each measure's mean over worlds with a 95 % bootstrap interval
(worlds resampled, :func:`analysis.evaluate.stats.nested_bootstrap_mean`) and the mean interpolated
precision-recall curve.

World references name the axes (:func:`world_ref`): ``FAMILY:SPLIT:N`` is the plain appearance
seen by the forward camera; ``FAMILY+textured:SPLIT:N``, ``FAMILY+panoramic:SPLIT:N`` and
``FAMILY+textured+panoramic:SPLIT:N`` the others. The ``stitched`` camera is the benchmark's own:
panoramas stitched from four forward views rendered at each scored view's true pose in the
forward camera's world (:mod:`analysis.placerec.stitched`), for worlds that record no panorama.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from analysis.placerec.descriptors import load_descriptor
from analysis.placerec.scoring import MEASURES, RECALL_GRID, PairRule, label_pairs, world_measures
from analysis.run.io import atomic_write_text
from ratslam2.core.panorama import is_panoramic

__all__ = ["APPEARANCES", "CAMERAS", "STITCHED", "BenchmarkPlan", "world_ref", "plan_refs", "score_world",
           "run_benchmark", "summarise", "FORMAT"]

#: The appearances and cameras a world reference can name (the first of each is unnamed).
APPEARANCES = ("plain", "textured")
CAMERAS = ("forward", "panoramic")
#: A camera of the benchmark only: panoramas stitched from the forward camera's world
#: (:mod:`analysis.placerec.stitched`), scored on the forward camera's worlds.
STITCHED = "stitched"
#: Version of the per-world result files; a change makes reruns score again.
FORMAT = 2
#: Most views of one episode scored (a similarity matrix of this size is 80 MB).
MAX_VIEWS = 3200


def world_ref(family: str, appearance: str, camera: str, split: str, world: int) -> str:
    """The world reference of one (family, appearance, camera) world, e.g. ``rooms+textured:test:7``
    (the ``stitched`` camera's is the forward camera's)."""
    if appearance not in APPEARANCES:
        raise ValueError(f"--appearance must be one of {', '.join(APPEARANCES)}, got {appearance!r}")
    if camera == STITCHED:
        camera = CAMERAS[0]
    if camera not in CAMERAS:
        raise ValueError(f"--camera must be one of {', '.join(CAMERAS + (STITCHED,))}, got {camera!r}")
    axes = [a for a, default in ((appearance, APPEARANCES[0]), (camera, CAMERAS[0])) if a != default]
    return f"{'+'.join([family] + axes)}:{split}:{int(world)}"


@dataclass(frozen=True)
class BenchmarkPlan:
    """What to score.

    Parameters
    ----------
    families : tuple of str
        Scenario families (``rooms``, ``aliased``, ...).
    split : str
        ``tune`` or ``test``.
    worlds : int
        Worlds ``0 .. worlds - 1`` of each (>= 1).
    appearances, cameras : tuple of str
        Of :data:`APPEARANCES` and :data:`CAMERAS`.
    descriptors : tuple of str
        Built-in descriptor names or ``package.module:Class`` paths.
    stride : int
        Every ``stride``-th step's view is scored (>= 1 step).
    seed : int
        The episodes' seed (>= 0).
    rule : PairRule
        Same and different places.
    """

    families: tuple[str, ...]
    split: str = "test"
    worlds: int = 20
    appearances: tuple[str, ...] = ("plain",)
    cameras: tuple[str, ...] = ("forward",)
    descriptors: tuple[str, ...] = ("ratslam", "visual-graph", "ratslam2", "hog")
    stride: int = 2
    seed: int = 0
    rule: PairRule = field(default_factory=PairRule)

    def __post_init__(self) -> None:
        from analysis.commands.compare import MAX_WORLDS, SPLITS

        for name in ("families", "appearances", "cameras", "descriptors"):
            value = tuple(getattr(self, name))
            if not value:
                raise ValueError(f"BenchmarkPlan.{name} must not be empty")
            object.__setattr__(self, name, value)
        if self.split not in SPLITS:
            raise ValueError(f"--split must be one of {', '.join(SPLITS)}, got {self.split!r}")
        for name, low, high in (("worlds", 1, MAX_WORLDS), ("stride", 1, 10_000), ("seed", 0, 2**31 - 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= high:
                raise ValueError(f"--{name} must be an integer in {low}..{high}, got {v!r}")
        for a in self.appearances:
            world_ref("f", a, CAMERAS[0], "test", 0)
        for c in self.cameras:
            world_ref("f", APPEARANCES[0], c, "test", 0)


def plan_refs(plan: BenchmarkPlan) -> list[tuple[str, str, str, int, str]]:
    """``(family, appearance, camera, world, ref)`` of every world of the plan, each checked.

    Every reference is loaded as a spec (no recording), so an unknown family, or an appearance
    or camera the scenarios do not have, fails here in one line before anything is written.
    """
    from scenarios.spec_io import load_spec

    out = []
    for family in plan.families:
        for appearance in plan.appearances:
            for camera in plan.cameras:
                for w in range(plan.worlds):
                    ref = world_ref(family, appearance, camera, plan.split, w)
                    try:
                        load_spec(ref)
                    except ValueError as exc:
                        raise ValueError(f"world {ref!r}: {' '.join(str(exc).split())}") from None
                    out.append((family, appearance, camera, w, ref))
    return out


def _views(episode, stride: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The scored views: ``(images, steps, true poses)`` of every ``stride``-th image."""
    if episode.images is None:
        raise ValueError(f"episode {episode.scenario!r} has no camera images")
    steps = (np.arange(len(episode)) if episode.image_steps is None
             else np.asarray(episode.image_steps, dtype=np.int64))
    pick = np.arange(0, len(steps), stride)
    if len(pick) > MAX_VIEWS:
        raise ValueError(f"episode {episode.scenario!r}: {len(pick)} views at stride {stride} exceed "
                         f"{MAX_VIEWS}; raise --stride")
    return episode.images[pick], steps[pick], np.asarray(episode.truth, dtype=float)[steps[pick]]


def score_world(episode, descriptor_cls, plan: BenchmarkPlan) -> dict:
    """One descriptor's measures on one episode (the measures of ``world_measures`` and timings)."""
    images, steps, poses = _views(episode, plan.stride)
    return score_views(images, steps, poses, episode.setup.camera, descriptor_cls, plan)


def score_views(images, steps, poses, camera, descriptor_cls, plan: BenchmarkPlan) -> dict:
    """One descriptor's measures on views ``images`` at ``steps`` with true ``poses``, seen by ``camera``."""
    t0 = time.perf_counter()
    descriptor = descriptor_cls(camera)
    described = descriptor.describe(images)
    t1 = time.perf_counter()
    sims = np.asarray(descriptor.similarity(described, described), dtype=float)
    t2 = time.perf_counter()
    if sims.shape != (len(images), len(images)) or not np.all(np.isfinite(sims)):
        raise ValueError(f"descriptor {descriptor_cls.name!r}: similarity must return a finite "
                         f"({len(images)}, {len(images)}) matrix, got shape {sims.shape}")
    later, earlier, same = label_pairs(poses, steps, plan.rule, any_heading=is_panoramic(camera))
    scores = sims[later, earlier]
    out = world_measures(scores[same], scores[~same], plan.rule.false_match_rate)
    out.update(n_views=int(len(images)), describe_s=t1 - t0, similarity_s=t2 - t1)
    return out


def _views_of(episode, ref: str, camera: str, plan: BenchmarkPlan):
    """``(images, steps, poses, camera setup)`` of the scored views of one world."""
    images, steps, poses = _views(episode, plan.stride)
    if camera != STITCHED:
        return images, steps, poses, episode.setup.camera
    from analysis.placerec.stitched import stitched_panoramas
    from scenarios.spec_io import load_spec

    images, setup = stitched_panoramas(load_spec(ref), plan.seed, poses)
    return images, steps, poses, setup


def _key(ref: str, episode, name: str, cls: type, plan: BenchmarkPlan) -> dict:
    return {"format": FORMAT, "ref": ref, "spec_hash": str(episode.spec_hash), "seed": plan.seed,
            "descriptor": name, "class": f"{cls.__module__}:{cls.__qualname__}",
            "config": repr(getattr(cls, "config", None)), "stride": plan.stride,
            "rule": asdict(plan.rule)}


def _file_name(ref: str, name: str, seed: int) -> str:
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in f"{ref}__{name}")
    return f"{safe}__s{seed}.json"


def run_benchmark(plan: BenchmarkPlan, out: Path, cache_dir: Path | None = None, progress=None,
                  classes: dict | None = None):
    """Score every world of ``plan`` (reusing finished ones in ``out/worlds``): a DataFrame, one row
    per world and descriptor. ``classes`` (name -> descriptor class) replaces the classes of
    ``plan.descriptors`` (loaded by name by default)."""
    import pandas as pd

    from scenarios.record import episode_for

    if classes is None:
        classes = {name: load_descriptor(name) for name in plan.descriptors}  # bad classes fail first
    refs = plan_refs(plan)
    folder = Path(out) / "worlds"
    rows = []
    for family, appearance, camera, w, ref in refs:
        episode = episode_for(ref, plan.seed, cache_dir)
        label = ref if camera != STITCHED else f"{ref}+{STITCHED}"
        views = None
        for name, cls in classes.items():
            key = _key(label, episode, name, cls, plan)
            path = folder / _file_name(label, name, plan.seed)
            result = None
            if path.is_file():
                try:
                    saved = json.loads(path.read_text())
                    result = saved["result"] if saved.get("key") == key else None
                except (ValueError, KeyError, TypeError):
                    result = None  # damaged: score it again
            if result is None:
                if views is None:
                    views = _views_of(episode, ref, camera, plan)
                measured = score_views(*views, cls, plan)
                result = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in measured.items()}
                atomic_write_text(path, json.dumps({"key": key, "result": result}, allow_nan=True))
            rows.append({"descriptor": name, "family": family, "appearance": appearance,
                         "camera": camera, "world": w, "ref": ref, **result})
            if progress is not None:
                progress(label, name, result)
    return pd.DataFrame(rows)


def summarise(worlds, seed: int = 0):
    """Per (descriptor, camera, family, appearance): each measure's mean over worlds with its 95 %
    bootstrap interval, and the mean interpolated precision at each recall of the grid (two
    DataFrames)."""
    import pandas as pd

    from analysis.evaluate.stats import nested_bootstrap_mean

    rng = np.random.default_rng(seed)
    group = ["descriptor", "camera", "family", "appearance"]
    table, curves = [], []
    for keys, part in worlds.groupby(group, sort=False):
        row = dict(zip(group, keys), worlds=int(part["world"].nunique()),
                   pairs_same=int(part["n_same"].sum()), pairs_different=int(part["n_different"].sum()))
        for m in MEASURES:
            iv = nested_bootstrap_mean(part[m].to_numpy(dtype=float), part["world"].to_numpy(), rng)
            row.update({m: iv.value, f"{m}_low": iv.low, f"{m}_high": iv.high})
        table.append(row)
        precision = np.array([np.asarray(p, dtype=float) for p in part["precision"]])
        finite = np.isfinite(precision)
        count = finite.sum(axis=0)
        total = np.where(finite, precision, 0.0).sum(axis=0)
        mean = np.where(count > 0, total / np.maximum(count, 1), math.nan)
        curves += [dict(zip(group, keys), recall=float(r), precision=float(p)) for r, p in zip(RECALL_GRID, mean)]
    return pd.DataFrame(table), pd.DataFrame(curves)
