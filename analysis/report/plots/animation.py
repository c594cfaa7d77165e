"""An animation of one run: the arena, the camera's view, the belief and the error, step by step.

:func:`animate_run` builds a four-panel figure and a :class:`RunAnimation`: a
:class:`matplotlib.animation.FuncAnimation` over the chosen steps (:func:`frame_steps`, blitted
when shown) and the frame function. Each frame only moves what changes (``set_data``,
``set_offsets``, an image's array, an ellipse's geometry); those artists are animated, so
:func:`save_animation` draws the static figure once and blits them onto it for every frame,
writing a GIF with Pillow or an MP4 with imageio's ffmpeg (``imageio-ffmpeg``, the ``animate``
extra).

Panels:

- **arena**: walls, landmarks, the true path (grey), the true and estimated paths up to the
  step, the kidnaps (dashed arrows); the axes cover the arena and every estimate;
- **camera**: the episode's image of the step (or a note that the episode has none);
- **belief**: the recorded belief of the step (:mod:`analysis.run.belief_recording`): a grid as log10 of its
  mass relative to its peak (four decades), particles as dots, a Gaussian as its 95 % ellipse;
  with the true and estimated positions; or a note that the estimator has no read-out;
- **error**: the position error over the run (log axis when it spans more than a decade),
  the kidnaps as vertical lines, a cursor at the step.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.animation import FuncAnimation
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse

from analysis.report.plots.arena import kidnap_artists, plot_arena, plot_trajectory
from analysis.report.plots.styles import KIDNAP_COLOR, estimator_style
from analysis.run.belief_recording import RecordedBelief
from scenarios.episode import Episode
from scenarios.spec_io import parse_spec

__all__ = ["FORMATS", "MAX_FRAMES", "DPI", "frame_steps", "RunAnimation", "animate_run", "render_frames",
           "save_animation", "MissingExtra"]

#: Output formats by file suffix.
FORMATS = (".gif", ".mp4")
#: Frames of an animation when ``every`` is not given (``every`` = ceil(steps / MAX_FRAMES)).
MAX_FRAMES = 200
#: Scale of the 95 % ellipse of a 2-D Gaussian: sqrt of the chi-square 0.95 quantile, 2 dof.
_ELLIPSE_95 = math.sqrt(-2.0 * math.log(0.05))
#: Decades of a grid belief shown below its peak.
_DECADES = 4.0
#: The box behind a note in the belief panel.
_NOTE = dict(fc="w", ec="none", alpha=0.8, pad=1.5)
#: Pixels per inch of the figure (11 x 8 in: 880 x 640 pixels, both multiples of 16 for MP4).
DPI = 80


class MissingExtra(ImportError):
    """An optional dependency of a format is not installed."""


def frame_steps(n_steps: int, every: int | None = None, kidnaps: Sequence[int] = ()) -> np.ndarray:
    """The steps drawn: every ``every``-th step from 0, the last, and each kidnap's step and the one
    before it. ``every`` None: ``ceil(n_steps / MAX_FRAMES)``."""
    if n_steps < 1:
        raise ValueError("the run has no steps")
    if every is None:
        every = max(1, math.ceil(n_steps / MAX_FRAMES))
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise ValueError(f"--every must be an integer >= 1, got {every!r}")
    steps = set(range(0, n_steps, int(every))) | {n_steps - 1}
    steps |= {s for k in kidnaps for s in (k - 1, k) if 0 <= s < n_steps}
    return np.array(sorted(steps), dtype=int)


def _ellipse_geometry(cov: np.ndarray) -> tuple[float, float, float]:
    """Width, height (m) and angle (deg) of the 95 % ellipse of a 2×2 covariance."""
    vals, vecs = np.linalg.eigh(0.5 * (cov + cov.T))
    vals = np.maximum(vals, 0.0)
    angle = math.degrees(math.atan2(vecs[1, 1], vecs[0, 1]))
    return 2 * _ELLIPSE_95 * math.sqrt(vals[1]), 2 * _ELLIPSE_95 * math.sqrt(vals[0]), angle


def _arena_of(episode: Episode):
    """The episode's spec (walls in their colours), or its sensor setup where the spec is not one
    (a hand-made episode)."""
    try:
        return parse_spec(episode.spec)
    except (ValueError, KeyError, TypeError):
        return episode.setup


def _limits(episode: Episode, est: np.ndarray) -> tuple[tuple[float, float], tuple[float, float]]:
    """Axes covering the arena (with its walls) and every estimate, with a small margin."""
    x0, y0, x1, y1 = episode.setup.bounds
    xs = np.concatenate([[x0, x1], est[:, 0][np.isfinite(est[:, 0])]])
    ys = np.concatenate([[y0, y1], est[:, 1][np.isfinite(est[:, 1])]])
    pad = 0.05 * max(xs.max() - xs.min(), ys.max() - ys.min())
    return (xs.min() - pad, xs.max() + pad), (ys.min() - pad, ys.max() + pad)


@dataclass(frozen=True, eq=False)
class RunAnimation:
    """A run's animation: the figure, the frame function and the steps it draws.

    ``draw(step)`` updates the animated artists to ``step`` and returns them; ``animation`` is a
    blitted :class:`~matplotlib.animation.FuncAnimation` of it for display.
    """

    figure: Figure
    draw: Callable[[int], list]
    steps: np.ndarray
    animation: FuncAnimation


def animate_run(episode: Episode, trajectory: pd.DataFrame, belief: RecordedBelief | None,
                steps: np.ndarray, *, title: str = "", fps: int = 10,
                figsize: tuple[float, float] = (11.0, 8.0), label: str | None = None) -> RunAnimation:
    """Build the figure and the animation of a run over ``steps``.

    Parameters
    ----------
    episode : scenarios.episode.Episode
        The run's episode (arena, images, kidnaps).
    trajectory : pandas.DataFrame
        The run's ``trajectory.csv`` (``x, y, true_x, true_y, err_x, err_y``).
    belief : RecordedBelief or None
        The recorded belief; None draws a note in its panel.
    steps : numpy.ndarray of int
        The steps to draw, in order (:func:`frame_steps`).
    title : str
        The figure's title (the run id).
    fps : int
        Frames per second (the animation's interval).
    label : str, optional
        The estimator's label: its estimate is drawn in its colour
        (:func:`analysis.report.plots.styles.estimator_style`).

    A kidnap's marks (arrow, cross) appear from the frame of its step on, the step at which the
    robot is at its new pose; the true route is drawn cut at each kidnap.
    """
    n = len(trajectory)
    if n != len(episode):
        raise ValueError(f"the run has {n} steps, its episode {len(episode)}: not the run's episode")
    if belief is not None and belief.n_steps != n:
        raise ValueError(f"the belief file has {belief.n_steps} steps, the run {n}")
    est = trajectory[["x", "y"]].to_numpy(float)
    truth = trajectory[["true_x", "true_y"]].to_numpy(float)
    err = np.hypot(trajectory["err_x"].to_numpy(float), trajectory["err_y"].to_numpy(float))
    kidnaps = [k.step for k in episode.kidnaps if 0 <= k.step < n]
    t = np.arange(n)
    cut = np.zeros(n, dtype=bool)
    cut[kidnaps] = True  # a kidnap's jump is not a path: NaN before the step breaks the true path

    fig = Figure(figsize=figsize, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    ax_arena, ax_cam, ax_bel, ax_err = fig.subplots(2, 2).ravel()
    fig.suptitle(title)
    xlim, ylim = _limits(episode, est)

    # arena
    plot_arena(ax_arena, _arena_of(episode), landmark_labels=False)
    plot_trajectory(ax_arena, truth, breaks=kidnaps, color="0.8", lw=0.8, zorder=1)
    marks = kidnap_artists(ax_arena, episode)
    for _, artists in marks:
        for artist in artists:
            artist.set_animated(True)
    color = estimator_style(label).color if label else "tab:blue"
    true_line, = ax_arena.plot([], [], color="k", lw=1.2, label="truth", zorder=6, animated=True)
    est_line, = ax_arena.plot([], [], color=color, lw=1.2, label=f"estimate ({label})" if label
                              else "estimate", zorder=6, animated=True)
    true_dot, = ax_arena.plot([], [], "o", color="k", ms=6, zorder=7, animated=True)
    est_dot, = ax_arena.plot([], [], "o", color=color, ms=6, zorder=7, animated=True)
    ax_arena.set_xlim(*xlim)
    ax_arena.set_ylim(*ylim)
    ax_arena.set_title("arena: truth, estimate, kidnaps")
    ax_arena.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)

    # camera
    ax_cam.set_xticks([])
    ax_cam.set_yticks([])
    cam = None
    if episode.images is not None:
        cam = ax_cam.imshow(episode.images[steps[0]], interpolation="nearest", animated=True)
    else:
        ax_cam.text(0.5, 0.5, "this episode has no camera images", ha="center", va="center",
                    transform=ax_cam.transAxes)
    cam_title = ax_cam.set_title("camera, step 0 (kidnapped)")  # the longest, for the layout
    cam_title.set_animated(True)

    # belief
    plot_arena(ax_bel, episode.setup, landmark_labels=False)
    kind = "not recorded" if belief is None else belief.kind
    update_belief = _belief_artists(ax_bel, belief, fig)
    bel_true, = ax_bel.plot([], [], "o", mfc="none", mec="lime", mew=1.5, ms=8, label="truth", zorder=8,
                            animated=True)
    bel_est, = ax_bel.plot([], [], "D", mfc="none", mec="cyan", mew=1.5, ms=8, label="estimate", zorder=8,
                           animated=True)  # hollow: the belief's cell under it stays visible
    ax_bel.set_xlim(*xlim)
    ax_bel.set_ylim(*ylim)
    ax_bel.set_title(f"belief ({kind})")
    ax_bel.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    if belief is None or belief.kind == "none":
        why = ("no belief recorded for this run" if belief is None
               else "this estimator has no belief read-out")
        ax_bel.text(0.5, 0.5, why, ha="center", va="center", transform=ax_bel.transAxes,
                    bbox=dict(fc="w", ec="0.5"))

    # error
    positive = err[err > 0]
    ax_err.plot(t, err, color=color, lw=1.0, label="position error")
    if positive.size and positive.max() / max(positive.min(), 1e-12) > 10:
        ax_err.set_yscale("log")
        ax_err.set_ylim(max(positive.min(), positive.max() * 1e-4) / 1.5, positive.max() * 1.5)
    for n_k, k in enumerate(kidnaps):
        ax_err.axvline(k, color=KIDNAP_COLOR, ls="--", lw=1, label="kidnap" if n_k == 0 else None)
    cursor = ax_err.axvline(steps[0], color="k", lw=1, animated=True)
    err_dot, = ax_err.plot([], [], "o", color=color, ms=5, animated=True)
    ax_err.set_xlim(0, max(n - 1, 1))
    ax_err.set_xlabel("step")
    ax_err.set_ylabel("position error (m)")
    ax_err.set_title("error over time")
    ax_err.grid(True, alpha=0.3)
    ax_err.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)

    def true_path(i: int) -> tuple[np.ndarray, np.ndarray]:
        p = np.insert(truth[: i + 1], np.flatnonzero(cut[: i + 1]), np.nan, axis=0)
        return p[:, 0], p[:, 1]

    def draw(i: int):
        true_line.set_data(*true_path(i))
        est_line.set_data(est[: i + 1, 0], est[: i + 1, 1])  # the estimate's own jumps are its own
        true_dot.set_data([truth[i, 0]], [truth[i, 1]])
        est_dot.set_data([est[i, 0]], [est[i, 1]])
        bel_true.set_data([truth[i, 0]], [truth[i, 1]])
        bel_est.set_data([est[i, 0]], [est[i, 1]])
        cursor.set_xdata([i, i])
        err_dot.set_data([i], [err[i]])
        changed = [true_line, est_line, true_dot, est_dot, bel_true, bel_est, cursor, err_dot, cam_title]
        for step, artists in marks:  # a kidnap is shown from its step on, never before
            for artist in artists:
                artist.set_visible(i >= step)
            changed += artists
        if cam is not None:
            cam.set_data(episode.images[i])
            changed.append(cam)
        cam_title.set_text(f"camera, step {i}" + (" (kidnapped)" if i in kidnaps else ""))
        changed += update_belief(i)
        changed.sort(key=lambda artist: artist.get_zorder())  # blitted in this order
        return changed

    draw(int(steps[0]))
    fig.draw_without_rendering()  # lay the figure out once (constrained layout), then keep it
    fig.set_layout_engine("none")
    anim = FuncAnimation(fig, draw, frames=[int(s) for s in steps], interval=1000.0 / fps,
                         blit=True, repeat=False)
    return RunAnimation(fig, draw, np.asarray(steps, dtype=int), anim)


def _note(ax, color: str):
    """An animated line of text in the panel's lower left corner."""
    return ax.text(0.02, 0.02, "", transform=ax.transAxes, fontsize=7, bbox=_NOTE, color=color,
                   zorder=9, animated=True)


def _belief_artists(ax, belief: RecordedBelief | None, fig):
    """Draw the belief's artists on ``ax``; return the per-step update (it returns the changed)."""
    if belief is None or belief.kind == "none":
        return lambda i: []
    a = belief.arrays
    if belief.kind == "grid":
        xe, ye = a["x_edges"], a["y_edges"]
        mass, outside = a["grid_mass"], a["grid_outside"]
        image = ax.imshow(np.ma.masked_all((len(ye) - 1, len(xe) - 1)), origin="lower",
                          extent=(xe[0], xe[-1], ye[0], ye[-1]), cmap="magma",
                          vmin=-_DECADES, vmax=0.0, interpolation="nearest", zorder=2, alpha=0.9,
                          animated=True)
        fig.colorbar(image, ax=ax, label="log10 p / p_max", shrink=0.8, location="left")
        note = _note(ax, KIDNAP_COLOR)

        def update(i: int):
            m = mass[i]
            peak = m.max()
            floor = np.full(m.shape, -_DECADES)
            shown = np.log10(np.maximum(m / peak, 10 ** -_DECADES)) if peak > 0 else floor
            image.set_data(np.ma.masked_less_equal(shown, -_DECADES))  # the arena shows through
            note.set_text(f"mass outside the grid: {outside[i]:.0%}" if outside[i] > 0.005 else "")
            return [image, note]
        return update
    if belief.kind == "particles":
        xy, w = a["particles_xy"], a["particles_w"]
        cloud = ax.scatter(np.zeros(0), np.zeros(0), s=10, c="tab:orange", alpha=0.5, lw=0,
                           zorder=7, label="particles", animated=True)
        total = int(a.get("n_particles", 0))
        note = _note(ax, "tab:orange")

        def update(i: int):
            keep = w[i] > 0
            p, wi = xy[i][keep].astype(float), w[i][keep].astype(float)
            cloud.set_offsets(p)
            cloud.set_sizes(np.clip(10.0 * wi * keep.sum(), 3.0, 60.0))
            spread = math.sqrt(max(0.0, float(wi @ np.sum((p - wi @ p) ** 2, axis=1))))
            note.set_text(f"{keep.sum()} drawn by weight from {total} particles; "
                          f"rms spread {spread:.2g} m")
            return [cloud, note]
        return update
    mean, cov = a["mean"], a["cov"]
    ellipse = Ellipse((0, 0), 0, 0, fill=True, fc=(0.12, 0.47, 0.71, 0.25), ec="tab:blue", lw=1.5,
                      zorder=4, label="95 % ellipse", animated=True)
    ax.add_patch(ellipse)
    centre, = ax.plot([], [], ".", color="tab:blue", zorder=5, animated=True)
    size = _note(ax, "tab:blue")

    def update(i: int):
        if not np.all(np.isfinite(mean[i])) or not np.all(np.isfinite(cov[i])):
            ellipse.set_visible(False)
            centre.set_data([], [])
            size.set_text("no covariance at this step")
            return [ellipse, centre, size]
        width, height, angle = _ellipse_geometry(cov[i].astype(float))
        ellipse.set_visible(True)
        ellipse.set_center(tuple(mean[i].astype(float)))
        ellipse.set_width(width)
        ellipse.set_height(height)
        ellipse.set_angle(angle)
        centre.set_data([mean[i, 0]], [mean[i, 1]])
        size.set_text(f"95 % ellipse: {width:.2g} m x {height:.2g} m")
        return [ellipse, centre, size]
    return update


def render_frames(run: RunAnimation) -> Iterator[np.ndarray]:
    """The frames of ``run`` as RGB arrays (height, width, 3), uint8.

    The static figure is drawn once; each frame restores it and draws the animated artists.
    """
    canvas = run.figure.canvas
    canvas.draw()  # everything but the animated artists
    background = canvas.copy_from_bbox(run.figure.bbox)
    for step in run.steps:
        canvas.restore_region(background)
        for artist in run.draw(int(step)):
            run.figure.draw_artist(artist)
        yield np.asarray(canvas.buffer_rgba())[:, :, :3].copy()


def save_animation(run: RunAnimation, path: str | os.PathLike, fps: int = 10) -> Path:
    """Write the animation to ``path`` (``.gif`` or ``.mp4``) atomically; return the path.

    A GIF is written by Pillow (each frame with its own 256-colour palette, looping); an MP4 by
    imageio's ffmpeg (H.264, yuv420p). Raises ``ValueError`` for another suffix or a bad ``fps``
    and :class:`MissingExtra` for an MP4 without ``imageio`` and ``imageio-ffmpeg``.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"--out {path}: unknown format {path.suffix or '(none)'!r}; use .gif or .mp4")
    if isinstance(fps, bool) or not isinstance(fps, (int, np.integer)) or not 1 <= fps <= 60:
        raise ValueError(f"--fps must be an integer in 1..60, got {fps!r}")
    if suffix == ".mp4":
        try:
            import imageio.v2 as imageio
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise MissingExtra("MP4 needs imageio and imageio-ffmpeg: pip install 'ratslam2[animate]' "
                               "(or write a .gif)") from None
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.tmp-", suffix=suffix)
    os.close(fd)
    try:
        if suffix == ".gif":
            from PIL import Image

            frames = [Image.fromarray(f).quantize(256, method=Image.Quantize.FASTOCTREE)
                      for f in render_frames(run)]
            frames[0].save(tmp, save_all=True, append_images=frames[1:], duration=round(1000 / fps),
                           loop=0)
        else:
            with imageio.get_writer(tmp, format="FFMPEG", fps=int(fps), codec="libx264",
                                    pixelformat="yuv420p", macro_block_size=16) as writer:
                for frame in render_frames(run):
                    writer.append_data(frame)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # as an ordinary file, not mkstemp's 0600
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
