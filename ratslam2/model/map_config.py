"""RatSLAM 2.0's experience-map configuration: the map's own settings and what the map loop adds.

The map itself (:class:`ratslam2.core.experience_map.ExperienceMap`) takes an
:class:`~ratslam2.core.experience_map.ExperienceGraphConfig`; :meth:`ExperienceMapConfig.graph`
gives it the fields it needs. The others say when RatSLAM 2.0 uses the map and how its loop
recognises a node.
"""

from __future__ import annotations

from dataclasses import dataclass

from ratslam2.core.config import check_integer, check_positive
from ratslam2.core.experience_map import ExperienceGraphConfig

__all__ = ["ExperienceMapConfig"]

_GRAPH = ExperienceGraphConfig()  # the map's defaults, which RatSLAM 2.0 keeps


@dataclass(frozen=True)
class ExperienceMapConfig:
    """Configuration of RatSLAM 2.0's experience map (our addition; off in the report's configuration).

    The drift model (variances of a link's odometry, and of the map pose since the last loop
    closure) defaults to the Husky's skid-steer slip in the physics scenarios, fitted as
    ``docs/findings.md`` says.

    Parameters
    ----------
    enabled : bool
        Whether the estimate comes from the map (the current node's pose composed with the
        odometry since) rather than from the grid decode.
    recognition_sigma, recognition_heading : float
        Uncertainty (m, rad; > 0) of recognising a node: the label is a grid cell (0.3 m and 9
        degrees in Table 3's modules on a 10 m arena), and a view is recognised over a range of
        headings (``docs/findings.md``).
    drift, drift_turn : float
        Position variance per metre driven and per radian turned (m^2/m, m^2/rad; > 0).
    heading_drift, heading_drift_path : float
        Heading variance per radian turned and per metre driven (rad^2/rad, rad^2/m; > 0).
    label_tolerance : float
        How far (cells, per axis) two labels may be apart and name one place (the wake test:
        :meth:`~ratslam2.core.experience_map.ExperienceMap.in_wake`,
        :meth:`~ratslam2.core.experience_map.ExperienceMap.candidates`).
    propose : str
        Where candidate nodes come from: ``"memory"`` (the ``proposals`` nodes whose labels the
        grid code recalled by the hippocampal-sensory memory supports most:
        :meth:`~ratslam2.core.experience_map.ExperienceMap.recalled_nodes`) or ``"views"`` (every
        node: classic RatSLAM's local view cells, an ablation that shows what a perfect recall
        would give). The candidate whose stored view is most like the view is recognised if the
        similarity reaches ``view_match``.
    place : str
        What names a node's place: ``"grid"`` (the grid code's label, the cells of the grid's
        position when the node was stored, which the memory is taught and recalls) or ``"pose"``
        (the map pose, as the original RatSLAM's experiences are named by their pose-cell
        coordinates: nothing is stored in the memory, no grid label is formed, and the store
        limits are measured on the map pose, in the grid's cells; an ablation that shows what
        the grid code adds). ``"pose"`` needs ``propose = "views"``: without grid
        labels the memory has nothing to recall.
    proposals : int
        Candidates the memory proposes (>= 1).
    view_match : float
        Cosine similarity (of views less the running mean view, in (-1, 1]) of the view and a
        candidate node's stored view needed to recognise the node.
    gate : float
        Squared Mahalanobis distance of a recognition from the map pose beyond which the drift
        model cannot explain it (> 0; 16.27 is chi-square with 3 degrees of freedom at 0.999).
    solve_above : float
        Squared whitened residual (>= 0; chi-square, 3 degrees of freedom) of a loop closure's
        link at the current poses below which the graph is not solved again (0: every closure).
    drift_from_setup : bool
        Take the drift model from the robot's calibrated odometry noise
        (``SensorSetup.odometry_noise``: its per-step variances) instead of ``drift`` ...
        ``heading_drift_path``, where the setup has one.
    closure_contradiction : float
        Largest distance of a recognised node from the map pose that a loop closure may bridge,
        in units of the relocalisation thresholds (``relocalisation.distance`` m and
        ``relocalisation.heading`` rad; > 0). A farther recognition is evidence of a reset.

    Every field is ours (the report has no experience map); the drift defaults are fitted as
    said above, the others chosen on ``square-loop`` and ``long-tour`` (``docs/findings.md``).
    """

    enabled: bool = False
    recognition_sigma: float = _GRAPH.recognition_sigma
    recognition_heading: float = _GRAPH.recognition_heading
    drift: float = _GRAPH.drift
    drift_turn: float = _GRAPH.drift_turn
    heading_drift: float = _GRAPH.heading_drift
    heading_drift_path: float = _GRAPH.heading_drift_path
    label_tolerance: float = _GRAPH.label_tolerance
    view_match: float = 0.9
    propose: str = "memory"
    place: str = "grid"
    proposals: int = 8
    gate: float = 16.27
    closure_contradiction: float = 1.0
    drift_from_setup: bool = False
    solve_above: float = _GRAPH.solve_above

    def __post_init__(self) -> None:
        for name in ("enabled", "drift_from_setup"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"experience_map.{name} must be true or false, got {getattr(self, name)!r}")
        for name in ("recognition_sigma", "recognition_heading", "drift", "drift_turn", "heading_drift",
                     "heading_drift_path", "gate", "closure_contradiction"):
            check_positive("experience_map", name, getattr(self, name))
        check_positive("experience_map", "label_tolerance", self.label_tolerance, allow_zero=True)
        check_positive("experience_map", "solve_above", self.solve_above, allow_zero=True)
        if self.propose not in ("memory", "views"):
            raise ValueError(f"experience_map.propose must be one of memory, views, got {self.propose!r}")
        if self.place not in ("grid", "pose"):
            raise ValueError(f"experience_map.place must be one of grid, pose, got {self.place!r}")
        if self.place == "pose" and self.propose != "views":
            raise ValueError(f"experience_map.place = pose needs experience_map.propose = views (the memory "
                             f"recalls grid labels, and a pose-named node has none), got {self.propose!r}")
        check_integer("experience_map", "proposals", self.proposals, minimum=1)
        v = self.view_match
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not -1.0 < v <= 1.0:
            raise ValueError(f"experience_map.view_match must be in (-1, 1], got {v!r}")
        object.__setattr__(self, "_graph", ExperienceGraphConfig(
            recognition_sigma=self.recognition_sigma, recognition_heading=self.recognition_heading,
            drift=self.drift, drift_turn=self.drift_turn, heading_drift=self.heading_drift,
            heading_drift_path=self.heading_drift_path, label_tolerance=self.label_tolerance,
            solve_above=self.solve_above))

    def graph(self) -> ExperienceGraphConfig:
        """The experience map's own configuration (the fields it reads)."""
        return self._graph

    def odometry_variance(self, path: float, turn: float) -> tuple[float, float]:
        """Variance (m^2 per axis, rad^2) of odometry over ``path`` m and ``turn`` rad
        (:meth:`ratslam2.core.experience_map.ExperienceGraphConfig.odometry_variance`)."""
        return self._graph.odometry_variance(path, turn)
