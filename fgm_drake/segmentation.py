"""Object segmentation against a background image pair (paper Sect. 3.2).

Colour-only (Eq. 2) thresholds ``||I - B||``; RGB-D (Eq. 3) thresholds
``||w * ([I, D'] - [B, D'_B])||`` with ``w = [0.6, 0.6, 0.6, 0.4]``. The
depth channel is the normalised height change
``D' = min(|d_B - d| / depth_scale_m, 1)``, so a change of ``depth_scale_m``
weighs as much as a full change of one colour channel. Where depth is
invalid in either image only the colour term counts.

The clean-up (opening, small-hole filling, one connected component) is not
in the paper; a real camera needs it.
"""

from __future__ import annotations

import logging

import cv2
import numpy as np

from fgm_drake._validation import (
    as_color,
    as_depth,
    require_same_shape,
    require_some_valid_depth,
)
from fgm_drake.config import PlannerConfig

logger = logging.getLogger(__name__)

RegionOfInterest = tuple[int, int, int, int]


def foreground_distance(
    color: np.ndarray,
    depth: np.ndarray | None,
    background_color: np.ndarray,
    background_depth: np.ndarray | None,
    config: PlannerConfig,
) -> np.ndarray:
    """The per-pixel distance that Eq. 2 or Eq. 3 thresholds, (H, W) float32.

    ``config.segmentation == "color"`` gives the unweighted colour distance of
    Eq. 2 and ignores depth; ``"rgbd"`` gives the weighted distance of Eq. 3.
    """
    color_f = as_color(color, "color")
    background_f = as_color(background_color, "background_color")
    require_same_shape({"color": color, "background_color": background_color})
    color_diff_sq = np.sum((color_f - background_f) ** 2, axis=2)
    if config.segmentation == "color":
        return np.sqrt(color_diff_sq)
    if depth is None or background_depth is None:
        raise ValueError(
            "RGB-D segmentation needs depth and background_depth; pass both or set "
            "PlannerConfig(segmentation='color')"
        )
    depth = as_depth(depth, "depth")
    background_depth = as_depth(background_depth, "background_depth")
    require_same_shape(
        {
            "color": color,
            "depth": depth,
            "background_color": background_color,
            "background_depth": background_depth,
        }
    )
    valid = require_some_valid_depth(depth, "depth") & require_some_valid_depth(
        background_depth, "background_depth"
    )
    with np.errstate(invalid="ignore"):
        height_change = np.abs(background_depth - depth) / config.depth_scale_m
    depth_term = np.where(valid, np.minimum(height_change, 1.0), 0.0).astype(np.float32)
    weighted_sq = (config.color_weight**2) * color_diff_sq + (config.depth_weight**2) * (
        depth_term**2
    )
    return np.sqrt(weighted_sq)


def clean_mask(
    raw: np.ndarray, config: PlannerConfig, roi: RegionOfInterest | None = None
) -> np.ndarray:
    """Opening, small-hole filling, and the object's connected component.

    Parameters
    ----------
    raw : (H, W) bool, thresholded foreground.
    config : ``opening_radius_px``, ``max_hole_area_px`` and
        ``min_object_area_px`` are used.
    roi : optional ``(u0, v0, u1, v1)`` [px, exclusive ends]: keep the largest
        component that overlaps it instead of the largest overall.

    Returns
    -------
    (H, W) bool; all False when nothing of at least ``min_object_area_px``
    pixels remains.
    """
    mask = raw.astype(np.uint8)
    if config.opening_radius_px > 0:
        size = 2 * config.opening_radius_px + 1
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel)

    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if count <= 1:
        return np.zeros(raw.shape, dtype=bool)
    areas = stats[1:, cv2.CC_STAT_AREA].astype(np.int64)
    if roi is not None:
        u0, v0, u1, v1 = roi
        in_roi = np.unique(labels[max(v0, 0) : v1, max(u0, 0) : u1])
        overlapping = np.zeros(count, dtype=bool)
        overlapping[in_roi] = True
        areas = np.where(overlapping[1:], areas, 0)
    best = int(np.argmax(areas))
    if areas[best] < config.min_object_area_px:
        logger.info(
            "no foreground component reaches %d px (largest: %d px)",
            config.min_object_area_px,
            int(areas[best]),
        )
        return np.zeros(raw.shape, dtype=bool)
    mask = (labels == best + 1).astype(np.uint8)

    if config.max_hole_area_px > 0:
        # Holes are background components that do not touch the border.
        hole_count, hole_labels, hole_stats, _ = cv2.connectedComponentsWithStats(
            1 - mask, connectivity=4
        )
        height, width = mask.shape
        x, y, w, h, area = (hole_stats[:, i] for i in range(5))
        touches_border = (x == 0) | (y == 0) | (x + w == width) | (y + h == height)
        fill = ~touches_border & (area <= config.max_hole_area_px)
        fill[0] = False  # label 0 is the object itself
        mask[fill[hole_labels]] = 1
    return mask.astype(bool)


def segment(
    color: np.ndarray,
    depth: np.ndarray | None,
    background_color: np.ndarray,
    background_depth: np.ndarray | None,
    config: PlannerConfig | None = None,
    *,
    roi: RegionOfInterest | None = None,
) -> np.ndarray:
    """Segments the object from a background image pair.

    Parameters
    ----------
    color, background_color : (H, W, 3) uint8 RGB images of the scene with and
        without the object.
    depth, background_depth : (H, W) float depth images [m] (0, NaN or inf
        where the sensor has no reading); may be None with
        ``config.segmentation == "color"``.
    config : thresholds, weights and clean-up sizes.
    roi : optional ``(u0, v0, u1, v1)`` [px]: prefer the object overlapping it.

    Returns
    -------
    (H, W) bool mask of the object; all False when no object is found.
    """
    config = config or PlannerConfig()
    distance = foreground_distance(color, depth, background_color, background_depth, config)
    threshold = config.color_threshold if config.segmentation == "color" else config.rgbd_threshold
    return clean_mask(distance > threshold, config, roi)


def intersection_over_union(mask: np.ndarray, truth: np.ndarray) -> float:
    """IoU of two bool masks of one shape; 1.0 when both are empty."""
    if mask.shape != truth.shape:
        raise ValueError(f"masks differ in shape: {mask.shape} vs {truth.shape}")
    union = np.count_nonzero(mask | truth)
    if union == 0:
        return 1.0
    return np.count_nonzero(mask & truth) / union
