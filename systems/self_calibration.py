"""Self-calibration: the head camera measured against the robot's own arm.

Once per trial, before the views, the left arm is posed at
:data:`CALIBRATION_ARM_Q`, reaching over the table into the camera's view.
The robot knows where every one of its links then is (forward kinematics in
the world frame W, its base), so it can render the depth image it expects
from where it believes the camera is, ``X_WCb``. The camera's real depth
image of the arm is measured from the true pose ``X_WC``. Registering the
measured points onto the expected ones (point-to-plane ICP, robot pixels
only) gives ``X_CbC``, the pose of the true camera in the believed one; its
inverse is the estimated calibration error ``X_CCb`` (the error the
simulation injected is ``X_WCb = X_WC * X_CCb``).

Why this frame: a measured point ``p_C`` and its model point in the believed
frame are related by ``p_Cb = X_CbC * p_C`` exactly, whatever the error, so
the registration solves for the error directly in the camera's own frame.

Simulation shortcuts, stated: the arm is put at the calibration pose in the
context (and its joint positions restored afterwards) instead of being
driven there by the PD controllers, so the trial's physics is unchanged; and
the expected view is rendered by the simulator's own renderer with the
scene's geometry, of which only the robot's pixels (by render label) are
used, which a real robot can render from its own model.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import Context
from scipy import ndimage
from scipy.spatial import cKDTree

from fgm_drake.camera import CameraIntrinsics, back_project
from fgm_drake.models.dimensions import TABLE_TOP_Z_M
from fgm_drake.systems.perception import depth_array, intrinsics_from_camera_info
from fgm_drake.systems.station import GraspStation

logger = logging.getLogger(__name__)

# The left arm reaching over the table towards the camera, its gripper open
# 0.26 m above the table top near the middle of the object region (IK for
# the tool at (0.60, 0.25, 1.02) m, turned 0.5 rad about two axes from
# straight down so the camera sees the forearm along its length, the wrist
# and the gripper from the side):
# 7 arm joints [rad], then the 2 fingers [m] (open 8 cm, so the camera
# sees both pads apart).
CALIBRATION_ARM_Q = (0.383, -0.823, -1.149, 2.063, 0.368, 0.581, 0.972, 0.04, 0.04)
# How far the believed view may be off the true one, in pixels: measured
# pixels this far outside the expected robot silhouette are not the robot.
# 1 degree of error moves the image by 9 px at f = 525 px; 4 degrees and
# 2 cm at 0.8 m give about 50.
_SEARCH_MARGIN_PX = 50
# ICP: pairs farther apart than this are not the same surface [m]; the
# bound shrinks from the first to the last as the estimate improves.
_FIRST_MATCH_DISTANCE_M = 0.08
_LAST_MATCH_DISTANCE_M = 0.006
_MAX_ITERATIONS = 60
# Converged when an iteration turns less than this [rad] and moves less [m].
_CONVERGED_TURN_RAD = 1e-6
_CONVERGED_MOVE_M = 1e-6
# At most this many measured points near the arm take part (evenly spaced
# pixels: the cost of ICP, not its accuracy, grows with them).
_MAX_MEASURED_POINTS = 12000
# At most this many measured table-top points take part.
_MAX_TABLE_POINTS = 4000
# Neighbouring expected points farther apart than this in depth lie across
# an edge: no normal is taken there [m].
_NORMAL_EDGE_STEP_M = 0.01


@dataclass(frozen=True)
class SelfCalibration:
    """What the registration found.

    ``X_CCb``: the estimated calibration error (the believed camera frame Cb
    in the true one C). ``rms_m``: root mean square point-to-plane distance
    of the matched pairs at the end [m]. ``matched``: how many measured
    points were matched; ``iterations``: ICP iterations run.
    """

    X_CCb: RigidTransform
    rms_m: float
    matched: int
    iterations: int


def robot_render_labels(station: GraspStation) -> np.ndarray:
    """The render labels (int) of the robot's visual geometry: its bodies'
    indices, as MultibodyPlant labels them."""
    plant = station.plant
    inspector = station.scene_graph.model_inspector()
    labels = set()
    for index in plant.GetBodyIndices(station.robot):
        for geometry_id in plant.GetVisualGeometriesForBody(plant.get_body(index)):
            properties = inspector.GetPerceptionProperties(geometry_id)
            if properties is not None and properties.HasProperty("label", "id"):
                labels.add(int(properties.GetProperty("label", "id")))
    return np.array(sorted(labels))


def surface_normals(points: np.ndarray, usable: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals of an organised point cloud, facing the camera.

    Parameters
    ----------
    points : (H, W, 3) camera-frame points [m] (NaN where invalid).
    usable : (H, W) bool, the pixels that belong to the surface.

    Returns
    -------
    normals : (H, W, 3), from the central differences of the four
        neighbours; NaN where a neighbour is unusable or across a depth step.
    has_normal : (H, W) bool.
    """
    right, left = np.roll(points, -1, axis=1), np.roll(points, 1, axis=1)
    down, up = np.roll(points, -1, axis=0), np.roll(points, 1, axis=0)
    normals = np.cross(right - left, down - up)
    neighbours = (np.roll(usable, -1, 1) & np.roll(usable, 1, 1) & np.roll(usable, -1, 0)
                  & np.roll(usable, 1, 0) & usable)
    neighbours[0, :] = neighbours[-1, :] = neighbours[:, 0] = neighbours[:, -1] = False
    steps = np.stack([right, left, down, up])[..., 2] - points[None, ..., 2]
    with np.errstate(invalid="ignore"):
        smooth = np.all(np.abs(steps) < _NORMAL_EDGE_STEP_M, axis=0)
    length = np.linalg.norm(normals, axis=2)
    has_normal = neighbours & smooth & (length > 0)
    normals = normals / np.where(has_normal, length, np.nan)[..., None]
    # Towards the camera (the origin): n . p < 0.
    flip = np.sum(normals * points, axis=2) > 0
    normals[flip] *= -1.0
    return normals, has_normal


def register_point_to_plane(
    measured: np.ndarray, expected: np.ndarray, expected_normals: np.ndarray,
    plane_points: np.ndarray | None = None, plane: tuple[np.ndarray, float] | None = None,
) -> tuple[RigidTransform, float, int, int]:
    """Point-to-plane ICP: the rigid transform ``X_EM`` that best maps the
    measured points onto the expected surface (and, optionally, a second
    set of measured points onto a known plane).

    Parameters
    ----------
    measured : (N, 3) points in frame M [m].
    expected : (K, 3) points in frame E [m], with unit ``expected_normals``
        (K, 3).
    plane_points : (P, 3) more points in frame M [m] that lie on ``plane``,
        ``(normal_E (3,), offset_m)`` with ``normal_E . p_E + offset_m = 0``.

    Returns
    -------
    ``(X_EM, rms_m, matched, iterations)``: each iteration pairs every
    measured point with its nearest expected point (a plane point with its
    foot on the plane), keeps pairs closer than a bound that shrinks from
    8 cm to 6 mm (and to three times the median distance), and solves the
    linearised small-angle least squares ``sum ((p + w x p + t - q) . n)^2``
    for the turn ``w`` [rad] and shift ``t`` [m].
    """
    tree = cKDTree(expected)
    if plane_points is None:
        plane_points, plane = np.zeros((0, 3)), (np.array([0.0, 0.0, 1.0]), 0.0)
    plane_normal, plane_offset = np.asarray(plane[0], dtype=float), float(plane[1])
    R = np.eye(3)
    p = np.zeros(3)
    rms, matched, iteration = float("nan"), 0, 0
    bounds = np.geomspace(_FIRST_MATCH_DISTANCE_M, _LAST_MATCH_DISTANCE_M, _MAX_ITERATIONS // 2)
    for iteration in range(1, _MAX_ITERATIONS + 1):
        moved = measured @ R.T + p
        distance, nearest = tree.query(moved, distance_upper_bound=_FIRST_MATCH_DISTANCE_M)
        found = np.isfinite(distance)
        bound = bounds[min(iteration - 1, len(bounds) - 1)]
        if np.any(found):
            bound = max(min(bound, 3.0 * float(np.median(distance[found]))),
                        _LAST_MATCH_DISTANCE_M)
        keep = found & (distance < bound)
        on_plane = plane_points @ R.T + p
        height = on_plane @ plane_normal + plane_offset
        keep_plane = np.abs(height) < bound
        matched = int(np.count_nonzero(keep))
        if matched < 6:
            raise ValueError(f"self-calibration matched only {matched} measured points to the "
                             "robot's expected view; is the arm in the camera's view?")
        source = np.vstack([moved[keep], on_plane[keep_plane]])
        normals = np.vstack([expected_normals[nearest[keep]],
                             np.tile(plane_normal, (np.count_nonzero(keep_plane), 1))])
        residual = np.concatenate([
            np.sum((expected[nearest[keep]] - moved[keep]) * normals[:matched], axis=1),
            -height[keep_plane]])
        rows = np.hstack([np.cross(source, normals), normals])
        step, *_ = np.linalg.lstsq(rows, residual, rcond=None)
        rms = float(np.sqrt(np.mean(residual**2)))
        turn, shift = step[:3], step[3:]
        angle = np.linalg.norm(turn)
        dR = _rotation_from_vector(turn) if angle > 0 else np.eye(3)
        R, p = dR @ R, dR @ p + shift
        if (angle < _CONVERGED_TURN_RAD and np.linalg.norm(shift) < _CONVERGED_MOVE_M
                and iteration > len(bounds)):
            break
    return RigidTransform(RotationMatrix(R), p), rms, matched, iteration


def _rotation_from_vector(turn: np.ndarray) -> np.ndarray:
    """The rotation matrix of the rotation vector ``turn`` (3,) [rad]."""
    angle = np.linalg.norm(turn)
    k = turn / angle
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def estimate_calibration_error(
    station: GraspStation, context: Context, noise_seed: int, *, use_table_plane: bool = True
) -> SelfCalibration:
    """Poses the arm at :data:`CALIBRATION_ARM_Q`, compares the camera's depth
    image (noisy, from ``noise_seed``) with the view expected from the
    believed camera pose, and returns the estimated calibration error.

    The measured points near the expected robot silhouette are registered
    onto the expected robot surface, and at the same time the measured
    table top onto the known table plane (level, ``TABLE_TOP_Z_M`` high):
    the arm alone fixes the turn about the vertical and the horizontal
    shift, but leaves a turn about the camera's own axes nearly
    interchangeable with a shift (every arm point is about as far away);
    the table top, which spans a wide range of distances, tells them apart.

    ``use_table_plane=False`` registers the arm alone. The robot's joint positions
    in ``context`` are restored before it returns; the depth noise seed
    stays ``noise_seed``. Raises ValueError when the arm is not in view.
    """
    plant = station.plant
    plant_context = plant.GetMyMutableContextFromRoot(context)
    q_before = plant.GetPositions(plant_context, station.robot)
    if len(CALIBRATION_ARM_Q) != len(q_before):
        raise ValueError(f"CALIBRATION_ARM_Q has {len(CALIBRATION_ARM_Q)} positions; the robot "
                         f"has {len(q_before)}")
    plant.SetPositions(plant_context, station.robot, np.array(CALIBRATION_ARM_Q))
    try:
        station.set_noise_seed(context, noise_seed)
        measured_depth = depth_array(
            station.port("depth_image").Eval(station.perception_context(context)))
        X_WCb = station.X_WC(context) @ station.to_gripper_pose.calibration_error(
            station.to_gripper_pose.GetMyContextFromRoot(context))
        expected_depth, expected_labels = _render_expected_view(
            station, station.perception_context(context), X_WCb)
    finally:
        plant.SetPositions(plant_context, station.robot, q_before)
    # The table plane z = TABLE_TOP_Z_M in the believed camera frame.
    table_normal_Cb = X_WCb.rotation().inverse() @ np.array([0.0, 0.0, 1.0])
    table_plane_Cb = (table_normal_Cb, float(X_WCb.translation()[2] - TABLE_TOP_Z_M))
    return _register_views(
        measured_depth, expected_depth,
        np.isin(expected_labels, robot_render_labels(station)),
        (expected_labels == _table_render_label(station)) & use_table_plane, table_plane_Cb,
        intrinsics_from_camera_info(station.camera_info))


def _table_render_label(station: GraspStation) -> int:
    plant = station.plant
    body = plant.GetBodyByName("table")
    inspector = station.scene_graph.model_inspector()
    (geometry_id, *_) = plant.GetVisualGeometriesForBody(body)
    return int(inspector.GetPerceptionProperties(geometry_id).GetProperty("label", "id"))


def _render_expected_view(station: GraspStation, context: Context,
                          X_WCb: RigidTransform) -> tuple[np.ndarray, np.ndarray]:
    """The depth [m] and render labels, (H, W) each, that the camera would
    see from ``X_WCb``, noise-free."""
    scene_graph = station.scene_graph
    query = scene_graph.get_query_output_port().Eval(
        scene_graph.GetMyContextFromRoot(context))
    depth_camera = station.sensor.default_depth_render_camera()
    color_camera = station.sensor.default_color_render_camera()
    world = scene_graph.world_frame_id()
    X_WS_depth = X_WCb @ depth_camera.core().sensor_pose_in_camera_body()
    X_WS_color = X_WCb @ color_camera.core().sensor_pose_in_camera_body()
    depth = depth_array(query.RenderDepthImage(depth_camera, world, X_WS_depth))
    labels = np.array(query.RenderLabelImage(color_camera, world, X_WS_color).data[..., 0])
    return depth, labels


def _evenly_spaced(indices: np.ndarray, limit: int) -> np.ndarray:
    return indices[::max(1, len(indices) // limit)]


def _register_views(measured_depth: np.ndarray, expected_depth: np.ndarray,
                    expected_robot: np.ndarray, expected_table: np.ndarray,
                    table_plane_Cb: tuple[np.ndarray, float],
                    intrinsics: CameraIntrinsics) -> SelfCalibration:
    """ICP of the measured depth near the expected robot silhouette onto the
    expected robot surface, and of the measured table top onto its plane.
    Images (H, W): depths [m], ``expected_robot`` and ``expected_table``
    bool; ``table_plane_Cb`` is ``(normal (3,), offset [m])`` in Cb."""
    expected_points, expected_valid = back_project(expected_depth, intrinsics)
    normals, has_normal = surface_normals(expected_points, expected_robot & expected_valid)
    if np.count_nonzero(has_normal) < 100:
        raise ValueError("self-calibration: the robot is not in the camera's expected view")
    near_robot = ndimage.distance_transform_edt(~expected_robot) <= _SEARCH_MARGIN_PX
    # The table top well inside its outline (not its edge faces or legs).
    table_top = ndimage.distance_transform_edt(expected_table) > _SEARCH_MARGIN_PX
    measured_points, measured_valid = back_project(measured_depth, intrinsics)
    measured_points = measured_points.reshape(-1, 3)
    robot_pixels = np.flatnonzero(near_robot & measured_valid)
    table_pixels = np.flatnonzero(table_top & ~near_robot & measured_valid)
    X_CbC, rms, matched, iterations = register_point_to_plane(
        measured_points[_evenly_spaced(robot_pixels, _MAX_MEASURED_POINTS)],
        expected_points[has_normal], normals[has_normal],
        measured_points[_evenly_spaced(table_pixels, _MAX_TABLE_POINTS)], table_plane_Cb)
    logger.debug("self-calibration: %d points matched, rms %.2f mm, %d iterations",
                 matched, rms * 1000, iterations)
    return SelfCalibration(X_CbC.inverse(), rms, matched, iterations)


def self_calibrate(station: GraspStation, context: Context, noise_seed: int) -> SelfCalibration:
    """Estimates the calibration error (:func:`estimate_calibration_error`)
    and hands it to the station's GraspToGripperPose, which takes it out of
    the believed camera pose from then on."""
    calibration = estimate_calibration_error(station, context, noise_seed)
    station.to_gripper_pose.set_estimated_calibration_error(
        station.to_gripper_pose.GetMyMutableContextFromRoot(context), calibration.X_CCb)
    return calibration
