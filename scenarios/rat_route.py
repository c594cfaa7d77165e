"""Rat-like routes: a RatInABox agent's foraging path, turned into waypoints the robot drives.

RatInABox (George et al. 2024, eLife 13:e85274) moves its agent by Ornstein-Uhlenbeck processes
on speed and turning rate fitted to rats foraging in a 1 m box (Sargolini et al. 2006), with
wall repulsion and a tendency to follow walls (thigmotaxis). :func:`rat_waypoints` runs that
agent, with the library's default motion parameters, in the family arena shrunk by ``scale``
(a 10 m room is a rat's 1 m box at the default 10), inside the route's margin and outside a
12-sided wall around every pillar (``clearance`` m from its surface), and scales its path back up;
the path is then cut into waypoints ``spacing`` m apart along it. The route is drawn once, when
the world is drawn (:mod:`scenarios.family_draw`), so a written spec is an ordinary
``waypoints`` segment and recording needs no RatInABox.

Determinism: RatInABox draws from numpy's global generator. The global state is saved, seeded
from the world's generator (one draw), and restored afterwards, even on an error, so the route
is a function of the world's draw alone and no caller's global random state changes.
"""

from __future__ import annotations

import contextlib
import io
import math
import warnings

import numpy as np

__all__ = ["rat_waypoints", "RAT_DT", "RAT_SPEED", "PILLAR_SIDES"]

RAT_DT = 0.05  # s, RatInABox's own default time step (its processes are integrated by Euler)
PILLAR_SIDES = 12  # sides of the wall kept around each pillar
RAT_SPEED = 0.08  # m/s, RatInABox's default mean speed (in the rat's box)
PATIENCE = 5.0  # updates allowed, as a multiple of those the length takes at that speed


def _pillar_walls(x: float, y: float, reach: float) -> list[np.ndarray]:
    """Walls of a regular polygon circumscribing the circle of radius ``reach`` about (x, y)."""
    r = reach / math.cos(math.pi / PILLAR_SIDES)
    pts = [(x + r * math.cos(2 * math.pi * k / PILLAR_SIDES),
            y + r * math.sin(2 * math.pi * k / PILLAR_SIDES)) for k in range(PILLAR_SIDES + 1)]
    return [np.array([a, b]) for a, b in zip(pts[:-1], pts[1:])]


def rat_waypoints(lo: tuple[float, float], hi: tuple[float, float], obstacles: np.ndarray,
                  clearance: float, start: tuple[float, float], length: float, spacing: float,
                  scale: float, rng: np.random.Generator) -> list[tuple[float, float]]:
    """Waypoints (m, rounded to mm) of a RatInABox foraging path of about ``length`` m.

    Parameters
    ----------
    lo, hi : tuple of float
        The corners (m) of the rectangle the path stays in.
    obstacles : numpy.ndarray, shape (k, 3)
        Pillars ``x, y, radius`` (m); the path keeps ``clearance`` m from their surfaces.
    start : tuple of float
        Where the path starts (m); must be inside ``lo, hi`` and clear of the pillars.
    length : float
        The path's length (m) to reach.
    spacing : float
        Metres along the path between waypoints.
    scale : float
        The arena is shrunk by this factor for the rat (see the module docstring).
    rng : numpy.random.Generator
        The world's draw; one integer is drawn from it to seed RatInABox.
    """
    seed = int(rng.integers(2**32))
    state = np.random.get_state()
    try:
        np.random.seed(seed)
        path = _run_agent(lo, hi, obstacles, clearance, start, length, scale)
    finally:
        np.random.set_state(state)
    return _resample(path, spacing)


def _run_agent(lo, hi, obstacles, clearance, start, length, scale) -> np.ndarray:
    with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
        warnings.simplefilter("ignore")
        from ratinabox.Agent import Agent
        from ratinabox.Environment import Environment

        s = 1.0 / scale
        (x0, y0), (x1, y1) = lo, hi
        env = Environment(params={"boundary": [[x0 * s, y0 * s], [x1 * s, y0 * s],
                                               [x1 * s, y1 * s], [x0 * s, y1 * s]]})
        for x, y, radius in np.asarray(obstacles, dtype=float).reshape(-1, 3):
            for wall in _pillar_walls(x * s, y * s, (radius + clearance) * s):
                env.add_wall(wall)
        agent = Agent(env, params={"dt": RAT_DT, "save_history": False})
        agent.pos = np.array(start, dtype=float) * s
        points, travelled = [np.array(start, dtype=float)], 0.0
        for _ in range(int(PATIENCE * length / scale / RAT_SPEED / RAT_DT) + 100):
            agent.update()
            p = np.asarray(agent.pos, dtype=float) * scale
            travelled += float(np.linalg.norm(p - points[-1]))
            points.append(p)
            if travelled >= length:
                return np.asarray(points)
    raise ValueError(f"route: the rat covered {travelled:.1f} m of {length:.1f} m in the time "
                     "allowed")


def _resample(path: np.ndarray, spacing: float) -> list[tuple[float, float]]:
    """Points every ``spacing`` m of arc length along ``path`` (its start left out, its end in)."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    at = np.arange(spacing, arc[-1], spacing)
    if len(at) == 0 or arc[-1] - at[-1] > spacing / 2:
        at = np.append(at, arc[-1])
    xs, ys = np.interp(at, arc, path[:, 0]), np.interp(at, arc, path[:, 1])
    return [(float(round(x, 3)), float(round(y, 3))) for x, y in zip(xs, ys)]
