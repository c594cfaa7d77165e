"""One colour and one line style per estimator, the same in every figure, report and animation.

:func:`estimator_style` gives an estimator label its :class:`Style`. The built-in labels (every
built-in name and preset, as ``ratslam2 compare`` labels them: ``ekf``, ``ekf:map``…) have fixed
styles in :data:`BUILTIN_STYLES`: one hue per estimator family (dead reckoning black; EKF
blues, MCL oranges, factor graphs greens, the visual pose graph teal, RatSLAM browns,
RatSLAM 2.0 purples, the range-only estimators their own hues), its presets told apart by shade
and line style. Any other label (a TOML ``label``, a user's class) gets a style derived from the
SHA-256 of the label, so it does not depend on which other estimators a figure shows or on the
order they were given. Kidnaps are drawn in :data:`KIDNAP_COLOR`, which no estimator uses.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from dataclasses import dataclass

__all__ = [
    "BUILTIN_STYLES",
    "DERIVED_COLORS",
    "KIDNAP_COLOR",
    "LINESTYLES",
    "Style",
    "estimator_colors",
    "estimator_style",
    "estimator_styles",
]


@dataclass(frozen=True)
class Style:
    """How one estimator is drawn: a matplotlib colour (hex) and line style."""

    color: str
    linestyle: str


#: The line styles estimators are drawn with (solid, dashed, dash-dot, dotted).
LINESTYLES: tuple[str, ...] = ("-", "--", "-.", ":")

#: Kidnap markers and lines (a colour no estimator is drawn in).
KIDNAP_COLOR = "#dc143c"

_S = Style
#: Fixed styles of the built-in labels.
BUILTIN_STYLES: dict[str, Style] = {
    "odometry": _S("#000000", "-"),
    "odometry:no-covariance": _S("#000000", "--"),
    "ekf": _S("#08519c", "-"),
    "ekf:map": _S("#08519c", "--"),
    "ekf:nominal": _S("#08519c", ":"),
    "ekf:nn": _S("#4292c6", "-"),
    "ekf:map-nn": _S("#4292c6", "--"),
    "ekf:jcbb": _S("#4292c6", "-."),
    "ekf:map-jcbb": _S("#4292c6", ":"),
    "mcl": _S("#d95f02", "-"),
    "mcl:augmented": _S("#d95f02", "--"),
    "mcl:nn": _S("#fd8d3c", "-"),
    "mcl:augmented-nn": _S("#fd8d3c", "--"),
    "factor-graph": _S("#006d2c", "-"),
    "factor-graph:robust": _S("#006d2c", "--"),
    "factor-graph:nn": _S("#41ab5d", "-"),
    "visual-graph": _S("#01665e", "-"),
    "visual-graph:strict": _S("#35978f", "--"),
    "ratslam": _S("#8c510a", "-"),
    "ratslam:colour": _S("#bf812d", "--"),
    "ratslam2": _S("#6a3d9a", "-"),
    "ratslam2:report": _S("#9e6ebd", "--"),
    "ekf-ranges": _S("#c51b7d", "-"),
    "ekf-ranges:slam": _S("#c51b7d", "--"),
    "mcl-ranges": _S("#e6ab02", "-"),
    "range-graph": _S("#7570b3", "-"),
    "range-graph:reference": _S("#7570b3", "--"),
    "ratslam2-ranges": _S("#6a3d9a", "-."),
}
del _S

#: Colours of labels that are not built in (matplotlib's tab10 without its grey and red).
DERIVED_COLORS: tuple[str, ...] = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf",
)


def estimator_style(label: str) -> Style:
    """The style of the estimator labelled ``label``: fixed for built-ins, else from its hash.

    A label that is not built in gets colour ``DERIVED_COLORS[h % 8]`` and line style
    ``LINESTYLES[(h // 8) % 4]``, ``h`` the first eight bytes of the label's SHA-256 (UTF-8).
    """
    label = str(label)
    if label in BUILTIN_STYLES:
        return BUILTIN_STYLES[label]
    h = int.from_bytes(hashlib.sha256(label.encode("utf-8")).digest()[:8], "big")
    return Style(DERIVED_COLORS[h % len(DERIVED_COLORS)],
                 LINESTYLES[(h // len(DERIVED_COLORS)) % len(LINESTYLES)])


def estimator_styles(labels: Iterable[str]) -> dict[str, Style]:
    """label -> :func:`estimator_style`, in the order given."""
    return {str(label): estimator_style(label) for label in labels}


def estimator_colors(labels: Iterable[str]) -> dict[str, str]:
    """label -> the colour of :func:`estimator_style`, in the order given."""
    return {label: style.color for label, style in estimator_styles(labels).items()}
