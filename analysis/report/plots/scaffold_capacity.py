"""Figures 1-5 of the report (sections 3.1-3.2): the grid-hippocampal scaffold.

Each function draws on the axes it is given from a results table (a pandas DataFrame with the
columns written by :mod:`analysis.experiments.scaffold_recall` and ``scaffold_capacity``)
and returns the axes. Lines are means over runs, bands +- one standard deviation.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = [
    "plot_error_vs_nh",
    "plot_recovered_vs_nh",
    "plot_nh_needed",
    "plot_w_gh_comparison",
    "nh_needed_table",
]

_INIT_STYLE = {"sparse": "-", "mean": "--"}


def _band(ax, x, mean, std, label, color=None, linestyle="-", marker="o"):
    (line,) = ax.plot(x, mean, linestyle=linestyle, marker=marker, ms=3, label=label, color=color)
    ax.fill_between(x, mean - std, mean + std, color=line.get_color(), alpha=0.15, lw=0)
    return line


def _curves(ax, df, y, group, style_by=None):
    keys = sorted(df[group].unique())
    colors = {key: f"C{i % 10}" for i, key in enumerate(keys)}
    styles = sorted(df[style_by].unique()) if style_by else [None]
    for key in keys:
        for st in styles:
            sub = df[(df[group] == key) & ((df[style_by] == st) if style_by else True)]
            if sub.empty:
                continue
            agg = sub.groupby("n_h")[y].agg(["mean", "std"]).fillna(0.0).sort_index()
            label = f"{key}" + (f", {st}" if st is not None else "")
            _band(ax, agg.index.to_numpy(), agg["mean"].to_numpy(), agg["std"].to_numpy(), label,
                  color=colors[key], linestyle=_INIT_STYLE.get(st, "-") if style_by else "-")
    return ax


def plot_error_vs_nh(ax, df: pd.DataFrame, group: str = "n_patterns", style_by: str | None = "init",
                     title: str | None = None):
    """Mean absolute hippocampal error (g -> h -> g -> denoise -> h) against N_h (Figures 1, 2, 4).

    One colour per value of ``group``; one line style per value of ``style_by`` (the init: solid
    sparse, dashed mean). The y axis is symmetric-log so that exact zeros stay visible.
    """
    _curves(ax, df, "mean_abs_h_error", group, style_by)
    ax.set_yscale("symlog", linthresh=1e-4)
    ax.set_ylim(bottom=0)
    ax.set_xlabel("hippocampal cells $N_h$")
    ax.set_ylabel("mean |h - h'|")
    ax.set_title(title or "hippocampal error after one recall")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, title=group, title_fontsize=7)
    return ax


def plot_recovered_vs_nh(ax, df: pd.DataFrame, group: str = "modules", style_by: str | None = None,
                         column: str = "frac_recovered", title: str | None = None):
    """Fraction of patterns recovered against N_h (Figures 3 and 5).

    ``column`` is ``frac_recovered`` (module-wise winner-take-all gives back the pattern, i.e. it
    is a fixed point) or ``frac_recovered_l1`` (the report's ``||g - W_gh h||_1 < 0.02``).
    """
    _curves(ax, df, column, group, style_by)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("hippocampal cells $N_h$")
    ax.set_ylabel("fraction of patterns recovered" + (" (L1)" if column.endswith("l1") else " (WTA)"))
    ax.set_title(title or "patterns recovered")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, title=group, title_fontsize=7)
    return ax


def plot_nh_needed(ax, needed: pd.DataFrame, x: str, label_col: str = "modules", hue: str = "sweep",
                   title: str | None = None, xlabel: str | None = None, annotate: bool = True,
                   column: str = "nh_needed", linestyle: str = "-"):
    """N_h needed for full recovery against ``x`` (number of modules or patterns), Figure 5.

    ``needed`` has one row per (configuration, run) with columns ``x``, ``nh_needed``, ``hue`` and
    ``label_col``; points are runs, lines join the means (``annotate``: label each mean with
    ``label_col``). ``column`` is the N_h column (``nh_needed``, or ``nh_needed_99`` for 99 % of
    the patterns).
    """
    for i, (key, sub) in enumerate(needed.groupby(hue, sort=True)):
        color = f"C{i}"
        agg = sub.groupby(x)[column].agg(["mean", "std"]).fillna(0.0).sort_index()
        ax.errorbar(agg.index, agg["mean"], yerr=agg["std"], color=color, marker="o", capsize=3,
                    label=str(key), linestyle=linestyle)
        ax.scatter(sub[x], sub[column], color=color, s=8, alpha=0.4)
        for xv, lab in (sub.groupby(x)[label_col].first().items() if annotate else ()):
            ax.annotate(lab, (xv, agg.loc[xv, "mean"]), fontsize=6, xytext=(3, 4),
                        textcoords="offset points", color=color)
    ax.set_xlabel(xlabel or x)
    ax.set_ylabel("$N_h$ for all patterns fixed points" if column == "nh_needed"
                  else "$N_h$ needed (" + column.removeprefix("nh_needed").strip("_") + " %)")
    ax.set_title(title or "hippocampal cells needed")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return ax


def plot_w_gh_comparison(ax, df: pd.DataFrame, column: str = "frac_recovered", title: str | None = None):
    """Pseudoinverse against Hebbian W_gh: ``column`` against N_h, one line per (w_gh, init)."""
    for i, ((w, init), sub) in enumerate(df.groupby(["w_gh", "init"], sort=True)):
        agg = sub.groupby("n_h")[column].agg(["mean", "std"]).fillna(0.0).sort_index()
        _band(ax, agg.index.to_numpy(), agg["mean"].to_numpy(), agg["std"].to_numpy(),
              f"{w}, {init}", color=f"C{0 if w == 'pinv' else 1}",
              linestyle=_INIT_STYLE.get(init, "-"))
    ax.set_xlabel("hippocampal cells $N_h$")
    ax.set_ylabel(column.replace("_", " "))
    ax.set_title(title or "W_gh: pseudoinverse vs Hebbian")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return ax


def nh_needed_table(df: pd.DataFrame, level: float = 1.0) -> pd.DataFrame:
    """Per (variant if present, modules, init, w_gh, run): the smallest N_h from which ``frac_recovered >= level``
    holds at every larger N_h tried (NaN if never)."""
    rows = []
    keys = (["variant"] if "variant" in df.columns else []) + ["modules", "init", "w_gh", "run"]
    for key, sub in df.groupby(keys, sort=False):
        sub = sub.sort_values("n_h")
        ok = (sub["frac_recovered"].to_numpy() >= level - 1e-12)
        # from the largest N_h down: the start of the final run of successes
        nh = np.nan
        if ok.size and ok[-1]:
            j = ok.size - 1
            while j > 0 and ok[j - 1]:
                j -= 1
            nh = float(sub["n_h"].to_numpy()[j])
        first = sub.iloc[0]
        rows.append(dict(zip(keys, key), nh_needed=nh, n_modules=int(first["n_modules"]),
                         n_patterns=int(first["n_patterns_total"]), dims=int(first["dims"]),
                         sweep=first.get("sweep", "")))
    return pd.DataFrame(rows)
