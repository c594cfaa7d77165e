"""The framework's core: what every estimator, scenario and analysis shares.

The estimator contract (:mod:`~ratslam2.core.interface`, :mod:`~ratslam2.core.setup`,
:mod:`~ratslam2.core.readouts`, :mod:`~ratslam2.core.contract`), configuration building
(:mod:`~ratslam2.core.config`), and the numerical kernels more than one estimator uses: SE(2)
arithmetic and angles, run seeds, the pose-graph solve and the experience map over it, image and
panorama kernels. It imports numpy and scipy and nothing else of the project; ``baselines`` and
``scenarios`` import only this package (``tests/test_layering.py``).
"""
