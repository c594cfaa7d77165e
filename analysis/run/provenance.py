"""Where a result came from: the git commit and dirtiness of the checkout, package versions,
the platform and the time, recorded in every run record (``run.json``)."""

from __future__ import annotations

import functools
import platform
import subprocess
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = ["provenance"]

_VERSIONED = ("numpy", "scipy", "pandas", "pybullet", "filterpy", "gtsam", "tqdm", "ratslam2")


@functools.lru_cache(maxsize=1)
def _git_state() -> tuple[str, bool | None]:
    """``(commit, dirty)`` of the checkout holding this package; ``("unknown", None)`` outside git."""
    root = Path(__file__).resolve().parent.parent
    try:
        commit = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"],
            capture_output=True, text=True, check=True, timeout=10,
        ).stdout.strip()
        status = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, check=True, timeout=10,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return "unknown", None
    return commit or "unknown", bool(status.strip())


@functools.lru_cache(maxsize=1)
def _versions() -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for name in _VERSIONED:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def provenance() -> dict[str, Any]:
    """Where a result came from: git commit and dirtiness, package versions, platform, time (UTC)."""
    commit, dirty = _git_state()
    return {
        "git_commit": commit,
        "git_dirty": dirty,
        "versions": dict(_versions()),
        "platform": platform.platform(),
        "created_utc": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }
