"""The RatSLAM 2.0 estimators (the grid loop and the map loop) on cheap synthetic streams (no simulator)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from ratslam2.core.config import from_mapping
from ratslam2.core.contract import check_estimator
from ratslam2.core.interface import NotResetError, Odometry, Pose2, Step
from ratslam2.core.setup import CameraSetup, OdometryNoise, SensorSetup
from ratslam2.model.grid_loop import GridLoopSLAM, merge_beliefs
from ratslam2.model.loop_configs import GridLoopConfig, MapLoopConfig, RatSLAM2Config
from ratslam2.model.map_config import ExperienceMapConfig
from ratslam2.model.map_loop import MapLoopSLAM
from ratslam2.model.sections import (
    AttractorConfig,
    BeliefConfig,
    PolicyConfig,
    RecallConfig,
    RelocalisationConfig,
)
from ratslam2.model.senses import SensesConfig
from ratslam2.model.slam import RatSLAM2


def _small(base, **kw):
    """``base`` on small modules (R = 20 cells per axis): the scaffold and every step are cheap."""
    scaffold = replace(base.scaffold, modules=((4, 4, 4), (5, 5, 5)), n_h=200)
    return replace(base, **{"scaffold": scaffold, "senses": SensesConfig(rows=12, cols=16), **kw})


#: the synthetic stream's odometry is far better than the Husky's, whose slip the preset's drift
#: model describes: a kidnap must stand out from the drift the model allows
SYNTHETIC_DRIFT = ExperienceMapConfig(enabled=True, drift=1e-3, drift_turn=1e-3, heading_drift=1e-3,
                                      heading_drift_path=1e-4)


def _ours(**kw):
    ours = RatSLAM2.presets["default"]
    drift = replace(SYNTHETIC_DRIFT, closure_contradiction=ours.experience_map.closure_contradiction)
    return _small(ours, **{"experience_map": drift, **kw})


def _grid(**kw):
    """Our settings in the grid loop, with relocalisation (which recalls views, so the memory
    learns both directions)."""
    ours = RatSLAM2.presets["default"]
    return _small(GridLoopConfig(
        scaffold=ours.scaffold, memory=replace(ours.memory, learn_views=True), senses=ours.senses,
        attractor=AttractorConfig(enabled=False),
        belief=BeliefConfig(smoothing="subcell-argmax", subcell_window=2, decode="crt-mean"),
        recall=RecallConfig(place="marginal"), policy=PolicyConfig(store_policy="on-change"),
        relocalisation=RelocalisationConfig(enabled=True, distance=1.5)), **kw)


def _report(**kw):
    return _small(RatSLAM2.presets["report"], **kw)


def _render(pose, texture, arena, h, w, fov=math.radians(90)):
    """A pinhole view of a square arena whose walls carry a random colour texture.

    Each image column casts a ray from the pose at its bearing, hits a wall at some distance and
    sees that wall's texture there; the wall fills the rows within ``h / (2 d)`` of the horizon,
    the rest is floor and sky. The view is a continuous function of the pose, as a camera's is.
    """
    bearings = pose.theta + fov * (0.5 - (np.arange(w) + 0.5) / w)
    dx, dy = np.cos(bearings), np.sin(bearings)
    with np.errstate(divide="ignore"):
        tx = np.where(dx > 0, (arena - pose.x) / dx, np.where(dx < 0, -pose.x / dx, np.inf))
        ty = np.where(dy > 0, (arena - pose.y) / dy, np.where(dy < 0, -pose.y / dy, np.inf))
    d = np.minimum(tx, ty)
    hx, hy = pose.x + d * dx, pose.y + d * dy
    # position along the perimeter (0 .. 4 arena), continuous around the corners
    along = np.where(tx < ty, np.where(dx > 0, arena + hy, 3 * arena + (arena - hy)),
                     np.where(dy > 0, 2 * arena + (arena - hx), hx))
    n_tex = texture.shape[0]
    idx = (along / (4 * arena) * n_tex).astype(int) % n_tex
    colour = texture[idx]  # (w, 3)
    half = np.clip(0.5 * h / np.maximum(d, 1e-3) * 2.0, 0, h / 2)
    rows = np.abs(np.arange(h) + 0.5 - h / 2)[:, None]
    wall = rows <= half[None, :]
    img = np.where(wall[..., None], colour[None, :, :], np.array([90, 90, 90])[None, None, :])
    return img.astype(np.uint8)


def _world(n_steps, *, seed=0, arena=10.0, kidnap_at=None, kidnap_to=None, noisy=True, h=12, w=16):
    """A square loop in a textured arena (see :func:`_render`).

    With ``kidnap_at``, the robot is moved before that step to where it was after step
    ``kidnap_to`` and drives on from there as it did then (so it revisits known places).
    """
    rng = np.random.default_rng(seed)
    noise = OdometryNoise(0.005, 0.03, 0.003, 0.02, 0.01) if noisy else OdometryNoise()
    setup = SensorSetup(dt=1.0, bounds=(0.0, 0.0, arena, arena), odometry_noise=noise,
                        camera=CameraSetup(w, h, math.radians(90)))
    texture = np.random.default_rng(99).integers(0, 256, size=(160, 3))
    margin, speed, turn_steps = 0.25 * arena, 0.25, 6
    start = Pose2(margin, margin, 0.0)
    per_side = int(round((arena - 2 * margin) / speed))
    pattern = [(speed, 0.0)] * per_side + [(0.0, (math.pi / 2) / turn_steps)] * turn_steps
    pose, steps, truth = start, [], np.empty((n_steps, 3))
    phase = 0
    for k in range(n_steps):
        if kidnap_at is not None and k == kidnap_at:
            pose, measured = Pose2.from_array(truth[kidnap_to]), Odometry(0.0, 0.0, 0.0)
            phase = kidnap_at - kidnap_to - 1
        else:
            dx, dth = pattern[(k - phase) % len(pattern)]
            pose = pose.compose(Odometry(dx, 0.0, dth))
            e = rng.normal(size=3) * noise.sigmas(dx, 0.0, dth)
            measured = Odometry(dx + e[0], e[1], dth + e[2])
        truth[k] = pose.as_array()
        steps.append(Step(float(k + 1), measured, _render(pose, texture, arena, h, w)))
    return setup, start, steps, truth


def _run(est, setup, start, steps, seed=0):
    est.reset(start, seed, setup)
    return [est.step(s) for s in steps]


def _pos_err(estimates, truth):
    p = np.array([e.pose.as_array() for e in estimates])
    return np.hypot(p[:, 0] - truth[:, 0], p[:, 1] - truth[:, 1])


def test_config_loads_nested_sections_from_a_mapping_and_validates():
    cfg = from_mapping(GridLoopConfig, {"belief": {"smoothing": "polynomial", "exponent": 3.0},
                                        "attractor": {"sigma_xy": 0.5},
                                        "scaffold": {"modules": "3x3x3,4x4x4"},
                                        "relocalisation": {"enabled": True, "steps": 2}})
    assert cfg.belief.smoothing == "polynomial" and cfg.attractor.sigma_xy == 0.5
    assert cfg.scaffold.modules == ((3, 3, 3), (4, 4, 4)) and cfg.relocalisation.steps == 2
    # a section left out keeps the base's values
    base = RatSLAM2.presets["default"]
    over = from_mapping(MapLoopConfig, {"hypotheses": {"long_path": 3.0}}, base=base)
    assert over.hypotheses.long_path == 3.0 and over.belief == base.belief
    assert over.experience_map == base.experience_map
    with pytest.raises(ValueError, match="unknown key belief.smoothing for GridFrameConfig"):
        from_mapping(MapLoopConfig, {"belief": {"smoothing": "argmax"}}, base=base)
    with pytest.raises(ValueError, match="experience_map.enabled must be true"):
        from_mapping(MapLoopConfig, {"experience_map": {"enabled": False}}, base=base)
    with pytest.raises(ValueError, match="belief.smoothing"):
        BeliefConfig(smoothing="median")
    with pytest.raises(ValueError, match="belief.temperature"):
        BeliefConfig(temperature=-1.0)
    with pytest.raises(ValueError, match="coprime"):
        from_mapping(GridLoopConfig, {"scaffold": {"modules": "4x4x4,6x5x5"}})
    with pytest.raises(ValueError, match="scaffold.modules must be 3-D"):
        from_mapping(GridLoopConfig, {"scaffold": {"modules": "3x3,4x4"}})
    with pytest.raises(ValueError, match="unknown key belief.smothing"):
        from_mapping(GridLoopConfig, {"belief": {"smothing": "argmax"}})
    with pytest.raises(ValueError, match="unknown key smoothing"):  # no flattened copies
        from_mapping(GridLoopConfig, {"smoothing": "argmax"})
    with pytest.raises(ValueError, match="relocalisation.steps"):
        RelocalisationConfig(steps=0)
    with pytest.raises(ValueError, match="recall.wake_steps"):
        RecallConfig(wake_steps=-1)
    with pytest.raises(ValueError, match="policy.merge"):
        PolicyConfig(merge="pull")
    with pytest.raises(ValueError, match="experience_map.gate"):
        from_mapping(MapLoopConfig, {"experience_map": {"gate": 0}})
    with pytest.raises(ValueError, match="GridLoopConfig.belief must be a BeliefConfig"):
        GridLoopConfig(belief={"smoothing": "argmax"})
    # a grid loop's section carries fields the map loop does not read: refused
    with pytest.raises(ValueError, match="MapLoopConfig.belief must be a GridFrameConfig"):
        MapLoopConfig(belief=BeliefConfig())


def test_presets_are_table_3_and_ours():
    assert set(RatSLAM2.presets) == {"default", "report", "views", "poses"}
    rep, ours = RatSLAM2.presets["report"], RatSLAM2.presets["default"]
    assert rep.relocalisation.enabled is False and ours.relocalisation.enabled is True
    assert isinstance(rep, GridLoopConfig) and isinstance(ours, MapLoopConfig)
    # Table 3
    assert rep.scaffold.modules == ((5, 5, 5), (8, 8, 8)) and rep.scaffold.n_h == 600
    assert rep.scaffold.psi == 0.1 and ours.scaffold.psi == 0.9
    assert rep.attractor == AttractorConfig(True, 0.3, 0.3, 0.004, 1)
    assert RatSLAM2().config == ours
    assert type(RatSLAM2()) is MapLoopSLAM and type(RatSLAM2(rep)) is GridLoopSLAM
    with pytest.raises(ValueError, match="config must be a RatSLAM2Config, got SensesConfig"):
        RatSLAM2(SensesConfig())
    with pytest.raises(ValueError, match="GridLoopConfig or a MapLoopConfig"):
        RatSLAM2(RatSLAM2Config())  # the shared sections alone configure no loop


def test_step_before_reset_raises_not_reset_error():
    est = RatSLAM2(_ours())
    with pytest.raises(NotResetError, match="MapLoopSLAM.step called before reset"):
        est.step(Step(1.0, Odometry(0.1, 0.0, 0.0)))
    with pytest.raises(NotResetError, match="MapLoopSLAM.belief_xy called before reset"):
        est.belief_xy()
    with pytest.raises(NotResetError, match="GridLoopSLAM.step called before reset"):
        RatSLAM2(_report()).step(Step(1.0, Odometry(0.1, 0.0, 0.0)))


def test_decoding_round_trip_at_the_initial_pose():
    setup = SensorSetup(dt=1.0, bounds=(-2.0, 1.0, 8.0, 9.0))
    rng = np.random.default_rng(0)
    est = RatSLAM2(_ours())
    for _ in range(6):
        pose = Pose2(rng.uniform(-2, 8), rng.uniform(1, 9), rng.uniform(-math.pi, math.pi))
        est.reset(pose, 1, setup)
        out = est.step(Step(1.0, Odometry(0.0, 0.0, 0.0)))
        np.testing.assert_allclose(out.pose.as_array()[:2], pose.as_array()[:2], atol=1e-9)
        assert abs(math.remainder(out.pose.theta - pose.theta, 2 * math.pi)) < 1e-9


def test_blind_tracking_with_subcell_argmax_equals_dead_reckoning():
    # ratshift + subcell-argmax + CRT decode integrate odometry exactly (the belief never spreads).
    setup, start, steps, truth = _world(150, noisy=True)
    blind = [Step(s.t, s.odometry) for s in steps]
    est = _run(RatSLAM2(_ours()), setup, start, blind)
    pose = start
    for e, s in zip(est, blind):
        pose = pose.compose(s.odometry)
        np.testing.assert_allclose(e.pose.as_array()[:2], pose.as_array()[:2], atol=1e-6)
        assert abs(math.remainder(e.pose.theta - pose.theta, 2 * math.pi)) < 1e-6


def test_merges_follow_algorithm_8():
    rng = np.random.default_rng(1)
    p = [rng.random((3, 3, 3))]
    p[0] /= p[0].sum()
    r = [rng.random((3, 3, 3))]
    add = merge_beliefs(p, r, "additive")[0]
    np.testing.assert_allclose(add, (p[0] + r[0] / r[0].sum()) / 2)
    mul = merge_beliefs(p, r, "multiplicative")[0]
    np.testing.assert_allclose(mul, p[0] * r[0] / np.sum(p[0] * r[0]))
    # a recalled module with no mass leaves the prediction as it was
    np.testing.assert_array_equal(merge_beliefs(p, [np.zeros((3, 3, 3))], "multiplicative")[0], p[0])


def test_passes_the_estimator_contract():
    check_estimator(lambda: RatSLAM2(_ours()))


@pytest.mark.slow
def test_twenty_thousand_steps_stay_normalised_and_finite():
    rep = RatSLAM2.presets["report"]
    cfg = replace(rep, scaffold=replace(rep.scaffold, modules=((2, 2, 2), (3, 3, 3)), n_h=40),
                  senses=SensesConfig(rows=2, cols=3), belief=replace(rep.belief, temperature=0.05))
    setup, start, steps, truth = _world(400, noisy=True, h=4, w=6)
    est = RatSLAM2(cfg)
    est.reset(start, 3, setup)
    for k in range(20_000):  # the camera on every other step keeps this cheap (10,000 stores)
        s = steps[k % len(steps)]
        out = est.step(Step(float(k + 1), s.odometry, s.image if k % 2 else None))
        if k % 2000 == 1999:
            for state in est.module_states():
                assert np.all(np.isfinite(state)) and state.min() >= 0
                assert state.sum() == pytest.approx(1.0, abs=1e-9)
            assert all(math.isfinite(v) for v in out.info.values())
    assert out.info["n_memories"] > 5000


def test_kidnap_to_a_visited_place_triggers_one_relocalisation():
    setup, start, steps, truth = _world(200, kidnap_at=150, kidnap_to=60)
    est = _run(RatSLAM2(_ours()), setup, start, steps)
    rel = np.flatnonzero([e.info["relocalised"] for e in est])
    assert np.flatnonzero([e.info["reset"] for e in est]).tolist() == rel.tolist()
    assert rel.tolist() and len(rel) == 1 and 150 <= rel[0] <= 162  # within a dozen steps
    err = _pos_err(est, truth)
    assert err[149] < 1.0 and err[151] > 2.0  # tracking before, lost right after the jump
    assert err[rel[0] + 1:].max() < 0.6  # relocalised and tracking again


@pytest.mark.parametrize("mode", ["map", "grid"])
def test_revisits_without_kidnap_trigger_no_relocalisation(mode):
    setup, start, steps, truth = _world(230)
    est = _run(RatSLAM2(_ours() if mode == "map" else _grid()), setup, start, steps)
    assert sum(e.info["relocalised"] for e in est) == 0 and sum(e.info["reset"] for e in est) == 0
    key = "view_match" if mode == "map" else "familiarity"  # the map loop matches nodes' views
    assert max(e.info[key] for e in est[110:]) > 0.9  # the second lap is familiar


def test_loop_closures_pull_the_second_lap_back_from_the_drift():
    # odometry with a bias (every turn over-reported by 4 %) drifts steadily; the second lap
    # recognises the first lap's nodes and the map is relaxed to the closures
    setup, start, steps, truth = _world(230)
    biased = [Step(s.t, Odometry(s.odometry.dx, s.odometry.dy, 1.04 * s.odometry.dtheta), s.image) for s in steps]
    est = _run(RatSLAM2(_ours()), setup, start, biased)
    dead, pose = [], start
    for s in biased:
        pose = pose.compose(s.odometry)
        dead.append(pose.as_array())
    dead = np.array(dead)
    dr_err = np.hypot(*(dead[:, :2] - truth[:, :2]).T)
    err = _pos_err(est, truth)
    closures = np.flatnonzero([e.info["loop_closure"] for e in est])
    assert closures.size >= 5 and closures.min() >= 100  # none in the first lap (its own wake)
    np.testing.assert_allclose(err[:100], dr_err[:100], atol=1e-6)  # the first lap: odometry
    assert err[130:].mean() < 0.5 * dr_err[130:].mean()
    assert sum(e.info["reset"] for e in est) == 0


def test_the_final_trajectory_corrects_the_first_lap_that_the_online_estimate_could_not():
    # the same biased loop: the online estimate of the first lap is dead reckoning, made before
    # any closure; the second lap's closures to the first lap's nodes are solved with node 0
    # fixed at the true start, which spreads the lap's drift back over the first lap, so its
    # final poses must lie nearer the truth than its online ones did
    setup, start, steps, truth = _world(230)
    biased = [Step(s.t, Odometry(s.odometry.dx, s.odometry.dy, 1.04 * s.odometry.dtheta), s.image) for s in steps]
    est = RatSLAM2(_ours())
    online = np.array([e.pose.as_array() for e in _run(est, setup, start, biased)])
    final = est.final_trajectory()
    assert final.shape == (230, 3)
    rms = lambda p, sl: float(np.sqrt(np.mean(np.sum((p[sl, :2] - truth[sl, :2]) ** 2, axis=1))))  # noqa: E731
    assert est.map.n_closures >= 5
    assert rms(final, slice(0, 100)) < 0.6 * rms(online, slice(0, 100))
    assert rms(final, slice(None)) < rms(online, slice(None))
    np.testing.assert_allclose(final[-1], online[-1], atol=1e-9)  # the last step: after the last solve


def test_the_report_configuration_does_not_relocalise():
    setup, start, steps, truth = _world(180, kidnap_at=150, kidnap_to=60)
    est = _run(RatSLAM2(_report()), setup, start, steps)
    assert sum(e.info["relocalised"] for e in est) == 0
    info = est[-1].info
    assert {"familiarity", "contradiction", "relocalised", "n_memories", "entropy"} <= set(info)


def test_belief_xy_is_a_distribution_peaked_at_the_estimate():
    setup, start, steps, truth = _world(30, noisy=False)
    est = RatSLAM2(_ours())
    out = _run(est, setup, start, steps)[-1]
    xs, ys, p = est.belief_xy()
    assert p.shape == (xs.size, ys.size) and p.sum() == pytest.approx(1.0)
    i, j = np.unravel_index(np.argmax(p), p.shape)
    cell = xs[1] - xs[0]
    assert abs(xs[i] - out.pose.x) <= cell and abs(ys[j] - out.pose.y) <= cell


def test_report_first_step_with_an_empty_memory_is_the_blind_prediction():
    # nothing is stored yet: the senses must not touch the belief (no merge with an empty memory)
    setup, start, steps, truth = _world(3, noisy=False)
    seen, blind = RatSLAM2(_report()), RatSLAM2(_report())
    seen.reset(start, 0, setup)
    blind.reset(start, 0, replace(setup, camera=None))
    a, b = seen.step(steps[0]), blind.step(Step(steps[0].t, steps[0].odometry))
    np.testing.assert_array_equal(a.pose.as_array(), b.pose.as_array())
    for sa, sb in zip(seen.module_states(), blind.module_states()):
        np.testing.assert_array_equal(sa, sb)
    assert a.info["n_memories"] == 1.0  # the view was stored after the (skipped) merge


@pytest.mark.parametrize("dx, cells_per_step", [(0.8, 1), (0.4, 0)])
def test_report_smoothing_moves_a_one_hot_belief_by_whole_cells(dx, cells_per_step):
    # Softmax at tau = 0.01 on a state of probabilities is an argmax: ratshift by f cells makes
    # (1 - f, f) on two cells and the smoother keeps the larger, so a step of more than half a
    # cell counts as a whole cell and one of less is lost (section 2.5's complaint about argmax).
    # On seed-kidnap a step is 0.25 m = 0.83 cells (k = 40 cells / 12 m): x overshoots by
    # 0.05 m a step, and a 6 degree turn (0.67 of a 9 degree cell) counts as 9 degrees.
    setup = SensorSetup(dt=1.0, bounds=(0.0, 0.0, 20.0, 20.0))
    est = RatSLAM2(_report(belief=BeliefConfig(cells_per_metre=1.0, margin=0.0)))
    est.reset(Pose2(5.0, 5.0, 0.0), 0, setup)  # cell 5: a one-hot belief
    for k in range(1, 7):
        out = est.step(Step(float(k), Odometry(dx, 0.0, 0.0)))
        assert out.pose.x == pytest.approx(5.0 + k * cells_per_step, abs=1e-9)
        assert out.pose.y == pytest.approx(5.0, abs=1e-9)


def test_multiplicative_merge_keeps_the_prediction_tail_where_the_recall_is_zero_at_its_peak():
    # Algorithm 8's product, exactly: after a shift of 0.67 cells and softmax at tau = 0.01 the
    # cell left behind keeps e^{-0.33 / 0.01} ~ 5e-15 of the mass; ReLU(W_gh h_bar) is exactly
    # zero on about half the cells, and a recall that is zero at the new cell but not at the old
    # one (the place the last view was stored at) moves the belief back there. With argmax
    # (exact zeros) the product has no mass and the prediction is kept.
    from ratslam2.model.grid_shift import ratshift
    from ratslam2.model.smoothing import smooth

    one_hot = np.zeros((5, 5, 5))
    one_hot[2, 0, 0] = 1.0
    shifted = ratshift(one_hot, (0.67, 0.0, 0.0))  # 0.33 at x = 2, 0.67 at x = 3
    recalled = np.zeros((5, 5, 5))
    recalled[2, 0, 0], recalled[4, 0, 0] = 0.8, 0.3  # zero at x = 3
    soft = smooth(shifted, "softmax", temperature=0.01)
    assert np.unravel_index(np.argmax(soft), soft.shape) == (3, 0, 0)
    merged = merge_beliefs([soft], [recalled], "multiplicative")[0]
    assert np.unravel_index(np.argmax(merged), merged.shape) == (2, 0, 0)
    assert merged[2, 0, 0] > 0.99
    hard = smooth(shifted, "argmax")
    np.testing.assert_array_equal(merge_beliefs([hard], [recalled], "multiplicative")[0], hard)


def test_the_recall_read_at_some_cells_is_the_full_recall_there():
    from ratslam2.model.senses import camera_sense

    setup, start, steps, _ = _world(40)
    est = RatSLAM2(_ours())
    _run(est, setup, start, steps)
    recall = est.state.recall
    s = camera_sense(est.config.senses, setup).vector(steps[-1])
    full = np.maximum(recall.scaffold.grid_from_hippocampal(recall.learner.recall_h(s)), 0.0)
    assert full.max() > 0
    for cells in (np.array([0, 3, 7, 100]), np.array([0, 3, 7, 100]), np.arange(5, 60, 4)):
        np.testing.assert_allclose(recall.grid_at(s, cells), full[cells], rtol=1e-12, atol=1e-15)


def test_the_views_ablation_searches_every_stored_view_and_still_relocalises_after_a_kidnap():
    views, ours = RatSLAM2.presets["views"], RatSLAM2.presets["default"]
    assert views.experience_map.propose == "views" and ours.experience_map.propose == "memory"
    assert replace(views, experience_map=ours.experience_map) == ours  # the one switch apart
    setup, start, steps, truth = _world(200, kidnap_at=150, kidnap_to=60)
    drift = replace(_ours().experience_map, propose="views")
    est = _run(RatSLAM2(_ours(experience_map=drift)), setup, start, steps)
    rel = np.flatnonzero([e.info["relocalised"] for e in est])
    assert len(rel) == 1 and 150 <= rel[0] <= 162
    assert _pos_err(est, truth)[rel[0] + 1:].max() < 0.6
