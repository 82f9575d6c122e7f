"""Drawing a plan in Meshcat: camera frustum, point cloud, ellipses, rectangles, gripper.

Everything is drawn in the world frame under ``/fgm``; the robot, table and
object come from the station's own MeshcatVisualizer.
"""

from __future__ import annotations

import logging

import numpy as np
from pydrake.geometry import Box, Meshcat, MeshcatParams, Rgba
from pydrake.math import RigidTransform
from pydrake.perception import BaseField, Fields, PointCloud

from fgm_drake.camera import back_project
from fgm_drake.models.dimensions import PAD_SIZE_M
from fgm_drake.planner import GraspPlan
from fgm_drake.systems.perception import intrinsics_from_camera_info
from fgm_drake.systems.station import CapturedView, GraspStation

ROOT = "/fgm"
_REJECTED = Rgba(0.9, 0.15, 0.15, 1.0)
_FEASIBLE = Rgba(1.0, 0.6, 0.0, 1.0)
_CHOSEN = Rgba(0.0, 0.85, 0.0, 1.0)
_ELLIPSE = Rgba(0.3, 0.6, 1.0, 1.0)
_JAWS = Rgba(1.0, 1.0, 0.0, 1.0)
# Frustum drawn to this depth [m].
_FRUSTUM_DEPTH_M = 1.3
# Every n-th pixel (both ways) around the object goes into the point cloud,
# out to this distance from the object [m].
_CLOUD_STRIDE = 2
_CLOUD_RADIUS_M = 0.2


def make_meshcat(port: int | None = None, *, announce: bool = True) -> Meshcat:
    """Drake's Meshcat server, listening on localhost only. ``announce``
    False keeps Drake from logging its address (for a server that only
    records HTML replays and is gone when the command ends)."""
    drake_log = logging.getLogger("drake")
    level = drake_log.level
    if not announce:
        drake_log.setLevel(max(level, logging.WARNING))
    try:
        return Meshcat(MeshcatParams(host="localhost", port=port))
    finally:
        drake_log.setLevel(level)


def draw_frustum(meshcat: Meshcat, station: GraspStation, X_WC: RigidTransform) -> None:
    info = station.camera_info
    corners = np.array([[0, 0], [info.width(), 0], [info.width(), info.height()],
                        [0, info.height()]], float)
    intrinsics = intrinsics_from_camera_info(info)
    far = intrinsics.rays(corners) * _FRUSTUM_DEPTH_M
    origin = np.repeat(X_WC.translation()[:, None], 4, axis=1)
    far_W = X_WC.multiply(far.T)
    meshcat.SetLineSegments(f"{ROOT}/camera/rays", origin, far_W, 1.0, Rgba(0.2, 0.2, 0.2, 1))
    loop = np.hstack([far_W, far_W[:, :1]])
    meshcat.SetLine(f"{ROOT}/camera/far", loop, 1.0, Rgba(0.2, 0.2, 0.2, 1))


def draw_point_cloud(meshcat: Meshcat, station: GraspStation, view: CapturedView,
                     mask: np.ndarray, X_WC: RigidTransform) -> None:
    """The camera's points within ``_CLOUD_RADIUS_M`` of the segmented
    object, in their image colours; the object's own points all of them."""
    intrinsics = intrinsics_from_camera_info(station.camera_info)
    points, valid = back_project(view.depth, intrinsics)
    if mask.any() and (valid & mask).any():
        centre = np.median(points[valid & mask], axis=0)
        near = np.linalg.norm(np.where(valid[..., None], points, np.inf) - centre, axis=2)
        valid &= near < _CLOUD_RADIUS_M
    else:
        valid &= view.depth < 3.0
    step = np.zeros_like(valid)
    step[::_CLOUD_STRIDE, ::_CLOUD_STRIDE] = True
    chosen = valid & (step | mask)
    cloud = PointCloud(int(chosen.sum()), Fields(BaseField.kXYZs | BaseField.kRGBs))
    cloud.mutable_xyzs()[:] = X_WC.multiply(points[chosen].T)
    cloud.mutable_rgbs()[:] = view.color[chosen].T
    meshcat.SetObject(f"{ROOT}/point_cloud", cloud, point_size=0.003)


def _pixels_to_world(plan: GraspPlan, station: GraspStation, uv: np.ndarray, height_m: float,
                     X_WC: RigidTransform) -> np.ndarray:
    intrinsics = intrinsics_from_camera_info(station.camera_info)
    p_C = plan.support_plane.intersect(uv, height_m, intrinsics)
    return X_WC.multiply(p_C.T)


def draw_plan(meshcat: Meshcat, station: GraspStation, plan: GraspPlan,
              X_WC: RigidTransform) -> None:
    """Ellipses (2 sigma) of every K tried, every candidate rectangle, and the
    chosen grasp, drawn on the object's top surface."""
    meshcat.Delete(f"{ROOT}/plan")
    if plan.support_plane is None:
        return
    height = plan.grasp.candidate.top_height_m if plan.grasp else (
        plan.candidates[0].top_height_m if plan.candidates else 0.0)
    angles = np.linspace(0, 2 * np.pi, 48)
    for fit in plan.fits:
        for i, (mean, covariance) in enumerate(zip(fit.means, fit.covariances, strict=True)):
            eigenvalues, eigenvectors = np.linalg.eigh(covariance)
            radii = 2.0 * np.sqrt(np.maximum(eigenvalues, 0.0))
            circle = np.stack([np.cos(angles), np.sin(angles)], axis=1) * radii
            uv = mean + circle @ eigenvectors.T
            meshcat.SetLine(f"{ROOT}/plan/K{fit.k}/ellipse{i}",
                            _pixels_to_world(plan, station, uv, height, X_WC), 2.0, _ELLIPSE)
    chosen = plan.grasp.candidate if plan.grasp else None
    for n, c in enumerate(plan.candidates):
        corners = c.rectangle.corners()
        loop = np.vstack([corners, corners[:1]])
        color = _CHOSEN if c is chosen else (_FEASIBLE if c.feasible else _REJECTED)
        meshcat.SetLine(f"{ROOT}/plan/K{c.k}/rectangle{n}",
                        _pixels_to_world(plan, station, loop, c.top_height_m, X_WC),
                        4.0 if c is chosen else 2.0, color)
    if chosen is not None:
        jaws = chosen.rectangle.jaw_segments()
        for j, segment in enumerate(jaws):
            meshcat.SetLine(f"{ROOT}/plan/jaw{j}",
                            _pixels_to_world(plan, station, segment, chosen.top_height_m, X_WC),
                            6.0, _JAWS)


def draw_gripper_target(meshcat: Meshcat, X_WG: RigidTransform, opening_m: float) -> None:
    """Two finger pads and a palm at the target pose: G's +z approaches, +y closes."""
    path = f"{ROOT}/gripper_target"
    meshcat.SetTransform(path, X_WG)
    finger = Box(*PAD_SIZE_M)
    # The pads' inner faces at +-opening/2, their tips at the tool frame.
    half_thickness, half_length = PAD_SIZE_M[1] / 2, PAD_SIZE_M[2] / 2
    for side, sign in (("left", 1.0), ("right", -1.0)):
        meshcat.SetObject(f"{path}/{side}_finger", finger, Rgba(0.1, 0.8, 0.1, 0.6))
        meshcat.SetTransform(f"{path}/{side}_finger", RigidTransform(
            [0.0, sign * (opening_m / 2 + half_thickness), -half_length]))
    meshcat.SetObject(f"{path}/palm", Box(0.03, opening_m + 0.03, 0.02),
                      Rgba(0.1, 0.8, 0.1, 0.6))
    meshcat.SetTransform(f"{path}/palm", RigidTransform([0.0, 0.0, -0.1]))


def show_view(meshcat: Meshcat, station: GraspStation, context, view: CapturedView,
              plan: GraspPlan) -> None:
    """Publishes the scene and draws everything about one planned view."""
    station.ForcedPublish(context)
    X_WC = station.X_WC(context)
    draw_frustum(meshcat, station, X_WC)
    mask = station.mask(context)
    draw_point_cloud(meshcat, station, view, mask, X_WC)
    draw_plan(meshcat, station, plan, X_WC)
    meshcat.Delete(f"{ROOT}/gripper_target")
    if plan.grasp is not None:
        X_WG = station.X_WG(context)
        draw_gripper_target(meshcat, X_WG, plan.grasp.opening_m)
    target = station.object_pose(context).translation()
    # Look from across the table, front left of the robot.
    meshcat.SetCameraPose(target + np.array([0.35, 0.3, 0.3]), target)
