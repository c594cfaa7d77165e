"""RatSLAM 2.0, the grid-hippocampal SLAM model: grid modules, scaffold, memory, senses, and its two loops.

Built on :mod:`ratslam2.core` and nothing else of the project.
"""
