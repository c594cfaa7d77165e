"""The cost of the appearance and camera axes: recording one world four ways, in one run.

``record-axes`` records world ``rooms:test:0`` (quick: the ``tiny`` scenario) as plain and
textured, with the forward and the panoramic camera (the same route, physics and noise each
time), and prints the recording cost per step of each and its ratio to plain + forward; then,
in the same world, the cost of one camera frame alone of each. Costs are the process's CPU time
(PyBullet's DIRECT client runs in it), the minimum over interleaved rounds (two recordings, three
rounds of 40 frames), so other processes on the machine disturb them least.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from analysis.benchmarks import Benchmark, BenchResult
from ratslam2.core.interface import Pose2
from scenarios.appearance import Appearance
from scenarios.record import record
from scenarios.spec import CameraSpec
from scenarios.spec_io import load_spec

__all__ = ["BENCHMARKS", "axis_variants"]

AXES = (("plain", "forward"), ("textured", "forward"), ("plain", "panoramic"),
        ("textured", "panoramic"))


def axis_variants(name: str) -> dict[tuple[str, str], object]:
    """The spec ``name`` under each (appearance, camera) of :data:`AXES`: a world ref's axes, or
    for a fixed scenario, textures seeded 0 and the panoramic camera's defaults."""
    from scenarios.family import parse_world_ref

    if parse_world_ref(name) is not None:
        ref = parse_world_ref(name)
        base = ref.family
        return {(a, c): load_spec(f"{base}+{a}+{c}:{ref.split}:{ref.world}") for a, c in AXES}
    spec = load_spec(name)
    out = {}
    for a, c in AXES:
        world = dataclasses.replace(spec.world, appearance=Appearance(kind=a))
        cam = spec.sensors.camera if c == "forward" else CameraSpec(kind="panoramic")
        out[(a, c)] = dataclasses.replace(spec, world=world,
                                          sensors=dataclasses.replace(spec.sensors, camera=cam))
    return out


def _frame_ms(spec, n: int = 40) -> float:
    from scenarios.bullet import connect
    from scenarios.sensors import render_camera
    from scenarios.world import build_world

    client = connect()
    try:
        build_world(client, spec.world, spec.robot.start, np.random.default_rng(0))
        s = spec.robot.start
        t0 = time.process_time()
        for k in range(n):
            pose = Pose2(s.x, s.y, math.radians(s.theta_deg) + k * 0.157)
            render_camera(client, pose, spec.sensors.camera)
        return (time.process_time() - t0) / n * 1e3
    finally:
        client.disconnect()


def _record_axes(quick: bool) -> list[BenchResult]:
    name = "tiny" if quick else "rooms:test:0"
    variants = axis_variants(name)
    b = "record-axes"
    rows, per_step, notes = [], dict.fromkeys(AXES, math.inf), {}
    for _round in range(1 if quick else 2):
        for axes, spec in variants.items():
            t0 = time.process_time()
            ep = record(spec, 0)
            per_step[axes] = min(per_step[axes], (time.process_time() - t0) / len(ep) * 1e3)
            notes[axes] = f"{len(ep)} steps, {'x'.join(map(str, ep.images.shape[1:3][::-1]))} px"
    for axes in AXES:
        rows.append(BenchResult(b, f"record {name} {axes[0]} + {axes[1]}, per step",
                                per_step[axes], "ms CPU", notes[axes]))
    base = per_step[("plain", "forward")]
    for axes in AXES[1:]:
        rows.append(BenchResult(b, f"{axes[0]} + {axes[1]} / plain + forward, recording",
                                per_step[axes] / base, "x"))
    frames = {axes: math.inf for axes in AXES}
    for _round in range(1 if quick else 3):
        for axes in AXES:
            frames[axes] = min(frames[axes], _frame_ms(variants[axes]))
    for axes in AXES:
        rows.append(BenchResult(b, f"one camera frame, {axes[0]} + {axes[1]}", frames[axes],
                                "ms CPU"))
    for axes in AXES[1:]:
        rows.append(BenchResult(b, f"{axes[0]} + {axes[1]} / plain + forward, one frame",
                                frames[axes] / frames[("plain", "forward")], "x"))
    return rows


BENCHMARKS = (
    Benchmark("record-axes", "recording cost per step: textured vs plain, panoramic vs forward",
              _record_axes),
)
