"""A station's background view, rendered once where nothing in it can change.

A trial's background view (every object parked out of sight under the
table top, always at the same pose) shows the table and the rest of the
fixed world, and the robot only where its geometry enters the camera's
view; at home it does not. While no geometry that moves (the robot's) can
be seen by either of the camera's render cameras, the clean images (before
the depth noise) are the same in every trial: :class:`BackgroundCache`
keeps them from the first render, and each trial adds its own depth noise
to them (:meth:`~fgm_drake.systems.perception.KinectDepthNoise.noisy`), the
images the renders would give.

The test is conservative: every moving geometry's oriented bounding box
must lie wholly outside one plane of each render camera's view frustum
(its image widened by ``FRUSTUM_MARGIN_PX`` on each side, between its
clipping planes). A box that may reach into the view, a camera on a moving
frame, or a geometry without a bounding box (a half space) means the
background is rendered, as without the cache.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Role
from pydrake.systems.framework import Context

# How far outside the image [pixels] a box must be to count as unseen.
FRUSTUM_MARGIN_PX = 4.0

# The 8 corners of a box of half widths 1, as signs (8, 3).
_CORNER_SIGNS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)],
                         dtype=float)


def frustum_planes(core, margin_px: float = FRUSTUM_MARGIN_PX) -> np.ndarray:
    """The 6 half spaces ``n . p_C + d >= 0`` (6, 4) of a render camera's
    view (a ``RenderCameraCore``) in its camera frame (x right, y down, z
    forward [m]): the near and far clipping planes and the image's four
    edges widened by ``margin_px`` [pixels]."""
    intrinsics, clipping = core.intrinsics(), core.clipping()
    fx, fy = intrinsics.focal_x(), intrinsics.focal_y()
    cx, cy = intrinsics.center_x(), intrinsics.center_y()
    w, h = intrinsics.width(), intrinsics.height()
    m = margin_px
    return np.array([
        [0.0, 0.0, 1.0, -clipping.near()],
        [0.0, 0.0, -1.0, clipping.far()],
        [fx, 0.0, cx + m, 0.0],          # u >= -m
        [-fx, 0.0, w + m - cx, 0.0],     # u <= w + m
        [0.0, fy, cy + m, 0.0],          # v >= -m
        [0.0, -fy, h + m - cy, 0.0],     # v <= h + m
    ])


def boxes_outside(corners_C: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """Whether each box, given by its corners (n, 8, 3) in the camera frame
    [m], lies wholly outside one of the half spaces ``planes`` (6, 4): (n,)
    bool. True means the box cannot be seen; False that it may be."""
    values = corners_C @ planes[:, :3].T + planes[:, 3]   # (n, 8, 6)
    return np.any(np.all(values < 0.0, axis=1), axis=1)


class BackgroundCache:
    """The clean background images of one station, kept while no moving
    geometry can be seen (module docstring)."""

    def __init__(self, station) -> None:
        self._station = station
        inspector, plant = station.scene_graph.model_inspector(), station.plant
        # Geometry that stays put: the world's and that of bodies welded to
        # it (the table, the robot's base), and the parked objects'.
        still = [*plant.GetBodiesWeldedTo(plant.world_body()),
                 *(item.body for item in station.objects)]
        still_frames = {inspector.world_frame_id()} | {
            frame for frame in (plant.GetBodyFrameIdIfExists(body.index()) for body in still)
            if frame is not None}
        self._geometries = [g for g in inspector.GetAllGeometryIds(Role.kPerception)
                            if inspector.GetFrameId(g) not in still_frames]
        corners, self._bounded = [], True
        for geometry in self._geometries:
            obb = inspector.GetObbInGeometryFrame(geometry)
            if obb is None:
                self._bounded = False
                break
            corners.append(obb.pose().multiply((_CORNER_SIGNS * obb.half_width()).T).T)
        # Each moving geometry's box corners in its own frame (n, 8, 3) [m].
        self._corners_G = np.array(corners).reshape(-1, 8, 3)
        self._images: tuple[AbstractValue, AbstractValue] | None = None
        # What the kept images were rendered with: the camera's pose and
        # render cameras, and the scene's geometry version.
        self._kept_with: tuple | None = None

    def _cameras(self, context: Context) -> tuple[Context, tuple]:
        """The camera's sensor context in ``context`` and its colour and
        depth render cameras' cores."""
        sensor = self._station.sensor
        sensor_context = sensor.GetMyContextFromRoot(context)
        return sensor_context, (sensor.GetColorRenderCamera(sensor_context).core(),
                                sensor.GetDepthRenderCamera(sensor_context).core())

    def _query(self, context: Context):
        scene_graph = self._station.scene_graph
        return scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))

    def moving_geometry_unseen(self, context: Context) -> bool:
        """Whether no moving geometry can be seen by the camera in
        ``context``'s state (a simulation context, with or without render
        engines)."""
        sensor = self._station.sensor
        sensor_context, cameras = self._cameras(context)
        if not self._bounded or (sensor.GetParentFrameId(sensor_context)
                                 != self._station.scene_graph.model_inspector().world_frame_id()):
            return False
        query = self._query(context)
        poses = [query.GetPoseInWorld(g) for g in self._geometries]
        R = np.array([X.rotation().matrix() for X in poses]).reshape(-1, 3, 3)
        p = np.array([X.translation() for X in poses]).reshape(-1, 1, 3)
        corners_W = self._corners_G @ R.transpose(0, 2, 1) + p
        X_WB = sensor.GetX_PB(sensor_context)
        for camera in cameras:
            X_CW = X_WB.multiply(camera.sensor_pose_in_camera_body()).inverse()
            corners_C = corners_W @ X_CW.rotation().matrix().T + X_CW.translation()
            if not np.all(boxes_outside(corners_C, frustum_planes(camera))):
                return False
        return True

    def _rendered_with(self, context: Context) -> tuple:
        """The camera's pose and render cameras in ``context``, and its
        scene's geometry version."""
        sensor_context, cameras = self._cameras(context)
        described = []
        for camera in cameras:
            i, clipping = camera.intrinsics(), camera.clipping()
            described.append((camera.renderer_name(), i.width(), i.height(), i.focal_x(),
                              i.focal_y(), i.center_x(), i.center_y(), clipping.near(),
                              clipping.far(),
                              camera.sensor_pose_in_camera_body().GetAsMatrix4().tobytes()))
        X_PB = self._station.sensor.GetX_PB(sensor_context)
        return ((X_PB.GetAsMatrix4().tobytes(), tuple(described)),
                self._query(context).inspector().geometry_version())

    def images(self, context: Context) -> tuple[AbstractValue, AbstractValue] | None:
        """The kept clean colour (ImageRgba8U) and depth (ImageDepth32F [m])
        images, or None before :meth:`keep` or where ``context``'s camera or
        scene geometry differ from theirs."""
        if self._images is None:
            return None
        cameras, version = self._rendered_with(context)
        kept_cameras, kept_version = self._kept_with
        if cameras != kept_cameras or not version.IsSameAs(kept_version, Role.kPerception):
            return None
        return self._images

    def keep(self, context: Context, color, depth) -> None:
        """Keeps copies of a background's clean colour and depth images,
        rendered in ``context``."""
        self._images = (AbstractValue.Make(color), AbstractValue.Make(depth))
        self._kept_with = self._rendered_with(context)
