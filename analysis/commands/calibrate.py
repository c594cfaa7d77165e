"""``ratslam2 calibrate [--out FILE] [--seeds N] [--mode physics|kinematic]``: fit the odometry
error model on the calibration course and write it as TOML (see :mod:`scenarios.calibration`)."""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("calibrate", help="fit the odometry error model on the calibration course")
    p.add_argument("--out", type=Path, default=Path("odometry-calibration.toml"),
                   help="TOML file to write (default odometry-calibration.toml); copy it to "
                        "scenarios/specs/odometry/NAME.toml to ship it as calibration NAME")
    p.add_argument("--seeds", type=int, default=3, help="recordings of the course (default 3)")
    p.add_argument("--mode", choices=("physics", "kinematic"), default="physics",
                   help="robot mode (default physics: the Husky's wheel slip included)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from scenarios.calibration import calibrate_odometry, course_spec, save_calibration

    spec = course_spec(mode=args.mode)
    t0 = time.perf_counter()
    cal = calibrate_odometry(spec, seeds=args.seeds)
    took = time.perf_counter() - t0
    header = (f"Odometry error model fitted by `ratslam2 calibrate --mode {args.mode} --seeds "
              f"{args.seeds}` on {cal.course}: per-step maximum likelihood, mean over seeds\n"
              "[noise]; [spread]: standard deviation over seeds; [bias]: systematic errors\n"
              "(turn_bias rad per rad turned on the spot, forward_bias m per m driven straight).")
    save_calibration(cal, args.out, header=header)
    print(f"{cal.course}: {cal.seeds} seeds x {cal.steps} steps in {took:.1f} s")
    for name, value in dataclasses.asdict(cal.noise).items():
        print(f"  {name:22s} {value:.5f} +- {getattr(cal.spread, name):.5f}")
    print(f"  turn-on-the-spot bias  {cal.turn_bias:+.4f} rad/rad; forward bias "
          f"{cal.forward_bias:+.4f} m/m")
    print(f"wrote {args.out}")
    return 0
