"""``ratslam2 scaffold info``: build a grid-hippocampal scaffold and print its figures."""

from __future__ import annotations

import argparse
import math
import os

import numpy as np

from ratslam2.model.grid import parse_modules
from ratslam2.model.grid_scaffold import Scaffold, ScaffoldConfig


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("scaffold", help="grid-hippocampal scaffold tools")
    ssub = p.add_subparsers(dest="scaffold_command", required=True, metavar="ACTION")
    info = ssub.add_parser("info", help="build a scaffold; print N_g, N_patts, active fraction, "
                                        "fixed points, build time")
    d = ScaffoldConfig()
    info.add_argument("--modules", default=",".join("x".join(map(str, s)) for s in d.modules),
                      help="module sizes, e.g. 3x3x3,4x4x4 (pairwise coprime per axis)")
    info.add_argument("--nh", type=int, default=d.n_h, help="hippocampal cells N_h")
    info.add_argument("--init", choices=("sparse", "mean"), default=d.init)
    info.add_argument("--psi", type=float, default=d.psi, help="target inactive fraction")
    info.add_argument("--gamma", type=float, default=d.gamma, help="sparse-init density")
    info.add_argument("--sigma", type=float, default=d.sigma, help="mean-init std")
    info.add_argument("--calibration", choices=("closed-form", "exact"), default=d.calibration)
    info.add_argument("--w-gh", choices=("pinv", "hebbian"), default=d.w_gh)
    info.add_argument("--solver", choices=("qr", "normal"), default=d.solver)
    info.add_argument("--seed", type=int, default=0)
    info.set_defaults(func=run_info)


def _available_bytes() -> int:
    """Physical memory of this machine (bytes); the scaffold's matrices must fit in half of it."""
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def check_scaffold_size(modules, n_h: int, limit: int | None = None) -> None:
    r"""Refuse a scaffold whose dense matrices would not fit in memory, before allocating them.

    With :math:`N_{patts} = \prod` of every module's sizes and :math:`N_g = \sum` of each
    module's cell count, the build holds float64 matrices of about
    :math:`(N_h + 2 N_g) N_{patts}` numbers.
    """
    n_patts = math.prod(math.prod(m) for m in modules)
    n_g = sum(math.prod(m) for m in modules)
    need = 8 * (n_h + 2 * n_g) * n_patts
    limit = _available_bytes() // 2 if limit is None else limit
    if need > limit:
        raise ValueError(
            f"--modules {','.join('x'.join(map(str, m)) for m in modules)}: {n_patts} patterns x "
            f"{n_h + 2 * n_g} cells need about {need / 2**30:.3g} GiB, more than the "
            f"{limit / 2**30:.3g} GiB allowed (half of this machine's memory)"
        )


def run_info(args: argparse.Namespace) -> int:
    if args.nh < 1:
        raise ValueError(f"--nh must be >= 1, got {args.nh}")
    check_scaffold_size(parse_modules(args.modules), args.nh)
    cfg = ScaffoldConfig(modules=parse_modules(args.modules), n_h=args.nh, init=args.init,
                         psi=args.psi, gamma=args.gamma, sigma=args.sigma,
                         calibration=args.calibration, w_gh=args.w_gh, solver=args.solver)
    sc = Scaffold.build(cfg, np.random.default_rng(args.seed))
    gm = sc.modules
    res = sc.evaluate(np.arange(gm.n_patterns))
    n_fixed = int(round(res["frac_recovered"] * gm.n_patterns))
    print(f"modules              {gm.label()}  (M={gm.n_modules}, D={gm.dims}, ranges {gm.ranges})")
    print(f"N_g                  {gm.n_g}")
    print(f"N_patts              {gm.n_patterns}")
    print(f"N_h                  {sc.n_h}   init {cfg.init}, W_gh {cfg.w_gh} ({cfg.solver})")
    print(f"theta                {sc.theta:.6g}")
    print(f"active fraction      {sc.active_fraction:.4f} realised, "
          f"{sc.expected_active_fraction:.4f} expected, {1 - cfg.psi:.4f} target (1 - psi)")
    print(f"fixed points         {n_fixed} / {gm.n_patterns} ({res['frac_recovered']:.4%})")
    print(f"mean |h - h'|        {res['mean_abs_h_error']:.4g}")
    print(f"build time           {sc.build_seconds:.3f} s")
    return 0
