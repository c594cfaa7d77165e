"""Every registered estimator and preset, as pytest parameters, and how to build one small."""

from __future__ import annotations

from dataclasses import replace

import pytest

from analysis.run.estimators import BUILTIN, EstimatorSpec


def builtin_cases() -> list:
    """``(name, preset)`` for every built-in estimator and each of its presets."""
    out = []
    for name in sorted(BUILTIN):
        spec = EstimatorSpec(name)
        try:
            cls = spec.estimator_class()
        except ValueError as exc:  # a registered estimator whose module has not landed yet
            out.append(pytest.param(name, None, marks=pytest.mark.skip(reason=str(exc))))
            continue
        for preset in sorted(getattr(cls, "presets", None) or {"default": None}):
            out.append(pytest.param(name, preset, id=f"{name}:{preset}"))
    return out


def small_builder(name: str, preset: str | None):
    """A builder of the estimator; RatSLAM 2.0 (and its subclasses) on a small scaffold
    (modules 3x3x3 and 4x4x4, N_h = 100): the tests are about the interface, and Table 3's
    64,000-pattern scaffold takes seconds to build."""
    spec = EstimatorSpec(name, preset)
    if not name.startswith("ratslam2"):
        return spec.build
    cfg = spec.config()
    small = replace(cfg, scaffold=replace(cfg.scaffold, modules=((3, 3, 3), (4, 4, 4)), n_h=100))
    cls = spec.estimator_class()
    return lambda: cls(small)
