"""Objects found from one depth image alone, with no background pair.

Not in the paper (whose Eq. 2-3 needs a picture of the empty table): the
support plane is fitted to the depth image itself, and an object is what
stands above it.

- The plane is fitted in inverse depth, ``1 / z = a u + b v + c`` over
  pixels ``(u, v)``: for a pinhole camera every plane not through the
  camera centre is exactly such a function, so no intrinsics are needed
  (:func:`fit_support_plane`, RANSAC on a seeded subsample, then least
  squares on the inliers).
- A pixel is above the plane when its depth [m] is nearer than the plane's
  along its ray by more than ``plane_min_height_m + plane_height_per_m2 *
  z^2`` (noise of structured-light and stereo cameras grows with the square
  of the distance; :func:`above_plane`).
- Sensor artefacts: zero-depth holes are filled where the object surrounds
  them (a black part, a specular patch; :func:`fill_depth_holes`); flying
  pixels, the mixed readings between a near edge and the far surface behind
  it, are dropped (:func:`flying_pixels`); a workspace mask, when given,
  keeps only its pixels.

:func:`fgm_drake.segmentation.segment_objects` and
:func:`fgm_drake.segmentation.segment` use these with
``PlannerConfig(segmentation="plane")`` or no background images.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import cv2
import numpy as np

from fgm_drake._validation import as_depth, as_mask, require_same_shape
from fgm_drake.camera import valid_depth
from fgm_drake.config import PlannerConfig

logger = logging.getLogger(__name__)

# RANSAC: pixels subsampled, hypotheses tried, inlier band [m] (a table
# seen by a RealSense at 0.45 m or a Kinect at 1 m stays within it; the
# refit on the inliers then sets the plane to well under it).
RANSAC_POINTS = 4000
RANSAC_ITERATIONS = 128
RANSAC_INLIER_M = 0.006
# Fewest valid pixels a plane is fitted to.
MIN_PLANE_PIXELS = 500
# A run of invalid depth becomes object where at least this share of the
# pixels around it are object (a shadow beside an object is about half).
HOLE_SURROUND_SHARE = 0.6
# Flying pixels: a reading this much nearer than the farthest and farther
# than the nearest of its 3 x 3 neighbours [m], both.
FLYING_STEP_M = 0.008


@dataclass(frozen=True)
class InverseDepthPlane:
    """A plane as inverse depth over the image: ``1 / z(u, v) = a u + b v + c``
    [1/m], with ``(u, v)`` pixel column and row [px].

    ``inliers`` is the share of the fitted pixels within the RANSAC band.
    """

    a: float
    b: float
    c: float
    inliers: float

    def depth(self, shape: tuple[int, int]) -> np.ndarray:
        """The plane's depth [m] at every pixel of an (H, W) image, (H, W)
        float32; +inf where the plane lies behind the camera (its horizon
        and beyond)."""
        height, width = shape
        u = np.arange(width, dtype=np.float32) * np.float32(self.a)
        v = np.arange(height, dtype=np.float32) * np.float32(self.b)
        inverse = v[:, None] + u[None, :] + np.float32(self.c)
        with np.errstate(divide="ignore"):
            return np.where(inverse > 0, 1.0 / inverse, np.inf).astype(np.float32)


def _plane_through(uvw: np.ndarray) -> np.ndarray | None:
    """(a, b, c) of ``w = a u + b v + c`` through three points (3, 3) (u, v, w)."""
    system = np.column_stack([uvw[:, 0], uvw[:, 1], np.ones(3)])
    if abs(np.linalg.det(system)) < 1e-9:
        return None
    return np.linalg.solve(system, uvw[:, 2])


def fit_support_plane(
    depth: np.ndarray, within: np.ndarray | None = None, seed: int = 0
) -> InverseDepthPlane | None:
    """The dominant plane of a depth image (the table), or None.

    Parameters
    ----------
    depth : (H, W) float depth [m]; 0, NaN or inf where there is no reading.
    within : optional (H, W) bool: only these pixels are fitted.
    seed : the RANSAC draws' seed (the same image gives the same plane).

    Returns
    -------
    The plane with the most pixels within ``RANSAC_INLIER_M`` [m] of it
    (depth along the ray) among ``RANSAC_ITERATIONS`` hypotheses through
    three of ``RANSAC_POINTS`` subsampled pixels, refitted by least squares
    in inverse depth on its inliers, each weighted by ``z^2`` so that the
    fit minimises depth [m] rather than inverse-depth error; None when fewer
    than ``MIN_PLANE_PIXELS`` pixels have valid depth.
    """
    depth = np.asarray(depth, dtype=np.float32)
    valid = valid_depth(depth)
    if within is not None:
        valid &= within
    rows, cols = np.nonzero(valid)
    if rows.size < MIN_PLANE_PIXELS:
        return None
    rng = np.random.default_rng(seed)
    pick = rng.choice(rows.size, size=min(RANSAC_POINTS, rows.size), replace=False)
    u, v = cols[pick].astype(float), rows[pick].astype(float)
    z = depth[rows[pick], cols[pick]].astype(float)
    uvw = np.column_stack([u, v, 1.0 / z])
    triples = rng.integers(0, u.size, size=(RANSAC_ITERATIONS, 3))
    best, best_count = None, -1
    design = np.column_stack([u, v, np.ones_like(u)])
    for triple in triples:
        coefficients = _plane_through(uvw[triple])
        if coefficients is None:
            continue
        inverse = design @ coefficients
        # |z - z_plane| = |1/w - 1/w_plane| ~ z z_plane |w - w_plane|
        with np.errstate(divide="ignore", invalid="ignore"):
            inlier = np.abs(z - 1.0 / inverse) < RANSAC_INLIER_M
        inlier &= inverse > 0
        count = int(np.count_nonzero(inlier))
        if count > best_count:
            best, best_count = coefficients, count
    if best is None:
        return None
    coefficients = best
    for _ in range(2):
        # Weighted least squares on the inliers: an inverse-depth residual
        # dw is a depth residual of about z^2 dw.
        inverse = design @ coefficients
        with np.errstate(divide="ignore", invalid="ignore"):
            inlier = (np.abs(z - 1.0 / inverse) < RANSAC_INLIER_M) & (inverse > 0)
        if np.count_nonzero(inlier) < 3:
            break
        weight = z[inlier] ** 2
        coefficients, *_ = np.linalg.lstsq(design[inlier] * weight[:, None],
                                           uvw[inlier, 2] * weight, rcond=None)
    inverse = design @ coefficients
    with np.errstate(divide="ignore", invalid="ignore"):
        share = float(np.mean((np.abs(z - 1.0 / inverse) < RANSAC_INLIER_M) & (inverse > 0)))
    return InverseDepthPlane(float(coefficients[0]), float(coefficients[1]),
                             float(coefficients[2]), share)


def flying_pixels(depth: np.ndarray, step_m: float = FLYING_STEP_M) -> np.ndarray:
    """(H, W) bool: readings that lie between a near edge and the far
    surface behind it, more than ``step_m`` [m] from both the nearest and
    the farthest valid reading of their 3 x 3 neighbourhood (a time-of-flight
    or stereo pixel that saw both). The near edge and the far surface
    themselves are never marked, nor is a steady slope (a pixel has a
    neighbour on its own surface)."""
    depth = np.asarray(depth, dtype=np.float32)
    valid = valid_depth(depth)
    square = np.ones((3, 3), np.uint8)
    readings = np.where(valid, depth, np.float32(0))
    nearest = cv2.erode(np.where(valid, depth, np.float32(np.inf)), square)
    farthest = cv2.dilate(readings, square)
    return valid & (readings - nearest > step_m) & (farthest - readings > step_m)


def above_plane(
    depth: np.ndarray, plane_depth: np.ndarray, config: PlannerConfig, share: float = 1.0
) -> np.ndarray:
    """(H, W) bool: valid pixels nearer than the plane along their ray by
    more than ``share * (config.plane_min_height_m +
    config.plane_height_per_m2 * z^2)`` [m] (``z`` the pixel's depth [m]).
    ``depth`` and ``plane_depth`` are (H, W) [m]."""
    with np.errstate(invalid="ignore"):
        threshold = np.float32(share) * (np.float32(config.plane_min_height_m) + np.float32(
            config.plane_height_per_m2) * depth * depth)
        return valid_depth(depth) & (plane_depth - depth > threshold)


def fill_depth_holes(foreground: np.ndarray, no_depth: np.ndarray,
                     share: float = HOLE_SURROUND_SHARE) -> np.ndarray:
    """``foreground`` (H, W) bool with the runs of ``no_depth`` (H, W) bool
    pixels (8-connected) whose surrounding pixels are at least ``share``
    foreground added: a part of an object the sensor could not read (black
    plastic, a shiny patch), not the shadow beside it."""
    count, runs = cv2.connectedComponents(no_depth.astype(np.uint8), connectivity=8)
    if count <= 1:
        return foreground
    # Each pixel just outside a run takes the run's number (the largest of
    # its neighbours', where two runs are near).
    grown = cv2.dilate(runs.astype(np.float32), np.ones((3, 3), np.uint8)).astype(np.int64)
    ring = (runs == 0) & (grown > 0)
    around = np.bincount(grown[ring], minlength=count)
    on_object = np.bincount(grown[ring & foreground], minlength=count)
    take = on_object >= share * np.maximum(around, 1)
    take[0] = False
    return foreground | take[runs]


@dataclass(frozen=True)
class PlaneForeground:
    """What :func:`plane_foreground` finds, all (H, W) bool but ``plane``.

    ``foreground``: object pixels, with the depth holes they surround;
    ``measured``: those of them with a depth reading (split lines are drawn
    there); ``jumps``: flying pixels, which lie on a depth jump (objects are
    split along them too); ``plane``: the support (None when none fitted,
    and then nothing is found).
    """

    foreground: np.ndarray
    measured: np.ndarray
    jumps: np.ndarray
    plane: InverseDepthPlane | None


def _table_color_distance(color: np.ndarray, on_plane: np.ndarray,
                          config: PlannerConfig) -> tuple[np.ndarray, float]:
    """Per-pixel distance (H, W) float32 of ``color`` (H, W, 3) uint8 from
    the median colour of the ``on_plane`` pixels (colour in [0, 1], as in
    Eq. 2), and the threshold above which a pixel is not the table's: the
    larger of ``config.plane_color_threshold`` and three times the on-plane
    pixels' median distance (a textured or unevenly lit table)."""
    rows, cols = np.nonzero(on_plane)
    step = max(1, rows.size // 20000)
    sample = color[rows[::step], cols[::step]].astype(np.float32)
    table = np.median(sample, axis=0)
    spread = float(np.median(np.linalg.norm(sample - table, axis=1))) / 255.0
    difference = color.astype(np.float32) - table
    distance = np.sqrt(np.einsum("ijk,ijk->ij", difference, difference)) / np.float32(255.0)
    return distance, max(config.plane_color_threshold, 3.0 * spread)


def plane_foreground(
    depth: np.ndarray,
    config: PlannerConfig,
    workspace: np.ndarray | None = None,
    color: np.ndarray | None = None,
) -> PlaneForeground:
    """What stands above the support plane of one depth image.

    A pixel is object when it stands above the plane by the threshold of
    :func:`above_plane`; with ``color`` and ``config.plane_color_threshold``
    > 0, also when it stands above it by half that and differs in colour
    from the table (the median colour of the pixels on the plane), provided
    it is connected to a pixel above the full threshold: a thin object (a
    7 mm wrench seen from 1 m, within two noise deviations of the table)
    keeps its thin parts, and a stain or shadow on the table, at the
    table's height, is never an object.

    Parameters
    ----------
    depth : (H, W) float depth [m]; 0, NaN or inf where there is no reading.
    config : ``plane_min_height_m``, ``plane_height_per_m2``,
        ``plane_color_threshold`` and ``seed`` are used.
    workspace : optional (H, W) bool: pixels outside it are never object
        (nor fitted).
    color : optional (H, W, 3) uint8 RGB of the same view.
    """
    depth = as_depth(depth, "depth")
    if workspace is not None:
        workspace = as_mask(workspace, "workspace mask")
        require_same_shape({"depth": depth, "workspace mask": workspace})
    flying = flying_pixels(depth)
    readable = valid_depth(depth) & ~flying
    if workspace is not None:
        readable &= workspace
    plane = fit_support_plane(depth, readable, config.seed)
    empty = np.zeros(depth.shape, dtype=bool)
    if plane is None:
        logger.info("no support plane: fewer than %d pixels with depth", MIN_PLANE_PIXELS)
        return PlaneForeground(empty, empty, empty, None)
    clean = np.where(readable, depth, np.float32(0))
    plane_depth = plane.depth(depth.shape)
    measured = above_plane(clean, plane_depth, config)
    if color is not None and config.plane_color_threshold > 0:
        low = above_plane(clean, plane_depth, config, share=0.5)
        with np.errstate(invalid="ignore"):
            on_plane = readable & (np.abs(plane_depth - clean) < 0.5 * RANSAC_INLIER_M)
        distance, threshold = _table_color_distance(color, on_plane, config)
        candidate = (measured | (low & (distance > threshold))).astype(np.uint8)
        count, pieces = cv2.connectedComponents(candidate, connectivity=8)
        seeded = np.zeros(count, dtype=bool)
        seeded[np.unique(pieces[measured])] = True
        seeded[0] = False
        measured = seeded[pieces]
    no_depth = ~readable if workspace is None else ~readable & workspace
    foreground = fill_depth_holes(measured, no_depth)
    logger.debug("support plane: %.0f %% of pixels within %.0f mm; %d above it",
                 100 * plane.inliers, 1000 * RANSAC_INLIER_M, int(np.count_nonzero(measured)))
    return PlaneForeground(foreground, measured, flying & foreground, plane)
