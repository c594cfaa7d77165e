"""The framework's core: what every estimator, scenario and analysis shares.

The estimator contract (:mod:`~ratslam2.core.interface`: steps, estimates, the protocols and what
the framework reads of an estimator; :mod:`~ratslam2.core.measurements`: poses and readings;
:mod:`~ratslam2.core.setup`: what an estimator is told at reset; :mod:`~ratslam2.core.readouts`:
belief read-outs; :mod:`~ratslam2.core.contract`: the conformance suite, run in
:mod:`~ratslam2.core.synthetic`'s simulator-free world), configuration building
(:mod:`~ratslam2.core.config`), and the numerical kernels more than one estimator uses: SE(2)
arithmetic (:mod:`~ratslam2.core.se2`) and angles (:mod:`~ratslam2.core.angles`), run seeds
(:mod:`~ratslam2.core.seeds`), file names (:mod:`~ratslam2.core.paths`), the pose-graph solve
(:mod:`~ratslam2.core.pose_graph`) and the experience map over it
(:mod:`~ratslam2.core.experience_map`), image and panorama kernels (:mod:`~ratslam2.core.images`,
:mod:`~ratslam2.core.panorama`). It imports numpy and scipy and nothing else of the project;
``baselines`` and ``scenarios`` import only this package of ``ratslam2``
(``tests/test_layering.py``).
"""
