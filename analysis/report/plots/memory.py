"""Memory curves (report figures 6-12): an error against the number of stored images, one line per
learner with a band of one standard deviation over runs, and the mean-image baseline dashed."""

from __future__ import annotations

__all__ = ["plot_memory_curves"]


def plot_memory_curves(ax, df, metric: str, baseline: str | None = None, n_h: int | None = None,
                       learners=None, logy: bool = False, logx: bool = True, ylim=None, xlim=None,
                       baseline_label: str = "mean image (baseline)"):
    """Draw ``metric`` against ``n_stored`` for each learner of ``df`` (the experiments' CSV).

    Parameters
    ----------
    ax : matplotlib Axes
    df : pandas.DataFrame
        Columns ``learner``, ``run``, ``n_stored``, ``metric`` (and ``baseline``).
    metric, baseline : str
        Column to plot, and the mean-image baseline column (drawn once, dashed black).
    n_h : int, optional
        Number of hippocampal cells, marked by a dotted vertical line.
    learners : sequence of str, optional
        Which learners, in which order (default: as they appear).
    baseline_label : str
        Legend entry of the baseline.

    Returns
    -------
    ax
    """
    names = list(learners) if learners is not None else list(dict.fromkeys(df["learner"]))
    for name in names:
        g = df[df["learner"] == name].groupby("n_stored")[metric]
        mean, sd = g.mean(), g.std(ddof=1).fillna(0.0)
        x = mean.index.to_numpy(float)
        line, = ax.plot(x, mean.to_numpy(), label=name, lw=1.5)
        lo = mean - sd
        if logy:
            lo = lo.clip(lower=mean * 1e-3)
        ax.fill_between(x, lo.to_numpy(), (mean + sd).to_numpy(), color=line.get_color(), alpha=0.2,
                        lw=0)
    if baseline is not None:
        b = df.groupby("n_stored")[baseline].mean()
        ax.plot(b.index.to_numpy(float), b.to_numpy(), "k--", lw=1.2, label=baseline_label)
    if n_h is not None:
        ax.axvline(n_h, color="grey", ls=":", lw=1.0, label=f"N_h = {n_h}")
    if logx:
        ax.set_xscale("log")
    if logy:
        ax.set_yscale("log")
    if ylim is not None:
        ax.set_ylim(*ylim)
    if xlim is not None:
        ax.set_xlim(*xlim)
    ax.set_xlabel("images stored")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return ax
