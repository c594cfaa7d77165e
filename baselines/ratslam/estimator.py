"""The original RatSLAM (OpenRatSLAM, Ball et al., Autonomous Robots 34, 2013) on camera and odometry.

Three parts, each in its module: the pose cells (:mod:`baselines.ratslam.pose_cells`), the local
view cells (:mod:`baselines.ratslam.local_view`) and the experience map
(:mod:`baselines.ratslam.experiences`). Parameter names are OpenRatSLAM's; the defaults are its
own except where our arenas and camera need them scaled (the cell size, the template size and
shift), as each field says.

Order of the updates in one step (OpenRatSLAM runs its three nodes on ROS messages; this is the
order its messages arrive in when a view and an odometry reading come together):

1. pose cells: excitation, local and global inhibition, normalisation, path integration by the
   step's odometry, then the peak (:meth:`PoseCells.update`);
2. experience map: the odometry is composed onto the odometry since the current experience;
3. if the step has an image: the local view cells match its template or learn a new one at the
   peak; a matched template injects energy into the pose cell it was learned at (not for the
   ``vt_recent`` newest; :meth:`LocalView.energy`), then every template's decay recovers (a
   panoramic camera's templates are matched at every circular column shift);
4. if the step has an image: the experience map's action for the peak and the template (a new
   experience, a loop closure and relaxation, a switch to a known experience, or nothing);
5. the estimate: the current experience's pose composed with the odometry since.

``final_trajectory()`` (:class:`ratslam2.core.readouts.TrajectoryReadout`) is the experience map's
final estimate of every step: each step's odometry since its experience composed onto that
experience's relaxed pose (:meth:`baselines.ratslam.experiences.Experiences.final_trajectory`).

Steps without an image run 1, 2 and 5. The estimator makes no random choice; it has no
covariance. ``info`` reports ``n_templates``, ``n_experiences``, ``n_closures``, ``new_template``
(0/1) and ``template_error`` (the best match's mean absolute difference, -1 where none was
compared).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ratslam2.core.config import RelocalisationKnob, estimator_config
from ratslam2.core.interface import Estimate, NotResetError, Pose2, Sensor, Step
from ratslam2.core.panorama import is_panoramic
from ratslam2.core.setup import SensorSetup

from .experiences import ExperienceConfig, Experiences
from .local_view import LocalView, LocalViewConfig
from .pose_cells import PoseCellConfig, PoseCells

__all__ = ["RatSLAMConfig", "RatSLAM"]


@dataclass(frozen=True)
class RatSLAMConfig:
    """The original RatSLAM's configuration, one section per part.

    ``[params.pose_cells] pc_cell_x_size = 0.5`` (or, in a sweep, ``"pose_cells.pc_cell_x_size"``)
    sets a field.

    Presets: ``default`` (OpenRatSLAM's grey templates) and ``colour`` (colour templates, ours).

    Parameters
    ----------
    pose_cells : PoseCellConfig
        The attractor network and the view cells' injection into it.
    local_view : LocalViewConfig
        The view templates.
    experience : ExperienceConfig
        The experience map.
    """

    pose_cells: PoseCellConfig = field(default_factory=PoseCellConfig)
    local_view: LocalViewConfig = field(default_factory=LocalViewConfig)
    experience: ExperienceConfig = field(default_factory=ExperienceConfig)

    def __post_init__(self) -> None:
        for name, cls in (("pose_cells", PoseCellConfig), ("local_view", LocalViewConfig),
                          ("experience", ExperienceConfig)):
            value = getattr(self, name)
            if not isinstance(value, cls):
                raise ValueError(f"RatSLAMConfig.{name} must be a {cls.__name__}, got {type(value).__name__}")

    def relocalisation_knob(self) -> RelocalisationKnob:
        """The setting that sets how readily it relocalises: ``pose_cells.pc_vt_inject_energy``,
        the energy a familiar view injects at the pose cell it was learned at (higher: the
        activity packet moves there sooner; OpenRatSLAM relocalises only by this injection)."""
        return RelocalisationKnob("pose_cells.pc_vt_inject_energy",
                                  (0.02, 0.05, 0.1, 0.15, 0.3, 0.6, 1.2), readier="higher",
                                  unit="activity")


class RatSLAM:
    """The original RatSLAM: pose cells, local view cells and an experience map (camera + odometry)."""

    name = "ratslam"
    uses = frozenset({Sensor.ODOMETRY, Sensor.CAMERA})
    config_class = RatSLAMConfig
    presets = {
        "default": RatSLAMConfig(),
        "colour": RatSLAMConfig(local_view=LocalViewConfig(vt_colour=True)),
    }

    def __init__(self, config: RatSLAMConfig | None = None) -> None:
        self.config = config = estimator_config("RatSLAM", RatSLAMConfig, config)

    def reset(self, initial_pose: Pose2, seed, setup: SensorSetup) -> None:
        """Start at ``initial_pose``; ``seed`` is unused (RatSLAM makes no random choice).

        Raises ``ValueError`` if the crop does not fit the camera's image.
        """
        if not isinstance(initial_pose, Pose2):
            raise ValueError(f"initial_pose must be a Pose2, got {type(initial_pose).__name__}")
        cfg = self.config
        camera = getattr(setup, "camera", None)
        if camera is not None:
            cfg.local_view.crop(camera.height, camera.width)
        pc = cfg.pose_cells
        self._cells = PoseCells(pc, initial_pose.theta)
        self._view = LocalView(cfg.local_view, pc.vt_active_decay, wrap=is_panoramic(camera))
        self._exp = Experiences(cfg.experience, initial_pose.as_array(), (pc.pc_dim_xy, pc.pc_dim_th))
        self._vt: int | None = None
        self._k = 0

    def final_trajectory(self) -> np.ndarray:
        """The experience map's final estimate of every step's pose (module docstring)."""
        if not hasattr(self, "_cells"):
            raise NotResetError("RatSLAM", "final_trajectory")
        return self._exp.final_trajectory()

    def step(self, step: Step) -> Estimate:
        if not hasattr(self, "_cells"):
            raise NotResetError("RatSLAM")
        pc = self.config.pose_cells
        odo = step.odometry
        peak = self._cells.update(odo.dx, odo.dy, odo.dtheta)
        self._exp.accumulate(odo.as_array())
        new, error = 0.0, -1.0
        if step.image is not None:
            vt, err, is_new = self._view.observe(step.image, peak)
            if not is_new:
                energy = self._view.energy(vt, self._vt, pc.pc_vt_inject_energy, pc.vt_recent)
                if energy > 0:
                    self._cells.inject(self._view.cells[vt], energy)
            self._view.restore(pc.pc_vt_restore)
            prev, self._vt = self._vt, vt
            self._exp.act(vt, prev, peak, self._k)
            new, error = float(is_new), (err if np.isfinite(err) else -1.0)
        self._exp.record()
        self._k += 1
        return Estimate(
            pose=Pose2.from_array(self._exp.pose()),
            info={"n_templates": float(self._view.n), "n_experiences": float(self._exp.map.n),
                  "n_closures": float(self._exp.n_closures), "new_template": new,
                  "template_error": float(error)},
        )
