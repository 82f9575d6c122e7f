"""Grasp quality under pose error (paper Eq. 23-24) and finger collisions.

A rectangle is split along its width into thirds S1, S2, S3; the jaws stand
in S1 and S3. Each of N seeded pairs draws ``p1`` uniformly in S1 and ``p2``
in S3; the jaws close along ``p1 -> p2``. The contacts are the first object
pixels met along that line from either side, and a pair scores
``s = |cos a1| |cos a2|`` (Eq. 23), ``a_j`` the 3-D angle between the closing
vector ``c2 - c1`` and the outward surface normal at ``c_j``. A pair whose
line misses the object scores 0. ``S(R)`` is the mean of ``s`` (Eq. 24).

Contact models:

- ``"line"`` (default): the closing line through ``p1`` and ``p2`` is walked
  from where it leaves the rectangle's short sides, because a finger sweeps in
  from outside the object. This is our reading: a pose error tilts and shifts
  the closing line, and the contacts are where that line enters the object.
- ``"segment"``: walked from ``p1`` and ``p2`` themselves, the paper's
  literal reading; a point drawn inside the object is its own contact.

Normals come from the gradient of the Gaussian-smoothed mask (the silhouette
normal in the image), mapped into 3-D in the grasp plane through the camera
model, so a tilted camera is handled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from fgm_drake.camera import CameraIntrinsics
from fgm_drake.geometry import SupportPlane
from fgm_drake.rectangle import GraspRectangle

# Contacts are searched at this spacing along the closing line [px].
_STEP_PX = 1.0
# A normal this short (smoothed-mask gradient per pixel) is no normal.
_MIN_GRADIENT = 1e-3
# Sub-pixel bits of the polygon corners given to OpenCV.
_SHIFT_BITS = 4


@dataclass(frozen=True)
class MaskWindow:
    """The object mask cropped to the part that matters, with its normals.

    ``origin_px`` (u, v) [px] is the top-left of the crop in the image. Pixels
    outside the crop are background.
    """

    mask: np.ndarray
    normal_u: np.ndarray
    normal_v: np.ndarray
    origin_px: tuple[int, int]

    @classmethod
    def from_crop(cls, crop: np.ndarray, origin_px: tuple[int, int], smoothing_px: float):
        """Wraps a crop (h, w) bool of the mask whose top-left pixel is
        ``origin_px``, with outward normals (-gradient of the smoothed mask).
        The crop must hold every object pixel plus ``3 * smoothing_px``."""
        smooth = cv2.GaussianBlur(
            crop.astype(np.float32), (0, 0), sigmaX=smoothing_px, borderType=cv2.BORDER_CONSTANT
        )
        grad_v, grad_u = np.gradient(smooth)
        return cls(crop, -grad_u, -grad_v, origin_px)

    def lookup(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest crop indices of pixels ``uv`` (..., 2) and whether each lies
        inside the crop: ``(index (..., 2) [row, col], inside (...))``."""
        col = np.rint(uv[..., 0]).astype(np.int64) - self.origin_px[0]
        row = np.rint(uv[..., 1]).astype(np.int64) - self.origin_px[1]
        inside = (row >= 0) & (row < self.mask.shape[0]) & (col >= 0) & (col < self.mask.shape[1])
        return np.stack([np.where(inside, row, 0), np.where(inside, col, 0)], axis=-1), inside

    def is_object(self, uv: np.ndarray) -> np.ndarray:
        """Whether each pixel ``uv`` (..., 2) is an object pixel."""
        index, inside = self.lookup(uv)
        return inside & self.mask[index[..., 0], index[..., 1]]

    def normals(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Outward image normals (N, 2), unit length, at pixels ``uv`` (N, 2),
        and whether each is defined (the gradient there is not ~0)."""
        index, inside = self.lookup(uv)
        n = np.stack(
            [self.normal_u[index[:, 0], index[:, 1]], self.normal_v[index[:, 0], index[:, 1]]],
            axis=1,
        )
        length = np.linalg.norm(n, axis=1)
        defined = inside & (length > _MIN_GRADIENT)
        return n / np.where(defined, length, 1.0)[:, None], defined


@dataclass(frozen=True)
class QualityResult:
    """S(R) and what it was made of.

    ``scores`` (N,) per pair; ``contacts_px`` (N, 2, 2) [px] with NaN where
    the pair missed the object; ``missed`` (N,) bool.
    """

    quality: float
    scores: np.ndarray
    contacts_px: np.ndarray
    missed: np.ndarray


def sample_contact_pairs(
    rect: GraspRectangle, n_pairs: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """N pairs ``p1`` uniform in S1 and ``p2`` uniform in S3, each (N, 2) [px].

    With N = 1 the one pair is the nominal one, the middles of S1 and S3 on
    the rectangle's centre line: S(R) without pose error.
    """
    if n_pairs == 1:
        s = rect.width_px / 3.0
        return rect.to_image(np.array([-s]), np.zeros(1)), rect.to_image(np.array([s]),
                                                                          np.zeros(1))
    third = rect.width_px / 3.0
    half_w, half_h = rect.width_px / 2.0, rect.height_px / 2.0
    s1 = rng.uniform(-half_w, -half_w + third, n_pairs)
    s3 = rng.uniform(half_w - third, half_w, n_pairs)
    t1 = rng.uniform(-half_h, half_h, n_pairs)
    t3 = rng.uniform(-half_h, half_h, n_pairs)
    return rect.to_image(s1, t1), rect.to_image(s3, t3)


def grasp_quality(
    rect: GraspRectangle,
    window: MaskWindow,
    plane: SupportPlane,
    grasp_height_m: float,
    intrinsics: CameraIntrinsics,
    n_pairs: int,
    rng: np.random.Generator,
    contact_model: str = "line",
) -> QualityResult:
    """Eq. 23-24: the mean antipodal score of ``n_pairs`` sampled contact pairs.

    ``grasp_height_m`` is the height above ``plane`` [m] at which the
    contacts and normals are mapped into 3-D.
    """
    p1, p2 = sample_contact_pairs(rect, n_pairs, rng)
    if contact_model == "line":
        s_p1, _ = rect.to_local(p1)
        s_p2, _ = rect.to_local(p2)
        span = s_p2 - s_p1  # > 0: S3 lies a third of the width beyond S1
        half_w = rect.width_px / 2.0
        direction = p2 - p1
        start = p1 - direction * ((s_p1 + half_w) / span)[:, None]
        end = p2 + direction * ((half_w - s_p2) / span)[:, None]
    else:
        start, end = p1, p2
    length = np.linalg.norm(end - start, axis=1)
    n_steps = max(int(math.ceil(length.max() / _STEP_PX)) + 1, 2)
    fraction = np.linspace(0.0, 1.0, n_steps)
    samples = start[:, None, :] + fraction[None, :, None] * (end - start)[:, None, :]
    on_object = window.is_object(samples)  # (N, steps)
    hit = on_object.any(axis=1)
    first = np.argmax(on_object, axis=1)
    last = n_steps - 1 - np.argmax(on_object[:, ::-1], axis=1)
    rows = np.arange(n_pairs)
    c1 = samples[rows, first]
    c2 = samples[rows, last]

    n1, defined1 = window.normals(c1)
    n2, defined2 = window.normals(c2)
    # 3-D contacts, and normals as the difference of mapped points one pixel
    # apart, all in the grasp plane.
    c1_3d = plane.intersect(c1, grasp_height_m, intrinsics)
    c2_3d = plane.intersect(c2, grasp_height_m, intrinsics)
    n1_3d = plane.intersect(c1 + n1, grasp_height_m, intrinsics) - c1_3d
    n2_3d = plane.intersect(c2 + n2, grasp_height_m, intrinsics) - c2_3d
    closing = c2_3d - c1_3d
    closing_length = np.linalg.norm(closing, axis=1)
    # A pair touching the object at a single point closes along its sampled line.
    fallback = (
        plane.intersect(end, grasp_height_m, intrinsics)
        - plane.intersect(start, grasp_height_m, intrinsics)
    )
    closing = np.where((closing_length > 1e-9)[:, None], closing, fallback)
    closing /= np.linalg.norm(closing, axis=1)[:, None]
    cos1 = np.abs(np.sum(closing * n1_3d, axis=1)) / np.maximum(
        np.linalg.norm(n1_3d, axis=1), 1e-12
    )
    cos2 = np.abs(np.sum(closing * n2_3d, axis=1)) / np.maximum(
        np.linalg.norm(n2_3d, axis=1), 1e-12
    )
    scores = np.where(hit & defined1 & defined2, cos1 * cos2, 0.0)
    contacts = np.stack([c1, c2], axis=1)
    contacts[~hit] = np.nan
    return QualityResult(float(scores.mean()), scores, contacts, ~hit)


def finger_strips_px(rect: GraspRectangle, finger_thickness_px: float) -> np.ndarray:
    """The corners (2, 4, 2) [px] of the two finger strips: each short side
    of the rectangle widened outwards by the finger thickness [px]."""
    half_w, half_h = rect.width_px / 2.0, rect.height_px / 2.0
    outer = half_w + max(finger_thickness_px, 1.0)
    return np.stack([
        rect.to_image(np.array([inner_s, outer_s, outer_s, inner_s]),
                      np.array([-half_h, -half_h, half_h, half_h]))
        for inner_s, outer_s in ((half_w, outer), (-half_w, -outer))
    ])


def polygon_area(corners: np.ndarray) -> float:
    """Area of a simple polygon (n, 2), in the units of its coordinates squared."""
    x, y = corners[:, 0], corners[:, 1]
    return 0.5 * abs(float(x @ np.roll(y, -1) - y @ np.roll(x, -1)))


def finger_overlap_px(
    rect: GraspRectangle, window: MaskWindow, finger_thickness_px: float
) -> tuple[int, int]:
    """The paper's test, in the image: object pixels under the two finger
    strips, and the strips' own area [px]: ``(overlap, area)``."""
    strips = np.zeros(window.mask.shape, np.uint8)
    origin = np.asarray(window.origin_px, dtype=float)
    corners = finger_strips_px(rect, finger_thickness_px)
    for strip in corners:
        fixed = np.rint((strip - origin) * (1 << _SHIFT_BITS)).astype(np.int32)
        cv2.fillConvexPoly(strips, fixed, 1, lineType=cv2.LINE_8, shift=_SHIFT_BITS)
    area = int(round(sum(polygon_area(strip) for strip in corners)))
    return int(np.count_nonzero(strips.view(bool) & window.mask)), area


def points_in_convex_polygon(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Which of ``points`` (N, 2) lie inside the convex polygon ``corners``
    (n, 2), given in order (either way round) -> (N,) bool."""
    edges = np.roll(corners, -1, axis=0) - corners
    offsets = points[:, None, :] - corners[None, :, :]
    cross = edges[None, :, 0] * offsets[..., 1] - edges[None, :, 1] * offsets[..., 0]
    return (cross >= 0).all(axis=1) | (cross <= 0).all(axis=1)
