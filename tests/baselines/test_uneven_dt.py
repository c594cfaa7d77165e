"""Uneven time steps, as in a robot's log: every registered estimator and preset runs finite on
the same motion with jittered time stamps, and gives the estimates it gives on even steps.

No estimator's model depends on the time between steps: every motion and noise model is a
function of the increment (distance and angle moved), which the log gives whatever the time it
took, and the per-step terms (noise floors, attractor updates, step-counted windows) are per
reading or per update (``docs/design.md``, "Time"). So the right behaviour under uneven ``dt``
is that the estimates do not change when only the time stamps do: any estimator that started to
read ``Step.t``, ``Odometry.dt`` or ``SensorSetup.dt`` would fail here and then needs its own
test that it uses the step's ``dt``.
"""

from dataclasses import replace

import numpy as np
import pytest

from ratslam2.core.contract import feed, synthetic_episode
from ratslam2.core.interface import Odometry, Step
from tests.builtin_cases import builtin_cases, small_builder

N_STEPS = 30


def _streams():
    """The same motion, readings and images twice: at 1 s a step, and at jittered times."""
    ep = synthetic_episode(N_STEPS, seed=4)
    rng = np.random.default_rng(11)
    cam = ep.setup.camera
    images = [rng.integers(0, 256, size=(cam.height, cam.width, 3), dtype=np.uint8)
              if k % 2 == 0 else None for k in range(N_STEPS)]
    dts = rng.uniform(0.2, 1.8, N_STEPS)
    times = np.cumsum(dts)
    even, uneven = [], []
    for k, s in enumerate(ep.steps):
        o = s.odometry
        even.append(Step(float(k + 1), Odometry(o.dx, o.dy, o.dtheta, 1.0), images[k], s.landmarks))
        uneven.append(Step(float(times[k]), Odometry(o.dx, o.dy, o.dtheta, float(dts[k])),
                           images[k], s.landmarks))
    return ep, even, uneven, float(np.median(dts))


def _run(est, ep, steps, setup):
    est.reset(ep.initial_pose, 7, setup)
    rows = []
    for s in steps:
        e = feed(est, s)
        cov = np.full(9, np.nan) if e.covariance is None else np.asarray(e.covariance).reshape(9)
        rows.append(np.concatenate([e.pose.as_array(), cov]))
    return np.array(rows)


@pytest.mark.parametrize("name, preset", builtin_cases())
def test_uneven_time_steps_run_finite_and_change_nothing(name, preset):
    ep, even, uneven, nominal = _streams()
    assert np.ptp([s.odometry.dt for s in uneven]) > 1.0  # genuinely uneven
    est = small_builder(name, preset)()
    a = _run(est, ep, even, ep.setup)
    b = _run(est, ep, uneven, replace(ep.setup, dt=nominal))
    assert np.all(np.isfinite(b[:, :3]))
    assert np.all(np.isfinite(b[:, 3:]) | np.isnan(a[:, 3:]))
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-12, equal_nan=True)
