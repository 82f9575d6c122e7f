"""Every object in one view: segment, then plan a grasp on each.

Not in the paper (which plans on one object): :func:`plan_scene` labels the
objects (:func:`fgm_drake.segment_objects`, against a background pair or,
without one, above the support plane fitted to the depth image) and plans on
each with :func:`fgm_drake.plan_grasp`, the other objects' pixels as
obstacles no finger may land on. An object that cannot be planned on (no
depth on its pixels, too few pixels) is skipped with the reason, never
raised; :func:`draw_scene` draws every object and grasp on one picture.
:func:`read_camera_file` reads a camera's intrinsics (and its depth unit,
where the file gives it) from the files datasets ship them in.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from scipy import ndimage

from fgm_drake._validation import as_depth, require_same_shape
from fgm_drake.camera import CameraIntrinsics, valid_depth
from fgm_drake.config import GripperSpec, PlannerConfig
from fgm_drake.grasp_plan import GraspPlan
from fgm_drake.overlay import draw_caption
from fgm_drake.planner import plan_grasp
from fgm_drake.segmentation import segment_objects, uses_plane


@dataclass
class ObjectPlan:
    """One labelled object and its plan.

    ``label`` is its number in :attr:`ScenePlan.labels`; ``area_px`` its
    pixels, ``depth_px`` those with a depth reading; ``box_px`` its bounding
    box ``(u0, v0, u1, v1)`` [px] (u1, v1 exclusive); ``centroid_px`` ``(u,
    v)`` [px]. ``plan`` is None when the object was skipped; ``reason``
    says why there is no grasp (skipped, or no feasible rectangle), None
    when one was found.
    """

    label: int
    area_px: int
    depth_px: int
    box_px: tuple[int, int, int, int]
    centroid_px: tuple[float, float]
    plan: GraspPlan | None
    reason: str | None

    @property
    def found(self) -> bool:
        return self.plan is not None and self.plan.found

    def to_dict(self) -> dict:
        """JSON-ready data (the plan's own :meth:`GraspPlan.to_dict` under ``plan``)."""
        return {
            "label": self.label,
            "found": self.found,
            "reason": self.reason,
            "area_px": self.area_px,
            "depth_px": self.depth_px,
            "box_px": list(self.box_px),
            "centroid_px": [float(c) for c in self.centroid_px],
            "plan": None if self.plan is None else self.plan.to_dict(),
        }


@dataclass
class ScenePlan:
    """What :func:`plan_scene` found: the (H, W) int32 label image (0 none,
    1..M objects), one :class:`ObjectPlan` per label in order, how the
    objects were segmented (``"plane"``: without a background; ``"rgbd"``
    or ``"color"``: against the background pair), and the time of each
    stage [ms] (``segment``, ``plan``, ``total``)."""

    labels: np.ndarray
    objects: list[ObjectPlan]
    segmentation: str
    timing_ms: dict[str, float] = field(default_factory=dict)

    @property
    def grasps(self) -> int:
        """How many objects have a grasp."""
        return sum(obj.found for obj in self.objects)

    def to_dict(self) -> dict:
        """JSON-ready data: one entry per object, the counts and the timing."""
        return {
            "segmentation": self.segmentation,
            "objects_found": len(self.objects),
            "grasps_found": self.grasps,
            "objects": [obj.to_dict() for obj in self.objects],
            "timing_ms": {name: float(ms) for name, ms in self.timing_ms.items()},
        }


def plan_scene(
    color: np.ndarray,
    depth: np.ndarray,
    intrinsics: CameraIntrinsics,
    *,
    background_color: np.ndarray | None = None,
    background_depth: np.ndarray | None = None,
    workspace: np.ndarray | None = None,
    gripper: GripperSpec | None = None,
    config: PlannerConfig | None = None,
) -> ScenePlan:
    """Segments every object in view and plans a grasp on each.

    Parameters
    ----------
    color : (H, W, 3) uint8 RGB.
    depth : (H, W) float depth [m]; 0, NaN or inf where the sensor has no
        reading.
    intrinsics : the camera that took ``depth``.
    background_color, background_depth : the background pair (paper Eq.
        2-3); both None (the default) to segment without one, above the
        support plane fitted to ``depth``.
    workspace : optional (H, W) bool: no object outside it.
    gripper, config : as for :func:`fgm_drake.plan_grasp`.

    Returns
    -------
    A :class:`ScenePlan`. An object with fewer than
    ``config.min_object_area_px`` pixels with depth is skipped with that
    reason; an object the planner refuses (its ValueError) gets the
    message as its reason; neither raises.

    Raises
    ------
    ValueError
        For images of the wrong type or size (named in the message).
    """
    config = config or PlannerConfig()
    gripper = gripper or GripperSpec()
    depth = as_depth(depth, "depth")
    require_same_shape({"color": np.asarray(color)[..., 0], "depth": depth})
    intrinsics.check_image_shape(depth.shape, "depth")
    start = time.perf_counter()
    labels = segment_objects(color, depth, background_color, background_depth, config,
                             workspace=workspace)
    segmented = time.perf_counter()
    # Each label's bounding box in one pass; each object is then measured
    # inside its box, and the label image read whole only once more (the
    # other objects' pixels).
    occupied = labels > 0
    x, y, w, h = cv2.boundingRect(occupied.view(np.uint8))
    boxes = [None if box is None else (slice(box[0].start + y, box[0].stop + y),
                                       slice(box[1].start + x, box[1].stop + x))
             for box in ndimage.find_objects(labels[y:y + h, x:x + w])]
    objects = [_plan_object(labels, label, box, occupied, depth, intrinsics, gripper, config)
               for label, box in enumerate(boxes, start=1) if box is not None]
    done = time.perf_counter()
    how = "plane" if uses_plane(config, background_color, background_depth) else (
        config.segmentation)
    return ScenePlan(labels, objects, how, {
        "segment": 1000 * (segmented - start),
        "plan": 1000 * (done - segmented),
        "total": 1000 * (done - start),
    })


def _plan_object(labels: np.ndarray, label: int, box: tuple[slice, slice],
                 occupied: np.ndarray, depth: np.ndarray, intrinsics: CameraIntrinsics,
                 gripper: GripperSpec, config: PlannerConfig) -> ObjectPlan:
    """The :class:`ObjectPlan` of ``label`` in the (H, W) label image, whose
    pixels lie within ``box`` (rows, columns; :func:`scipy.ndimage.find_objects`);
    ``occupied`` (H, W) bool is ``labels > 0``."""
    own = labels[box] == label
    # OpenCV lists the pixels in np.nonzero's order, in a fraction of its time.
    found = cv2.findNonZero(own.view(np.uint8)).reshape(-1, 2)
    rows, cols = found[:, 1], found[:, 0]
    v0, u0 = box[0].start, box[1].start
    rows += v0
    cols += u0
    area = int(rows.size)
    with_depth = int(np.count_nonzero(valid_depth(depth[rows, cols])))
    box_px = (int(cols.min()), int(rows.min()), int(cols.max()) + 1, int(rows.max()) + 1)
    centroid = (float(cols.mean()), float(rows.mean()))

    def skipped(reason: str) -> ObjectPlan:
        return ObjectPlan(label, area, with_depth, box_px, centroid, None, reason)

    if with_depth < config.min_object_area_px:
        return skipped(f"skipped: {with_depth} of its {area} pixels have a depth reading, "
                       f"fewer than min_object_area_px = {config.min_object_area_px}")
    # The full-size masks the planner takes: this object's, and every other's.
    mask = np.zeros(labels.shape, dtype=bool)
    mask[box] = own
    obstacles = occupied.copy()
    obstacles[box] &= ~own
    try:
        plan = plan_grasp(mask, depth, intrinsics, gripper, config, obstacles=obstacles)
    except ValueError as error:
        # The images were checked once for the scene: what remains is this
        # object's own (its depth, its size).
        return skipped(f"skipped: {error}")
    return ObjectPlan(label, area, with_depth, box_px, centroid, plan,
                      None if plan.found else plan.reason)


# Colours in RGB: grasp opening and jaws as in fgm_drake.overlay.
_OPENING = (0, 230, 0)
_JAWS = (255, 255, 0)
_NO_GRASP = (230, 40, 40)
_SHIFT_BITS = 4


def _fixed(points: np.ndarray) -> np.ndarray:
    return np.rint(np.asarray(points) * (1 << _SHIFT_BITS)).astype(np.int32)


def _label_colors(count: int) -> np.ndarray:
    """(count + 1, 3) uint8 RGB, one hue per label (golden-ratio steps), 0 black."""
    hues = (np.arange(count + 1) * 0.618034 % 1.0 * 180).astype(np.uint8)
    hsv = np.stack([hues, np.full_like(hues, 200), np.full_like(hues, 255)], axis=1)
    colors = cv2.cvtColor(hsv[None], cv2.COLOR_HSV2RGB)[0]
    colors[0] = 0
    return colors


def draw_scene(scene: ScenePlan, color: np.ndarray) -> np.ndarray:
    """One picture of a scene's plans, (H, W, 3) uint8 RGB: each object
    tinted in its own colour with its outline and number, its grasp's
    opening (green) and jaws (yellow) where it has one, its number in red
    where it has none, and a caption with the counts and the time."""
    image = np.ascontiguousarray(color, dtype=np.uint8).copy()
    labels = scene.labels
    colors = _label_colors(len(scene.objects))
    tint = colors[labels]
    inside = labels > 0
    image[inside] = (0.55 * image[inside] + 0.45 * tint[inside]).astype(np.uint8)
    line = max(1, round(max(image.shape[:2]) / 640))
    for obj in scene.objects:
        u0, v0, u1, v1 = obj.box_px
        own = (labels[v0:v1, u0:u1] == obj.label).astype(np.uint8)
        contours, _ = cv2.findContours(own, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE,
                                       offset=(u0, v0))
        cv2.drawContours(image, contours, -1, tuple(int(c) for c in colors[obj.label]), line,
                         cv2.LINE_AA)
    for obj in scene.objects:
        if obj.found:
            rect = obj.plan.grasp.candidate.rectangle
            corners = rect.corners()
            cv2.polylines(image, _fixed([corners[[0, 1]], corners[[3, 2]]]), False, _OPENING,
                          line, cv2.LINE_AA, _SHIFT_BITS)
            cv2.polylines(image, _fixed(rect.jaw_segments()), False, _JAWS, 2 * line,
                          cv2.LINE_AA, _SHIFT_BITS)
        u, v = obj.centroid_px
        text = str(obj.label)
        draw_caption(image, text, (int(u) - 6 * line, int(v) + 6 * line), 0.5 * line, line)
        if not obj.found:
            cv2.circle(image, (int(u), int(v)), 12 * line, _NO_GRASP, line, cv2.LINE_AA)
    caption = (f"{len(scene.objects)} objects, {scene.grasps} grasps "
               f"({scene.segmentation}), {scene.timing_ms.get('total', math.nan):.0f} ms")
    draw_caption(image, caption, (8, 20 * line), 0.55 * line, line)
    return image


# Keys of a 3 x 3 camera matrix in the .mat files datasets ship
# (GraspNet-1Billion's meta.mat: intrinsic_matrix; YCB-Video: intrinsic_matrix).
_MATRIX_KEYS = ("intrinsic_matrix", "K", "camera_matrix", "intrinsics")


def read_camera_file(path: str | Path) -> tuple[CameraIntrinsics, float | None]:
    """A camera's intrinsics, and the metres per depth unit when the file
    says, from a file.

    - ``.mat`` (MATLAB, as GraspNet-1Billion's and YCB-Video's ``meta.mat``):
      a 3 x 3 matrix under ``intrinsic_matrix`` (or ``K``,
      ``camera_matrix``, ``intrinsics``); ``factor_depth``, depth units per
      metre (1000: millimetres), gives the depth scale ``1 / factor_depth``.
    - ``.json`` or ``.intr`` (this package's ``camera.json``; Berkeley
      AUTOLAB's ``.intr``, keys with a leading underscore): ``fx``, ``fy``,
      ``cx``, ``cy`` [px], optional ``width``, ``height`` [px] and
      ``depth_scale`` [m per unit].

    Returns ``(intrinsics, depth_scale)``; ``depth_scale`` is None when the
    file does not give one. Raises ValueError naming the file and what is
    missing.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"camera file {path} does not exist")
    suffix = path.suffix.lower()
    if suffix == ".mat":
        from scipy import io as scipy_io

        try:
            data = scipy_io.loadmat(str(path))
        except (ValueError, OSError, NotImplementedError) as error:
            raise ValueError(f"cannot read {path} as a MATLAB file: {error}") from None
        key = next((k for k in _MATRIX_KEYS if k in data), None)
        if key is None:
            found = ", ".join(sorted(k for k in data if not k.startswith("__")))
            raise ValueError(f"{path} holds no camera matrix: expected one of "
                             f"{', '.join(_MATRIX_KEYS)}, found {found or 'nothing'}")
        matrix = np.asarray(data[key], dtype=float)
        if matrix.shape != (3, 3):
            raise ValueError(f"{path}: {key} must be a 3 x 3 camera matrix, got shape "
                             f"{matrix.shape}")
        intrinsics = CameraIntrinsics(float(matrix[0, 0]), float(matrix[1, 1]),
                                      float(matrix[0, 2]), float(matrix[1, 2]))
        scale = None
        if "factor_depth" in data:
            factor = float(np.asarray(data["factor_depth"], dtype=float).ravel()[0])
            if not factor > 0:
                raise ValueError(f"{path}: factor_depth must be > 0 depth units per metre, "
                                 f"got {factor}")
            scale = 1.0 / factor
        return intrinsics, scale
    if suffix in (".json", ".intr"):
        try:
            data = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
            raise ValueError(f"cannot read {path} as JSON: {error}") from None
        if not isinstance(data, dict):
            raise ValueError(f"{path} must hold a JSON object with fx, fy, cx, cy")
        values = {key.lstrip("_"): value for key, value in data.items()}
        missing = [key for key in ("fx", "fy", "cx", "cy") if key not in values]
        if missing:
            raise ValueError(f"{path} gives no {', '.join(missing)} (the camera's focal "
                             "lengths and principal point in pixels)")
        size = {key: values[key] for key in ("width", "height")
                if isinstance(values.get(key), int)}
        try:
            intrinsics = CameraIntrinsics(*(float(values[k]) for k in ("fx", "fy", "cx", "cy")),
                                          **size)
        except (TypeError, ValueError) as error:
            raise ValueError(f"{path}: {error}") from None
        scale = values.get("depth_scale")
        return intrinsics, None if scale is None else float(scale)
    raise ValueError(f"camera file {path}: expected a .mat (meta.mat), .json or .intr file")
