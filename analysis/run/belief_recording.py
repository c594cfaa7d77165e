"""Recording an estimator's belief per step (``compare --record-belief``) and reading it back.

An estimator with a ``belief()`` read-out (:class:`ratslam2.core.readouts.BeliefReadout`) is asked
for it after every step; one without it but with ``Estimate.covariance`` gives a Gaussian over
position from its estimate and covariance; any other records nothing but its kind ``"none"``.
What is kept, compactly, in ``OUT/runs/<run_id>/belief.npz`` (:data:`BELIEF_FILE`):

- a grid belief (:class:`~ratslam2.core.readouts.GridBelief2D`): its mass summed onto a fixed
  coarse grid over the arena (:func:`arena_grid`: :data:`GRID_CELLS` cells along the longer
  side, a :data:`GRID_MARGIN` margin around it), stored as float16 relative to each step's
  peak (``grid_mass``, with ``grid_peak``) and the mass that falls outside the grid
  (``grid_outside``);
- particles (:class:`~ratslam2.core.readouts.ParticleBelief`): at most :data:`MAX_PARTICLES` of
  them, chosen by weight (:func:`subsample_particles`), as ``particles_xy`` and
  ``particles_w`` (float32, NaN / 0 padded);
- a Gaussian (:class:`~ratslam2.core.readouts.GaussianBelief`): ``mean`` and ``cov`` (float32);
- for every kind, ``pose_cov``: the 3×3 ``Estimate.covariance`` of each step (NaN where none).

The belief is read after ``step`` returns, outside the time the runner measures.
"""

from __future__ import annotations

import io
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ratslam2.core.interface import Estimate
from ratslam2.core.readouts import BeliefReadout, GaussianBelief, GridBelief2D, ParticleBelief

__all__ = [
    "BELIEF_FILE",
    "BELIEF_VERSION",
    "GRID_CELLS",
    "GRID_MARGIN",
    "MAX_PARTICLES",
    "KINDS",
    "arena_grid",
    "rebin_mass",
    "subsample_particles",
    "BeliefRecorder",
    "RecordedBelief",
    "load_belief",
]

#: The file name of a run's recorded belief.
BELIEF_FILE = "belief.npz"
#: Format version written into the file (``version``).
BELIEF_VERSION = 1
#: Cells of the recorded grid along the arena's longer side.
GRID_CELLS = 40
#: Margin of the recorded grid around the arena, as a fraction of the arena's longer side.
GRID_MARGIN = 0.1
#: The most particles kept per step.
MAX_PARTICLES = 200
#: The recorded kinds: ``grid``, ``particles``, ``gaussian``, or ``none`` (no read-out).
KINDS = ("grid", "particles", "gaussian", "none")

_KIND_OF = {GridBelief2D: "grid", ParticleBelief: "particles", GaussianBelief: "gaussian"}


def arena_grid(bounds, cells: int = GRID_CELLS, margin: float = GRID_MARGIN) -> tuple[np.ndarray, np.ndarray]:
    """Edges ``(x_edges, y_edges)`` of square cells over ``bounds`` plus ``margin`` (m, m).

    ``cells`` cells span the longer side with its margins; the shorter side gets as many as fit.
    """
    x0, y0, x1, y1 = (float(b) for b in bounds)
    span = max(x1 - x0, y1 - y0)
    pad = margin * span
    width = (span + 2 * pad) / cells
    nx = max(1, math.ceil((x1 - x0 + 2 * pad) / width - 1e-9))
    ny = max(1, math.ceil((y1 - y0 + 2 * pad) / width - 1e-9))
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    return (cx + width * (np.arange(nx + 1) - nx / 2), cy + width * (np.arange(ny + 1) - ny / 2))


def rebin_mass(belief: GridBelief2D, x_edges: np.ndarray, y_edges: np.ndarray) -> tuple[np.ndarray, float]:
    """The belief's mass summed into the cells ``(y_edges, x_edges)`` by its cells' centres.

    Returns ``(mass (ny, nx), outside)``: the mass of each target cell and the mass whose cell
    centre lies outside the target grid.
    """
    mass = belief.mass()
    xc = 0.5 * (belief.x_edges[1:] + belief.x_edges[:-1])
    yc = 0.5 * (belief.y_edges[1:] + belief.y_edges[:-1])
    ix = np.searchsorted(x_edges, xc, side="right") - 1
    iy = np.searchsorted(y_edges, yc, side="right") - 1
    nx, ny = len(x_edges) - 1, len(y_edges) - 1
    ax = (ix[None, :] == np.arange(nx)[:, None]).astype(float)  # (nx, source nx)
    ay = (iy[None, :] == np.arange(ny)[:, None]).astype(float)  # (ny, source ny)
    out = ay @ mass @ ax.T
    return out, max(0.0, float(mass.sum() - out.sum()))


def subsample_particles(belief: ParticleBelief, k: int = MAX_PARTICLES) -> tuple[np.ndarray, np.ndarray]:
    """At most ``k`` particles that stand for the cloud: ``(xy (m, 2), weights (m,))``.

    With ``k`` or fewer particles, all of them with their weights. With more, ``k`` drawn by
    deterministic systematic selection on the weights (the particle under each of the
    cumulative weights ``(i + 1/2) / k``), each with weight ``1/k``: a particle of large weight
    may be taken more than once.
    """
    xy, w = belief.xy, belief.weights
    if len(w) <= k:
        return xy.copy(), w.copy()
    idx = np.searchsorted(np.cumsum(w), (np.arange(k) + 0.5) / k)
    return xy[np.minimum(idx, len(w) - 1)], np.full(k, 1.0 / k)


class BeliefRecorder:
    """Collects the belief of each of ``n_steps`` steps of one run over an arena's ``bounds``."""

    def __init__(self, n_steps: int, bounds) -> None:
        self.n = int(n_steps)
        self.x_edges, self.y_edges = arena_grid(bounds)
        self.kind: str | None = None
        self.n_particles = 0
        self._arrays: dict[str, np.ndarray] = {
            "pose_cov": np.full((self.n, 3, 3), np.nan, dtype=np.float32)}

    def _start(self, kind: str) -> None:
        n, ny, nx = self.n, len(self.y_edges) - 1, len(self.x_edges) - 1
        a = self._arrays
        if kind == "grid":
            a["grid_mass"] = np.zeros((n, ny, nx), dtype=np.float16)
            a["grid_peak"] = np.zeros(n, dtype=np.float32)
            a["grid_outside"] = np.zeros(n, dtype=np.float32)
        elif kind == "particles":
            a["particles_xy"] = np.full((n, MAX_PARTICLES, 2), np.nan, dtype=np.float32)
            a["particles_w"] = np.zeros((n, MAX_PARTICLES), dtype=np.float32)
        elif kind == "gaussian":
            a["mean"] = np.full((n, 2), np.nan, dtype=np.float32)
            a["cov"] = np.full((n, 2, 2), np.nan, dtype=np.float32)
        self.kind = kind

    def add(self, i: int, estimator, estimate: Estimate) -> None:
        """Record step ``i``: ``estimator.belief()`` where it has one, else the estimate's Gaussian.

        A fallback Gaussian whose covariance is not a valid one (asymmetric, not positive
        semi-definite) leaves the step's mean NaN.
        """
        a = self._arrays
        belief = estimator.belief() if isinstance(estimator, BeliefReadout) else None
        kind = "none"
        if belief is not None:
            kind = _KIND_OF.get(type(belief))
            if kind is None:
                raise ValueError(f"belief() returned {type(belief).__name__}; expected one of "
                                 "GridBelief2D, ParticleBelief, GaussianBelief")
        elif estimate.covariance is not None:
            kind = "gaussian"
            try:
                belief = GaussianBelief([estimate.pose.x, estimate.pose.y], estimate.covariance[:2, :2])
            except ValueError:
                belief = None
        if estimate.covariance is not None:
            a["pose_cov"][i] = estimate.covariance
        if self.kind is None or (self.kind == "none" and kind == "gaussian"):
            self._start(kind)  # a covariance that comes later than the first step starts the Gaussian
        elif kind != self.kind:
            if kind == "none" and self.kind == "gaussian":
                return  # a step without covariance: nothing to record
            raise ValueError(f"belief() changed kind at step {i}: {self.kind} before, {kind} now")
        if belief is None:
            return
        if kind == "grid":
            mass, outside = rebin_mass(belief, self.x_edges, self.y_edges)
            peak = float(mass.max())
            a["grid_peak"][i] = peak
            a["grid_outside"][i] = outside
            if peak > 0:
                a["grid_mass"][i] = mass / peak
        elif kind == "particles":
            self.n_particles = max(self.n_particles, len(belief.weights))
            xy, w = subsample_particles(belief)
            a["particles_xy"][i, :len(w)] = xy
            a["particles_w"][i, :len(w)] = w
        else:
            a["mean"][i] = belief.mean
            a["cov"][i] = belief.cov

    def to_bytes(self, meta: dict[str, str]) -> bytes:
        """The ``belief.npz`` content: the arrays, the grid, ``kind``, ``version`` and ``meta``."""
        if self.kind is None:
            self._start("none")
        arrays = dict(self._arrays)
        if self.kind == "grid":
            arrays["x_edges"], arrays["y_edges"] = self.x_edges, self.y_edges
        extra = {f"meta_{k}": np.array(str(v)) for k, v in meta.items()}
        buf = io.BytesIO()
        np.savez_compressed(buf, kind=np.array(self.kind), version=np.array(BELIEF_VERSION),
                            n_steps=np.array(self.n), n_particles=np.array(self.n_particles),
                            **arrays, **extra)
        return buf.getvalue()


@dataclass(frozen=True, eq=False)
class RecordedBelief:
    """A run's recorded belief, read back (:func:`load_belief`).

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    n_steps : int
        Steps of the run.
    arrays : dict of numpy.ndarray
        The stored arrays (see the module's description), ``grid_mass`` as float32 mass per cell.
    meta : dict of str
        What the runner noted (``estimator``, ``episode_cache``).
    """

    kind: str
    n_steps: int
    arrays: dict
    meta: dict

    def at(self, i: int) -> GridBelief2D | ParticleBelief | GaussianBelief | None:
        """The belief of step ``i`` as an interface object (a grid renormalised over its cells)."""
        a = self.arrays
        if self.kind == "grid":
            mass = a["grid_mass"][i].astype(float)
            if mass.sum() <= 0:
                return None
            area = np.outer(np.diff(a["y_edges"]), np.diff(a["x_edges"]))
            return GridBelief2D(a["x_edges"], a["y_edges"], mass / mass.sum() / area)
        if self.kind == "particles":
            w = a["particles_w"][i].astype(float)
            keep = w > 0
            return ParticleBelief(a["particles_xy"][i][keep], w[keep] / w[keep].sum())
        if self.kind == "gaussian":
            if not np.all(np.isfinite(a["mean"][i])):
                return None
            return GaussianBelief(a["mean"][i], a["cov"][i])
        return None


def load_belief(path: str | os.PathLike) -> RecordedBelief:
    """Read a ``belief.npz``; ``ValueError`` (one line, naming the file) when it is not one."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            files = {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise
    except (OSError, ValueError, EOFError) as exc:
        raise ValueError(f"{path}: not a readable belief file ({' '.join(str(exc).split())})") from None
    kind = str(files.pop("kind", ""))
    version = int(files.pop("version", -1))
    if kind not in KINDS or version != BELIEF_VERSION:
        raise ValueError(f"{path}: not a belief file of version {BELIEF_VERSION} (kind {kind!r}, "
                         f"version {version})")
    n = int(files.pop("n_steps"))
    meta = {k[len("meta_"):]: str(files.pop(k)) for k in list(files) if k.startswith("meta_")}
    if kind == "grid":
        files["grid_mass"] = files["grid_mass"].astype(np.float32) * files["grid_peak"][:, None, None]
    return RecordedBelief(kind, n, files, meta)
