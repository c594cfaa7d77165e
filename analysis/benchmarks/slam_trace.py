"""Every step's pose, covariance and info of RatSLAM 2.0's presets, to compare two versions.

The ``report`` and ``default`` (ours) presets replay seed 0 of ``square-loop``, ``seed-kidnap``
and ``kidnap-revisit`` (episodes cached in ``/tmp/model/cache``); ``--compare`` prints the largest
pose difference (heading wrapped) per run and every other array that differs by more than 1e-9.
Run it from each version's checkout (a refactoring must give identical traces)::

    (cd /path/to/old && PYTHONPATH=. python /path/to/new/analysis/benchmarks/slam_trace.py /tmp/old.npz)
    PYTHONPATH=. python analysis/benchmarks/slam_trace.py /tmp/new.npz
    python analysis/benchmarks/slam_trace.py --compare /tmp/old.npz /tmp/new.npz

About two minutes on one core. Not a registered benchmark (it defines no ``BENCHMARKS``).
"""
import sys
from pathlib import Path

import numpy as np

SCEN = ("square-loop", "seed-kidnap", "kidnap-revisit")
PRESETS = ("report", "ratslam2")


def run(out):
    from ratslam2.core.seeds import split_run_seed
    from ratslam2.model.slam import RatSLAM2
    from scenarios.record import episode_for
    data = {}
    for sc in SCEN:
        ep = episode_for(sc, 0, Path("/tmp/model/cache"))
        for pr in PRESETS:
            est = RatSLAM2(RatSLAM2.presets.get(pr) or RatSLAM2.presets["default"])
            est.reset(ep.initial_pose, split_run_seed(0).estimator, ep.setup)
            poses, covs, infos = [], [], {}
            for i in range(len(ep)):
                e = est.step(ep.step(i))
                poses.append(e.pose.as_array())
                covs.append(np.asarray(e.covariance))
                for k, v in e.info.items():
                    infos.setdefault(k, []).append(v)
            data[f"{sc}/{pr}/pose"] = np.array(poses)
            data[f"{sc}/{pr}/cov"] = np.array(covs)
            for k, v in infos.items():
                data[f"{sc}/{pr}/info/{k}"] = np.array(v, dtype=float)
            print(sc, pr, len(ep), "steps", flush=True)
    np.savez(out, **data)


def compare(a, b):
    A, B = np.load(a), np.load(b)
    worst = 0.0
    for key in sorted(set(A.files) | set(B.files)):
        if key not in A.files or key not in B.files:
            print("MISSING", key, key in A.files, key in B.files)
            continue
        x, y = A[key], B[key]
        d = float(np.max(np.abs(x - y))) if x.size else 0.0
        if key.endswith("/pose"):
            dd = x - y
            dd[:, 2] = (dd[:, 2] + np.pi) % (2 * np.pi) - np.pi
            d = float(np.max(np.abs(dd)))
            print(f"{key:45s} max |pose diff| {d:.3g}")
            worst = max(worst, d)
        elif d > 1e-9:
            print(f"{key:45s} max |diff| {d:.3g}")
    print("worst pose diff", worst)


if __name__ == "__main__":
    # run as a file, this folder would shadow the top-level ``scenarios`` package
    here = Path(__file__).resolve().parent
    sys.path = [p for p in sys.path if Path(p or ".").resolve() != here]
    if sys.argv[1] == "--compare":
        compare(sys.argv[2], sys.argv[3])
    else:
        run(sys.argv[1])
