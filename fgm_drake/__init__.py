"""fgm_drake: grasp planning with adaptive fuzzy Gaussian mixture models.

The numpy core (this package without ``fgm_drake.systems``) never imports
pydrake. Typical use::

    from fgm_drake import CameraIntrinsics, segment, plan_grasp
    mask = segment(color, depth, background_color, background_depth)
    labels = segment_objects(color, depth, background_color, background_depth)  # 0, 1..M
    plan = plan_grasp(mask, depth, CameraIntrinsics(525, 525, 319.5, 239.5))
    scene = plan_scene(color, depth, intrinsics)  # every object, no background needed
"""

from fgm_drake.camera import CameraIntrinsics, back_project
from fgm_drake.config import GripperSpec, PlannerConfig
from fgm_drake.grasp_plan import Candidate, Grasp, GraspPlan
from fgm_drake.mixture import ConvergenceWarning, FuzzyGaussianMixture
from fgm_drake.plan_scene import ObjectPlan, ScenePlan, draw_scene, plan_scene, read_camera_file
from fgm_drake.planner import plan_grasp
from fgm_drake.rectangle import GraspRectangle, rectangle_from_gaussian
from fgm_drake.scene import ObjectScene
from fgm_drake.segmentation import intersection_over_union, segment, segment_objects

__all__ = [
    "CameraIntrinsics",
    "Candidate",
    "ConvergenceWarning",
    "FuzzyGaussianMixture",
    "Grasp",
    "GraspPlan",
    "GraspRectangle",
    "GripperSpec",
    "ObjectPlan",
    "ObjectScene",
    "PlannerConfig",
    "ScenePlan",
    "back_project",
    "draw_scene",
    "intersection_over_union",
    "plan_grasp",
    "plan_scene",
    "read_camera_file",
    "rectangle_from_gaussian",
    "segment",
    "segment_objects",
]

__version__ = "0.1.0"
