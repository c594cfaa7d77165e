"""Top-down views of a scenario: walls, landmark pillars, clutter, trajectories, kidnap events.

Every function draws on the ``ax`` it is given and returns it. Coordinates are the arena's
(``[0, width] x [0, height]`` metres, see :mod:`scenarios.spec`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.patches import Circle, Rectangle

from analysis.report.plots.styles import KIDNAP_COLOR
from ratslam2.core.setup import SensorSetup
from scenarios.episode import Episode
from scenarios.spec import ScenarioSpec
from scenarios.spec_io import parse_spec
from scenarios.world import WALL_THICKNESS, panel_colors

__all__ = ["plot_arena", "plot_trajectory", "plot_kidnaps", "kidnap_artists", "plot_episode"]


def _as_spec(arena) -> ScenarioSpec | None:
    if isinstance(arena, ScenarioSpec):
        return arena
    if isinstance(arena, Episode):  # a log's episode (a bag, a Plaza log) has no scenario spec
        return None if arena.from_log else parse_spec(arena.spec)
    if isinstance(arena, Mapping):
        return parse_spec(arena)
    return None


def plot_arena(ax, arena: ScenarioSpec | SensorSetup | Episode | Mapping,
               clutter: np.ndarray | None = None, landmark_labels: bool = True):
    """Draw the arena's walls (in their panel colours), landmark pillars and clutter boxes.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    arena : ScenarioSpec, SensorSetup, Episode or spec mapping
        A spec (or an episode's) gives wall colours, pillar colours and sizes; a
        :class:`~ratslam2.core.setup.SensorSetup` (or the setup of an episode imported from a
        log) gives only the bounds and the landmark map.
    clutter : numpy.ndarray, shape (c, 3), optional
        ``x, y, side`` of clutter boxes (:func:`scenarios.world.place_clutter`).
    """
    spec = _as_spec(arena)
    t = WALL_THICKNESS
    ox = oy = 0.0  # the arena's lower-left corner
    if spec is not None:
        w, h = spec.world.width, spec.world.height
        walls = [((-t, -t), (w + 2 * t, t), 0), ((w, -t), (t, h + 2 * t), 1),
                 ((-t, h), (w + 2 * t, t), 2), ((-t, -t), (t, h + 2 * t), 3)]
        for (x0, y0), (dx, dy), k in walls:
            colors = panel_colors(spec.world.wall_colors[k], spec.world.wall_panels)
            n = len(colors)
            for i, c in enumerate(colors):
                # panels run south: west->east, east: south->north, north: east->west, west: north->south
                j = i if k in (0, 1) else n - 1 - i
                if dx > dy:
                    ax.add_patch(Rectangle((x0 + j * dx / n, y0), dx / n, dy, color=c, lw=0))
                else:
                    ax.add_patch(Rectangle((x0, y0 + j * dy / n), dx, dy / n, color=c, lw=0))
        landmarks = [(lm.id, lm.x, lm.y, lm.radius, lm.color) for lm in spec.world.landmarks]
    else:
        setup = arena.setup if isinstance(arena, Episode) else arena
        ox, oy, x1, y1 = setup.bounds
        w, h = x1 - ox, y1 - oy
        ax.add_patch(Rectangle((ox, oy), w, h, fill=False, ec="0.3", lw=2))
        landmarks = [(i, x, y, 0.15, (0.3, 0.3, 0.3)) for i, (x, y) in setup.landmark_map.items()]
        landmarks += [(i, x, y, 0.6, (0.8, 0.4, 0.1)) for i, (x, y) in setup.beacon_map.items()]
    for lid, x, y, r, color in landmarks:
        ax.add_patch(Circle((x, y), r, color=color, ec="k", lw=0.6, zorder=3))
        if landmark_labels:
            ax.annotate(str(lid), (x, y), xytext=(4, 4), textcoords="offset points", fontsize=7, zorder=4)
    if clutter is not None:
        for x, y, side in np.asarray(clutter).reshape(-1, 3):
            ax.add_patch(Rectangle((x - side / 2, y - side / 2), side, side, color="0.45", zorder=2))
    ax.set_xlim(ox - t - 0.2, ox + w + t + 0.2)
    ax.set_ylim(oy - t - 0.2, oy + h + t + 0.2)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return ax


def plot_trajectory(ax, xy: np.ndarray, label: str | None = None, breaks: Sequence[int] = (),
                    **style):
    """Draw a path, shape ``(n, 2)`` or ``(n, 3)`` (x, y[, theta]), as one line.

    ``breaks`` lists indices ``k`` where the line is cut between ``k - 1`` and ``k`` (a kidnap's
    jump is not a path). Extra keyword arguments go to ``ax.plot``.
    """
    xy = np.asarray(xy, dtype=float)[:, :2]
    cut = sorted(k for k in set(breaks) if 0 < k < len(xy))
    if cut:
        pieces = np.split(xy, cut)
        nan = np.full((1, 2), np.nan)
        xy = np.concatenate([p for piece in pieces for p in (piece, nan)][:-1])
    style.setdefault("lw", 1.2)
    ax.plot(xy[:, 0], xy[:, 1], label=label, **style)
    return ax


def plot_kidnaps(ax, episode: Episode, label: str | None = "kidnap"):
    """Mark each kidnap: a dashed arrow from the pose before the jump to the pose after it."""
    kidnap_artists(ax, episode, label)
    return ax


def kidnap_artists(ax, episode: Episode, label: str | None = "kidnap") -> list[tuple[int, list]]:
    """Draw each kidnap's marks (arrow, cross, step label) on ``ax``; return ``(step, artists)``
    per kidnap, in the episode's order (an animation shows them from their step on)."""
    out = []
    for n, k in enumerate(episode.kidnaps):
        before = episode.truth[k.step - 1, :2] if k.step > 0 else episode.initial_pose.as_array()[:2]
        arrow = ax.annotate("", xy=(k.pose.x, k.pose.y), xytext=tuple(before),
                            arrowprops=dict(arrowstyle="->", ls="--", color=KIDNAP_COLOR, lw=1.2),
                            zorder=5)
        cross, = ax.plot([k.pose.x], [k.pose.y], marker="X", color=KIDNAP_COLOR, ms=8, ls="none",
                         label=label if n == 0 else None, zorder=5)
        text = ax.annotate(f"step {k.step}", (k.pose.x, k.pose.y), xytext=(5, -10),
                           textcoords="offset points", fontsize=7, color=KIDNAP_COLOR)
        out.append((int(k.step), [arrow, cross, text]))
    return out


def plot_episode(ax, episode: Episode, clutter: np.ndarray | None = None):
    """Arena, true path (cut at kidnaps), start pose and kidnap events of a recorded episode."""
    plot_arena(ax, episode, clutter=clutter)
    plot_trajectory(ax, episode.truth, label="true path", breaks=[k.step for k in episode.kidnaps],
                    color="k")
    p0 = episode.initial_pose
    ax.plot([p0.x], [p0.y], marker="o", color="tab:green", ms=7, ls="none", label="start", zorder=5)
    ax.annotate("", xy=(p0.x + 0.6 * np.cos(p0.theta), p0.y + 0.6 * np.sin(p0.theta)),
                xytext=(p0.x, p0.y), arrowprops=dict(arrowstyle="->", color="tab:green", lw=1.5))
    plot_kidnaps(ax, episode)
    ax.set_title(f"{episode.scenario} (seed {episode.seed}, {len(episode)} steps)")
    ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    return ax
