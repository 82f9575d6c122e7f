"""Drake LeafSystems over the numpy planner: segmentation, planning, gripper pose.

Each system is a thin adapter: it converts Drake images to numpy arrays,
calls :mod:`fgm_drake`, and puts the answer on its output ports. They can be
used alone in any Diagram.
"""

from __future__ import annotations

import logging
import math

import cv2
import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import BasicVector, Context, LeafSystem
from pydrake.systems.sensors import CameraInfo, ImageDepth32F, ImageRgba8U

from fgm_drake.camera import CameraIntrinsics, valid_depth
from fgm_drake.config import GripperSpec, PlannerConfig
from fgm_drake.kinect import KINECT_V1_NOISE, KinectDepthNoiseModel
from fgm_drake.planner import GraspPlan, plan_grasp
from fgm_drake.segmentation import segment, segment_objects

logger = logging.getLogger(__name__)


def color_array(image: ImageRgba8U) -> np.ndarray:
    """A Drake RGBA image as (H, W, 3) uint8 RGB (a copy; OpenCV's, some 25x
    faster than numpy's copy of the strided channels). An empty image (a
    background never captured) gives an empty array, for its caller to say so."""
    data = image.data
    if data.size == 0:
        return np.empty((*data.shape[:2], 3), np.uint8)
    return cv2.cvtColor(data, cv2.COLOR_RGBA2RGB)


def depth_array(image: ImageDepth32F) -> np.ndarray:
    """A Drake depth image as (H, W) float32 metres (a copy); +inf (too far)
    and 0 (too near) stay, and the planner treats them as invalid."""
    return np.array(image.data[..., 0], dtype=np.float32)


def intrinsics_from_camera_info(info: CameraInfo) -> CameraIntrinsics:
    """Drake's CameraInfo as the core's CameraIntrinsics [px]."""
    return CameraIntrinsics(
        info.focal_x(), info.focal_y(), info.center_x(), info.center_y(),
        info.width(), info.height(),
    )


def _input_value(port, context: Context, what: str):
    if not port.HasValue(context):
        raise RuntimeError(
            f"{port.get_system().get_name()}: input port '{port.get_name()}' has no value; "
            f"connect it or fix it ({what})"
        )
    return port.Eval(context)


class RgbdSegmenter(LeafSystem):
    """Segments the object against a background image pair (paper Eq. 2/3).

    Input ports:
      - ``color_image`` (ImageRgba8U)
      - ``depth_image`` (ImageDepth32F, metres)
      - ``background_color_image`` (ImageRgba8U), taken without the object
      - ``background_depth_image`` (ImageDepth32F, metres)

    Output ports:
      - ``mask`` (abstract numpy (H, W) bool array; all False when no object)
      - ``labels`` (abstract numpy (H, W) int32 array: 0 background, 1..M
        the objects in view, touching ones split where the depth jumps; see
        :func:`fgm_drake.segment_objects`). A numpy array, like ``mask``,
        rather than Drake's ImageLabel16I: the planner and the numpy core
        take numpy arrays, so nothing is converted on the way.

    Where either depth image has no valid pixel at all, the colour-only rule
    (Eq. 2) is used instead of failing (and nothing is split).

    With ``PlannerConfig(segmentation="plane")`` no background is read: the
    objects are what stands above the support plane fitted to the depth
    image (:mod:`fgm_drake.support_segmentation`).
    """

    def __init__(self, config: PlannerConfig | None = None) -> None:
        super().__init__()
        self._config = config or PlannerConfig()
        color = AbstractValue.Make(ImageRgba8U())
        depth = AbstractValue.Make(ImageDepth32F())
        self._color_port = self.DeclareAbstractInputPort("color_image", color)
        self._depth_port = self.DeclareAbstractInputPort("depth_image", depth)
        self._background_color_port = self.DeclareAbstractInputPort(
            "background_color_image", color
        )
        self._background_depth_port = self.DeclareAbstractInputPort(
            "background_depth_image", depth
        )
        self.DeclareAbstractOutputPort(
            "mask", lambda: AbstractValue.Make(np.zeros((0, 0), bool)), self._calc_mask
        )
        self.DeclareAbstractOutputPort(
            "labels", lambda: AbstractValue.Make(np.zeros((0, 0), np.int32)),
            self._calc_labels,
        )

    def _calc_mask(self, context: Context, output: AbstractValue) -> None:
        output.set_value(segment(*self._images_and_config(context)))

    def _calc_labels(self, context: Context, output: AbstractValue) -> None:
        output.set_value(segment_objects(*self._images_and_config(context)))

    def _images_and_config(self, context: Context) -> tuple:
        """(color, depth, background_color, background_depth, config) for the core."""
        hint = "capture a background view without the object first"
        color = color_array(_input_value(self._color_port, context, "the camera's colour"))
        depth = depth_array(_input_value(self._depth_port, context, "the camera's depth"))
        if self._config.segmentation == "plane":
            # No background: the support plane is fitted to this depth
            # image (fgm_drake.support_segmentation); the background ports
            # are not read and may stay unconnected.
            return color, depth, None, None, self._config
        background_color = color_array(
            _input_value(self._background_color_port, context, hint)
        )
        background_depth = depth_array(
            _input_value(self._background_depth_port, context, hint)
        )
        if background_color.size == 0 or background_depth.size == 0:
            raise RuntimeError(f"{self.get_name()}: the background images are empty ({hint})")
        config = self._config
        if not (valid_depth(depth).any() and valid_depth(background_depth).any()):
            # Nothing within the depth range (a camera looking at the sky):
            # colour alone decides, and an empty view gives an empty mask.
            logger.warning("%s: no valid depth in view; segmenting by colour only",
                           self.get_name())
            config = config.replace(segmentation="color")
        return color, depth, background_color, background_depth, config


class FuzzyGmmGraspPlanner(LeafSystem):
    """Plans a grasp on the segmented object (paper Sect. 4).

    Input ports:
      - ``mask`` (abstract (H, W) bool array)
      - ``depth_image`` (ImageDepth32F, metres)
      - ``camera_info`` (abstract CameraInfo)
      - ``labels`` (abstract (H, W) int array, 0 background, 1..M objects,
        as :class:`RgbdSegmenter` gives it; optional)

    Which object: with the ``label`` parameter 0 (the default) the planner
    plans on ``mask``, as it always has, and ``labels`` is not read. With
    ``label`` = k >= 1 (the constructor's ``label`` or
    :meth:`set_label` per context) it plans on ``labels == k``, with the
    other labels' pixels as obstacles no finger may land on (their points
    and the space hidden behind them; :func:`fgm_drake.plan_grasp`), and
    ``mask`` may stay unconnected; a label not in the image plans on an
    empty mask (``found`` False, "no object in view").

    Output ports:
      - ``grasp_plan`` (abstract :class:`fgm_drake.GraspPlan`; ``found`` False
        with a reason when the mask is empty or no grasp is feasible)
      - ``X_CG`` (abstract RigidTransform: the gripper tool frame in the
        camera frame; identity when nothing was found)
      - ``opening`` (vector of 1: the opening to command [m]; 0 when none)
    """

    def __init__(
        self,
        gripper: GripperSpec | None = None,
        config: PlannerConfig | None = None,
        *,
        label: int = 0,
    ) -> None:
        super().__init__()
        self._gripper = gripper or GripperSpec()
        self._config = config or PlannerConfig()
        self._mask_port = self.DeclareAbstractInputPort(
            "mask", AbstractValue.Make(np.zeros((0, 0), bool))
        )
        self._depth_port = self.DeclareAbstractInputPort(
            "depth_image", AbstractValue.Make(ImageDepth32F())
        )
        self._camera_info_port = self.DeclareAbstractInputPort(
            "camera_info", AbstractValue.Make(CameraInfo(1, 1, 1.0, 1.0, 0.5, 0.5))
        )
        # Declared last so the older ports keep their indices.
        self._labels_port = self.DeclareAbstractInputPort(
            "labels", AbstractValue.Make(np.zeros((0, 0), np.int32))
        )
        self._label_index = self.DeclareAbstractParameter(
            AbstractValue.Make(_checked_label(label))
        )
        self._plan_port = self.DeclareAbstractOutputPort(
            "grasp_plan",
            lambda: AbstractValue.Make(GraspPlan.nothing("not planned yet")),
            self._calc_plan,
        )
        self.DeclareAbstractOutputPort(
            "X_CG", lambda: AbstractValue.Make(RigidTransform()), self._calc_X_CG
        )
        self.DeclareVectorOutputPort("opening", 1, self._calc_opening)

    def set_label(self, context: Context, label: int) -> None:
        """Plans on ``labels == label`` from now on; 0 plans on ``mask``."""
        context.get_mutable_abstract_parameter(self._label_index).set_value(
            _checked_label(label)
        )

    def label(self, context: Context) -> int:
        return context.get_abstract_parameter(self._label_index).get_value()

    def _calc_plan(self, context: Context, output: AbstractValue) -> None:
        label = self.label(context)
        obstacles = None
        if label == 0:
            mask = _input_value(self._mask_port, context, "the segmenter's mask")
        else:
            labels = np.asarray(_input_value(
                self._labels_port, context, f"the segmenter's labels, to plan on label {label}"
            ))
            mask = labels == label
            # The other objects: no finger may land on them.
            obstacles = (labels != 0) & ~mask
        depth = depth_array(_input_value(self._depth_port, context, "the camera's depth"))
        info = _input_value(self._camera_info_port, context, "the camera's CameraInfo")
        if np.count_nonzero(mask) < self._config.min_object_area_px:
            output.set_value(GraspPlan.nothing("no object in view: the mask is empty"))
            return
        intrinsics = intrinsics_from_camera_info(info)
        output.set_value(plan_grasp(mask, depth, intrinsics, self._gripper, self._config,
                                    obstacles=obstacles))

    def _calc_X_CG(self, context: Context, output: AbstractValue) -> None:
        plan: GraspPlan = self._plan_port.Eval(context)
        output.set_value(RigidTransform() if plan.grasp is None else RigidTransform(
            plan.grasp.X_CG))

    def _calc_opening(self, context: Context, output: BasicVector) -> None:
        plan: GraspPlan = self._plan_port.Eval(context)
        output.SetAtIndex(0, 0.0 if plan.grasp is None else plan.grasp.opening_m)


def _checked_label(label: int) -> int:
    if isinstance(label, bool) or not isinstance(label, (int, np.integer)) or label < 0:
        raise ValueError(
            f"label must be an integer >= 0 (0 = plan on the mask input), got {label!r}"
        )
    return int(label)


class GraspToGripperPose(LeafSystem):
    """Turns the camera-frame grasp into a world-frame gripper target.

    The robot knows the camera only through its calibration, so the target
    is ``X_WG = X_WC_believed * X_CG`` with ``X_WC_believed = X_WC * X_CCb``,
    where ``X_CCb`` is the calibration error (a parameter, identity by
    default; set it per trial with :meth:`set_calibration_error`). When the
    robot has estimated the error (self-calibration, a parameter set with
    :meth:`set_estimated_calibration_error`, identity by default), it
    believes ``X_WC * X_CCb * X_CCb_estimated^-1`` instead.

    With ``known_support_height_m`` (a horizontal support surface at that
    world height, such as a table the robot knows), the believed camera pose
    is first corrected so that the support plane the planner fitted lies
    there: see :func:`correct_with_support_plane`. Not in the paper.

    Input ports:
      - ``grasp_plan`` (abstract GraspPlan)
      - ``X_WC`` (abstract RigidTransform: the camera's true pose in world)

    Output ports:
      - ``X_WG`` (abstract RigidTransform: the tool-frame target; identity
        when no grasp was found)
      - ``opening`` (vector of 1 [m])
      - ``found`` (vector of 1: 1.0 when a grasp was planned, else 0.0)
    """

    def __init__(self, known_support_height_m: float | None = None) -> None:
        super().__init__()
        self._known_support_height_m = known_support_height_m
        self._plan_port = self.DeclareAbstractInputPort(
            "grasp_plan", AbstractValue.Make(GraspPlan.nothing("not planned yet"))
        )
        self._X_WC_port = self.DeclareAbstractInputPort(
            "X_WC", AbstractValue.Make(RigidTransform())
        )
        self._error_index = self.DeclareAbstractParameter(AbstractValue.Make(RigidTransform()))
        self._estimate_index = self.DeclareAbstractParameter(
            AbstractValue.Make(RigidTransform()))
        self.DeclareAbstractOutputPort(
            "X_WG", lambda: AbstractValue.Make(RigidTransform()), self._calc_X_WG
        )
        self.DeclareVectorOutputPort("opening", 1, self._calc_opening)
        self.DeclareVectorOutputPort("found", 1, self._calc_found)

    def set_calibration_error(self, context: Context, X_CCb: RigidTransform) -> None:
        """Sets the pose of the believed camera frame Cb in the true one C."""
        context.get_mutable_abstract_parameter(self._error_index).set_value(X_CCb)

    def calibration_error(self, context: Context) -> RigidTransform:
        return context.get_abstract_parameter(self._error_index).get_value()

    def set_estimated_calibration_error(self, context: Context,
                                        X_CCb_estimated: RigidTransform) -> None:
        """Sets the robot's own estimate of the calibration error, which it
        takes out of its believed camera pose."""
        context.get_mutable_abstract_parameter(self._estimate_index).set_value(X_CCb_estimated)

    def estimated_calibration_error(self, context: Context) -> RigidTransform:
        return context.get_abstract_parameter(self._estimate_index).get_value()

    def believed_X_WC(self, context: Context, X_WC: RigidTransform) -> RigidTransform:
        """Where the robot believes a camera at ``X_WC`` is: through the
        calibration error, less the robot's own estimate of it (before any
        support-plane correction)."""
        return (X_WC @ self.calibration_error(context)
                @ self.estimated_calibration_error(context).inverse())

    def _plan(self, context: Context) -> GraspPlan:
        return _input_value(self._plan_port, context, "the planner's grasp_plan")

    def _calc_X_WG(self, context: Context, output: AbstractValue) -> None:
        plan = self._plan(context)
        if plan.grasp is None:
            output.set_value(RigidTransform())
            return
        X_WCb = self.believed_X_WC(context, _input_value(self._X_WC_port, context,
                                                          "the camera pose"))
        if self._known_support_height_m is not None and plan.support_plane.fitted:
            X_WCb = correct_with_support_plane(
                X_WCb, plan.support_plane.normal_C, plan.support_plane.offset_m,
                self._known_support_height_m)
        output.set_value(X_WCb @ RigidTransform(plan.grasp.X_CG))

    def _calc_opening(self, context: Context, output: BasicVector) -> None:
        plan = self._plan(context)
        output.SetAtIndex(0, 0.0 if plan.grasp is None else plan.grasp.opening_m)

    def _calc_found(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, 1.0 if self._plan(context).found else 0.0)


def correct_with_support_plane(
    X_WCb: RigidTransform, normal_C: np.ndarray, offset_m: float, support_height_m: float
) -> RigidTransform:
    """A believed camera pose corrected against a known horizontal support.

    The camera saw the support plane ``normal_C . p_C + offset_m = 0``
    (``normal_C`` towards the camera). Through ``X_WCb`` it should be the
    plane ``z = support_height_m`` with normal +z. The smallest rotation of
    the camera about its own origin that makes the normals agree, then a
    vertical shift that puts the plane at its height, remove the
    calibration error's roll, pitch and height; a rotation about the
    vertical and a horizontal shift leave the plane unchanged and stay.
    """
    n_W = X_WCb.rotation().matrix() @ np.asarray(normal_C, dtype=float)
    up = np.array([0.0, 0.0, 1.0])
    axis = np.cross(n_W, up)
    sin_angle, cos_angle = np.linalg.norm(axis), float(n_W @ up)
    if sin_angle < 1e-12:
        R_fix = RotationMatrix()
    else:
        R_fix = RotationMatrix(AngleAxis(math.atan2(sin_angle, cos_angle), axis / sin_angle))
    R_WC = R_fix @ X_WCb.rotation()
    p_WC = X_WCb.translation().copy()
    p_W_plane = p_WC + R_WC.matrix() @ (-offset_m * np.asarray(normal_C, dtype=float))
    p_WC[2] += support_height_m - p_W_plane[2]
    return RigidTransform(R_WC, p_WC)


class KinectDepthNoise(LeafSystem):
    """Kinect v1-like depth noise: axial Gaussian noise growing with the
    square of distance, ``sigma = base + quadratic * (z - offset)^2`` [m],
    then disparity quantisation in steps of ``quantization * z^2`` [m].

    Deterministic: the noise is drawn from the seed parameter and the
    context time, so one trial's images can be re-made exactly.

    Input ports:
      - ``depth_image`` (ImageDepth32F, metres)

    Output ports:
      - ``depth_image`` (ImageDepth32F, metres; invalid pixels stay invalid)
    """

    def __init__(
        self,
        *,
        sigma_base_m: float = KINECT_V1_NOISE.sigma_base_m,
        sigma_quadratic_per_m: float = KINECT_V1_NOISE.sigma_quadratic_per_m,
        sigma_offset_m: float = KINECT_V1_NOISE.sigma_offset_m,
        quantization_per_m: float = KINECT_V1_NOISE.quantization_per_m,
        seed: int = 0,
    ) -> None:
        super().__init__()
        self._noise = KinectDepthNoiseModel(sigma_base_m, sigma_quadratic_per_m, sigma_offset_m,
                                            quantization_per_m)
        self._depth_port = self.DeclareAbstractInputPort(
            "depth_image", AbstractValue.Make(ImageDepth32F())
        )
        self._seed_index = self.DeclareAbstractParameter(AbstractValue.Make(int(seed)))
        self.DeclareAbstractOutputPort(
            "depth_image", lambda: AbstractValue.Make(ImageDepth32F()), self._calc_depth
        )

    def set_seed(self, context: Context, seed: int) -> None:
        context.get_mutable_abstract_parameter(self._seed_index).set_value(int(seed))

    def seed(self, context: Context) -> int:
        return context.get_abstract_parameter(self._seed_index).get_value()

    def noisy(self, image: ImageDepth32F, seed: int, time_s: float) -> ImageDepth32F:
        """``image`` with the noise this system adds at seed ``seed`` and
        context time ``time_s`` [s]: its output for that input, computed
        outside a diagram (a background rendered once, noised per trial)."""
        depth = image.data[..., 0]
        rng = np.random.default_rng([seed, int(round(time_s * 1e6))])
        result = ImageDepth32F(image.width(), image.height())
        result.mutable_data[..., 0] = self._noise.apply(depth, rng.standard_normal(depth.shape))
        return result

    def _calc_depth(self, context: Context, output: AbstractValue) -> None:
        output.set_value(self.noisy(self._depth_port.Eval(context), self.seed(context),
                                    context.get_time()))
