"""The support plane under the object and pixel-to-plane mapping.

The grasp lives in a plane parallel to the surface the object rests on: the
contacts, the closing vector and the contact normals of Eq. 23 are 3-D
vectors in that plane, and the gripper approaches along its normal
(``../shared/notes/paper-interpretation.md`` sect. 5 and 7). The plane is
fitted to the valid depth in a ring of pixels around the object mask.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from fgm_drake import kernels
from fgm_drake.camera import CameraIntrinsics

logger = logging.getLogger(__name__)

# A ring plane fit needs this many points, and its normal must be this
# close to facing the camera (cosine), or the object's depth is used instead.
MIN_PLANE_POINTS = 30
_MIN_FACING_COSINE = 0.2


@dataclass(frozen=True)
class SupportPlane:
    """A plane in the camera frame C: ``height(p_C) = normal_C . p_C + offset_m``.

    ``normal_C`` (3,) is a unit vector pointing from the plane towards the
    camera, so heights above the surface are positive [m]. ``fitted`` is
    False when no plane could be fitted and a fronto-parallel plane behind
    the object stands in for it.
    """

    normal_C: np.ndarray
    offset_m: float
    fitted: bool

    def height(self, p_C: np.ndarray) -> np.ndarray:
        """Height above the plane [m] of points ``p_C`` (N, 3) [m] -> (N,)."""
        return p_C @ self.normal_C + self.offset_m

    def intersect(
        self, uv: np.ndarray, height_m: float | np.ndarray, intrinsics: CameraIntrinsics
    ) -> np.ndarray:
        """Camera-frame points (N, 3) [m] where the rays of pixels ``uv``
        (N, 2) [px] meet the parallel plane ``height_m`` above this one
        (a number, or (N,) [m], one height per pixel)."""
        rays = intrinsics.rays(uv)
        along = rays @ self.normal_C
        # Rays nearly parallel to the plane never meet it in front of the
        # camera; the clamp keeps them far instead of dividing by zero.
        along = np.where(np.abs(along) < 1e-9, -1e-9, along)
        return rays * ((height_m - self.offset_m) / along)[:, None]


def median(values: np.ndarray) -> float:
    """``np.median`` of a 1-D array (the same number), without its overhead."""
    n = values.shape[0]
    middle = n // 2
    parted = np.partition(values, middle)
    if n % 2:
        return float(parted[middle])
    # The lower middle is the largest below: one selection, not numpy's two.
    return (float(parted[:middle].max()) + float(parted[middle])) / 2.0


def fit_plane(points_C: np.ndarray) -> tuple[np.ndarray, float] | None:
    """Least-squares plane through points (N, 3) [m], with one pass of
    outlier rejection; ``(normal, offset)`` facing the camera, or None.

    The normal is the eigenvector of the smallest eigenvalue of the points'
    3 x 3 scatter matrix (the last right-singular vector of the centred
    points, for the cost of a 3 x 3 problem). On the numba path one
    compiled loop (``_compiled.fit_plane``), the same plane to rounding."""
    if points_C.shape[0] < MIN_PLANE_POINTS:
        return None
    compiled = kernels.compiled()
    if compiled is not None:
        normal, offset, fitted = compiled.fit_plane(np.ascontiguousarray(points_C, dtype=float),
                                                    MIN_PLANE_POINTS)
        return (normal, float(offset)) if fitted else None
    chosen = points_C
    keep: np.ndarray | None = None
    normal = np.zeros(3)
    offset = 0.0
    for _ in range(2):
        if chosen.shape[0] < MIN_PLANE_POINTS:
            return None
        centroid = np.add.reduce(chosen, axis=0) / chosen.shape[0]
        centred = chosen - centroid
        # LAPACK's symmetric eigensolver straight, without numpy's wrapper.
        _, eigenvectors, _ = lapack.dsyevd(centred.T @ centred)
        normal = eigenvectors[:, 0].copy()  # contiguous, as the compiled kernels take it
        # Face the camera (origin): the height of the origin is positive.
        if -normal @ centroid < 0:
            normal = -normal
        offset = float(-normal @ centroid)
        residual = np.abs(points_C @ normal + offset)
        # The spread of the points fitted (all of them at first).
        spread = 1.4826 * median(residual[keep] if keep is not None else residual) + 1e-4
        keep = residual < 3.0 * spread
        chosen = points_C[keep]
    return normal, offset


def support_plane(
    ring_points_C: np.ndarray, object_points_C: np.ndarray
) -> SupportPlane:
    """The plane the object rests on.

    Parameters
    ----------
    ring_points_C : (N, 3) [m] valid points around the object.
    object_points_C : (M, 3) [m] valid points of the object, M >= 1.

    Returns
    -------
    The fitted plane when the ring gives one that faces the camera and lies
    behind the object; otherwise a plane facing the camera through the
    farthest object points (the object's own base).
    """
    return support_plane_and_heights(ring_points_C, object_points_C)[0]


def support_plane_and_heights(
    ring_points_C: np.ndarray, object_points_C: np.ndarray
) -> tuple[SupportPlane, np.ndarray, np.ndarray]:
    """:func:`support_plane`, with the object points' heights (M,) above it
    [m] and the order that sorts them (``np.argsort``), which it needs
    for their median."""
    fit = fit_plane(ring_points_C)
    if fit is not None:
        normal, offset = fit
        object_heights = object_points_C @ normal + offset
        order = np.argsort(object_heights)
        # np.median, read off the sorted heights.
        n = order.shape[0]
        middle = object_heights[order[n // 2]]
        median_height = float(middle if n % 2 else
                              (object_heights[order[n // 2 - 1]] + middle) / 2.0)
        plane = accepted_support(normal, offset, median_height)
        if plane is not None:
            return plane, object_heights, order
    return fallback_support(object_points_C)


def accepted_support(normal_C: np.ndarray, offset_m: float,
                     median_height_m: float) -> SupportPlane | None:
    """The plane fitted to the ring (``normal_C`` (3,), ``offset_m``) when it
    faces the camera and the object's median height above it
    (``median_height_m``) is positive; None (logged) when not."""
    axis_cosine = float(-normal_C[2])
    if axis_cosine > _MIN_FACING_COSINE and median_height_m > 0:
        return SupportPlane(normal_C, float(offset_m), fitted=True)
    logger.info(
        "support plane rejected (normal . -z = %.2f, median object height %.4f m)",
        axis_cosine,
        median_height_m,
    )
    return None


def fallback_support(object_points_C: np.ndarray) -> tuple[SupportPlane, np.ndarray, np.ndarray]:
    """The stand-in when no plane fits the ring: a plane facing the camera
    through the farthest object points (N, 3) [m] (the object's own base),
    with their heights (N,) [m] above it and the order that sorts them."""
    normal = np.array([0.0, 0.0, -1.0])
    base_depth = float(np.percentile(object_points_C[:, 2], 95))
    plane = SupportPlane(normal, base_depth, fitted=False)
    object_heights = plane.height(object_points_C)
    return plane, object_heights, np.argsort(object_heights)
