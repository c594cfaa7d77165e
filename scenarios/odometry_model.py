"""A fitted odometry error model and its TOML file (``scenarios/specs/odometry/NAME.toml``).

:mod:`scenarios.calibration` fits one on the calibration course; a spec names one with
``[odometry] calibration = "NAME"`` (or a ``.toml`` path), and
:func:`scenarios.record.setup_for` then tells every estimator its ``noise``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from ratslam2.core.config import load_toml
from ratslam2.core.setup import OdometryNoise

__all__ = ["OdometryCalibration", "calibration_path", "save_calibration", "load_calibration",
           "shipped_calibrations"]


def _odometry_dir() -> Path:
    return Path(str(resources.files("scenarios") / "specs" / "odometry"))


@dataclass(frozen=True)
class OdometryCalibration:
    """A fitted odometry error model.

    Attributes
    ----------
    noise : OdometryNoise
        The mean over seeds of the per-seed fits (what estimators are told).
    spread : OdometryNoise
        Standard deviation over seeds of each field (same units).
    turn_bias : float
        Mean heading error per radian turned on the spot (rad/rad), over all seeds.
    forward_bias : float
        Mean forward error per metre driven straight (m/m), over all seeds.
    seeds : int
        Recordings fitted.
    steps : int
        Steps per recording (mean).
    course : str
        The course and mode it was fitted on.
    """

    noise: OdometryNoise
    spread: OdometryNoise
    turn_bias: float
    forward_bias: float
    seeds: int
    steps: int
    course: str


def calibration_path(name_or_path: str | Path) -> Path:
    """The file of a shipped calibration name or a ``.toml`` path; ValueError when missing."""
    text = str(name_or_path)
    path = Path(text) if text.endswith(".toml") else _odometry_dir() / f"{text}.toml"
    if not path.is_file():
        raise ValueError(f"unknown odometry calibration {text!r}; shipped: "
                         f"{', '.join(shipped_calibrations()) or 'none'}")
    return path


def save_calibration(cal: OdometryCalibration, path: str | Path, header: str = "") -> None:
    """Write ``cal`` as TOML (``[noise]``, ``[spread]``, ``[bias]``, ``[fit]`` tables)."""
    import tomli_w

    data = {
        "noise": dataclasses.asdict(cal.noise),
        "spread": dataclasses.asdict(cal.spread),
        "bias": {"turn_bias": cal.turn_bias, "forward_bias": cal.forward_bias},
        "fit": {"seeds": cal.seeds, "steps": cal.steps, "course": cal.course},
    }
    comments = "".join(f"# {line}\n" for line in header.splitlines())
    Path(path).write_text(comments + tomli_w.dumps(data))


def shipped_calibrations() -> list[str]:
    """Names of the calibrations shipped in ``scenarios/specs/odometry`` (sorted)."""
    return sorted(p.stem for p in _odometry_dir().glob("*.toml"))


def load_calibration(name_or_path: str | Path) -> OdometryCalibration:
    """A shipped calibration by name, or one from a ``.toml`` path; ValueError when missing."""
    text = str(name_or_path)
    data = load_toml(calibration_path(text))
    try:
        return OdometryCalibration(
            noise=OdometryNoise(**data["noise"]), spread=OdometryNoise(**data["spread"]),
            turn_bias=float(data["bias"]["turn_bias"]),
            forward_bias=float(data["bias"]["forward_bias"]),
            seeds=int(data["fit"]["seeds"]), steps=int(data["fit"]["steps"]),
            course=str(data["fit"]["course"]))
    except (KeyError, TypeError) as exc:
        raise ValueError(f"odometry calibration {text}: missing or bad entry {exc}") from None
