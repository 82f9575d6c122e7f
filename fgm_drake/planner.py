"""The adaptive-K grasp planner (paper Sect. 4.3 and Eq. 25), by job:

- ``fgm_drake/grasp_plan.py``: what a plan holds (:class:`Candidate`,
  :class:`Grasp`, :class:`MixtureFit`, :class:`GraspPlan`);
- ``fgm_drake/scene.py``: the measurements every candidate shares
  (:class:`ObjectScene`: mask in, object points, support plane, heights,
  widths, finger overlaps and poses out);
- ``fgm_drake/search.py``: :func:`plan_grasp`, the search over K and the
  exhaustive baseline.

This module hands on their public names, as it held them before the split.
"""

from fgm_drake.grasp_plan import Candidate, Grasp, GraspPlan, MixtureFit
from fgm_drake.scene import ObjectScene
from fgm_drake.search import plan_grasp

__all__ = ["Candidate", "Grasp", "GraspPlan", "MixtureFit", "ObjectScene", "plan_grasp"]
