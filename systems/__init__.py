"""Drake systems around the fgm_drake planner (importable as ``fgm_drake.systems``).

- :mod:`fgm_drake.systems.perception`: LeafSystems ``RgbdSegmenter``,
  ``FuzzyGmmGraspPlanner``, ``GraspToGripperPose``, ``KinectDepthNoise``.
- :mod:`fgm_drake.systems.scenario`: the scenario schema and loader.
- :mod:`fgm_drake.systems.station`: the diagram builder.

This is the only part of fgm_drake that imports pydrake.
"""
