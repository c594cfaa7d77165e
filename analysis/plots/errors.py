"""Error over time, one line per estimator with a band of one standard deviation over seeds.

:func:`error_curves` gathers the per-step errors of every run of one scenario from a results
folder (the heading error wrapped to (-180°, 180°] first, so its absolute value lies in
[0°, 180°]); :func:`plot_axis_error` draws them on an axes it is given: the mean over seeds, a
band of one sample standard deviation kept inside the error's range, the kidnaps as vertical
lines, the legend beside the axes, and a logarithmic value axis when the curves span more than a
decade (:func:`spans_decades`). Line styles cycle with the colours, so two estimators with the
same errors stay told apart (earlier lines are also drawn wider).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping, Sequence

import numpy as np
from matplotlib.ticker import NullFormatter

__all__ = ["AXES", "LINESTYLES", "error_curves", "kidnap_steps", "plot_axis_error", "spans_decades"]

#: axis name -> (trajectory.csv column, unit, factor from the stored unit to the shown one)
AXES: dict[str, tuple[str, str, float]] = {
    "x": ("err_x", "m", 1.0),
    "y": ("err_y", "m", 1.0),
    "theta": ("err_theta", "°", 180.0 / math.pi),
    "position": ("", "m", 1.0),  # Euclidean: hypot(err_x, err_y)
}

#: Line styles, cycled with the estimator's index, so equal curves of two estimators both show.
LINESTYLES: tuple[str, ...] = ("-", "--", "-.", ":")

#: Upper end of each absolute error's range in the unit shown (None: unbounded).
_LIMIT = {"x": None, "y": None, "theta": 180.0, "position": None}


def _wrap(radians: np.ndarray) -> np.ndarray:
    """Angles wrapped to (-pi, pi]."""
    return -np.remainder(-radians + np.pi, 2 * np.pi) + np.pi


def spans_decades(curves: Mapping[str, tuple[np.ndarray, np.ndarray]], decades: float = 1.0) -> bool:
    """Whether the positive finite per-step means of ``curves`` span more than ``decades``.

    The span is the ratio of the 99th to the 5th percentile of the means (a few zero-error first
    steps and single spikes do not decide it).
    """
    means = [np.nanmean(np.atleast_2d(np.asarray(e, dtype=float)), axis=0) for _, e in curves.values()]
    values = np.concatenate(means) if means else np.empty(0)
    values = values[np.isfinite(values) & (values > 0)]
    if values.size < 2:
        return False
    low, high = np.percentile(values, [5, 99])
    return bool(low > 0 and np.log10(high / low) > decades)


def _runs_of(results_dir, scenario: str, estimators: Sequence[str] | None):
    from analysis.results import load_runs

    runs = load_runs(results_dir)
    runs = runs[runs["scenario"] == scenario]
    if runs.empty:
        raise ValueError(f"{results_dir}: no runs of scenario {scenario!r}")
    if estimators is not None:
        runs = runs[runs["estimator"].isin(list(estimators))]
    return runs


def error_curves(
    results_dir: str | os.PathLike,
    scenario: str,
    axis: str = "y",
    *,
    absolute: bool = True,
    estimators: Sequence[str] | None = None,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per-step errors of every run of ``scenario``, by estimator label.

    Parameters
    ----------
    axis : {"x", "y", "theta", "position"}
        Which error: a signed component (``err_x``, ``err_y`` in m, ``err_theta`` wrapped to
        (-180°, 180°] and shown in degrees) or the Euclidean position error.
    absolute : bool
        Take the absolute value of a component (as the report's figures do).

    Returns
    -------
    dict
        label -> ``(steps (n,), errors (n_seeds, n))``, seeds in increasing order; runs of
        different length are cut to the shortest.
    """
    from analysis.results import load_trajectory

    if axis not in AXES:
        raise ValueError(f"axis must be one of {', '.join(AXES)}, got {axis!r}")
    column, _, factor = AXES[axis]
    runs = _runs_of(results_dir, scenario, estimators)
    curves: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for label, group in runs.groupby("estimator", sort=False):
        rows = []
        steps = None
        for run_id in group.sort_values("seed")["run_id"]:
            traj = load_trajectory(results_dir, run_id)
            if axis == "position":
                values = np.hypot(traj["err_x"].to_numpy(float), traj["err_y"].to_numpy(float))
            else:
                values = traj[column].to_numpy(float)
                values = (_wrap(values) if axis == "theta" else values) * factor
                if absolute:
                    values = np.abs(values)
            rows.append(values)
            s = traj["step"].to_numpy()
            steps = s if steps is None or len(s) < len(steps) else steps
        n = min(len(r) for r in rows)
        curves[str(label)] = (np.asarray(steps[:n]), np.vstack([r[:n] for r in rows]))
    return curves


def kidnap_steps(results_dir: str | os.PathLike, scenario: str) -> list[int]:
    """The steps at which the scenario's kidnappings happen (from the runs' records), sorted."""
    from analysis.results import load_run

    runs = _runs_of(results_dir, scenario, None)
    found: set[int] = set()
    for run_id in runs["run_id"]:
        for event in load_run(results_dir, run_id).get("kidnap_events", []):
            found.add(int(event["step"]))
    return sorted(found)


def plot_axis_error(
    ax,
    curves: Mapping[str, tuple[np.ndarray, np.ndarray]],
    *,
    axis: str = "y",
    kidnaps: Iterable[int] = (),
    absolute: bool = True,
    band: bool = True,
    title: str | None = None,
    colors: Mapping[str, str] | None = None,
    legend: bool = True,
    yscale: str = "auto",
):
    """Draw the mean error per step of each estimator, with a ±1 standard deviation band.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    curves : Mapping
        label -> ``(steps (n,), errors (n_seeds, n))`` as from :func:`error_curves`; empty
        draws only the axes and a note saying there is nothing to show.
    axis : str
        Names the y label and its unit (see :data:`AXES`).
    kidnaps : iterable of int
        Steps of kidnapping events, drawn as dashed vertical lines.
    absolute : bool
        The errors are absolute: the band is kept inside [0, the error's upper limit] (180° for
        the heading).
    band : bool
        Shade mean ± sample standard deviation (ddof=1) where there are two seeds or more.
    colors : Mapping, optional
        label -> matplotlib colour, to keep an estimator's colour the same across figures.
    legend : bool
        Draw the legend, beside the axes (off for the lower panels of a stacked figure).
    yscale : {"auto", "linear", "log"}
        ``auto``: logarithmic when the absolute curves span more than a decade
        (:func:`spans_decades`); on a log axis values are floored at the smallest positive mean.

    Returns
    -------
    matplotlib.axes.Axes
    """
    if axis not in AXES:
        raise ValueError(f"axis must be one of {', '.join(AXES)}, got {axis!r}")
    if yscale not in ("auto", "linear", "log"):
        raise ValueError(f"yscale must be auto, linear or log, got {yscale!r}")
    nonneg = absolute or axis == "position"
    log = nonneg and (yscale == "log" or (yscale == "auto" and spans_decades(curves)))
    floor = 0.0
    if log:
        means = [np.nanmean(np.atleast_2d(np.asarray(e, dtype=float)), axis=0) for _, e in curves.values()]
        positive = np.concatenate(means) if means else np.empty(0)
        positive = positive[np.isfinite(positive) & (positive > 0)]
        floor = float(positive.min()) if positive.size else 1e-6
    upper = _LIMIT[axis] if nonneg else None
    for i, (label, (steps, errors)) in enumerate(curves.items()):
        errors = np.atleast_2d(np.asarray(errors, dtype=float))
        steps = np.asarray(steps)
        if errors.shape[1] != len(steps):
            raise ValueError(
                f"curves[{label!r}]: errors have {errors.shape[1]} steps, steps has {len(steps)}"
            )
        if errors.size == 0:
            continue
        color = (colors or {}).get(label, f"C{i % 10}")
        mean = np.nanmean(errors, axis=0)
        n = errors.shape[0]
        style = LINESTYLES[i % len(LINESTYLES)]
        # earlier lines wider, so a later line lying on one leaves its edges in view
        ax.plot(steps, np.maximum(mean, floor) if log else mean, color=color, ls=style,
                lw=max(1.0, 2.6 - 0.3 * i), label=f"{label} (n={n})")
        if band and n > 1:
            std = np.nanstd(errors, axis=0, ddof=1)
            low, high = mean - std, mean + std
            if nonneg:
                low = np.maximum(low, floor)  # an absolute error is never negative
            if upper is not None:
                high = np.minimum(high, upper)
            ax.fill_between(steps, low, high, color=color, alpha=0.15, lw=0)
    for j, step in enumerate(sorted(set(int(k) for k in kidnaps))):
        ax.axvline(step, color="crimson", ls="--", lw=1, label="kidnap" if j == 0 else None)
    _, unit, _ = AXES[axis]
    name = {"theta": "θ", "position": "position"}.get(axis, axis)
    ax.set_xlabel("step")
    ax.set_ylabel(
        f"{'|' + name + '| error' if absolute and axis != 'position' else name + ' error'} ({unit})"
        + (", log" if log else "")
    )
    if log:
        ax.set_yscale("log")
        ax.yaxis.set_minor_formatter(NullFormatter())  # labels on decades only: no overlaps
    elif nonneg:
        ax.set_ylim(bottom=0.0)
    if upper is not None and not log:
        top = ax.get_ylim()[1]
        ax.set_ylim(0.0, min(top, upper * 1.02))
    if not curves:
        ax.text(0.5, 0.5, "no runs", transform=ax.transAxes, ha="center", va="center", color="0.4")
    if title is not None:
        ax.set_title(title)
    ax.grid(True, alpha=0.3, which="both" if log else "major")
    if legend and ax.get_legend_handles_labels()[0]:
        # beside the axes: inside, it covers the curves of whichever steps it lands on
        ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    return ax
