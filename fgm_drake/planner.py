"""The adaptive-K grasp planner (paper Sect. 4.3 and Eq. 25), by job:

- ``fgm_drake/grasp_plan.py``: what a plan holds (:class:`Candidate`,
  :class:`Grasp`, :class:`MixtureFit`, :class:`GraspPlan`);
- ``fgm_drake/scene.py``: the measurements every candidate shares
  (:class:`ObjectScene`: mask in, object points, support plane, heights,
  widths, finger overlaps and poses out);
- ``fgm_drake/search.py``: the search over K and the exhaustive baseline;
- ``fgm_drake/compile_kernels.py``: the numba kernels, loaded once per
  process before the first plan's clock.

:func:`plan_grasp` here is the entry point (``fgm_drake.plan_grasp``): it
loads the kernels (:func:`fgm_drake.compile_kernels.ready`), then plans
(:func:`fgm_drake.search.plan_grasp`). This module also hands on the
public names of the modules above.
"""

from __future__ import annotations

import numpy as np

from fgm_drake import search
from fgm_drake.camera import CameraIntrinsics
from fgm_drake.config import GripperSpec, PlannerConfig
from fgm_drake.grasp_plan import Candidate, Grasp, GraspPlan, MixtureFit
from fgm_drake.scene import ObjectScene

__all__ = ["Candidate", "Grasp", "GraspPlan", "MixtureFit", "ObjectScene", "plan_grasp"]


def plan_grasp(
    mask: np.ndarray,
    depth: np.ndarray,
    intrinsics: CameraIntrinsics,
    gripper: GripperSpec | None = None,
    config: PlannerConfig | None = None,
    *,
    obstacles: np.ndarray | None = None,
) -> GraspPlan:
    """Plans a parallel-jaw grasp on a segmented object.

    Parameters
    ----------
    mask : (H, W) bool object mask (from :func:`fgm_drake.segment`).
    depth : (H, W) float depth image [m]; 0, NaN or inf where invalid.
    intrinsics : the camera that took ``depth``.
    gripper : opening, finger thickness, grasp depth [m].
    config : planner parameters; the defaults are the paper's.
    obstacles : optional (H, W) bool pixels of other objects (a neighbour in
        clutter): where their 3-D points, and with ``finger_check="hidden"``
        the space hidden behind them, lie under a finger, it lands there too.

    Returns
    -------
    A :class:`GraspPlan`. ``found`` is False, with every candidate's reason,
    when no K up to ``config.k_max`` gives a feasible rectangle.

    Raises
    ------
    ValueError
        For inputs of the wrong type or shape, an empty mask, or no valid
        depth on the object.
    """
    # Loading the compiled kernels is once per process, not part of a plan.
    # (Imported here, not with the package: python -m fgm_drake.compile_kernels
    # runs that module as __main__, which must not be imported before.)
    from fgm_drake import compile_kernels

    compile_kernels.ready()
    return search.plan_grasp(mask, depth, intrinsics, gripper, config, obstacles=obstacles)
