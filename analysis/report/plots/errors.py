"""Error over time, one line per estimator with a band of one standard deviation over seeds.

:func:`error_curves` gathers the per-step errors of every run of one scenario from a results
folder (the heading error wrapped to (-180°, 180°] first, so its absolute value lies in
[0°, 180°]); :func:`plot_axis_error` draws them on an axes it is given: the mean over seeds, a
band of one sample standard deviation kept inside the error's range, the kidnaps as wide
translucent bands, the legend beside the axes, and a logarithmic value axis when the curves span
more than a decade (:func:`spans_decades`), floored at the decade below the curves' 5th
percentile and at most four decades below their top (:func:`log_floor`), so an estimator whose
error is zero to rounding does not stretch the axis. Each estimator has its colour and line style of :mod:`analysis.report.plots.styles` (earlier
lines are also drawn wider, so equal curves both show). Runs longer than :data:`MAX_POINTS`
steps are drawn as means over bins of consecutive steps (:func:`bin_steps`).
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Iterable, Mapping, Sequence

import numpy as np
from matplotlib.ticker import NullFormatter

from analysis.report.plots.styles import KIDNAP_COLOR, LINESTYLES, estimator_style

__all__ = ["AXES", "LINESTYLES", "MAX_DECADES", "MAX_POINTS", "bin_steps", "error_curves", "kidnap_steps",
           "log_floor", "plot_axis_error", "spans_decades"]

#: axis name -> (trajectory.csv column, unit, factor from the stored unit to the shown one)
AXES: dict[str, tuple[str, str, float]] = {
    "x": ("err_x", "m", 1.0),
    "y": ("err_y", "m", 1.0),
    "theta": ("err_theta", "°", 180.0 / math.pi),
    "position": ("", "m", 1.0),  # Euclidean: hypot(err_x, err_y)
}

#: Longest curve drawn step by step; longer ones are averaged over bins of consecutive steps.
MAX_POINTS = 400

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


#: Most decades a logarithmic error axis spans below the curves' 99th percentile.
MAX_DECADES = 4


def log_floor(curves: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> float:
    """The lower end of a logarithmic error axis: the decade at or below the 5th percentile of
    the positive finite per-step means of ``curves``, but at most :data:`MAX_DECADES` decades
    below their 99th percentile (an estimator whose error is zero to rounding, 1e-12, does not
    squash the others); 1e-6 when there are none."""
    means = [np.nanmean(np.atleast_2d(np.asarray(e, dtype=float)), axis=0) for _, e in curves.values()]
    values = np.concatenate(means) if means else np.empty(0)
    values = values[np.isfinite(values) & (values > 0)]
    if not values.size:
        return 1e-6
    low, high = np.log10(np.percentile(values, [5, 99]))
    return float(10.0 ** max(np.floor(low), np.floor(high) - MAX_DECADES))


def bin_steps(steps: np.ndarray, errors: np.ndarray, max_points: int = MAX_POINTS):
    """Average ``errors (n_seeds, n)`` over bins of ``ceil(n / max_points)`` consecutive steps.

    Returns ``(steps, errors)`` unchanged when ``n <= max_points``; else each bin's first step
    and each seed's mean over the bin (NaN ignored), shapes ``(m,)`` and ``(n_seeds, m)``.
    """
    steps = np.asarray(steps)
    errors = np.atleast_2d(np.asarray(errors, dtype=float))
    n = len(steps)
    if n <= max_points:
        return steps, errors
    width = -(-n // max_points)
    starts = np.arange(0, n, width)
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a bin of NaN only stays NaN
        binned = np.stack([np.nanmean(errors[:, i:i + width], axis=1) for i in starts], axis=1)
    return steps[starts], binned


def _runs_of(results_dir, scenario: str, estimators: Sequence[str] | None):
    from analysis.run.results import load_runs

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
    from analysis.run.results import load_trajectory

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
    from analysis.run.results import load_run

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
        Steps of kidnapping events, drawn as wide translucent vertical bands.
    absolute : bool
        The errors are absolute: the band is kept inside [0, the error's upper limit] (180° for
        the heading).
    band : bool
        Shade mean ± sample standard deviation (ddof=1) where there are two seeds or more.
    colors : Mapping, optional
        label -> matplotlib colour, overriding :func:`analysis.report.plots.styles.estimator_style`
        (whose line style is kept).
    legend : bool
        Draw the legend, beside the axes (off for the lower panels of a stacked figure).
    yscale : {"auto", "linear", "log"}
        ``auto``: logarithmic when the absolute curves span more than a decade
        (:func:`spans_decades`); on a log axis the axis starts at :func:`log_floor` and values
        below it are drawn on it.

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
    floor = log_floor(curves) if log else 0.0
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
        steps, errors = bin_steps(steps, errors)
        style = estimator_style(label)
        color = (colors or {}).get(label, style.color)
        mean = np.nanmean(errors, axis=0)
        n = errors.shape[0]
        # earlier lines wider, so a later line lying on one leaves its edges in view
        ax.plot(steps, np.maximum(mean, floor) if log else mean, color=color, ls=style.linestyle,
                lw=max(1.0, 2.6 - 0.3 * i), label=f"{label} (n={n})")
        if band and n > 1:
            std = np.nanstd(errors, axis=0, ddof=1)
            low, high = mean - std, mean + std
            if nonneg:
                low = np.maximum(low, floor)  # an absolute error is never negative
            if upper is not None:
                high = np.minimum(high, upper)
            ax.fill_between(steps, low, high, color=color, alpha=0.12, lw=0)
    for j, step in enumerate(sorted(set(int(k) for k in kidnaps))):
        # a wide translucent band: drawn unlike any estimator's line
        ax.axvline(step, color=KIDNAP_COLOR, lw=6, alpha=0.25, zorder=0,
                   label="kidnap" if j == 0 else None)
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
        ax.set_ylim(bottom=floor)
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
