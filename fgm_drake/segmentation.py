"""Object segmentation against a background image pair (paper Sect. 3.2).

Colour-only (Eq. 2) thresholds ``||I - B||``; RGB-D (Eq. 3) thresholds
``||w * ([I, D'] - [B, D'_B])||`` with ``w = [0.6, 0.6, 0.6, 0.4]``. The
depth channel is the normalised height change
``D' = min(|d_B - d| / depth_scale_m, 1)``, so a change of ``depth_scale_m``
weighs as much as a full change of one colour channel. Where depth is
invalid in either image only the colour term counts.

The clean-up (opening, small-hole filling, one connected component) is not
in the paper; a real camera needs it.

:func:`segment_objects` (not in the paper either) labels every object in
view instead of keeping one, splitting objects that touch where the depth
jumps or folds between them.
"""

from __future__ import annotations

import logging

import cv2
import numpy as np
from scipy import ndimage

from fgm_drake import kernels
from fgm_drake._validation import (
    as_color,
    as_depth,
    as_mask,
    require_same_shape,
    require_some_valid_depth,
)
from fgm_drake.camera import valid_depth
from fgm_drake.config import PlannerConfig
from fgm_drake.support_segmentation import (
    SPLIT_AREA_SHARE,
    STRUCTURE_GAP_PX,
    PlaneForeground,
    _edge_structure,
    _hole_join_table,
    components_with_boxes,
    connected_components,
    height_above,
    plane_foreground,
    split_by_height,
)

logger = logging.getLogger(__name__)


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


def clean_mask(raw: np.ndarray, config: PlannerConfig) -> np.ndarray:
    """Opening, small-hole filling, and the object's connected component.

    Parameters
    ----------
    raw : (H, W) bool, thresholded foreground.
    config : ``opening_radius_px``, ``max_hole_area_px`` and
        ``min_object_area_px`` are used.

    Returns
    -------
    (H, W) bool; all False when nothing of at least ``min_object_area_px``
    pixels remains.
    """
    mask = _open(raw.astype(np.uint8), config.opening_radius_px)

    count, labels, areas = connected_components(mask, connectivity=8)
    if count <= 1:
        return np.zeros(raw.shape, dtype=bool)
    areas = areas[1:]
    best = int(np.argmax(areas))
    if areas[best] < config.min_object_area_px:
        logger.info(
            "no foreground component reaches %d px (largest: %d px)",
            config.min_object_area_px,
            int(areas[best]),
        )
        return np.zeros(raw.shape, dtype=bool)
    mask = (labels == best + 1).astype(np.uint8)
    return _fill_small_holes(mask, config.max_hole_area_px).astype(bool)


def _open(mask: np.ndarray, radius_px: int) -> np.ndarray:
    """Morphological opening of a (H, W) uint8 mask with a disc of
    ``radius_px`` [px]; the mask itself when the radius is 0."""
    if radius_px <= 0:
        return mask
    size = 2 * radius_px + 1
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    return cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel)


def _fill_small_holes(mask: np.ndarray, max_hole_area_px: int) -> np.ndarray:
    """The (H, W) uint8 mask with its holes of at most ``max_hole_area_px``
    [px] filled (in place); 0 = no filling."""
    if max_hole_area_px > 0:
        # Holes are background components that do not touch the border.
        hole_count, hole_labels = cv2.connectedComponents(1 - mask, connectivity=4)
        touches_border = np.zeros(hole_count, dtype=bool)
        for side in (hole_labels[0], hole_labels[-1], hole_labels[:, 0], hole_labels[:, -1]):
            touches_border[side] = True
        if touches_border[1:].all():
            # No background region inside: no hole.
            return mask
        area = np.bincount(hole_labels.ravel(), minlength=hole_count)
        fill = ~touches_border & (area <= max_hole_area_px)
        fill[0] = False  # label 0 is the object itself
        mask[fill[hole_labels]] = 1
    return mask


def _foreground(color, depth, background_color, background_depth,
                config: PlannerConfig) -> np.ndarray:
    """(H, W) bool pixels whose distance from the background (Eq. 2 or 3)
    exceeds the segmentation's threshold, before any clean-up. RGB-D
    images of the usual types (uint8 colour, float32 depth, one size) take
    one compiled pass on the numba path (``_compiled.rgbd_foreground``, the
    same pixels); anything else, and every error, goes through
    :func:`foreground_distance`."""
    compiled = kernels.compiled()
    if compiled is not None and config.segmentation == "rgbd" and _usual_rgbd(
            color, depth, background_color, background_depth):
        foreground, n_valid, n_background_valid = compiled.rgbd_foreground(
            color, background_color, depth, background_depth, np.float32(1.0 / 255.0),
            np.float32(config.color_weight**2), np.float32(config.depth_weight**2),
            np.float32(config.depth_scale_m), np.float32(config.rgbd_threshold))
        if n_valid and n_background_valid:
            return foreground
        # No valid depth in one of them: foreground_distance says which.
    distance = foreground_distance(color, depth, background_color, background_depth, config)
    threshold = config.color_threshold if config.segmentation == "color" else config.rgbd_threshold
    return distance > threshold


def _usual_rgbd(color, depth, background_color, background_depth) -> bool:
    """Whether the four images are uint8 (H, W, 3) colour and float32 (H, W)
    depth of one size: what cameras, files and the simulation give."""
    images = (color, background_color, depth, background_depth)
    if not all(isinstance(image, np.ndarray) for image in images):
        return False
    shape = color.shape
    return (len(shape) == 3 and shape[2] == 3 and color.dtype == np.uint8
            and background_color.shape == shape and background_color.dtype == np.uint8
            and depth.shape == shape[:2] and depth.dtype == np.float32
            and background_depth.shape == shape[:2] and background_depth.dtype == np.float32)


def segment(
    color: np.ndarray,
    depth: np.ndarray | None,
    background_color: np.ndarray | None = None,
    background_depth: np.ndarray | None = None,
    config: PlannerConfig | None = None,
    *,
    workspace: np.ndarray | None = None,
) -> np.ndarray:
    """Segments the object from a background image pair, or without one.

    Parameters
    ----------
    color, background_color : (H, W, 3) uint8 RGB images of the scene with and
        without the object.
    depth, background_depth : (H, W) float depth images [m] (0, NaN or inf
        where the sensor has no reading); may be None with
        ``config.segmentation == "color"``.
    config : thresholds, weights and clean-up sizes. With
        ``segmentation="plane"``, or both background images None, the
        object is what stands above the support plane fitted to ``depth``
        (:mod:`fgm_drake.support_segmentation`) and the backgrounds are
        not read.
    workspace : optional (H, W) bool: no object pixel outside it.

    Returns
    -------
    (H, W) bool mask of the object (the largest one in view); all False when
    no object is found.
    """
    config = config or PlannerConfig()
    raw, _ = _raw_foreground(color, depth, background_color, background_depth, config,
                             workspace)
    return clean_mask(raw, config)


def uses_plane(config: PlannerConfig, background_color: np.ndarray | None,
               background_depth: np.ndarray | None) -> bool:
    """Whether segmentation goes without a background: ``segmentation="plane"``,
    or no background image given at all. Raises ValueError for half a
    background pair, or colour-only segmentation with no background colour."""
    if config.segmentation == "plane":
        return True
    if background_color is None and background_depth is None:
        if config.segmentation == "color":
            raise ValueError(
                "colour-only segmentation (Eq. 2) needs a background colour image; give one, "
                "or segment without a background with PlannerConfig(segmentation='plane')")
        return True
    if background_color is None:
        raise ValueError("background_depth was given without background_color: give both "
                         "background images, or neither to segment without a background")
    # A background colour without its depth: foreground_distance says what
    # RGB-D segmentation needs.
    return False


def _raw_foreground(color, depth, background_color, background_depth, config: PlannerConfig,
                    workspace: np.ndarray | None, origin: tuple[int, int] = (0, 0),
                    frame_size: int | None = None
                    ) -> tuple[np.ndarray, PlaneForeground | None]:
    """The foreground before clean-up, (H, W) bool, and, without a
    background, what :func:`plane_foreground` found (None with a background
    pair: every foreground pixel counts for split lines); the images the
    part of a frame from ``origin`` on (:func:`plane_foreground`)."""
    if uses_plane(config, background_color, background_depth):
        if depth is None:
            raise ValueError("segmentation without a background needs the depth image")
        if color is not None:
            color = np.asarray(color)
            as_color(color, "color")
            require_same_shape({"color": color, "depth": as_depth(depth, "depth")})
            if color.dtype != np.uint8:
                color = None  # the table's colour model reads 8-bit colour only
        found = plane_foreground(depth, config, workspace, color, origin=origin,
                                 frame_size=frame_size)
        return found.foreground, found
    foreground = _foreground(color, depth, background_color, background_depth, config)
    if workspace is not None:
        workspace = as_mask(workspace, "workspace mask")
        require_same_shape({"color": foreground, "workspace mask": workspace})
        foreground &= workspace
    return foreground, None


def depth_jump_edges(
    depth: np.ndarray, step_m: float, within: np.ndarray | None = None
) -> np.ndarray:
    """Pixels on a depth discontinuity, (H, W) bool.

    A pixel is marked when its depth [m] differs by more than ``step_m`` [m]
    from one of its four neighbours, both readings valid (and, with
    ``within``, a (H, W) bool mask, both pixels inside it: the jump from an
    object down to the table is its outline, not a line between objects).
    Both sides of a jump are marked, so the edge is two pixels wide and
    4-connected regions cannot leak across it. Invalid depth (0, NaN, inf)
    never makes an edge.
    """
    return _jump_edges(depth, (step_m,), within)[0]


def _jump_edges(depth: np.ndarray, steps_m: tuple[float, ...],
                within: np.ndarray | None) -> list[np.ndarray]:
    """:func:`depth_jump_edges` for each step of ``steps_m`` [m], (H, W)
    bool each, from one pass over the depth differences; only the bounding
    box of ``within`` is read (no jump lies outside it)."""
    depth = np.asarray(depth, dtype=np.float32)
    valid = valid_depth(depth)
    box = (slice(None), slice(None))
    if within is not None:
        within = np.asarray(within, dtype=bool)
        valid &= within
        x, y, w, h = cv2.boundingRect(valid.view(np.uint8))
        box = (slice(y, y + h), slice(x, x + w))
    inner_valid = valid[box]
    filled = np.where(inner_valid, depth[box], np.float32(0))
    # Per axis, each pixel's difference from its next neighbour, and whether
    # both readings count.
    steps = [np.abs(np.diff(filled, axis=axis)) for axis in (0, 1)]
    both = [inner_valid[1:] & inner_valid[:-1], inner_valid[:, 1:] & inner_valid[:, :-1]]
    out = []
    for step_m in steps_m:
        edges = np.zeros(depth.shape, dtype=bool)
        inner = edges[box]
        down = (steps[0] > step_m) & both[0]
        inner[1:] |= down
        inner[:-1] |= down
        across = (steps[1] > step_m) & both[1]
        inner[:, 1:] |= across
        inner[:, :-1] |= across
        out.append(edges)
    return out


# Hysteresis of the split edges: a jump of at least this share of
# split_depth_step_m counts where it continues a full jump, so a contact
# line whose jump dips below the step in places stays closed. At a 14 mm
# step, 0.6 split 32 of 50 touching pairs, 0.5 28 and 0.7 27 (a sweep on
# 72 scenes like those of benchmarks/segment_objects.py, draws seeded 7).
WEAK_JUMP_RATIO = 0.6


def object_split_edges(
    depth: np.ndarray, step_m: float, within: np.ndarray | None = None
) -> np.ndarray:
    """The lines along which touching objects are split, (H, W) bool.

    Depth jumps of more than ``step_m`` [m] between neighbouring pixels
    (:func:`depth_jump_edges`, inside ``within``), continued by hysteresis
    along jumps of more than ``WEAK_JUMP_RATIO * step_m`` that touch them
    (as Canny links its edges), then thickened by one pixel inside
    ``within`` so that single-pixel gaps left by depth noise close. Isolated
    weak jumps (noise) are dropped.
    """
    strong, weak = _jump_edges(depth, (step_m, WEAK_JUMP_RATIO * step_m), within)
    # Every jump lies on a weak one: the rest is read on their bounding
    # box, one pixel wider for the thickening.
    x, y, w, h = cv2.boundingRect(weak.view(np.uint8))
    edges = np.zeros(weak.shape, dtype=bool)
    if w == 0:
        return edges
    box = (slice(max(y - 1, 0), y + h + 1), slice(max(x - 1, 0), x + w + 1))
    count, pieces = cv2.connectedComponents(weak[box].view(np.uint8), connectivity=8)
    continues_strong = np.bincount(pieces[strong[box]], minlength=count) > 0
    continues_strong[0] = False
    edges[box] = cv2.dilate(continues_strong[pieces].view(np.uint8),
                            np.ones((3, 3), np.uint8)).view(bool)
    if within is not None:
        edges &= np.asarray(within, dtype=bool)
    return edges


# Smoothing of the depth before its curvature is taken [px]: Kinect noise
# (about 2.5 mm a pixel at 1 m) would otherwise swamp it.
CREASE_SMOOTHING_PX = 1.0


def concave_crease_edges(
    depth: np.ndarray, curvature_m_per_px2: float, within: np.ndarray
) -> np.ndarray:
    """Pixels on a concave crease seen from the camera, (H, W) bool.

    Where one object's side rises from another (a low object in front of a
    taller one, a cylinder's flank meeting a flat top) the depth does not
    jump, but it folds: across the line it rises and falls again, so the
    depth's smallest second derivative there is strongly negative. Convex
    edges and curved tops (depth least at their nearest point) give positive
    curvature and are never marked. Pixels on the outline of ``within`` are
    not tested; a crease found inside is widened by one pixel (so it
    reaches the outline and cuts).

    Parameters
    ----------
    depth : (H, W) float depth [m]; invalid pixels (0, NaN, inf) ignored.
    curvature_m_per_px2 : a pixel is marked where the smallest eigenvalue of
        the Hessian of the smoothed depth is below minus this [m / px^2].
    within : (H, W) bool: only these pixels count; the depth outside is
        replaced by that of the nearest pixel inside, so an object's outline
        makes no crease.
    """
    within = np.asarray(within, dtype=bool)
    valid = valid_depth(depth) & within
    if not valid.any():
        return np.zeros(within.shape, dtype=bool)
    _, (rows, cols) = ndimage.distance_transform_edt(~valid, return_indices=True)
    # The fill (and the image border) bends a slope into a flat: the pixels
    # on the outline would see a fold as deep as the slope, so they are not
    # tested; creases found inside are then widened by a pixel, which takes
    # them across the outline so that they still cut.
    border = cv2.BORDER_REPLICATE
    filled = cv2.GaussianBlur(
        np.asarray(depth, dtype=np.float32)[rows, cols], (0, 0), CREASE_SMOOTHING_PX,
        borderType=border,
    )
    # Sobel second derivatives are 4 times the central differences.
    d_uu = cv2.Sobel(filled, cv2.CV_32F, 2, 0, ksize=3, borderType=border) / 4
    d_vv = cv2.Sobel(filled, cv2.CV_32F, 0, 2, ksize=3, borderType=border) / 4
    d_uv = cv2.Sobel(filled, cv2.CV_32F, 1, 1, ksize=3, borderType=border) / 4
    smallest = (d_uu + d_vv) / 2 - np.sqrt(((d_uu - d_vv) / 2) ** 2 + d_uv**2)
    square = np.ones((3, 3), np.uint8)
    interior = cv2.erode(
        within.astype(np.uint8), square, borderType=cv2.BORDER_CONSTANT, borderValue=0
    ).astype(bool)
    creases = ((smallest < -curvature_m_per_px2) & interior).astype(np.uint8)
    return cv2.dilate(creases, square).astype(bool) & within


def _seed_boundaries(seeds: np.ndarray) -> np.ndarray:
    """(H, W) bool pixels of a seed image (H, W) int (0 none) whose right or
    lower neighbour holds another seed (both sides marked: a 4-connected
    region cannot cross it)."""
    edges = np.zeros(seeds.shape, dtype=bool)
    for axis in (0, 1):
        a = seeds[1:] if axis == 0 else seeds[:, 1:]
        b = seeds[:-1] if axis == 0 else seeds[:, :-1]
        differ = (a != b) & (a > 0) & (b > 0)
        if axis == 0:
            edges[1:] |= differ
            edges[:-1] |= differ
        else:
            edges[:, 1:] |= differ
            edges[:, :-1] |= differ
    return edges


def _split_area_px(config: PlannerConfig, frame_shape: tuple[int, int]) -> int:
    """The fewest pixels [px] of an object split off another above the
    plane: ``SPLIT_AREA_SHARE`` of a frame of ``frame_shape``, at least
    ``config.min_object_area_px``."""
    return max(config.min_object_area_px,
               int(SPLIT_AREA_SHARE * frame_shape[0] * frame_shape[1]))


def _split_above_plane(mask: np.ndarray, depth: np.ndarray, found: PlaneForeground,
                       config: PlannerConfig, frame_shape: tuple[int, int] | None = None
                       ) -> np.ndarray:
    """Labels (H, W) int32 of the objects in ``mask`` (H, W) bool, found
    above the support plane (``found``; ``depth`` (H, W) [m]), the images
    part of a frame of ``frame_shape`` (default their own): the sizes
    below are the frame's shares.

    Objects are the peaks of the height above the plane with deep saddles
    between them (:func:`split_by_height`); every other pixel of a
    component goes to the nearest peak, split lines being flying pixels,
    depth jumps of more than ``config.split_depth_step_m`` (objects touching
    at different heights, :func:`object_split_edges`) and the lines where
    two peaks meet (:func:`split_touching_objects`; a region between them
    is an object with at least ``SPLIT_AREA_SHARE`` of the image's
    pixels). A component with no peak above ``FIRST_SPLIT_LEVEL_M`` (8 mm:
    depth noise on the table, far from the camera), or smaller than that
    share, is dropped. Labels split
    through a depth hole are joined again where both sides stand at one
    height (:func:`join_across_holes`: a drill's black chuck band). Labels
    that touch the edge of the image or of the workspace (``found.edge``),
    and the low pieces beside them, are dropped (a robot's base plate, an
    object cut by the frame; :func:`drop_edge_structure`).
    """
    if found.plane is None or not mask.any():
        return np.zeros(mask.shape, dtype=np.int32)
    heights = height_above(depth, found.plane_depth, found.measured)
    frame_shape = frame_shape or mask.shape
    split_area = _split_area_px(config, frame_shape)
    seeds = split_by_height(heights, config.min_object_area_px, split_area,
                            frame_width_px=frame_shape[1])
    # Components holding no seed pixel have no peak, and those smaller than
    # a seed kept apart are specks (a stain, the table's rim): gone before
    # the split.
    count, components, stats = components_with_boxes(mask.view(np.uint8))
    kept = np.zeros(count, dtype=bool)
    kept |= np.bincount(components[seeds > 0], minlength=count) > 0
    kept &= stats[:, cv2.CC_STAT_AREA] >= split_area
    kept[0] = False
    mask = kept[components]
    edges = found.jumps | _seed_boundaries(seeds) | (mask & (seeds == 0))
    if config.split_depth_step_m > 0:
        # Two objects touching at different heights with no saddle between
        # them (a glue stick against a mouse's side): the depth jumps.
        edges |= object_split_edges(depth, config.split_depth_step_m, within=found.measured)
    # A region cut off by flying pixels alone (a box's side face, a cap)
    # is an object of its own only as large as a seed kept apart.
    # The kept components, numbered in the same scan order as those of
    # ``mask`` alone: split as split_touching_objects(mask, edges,
    # split_area) splits them.
    labels = _split_components(components, stats, np.flatnonzero(kept), edges, split_area)
    n_labels = int(labels.max()) + 1
    if n_labels == 1:
        return labels
    # The joins and drops as tables over the labels (join_across_holes,
    # drop_edge_structure), and one pass over the image at the end. Every
    # label of the split holds pixels; after the joins, those that others
    # joined.
    present = np.ones(n_labels, dtype=bool)
    joined = _hole_join_table(labels, heights, found.foreground & ~found.measured)
    if joined is not None:
        labels = joined[labels]
        present[:] = False
        present[joined] = True
    dropped = _edge_structure(labels, found.edge, heights)
    present[:dropped.size] &= ~dropped
    present[0] = False
    # 1..M again, in the order they had.
    lookup = np.zeros(n_labels, dtype=np.int32)
    lookup[present] = np.arange(1, np.count_nonzero(present) + 1, dtype=np.int32)
    return lookup[labels]


def split_touching_objects(
    mask: np.ndarray, edges: np.ndarray, min_area_px: int
) -> np.ndarray:
    """Labels the objects of a foreground mask, split along ``edges``.

    Parameters
    ----------
    mask : (H, W) bool foreground (its connected components are objects or
        groups of touching objects).
    edges : (H, W) bool pixels where objects may meet (e.g.
        :func:`depth_jump_edges`).
    min_area_px : a region left between the edges counts as an object only
        with at least this many pixels [px]; smaller regions and the edge
        pixels go to the nearest (straight-line) such region of the same
        component.

    Returns
    -------
    (H, W) int32 labels: 0 background, 1..M objects, numbered in the order
    OpenCV meets them scanning rows from the top (deterministic). A
    component with no region large enough stays one object.
    """
    count, components, stats = components_with_boxes(mask.astype(np.uint8))
    return _split_components(components, stats, range(1, count), edges, min_area_px)


def _split_components(components: np.ndarray, stats: np.ndarray, chosen, edges: np.ndarray,
                      min_area_px: int) -> np.ndarray:
    """:func:`split_touching_objects` of the ``chosen`` components (label
    numbers, ascending) of the (H, W) int32 image ``components``, with
    their ``cv2.CC_STAT_*`` rows ``stats`` (:func:`components_with_boxes`);
    the others stay 0."""
    labels = np.zeros(components.shape, dtype=np.int32)
    next_label = 1
    for component in chosen:
        x, y, w, h = (int(stats[component, i]) for i in range(4))
        window = (slice(y, y + h), slice(x, x + w))
        inside = components[window] == component
        # Regions between the edges, 4-connected so they cannot cross an edge.
        region_count, regions, region_areas = connected_components(
            (inside & ~edges[window]).astype(np.uint8), connectivity=4
        )
        large = np.flatnonzero(region_areas[1:] >= min_area_px) + 1
        out = labels[window]
        if large.size <= 1:
            out[inside] = next_label
            next_label += 1
            continue
        # Renumber the large regions next_label.. and regrow every other
        # pixel of the component to its nearest large region.
        seeds = np.zeros(region_count, dtype=np.int32)
        seeds[large] = np.arange(next_label, next_label + large.size)
        seed_image = seeds[regions]
        out[inside] = _nearest_seed(seed_image)[inside]
        next_label += large.size
    return labels


def _nearest_seed(seed_image: np.ndarray) -> np.ndarray:
    """Each pixel of ``seed_image`` (H, W) int32 (0 where no seed) given the
    number of its nearest seed pixel, (H, W) int32: OpenCV's 5 x 5 chamfer
    distance, within 2 % of the straight-line one (a pixel almost as near
    to two seeds may go to the farther), in a fifth of the time of SciPy's
    exact transform on a frame's largest component."""
    seeded = seed_image != 0
    _, nearest = cv2.distanceTransformWithLabels(
        (~seeded).view(np.uint8), cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)
    # DIST_LABEL_PIXEL numbers the seed pixels 1.. row after row.
    cols_rows = cv2.findNonZero(seeded.view(np.uint8)).reshape(-1, 2)
    number = np.zeros(cols_rows.shape[0] + 1, dtype=np.int32)
    number[1:] = seed_image[cols_rows[:, 1], cols_rows[:, 0]]
    return number[nearest]


def segment_objects(
    color: np.ndarray,
    depth: np.ndarray | None,
    background_color: np.ndarray | None = None,
    background_depth: np.ndarray | None = None,
    config: PlannerConfig | None = None,
    *,
    workspace: np.ndarray | None = None,
) -> np.ndarray:
    """Segments every object in view, from a background image pair or without one.

    The foreground is thresholded as in :func:`segment` (Eq. 2 or 3, the
    same opening); each connected component of at least
    ``config.min_object_area_px`` pixels has its small holes filled (as
    :func:`segment` does for its one object) and is then split where the
    depth jumps by more than ``config.split_depth_step_m`` between
    neighbouring pixels (objects that touch at different heights; see
    :func:`object_split_edges`, or :func:`depth_jump_edges` with
    ``config.split_edges == "jumps"``, and :func:`split_touching_objects`),
    and along concave creases of the depth (one object's side rising from
    another with no jump; :func:`concave_crease_edges`, with
    ``config.split_crease_curvature_m_per_px2`` > 0). Objects that touch
    with neither between them stay one label. With
    ``config.split_color_edges`` (RGB-D with a background pair), each label
    is also split where a colour boundary between materials is a depth step
    of at least ``config.split_color_depth_step_m`` (an object lying on
    another; :func:`split_color_boundaries`). Colour-only segmentation
    (``config.segmentation == "color"``) or ``split_depth_step_m == 0``
    splits nothing: each component is one object.

    Parameters
    ----------
    color, background_color : (H, W, 3) uint8 RGB images of the scene with and
        without the objects.
    depth, background_depth : (H, W) float depth images [m] (0, NaN or inf
        where the sensor has no reading); may be None with
        ``config.segmentation == "color"``.
    config : thresholds, weights, clean-up sizes and the split step. With
        ``segmentation="plane"``, or both background images None, the
        foreground is what stands above the support plane fitted to
        ``depth`` (:func:`fgm_drake.support_segmentation.plane_foreground`:
        holes the object surrounds filled, flying pixels dropped), split the
        same way; the backgrounds are not read.
    workspace : optional (H, W) bool: no object pixel outside it (a
        workspace mask of the camera's own, the table's region).

    Returns
    -------
    (H, W) int32 label image: 0 background, 1..M the objects (numbered from
    the top of the image down, deterministically); all 0 when nothing is
    found. With one object in view, ``labels > 0`` equals :func:`segment`'s
    mask.
    """
    config = config or PlannerConfig()
    if workspace is not None and depth is not None and uses_plane(
            config, background_color, background_depth):
        # No object lies outside the workspace: the frame is segmented on
        # the workspace's bounding box, as the whole frame would be.
        depth = as_depth(depth, "depth")
        workspace = as_mask(workspace, "workspace mask")
        require_same_shape({"depth": depth, "workspace mask": workspace})
        crop = _workspace_crop(workspace)
        if crop is not None:
            rows, cols = crop
            if color is not None:
                color = np.asarray(color)
                as_color(color, "color")
                require_same_shape({"color": color, "depth": depth})
                color = color[crop]
            labels = np.zeros(depth.shape, dtype=np.int32)
            labels[crop] = _segment_objects(color, depth[crop], None, None, config,
                                            workspace[crop], (cols.start, rows.start),
                                            depth.shape)
            return labels
    return _segment_objects(color, depth, background_color, background_depth, config,
                            workspace)


# The workspace's bounding box is segmented with this margin [px]: the 3 x 3
# flying-pixel test, the jump edges and drop_edge_structure's neighbourhood
# of the pixels inside it see what they see in the whole frame.
_CROP_MARGIN_PX = STRUCTURE_GAP_PX + 2


def _workspace_crop(workspace: np.ndarray) -> tuple[slice, slice] | None:
    """The (rows, columns) of a workspace mask's (H, W) bool bounding box,
    ``_CROP_MARGIN_PX`` wider on each side within the frame and starting at
    an even row and column (the plane fit's every-other-pixel grid stays
    the frame's); None when that is the whole frame or the mask is empty."""
    x, y, w, h = cv2.boundingRect(workspace.view(np.uint8))
    if w == 0:
        return None
    height, width = workspace.shape
    x0, y0 = max(x - _CROP_MARGIN_PX, 0) // 2 * 2, max(y - _CROP_MARGIN_PX, 0) // 2 * 2
    x1, y1 = min(x + w + _CROP_MARGIN_PX, width), min(y + h + _CROP_MARGIN_PX, height)
    if (x1 - x0) * (y1 - y0) == height * width:
        return None
    return slice(y0, y1), slice(x0, x1)


def _segment_objects(color, depth, background_color, background_depth, config: PlannerConfig,
                     workspace: np.ndarray | None, origin: tuple[int, int] = (0, 0),
                     frame_shape: tuple[int, int] | None = None) -> np.ndarray:
    """:func:`segment_objects` on images that are the part of a frame of
    ``frame_shape`` from pixel ``origin`` ``(u0, v0)`` on (default: the
    whole frame)."""
    frame_size = None if frame_shape is None else frame_shape[0] * frame_shape[1]
    foreground, found = _raw_foreground(color, depth, background_color, background_depth,
                                        config, workspace, origin, frame_size)
    raw = _open(np.ascontiguousarray(foreground, dtype=bool).view(np.uint8),
                config.opening_radius_px)
    count, components, stats = components_with_boxes(raw)
    keep = stats[:, cv2.CC_STAT_AREA] >= config.min_object_area_px
    if found is not None:
        # A component whose box holds fewer pixels than a seed kept apart
        # is dropped by the split, its holes filled or not: not filled.
        keep &= (stats[:, cv2.CC_STAT_WIDTH] * stats[:, cv2.CC_STAT_HEIGHT]
                 >= _split_area_px(config, frame_shape or raw.shape))
    keep[0] = False
    mask = np.zeros(raw.shape, dtype=np.uint8)
    for component in np.flatnonzero(keep):
        # Holes are filled per component, exactly as segment() fills its one.
        x, y, w, h = (int(stats[component, i]) for i in range(4))
        # One pixel of margin so the hole test sees the outside of the box.
        y0, x0 = max(y - 1, 0), max(x - 1, 0)
        window = (slice(y0, y + h + 1), slice(x0, x + w + 1))
        own = (components[window] == component).astype(np.uint8)
        if w >= 3 and h >= 3:
            # (Narrower, it encloses no hole.)
            own = _fill_small_holes(own, config.max_hole_area_px)
        mask[window] |= own
    if found is not None:
        labels = _split_above_plane(mask.view(bool), as_depth(depth, "depth"), found, config,
                                    frame_shape)
    else:
        unfilled = keep[components]
        if config.segmentation == "color" or config.split_depth_step_m == 0 or depth is None:
            edges = np.zeros(mask.shape, dtype=bool)
        else:
            # Filled holes hold the table's depth: they must not draw edges.
            find_edges = (object_split_edges if config.split_edges == "hysteresis"
                          else depth_jump_edges)
            depth = as_depth(depth, "depth")
            edges = find_edges(depth, config.split_depth_step_m, within=unfilled)
            if config.split_crease_curvature_m_per_px2 > 0:
                edges |= concave_crease_edges(
                    depth, config.split_crease_curvature_m_per_px2, unfilled
                )
        labels = split_touching_objects(mask.astype(bool), edges, config.min_object_area_px)
        if config.split_color_edges and config.segmentation == "rgbd" and depth is not None:
            labels = split_color_boundaries(labels, color, depth, config)
    logger.debug("segment_objects: %d objects", int(labels.max()))
    return labels


# --- Colour boundaries inside a depth label (PlannerConfig.split_color_edges) ---
#
# In a heap, a thin object lying on another (a wrench under a flashlight,
# a pen on a scissors' blade) steps the depth by less than
# split_depth_step_m, but its outline is a change of colour. Colour edges
# alone cut two-coloured objects (a flashlight's cap, the pliers' handles),
# and depth steps alone cut one object's own parts (a stapler's arm over
# its base). Split where both say so: a change of material and a step in
# depth along the same boundary. Parameters chosen on the first looks of
# the pile scenario's 20 piles (benchmarks/segment_piles.py); each one's
# comment gives the share of objects at IoU >= 0.8 its neighbours gave.

# Half-width of the window a side's local depth plane is fitted in [px]
# (7 x 7 pixels, a side's own only): 54 % of the objects at IoU >= 0.8;
# 2 px let Kinect noise through (50 %), 4 px blurred thin parts (52 %).
COLOR_SPLIT_PLANE_RADIUS_PX = 3
# A boundary measured on fewer pixel pairs than this [px] is too short to
# tell a step from noise, and is not merged over: 45 touching pairs of 206
# split right, 41 merging over every boundary, 41 at 10 px.
COLOR_SPLIT_MIN_BOUNDARY_PX = 5
# Two sides are of different materials when their mean colours differ in
# direction (chromaticity) by at least this [deg]: one grey object's faces
# under different light differ by under 1 deg, a flashlight's blue body
# from its black cap by 25-33 deg, objects on each other 2-60 deg; 5 deg
# let blue scissors on grey metal merge (52 %), 2 deg no better (54 %).
MATERIAL_ANGLE_DEG = 3.0
# ... or in brightness by at least this ratio (brighter over darker mean
# colour): shading alone made up to 3.0 on the piles (a stapler's side and
# top, a tape's inside), black on grey (a clip on a stapler) 3.9-10; without
# this test 53 %, at 2.5 53 %.
MATERIAL_BRIGHTNESS_RATIO = 3.3


def color_edges(color: np.ndarray, step: float, within: np.ndarray | None = None
                ) -> np.ndarray:
    """Pixels on a colour edge, (H, W) bool.

    A pixel is marked where one of its four neighbours differs from it by
    more than ``step`` in some channel (colour in [0, 1]); both sides are
    marked, so 4-connected regions cannot cross the edge (as
    :func:`depth_jump_edges`). With ``within`` ((H, W) bool), only pairs of
    pixels both inside it count.

    Parameters
    ----------
    color : (H, W, 3) uint8 RGB image.
    step : the largest per-channel difference that is no edge, in (0, 1].
    """
    as_color(color, "color")  # the checks; the differences are taken on the uint8 counts
    color = np.asarray(color)
    edges = np.zeros(color.shape[:2], dtype=bool)
    box = (slice(None), slice(None))
    if within is not None:
        within = np.asarray(within, dtype=bool)
        require_same_shape({"color": edges, "within": within})
        x, y, w, h = cv2.boundingRect(within.view(np.uint8))
        if w == 0:
            return edges
        box = (slice(y, y + h), slice(x, x + w))
        within = within[box]
    counts = color[box].astype(np.int16)
    inner = edges[box]
    largest_count = step * 255.0
    for axis in (0, 1):
        change = np.abs(np.diff(counts, axis=axis))
        differ = (change[..., 0] > largest_count) | (change[..., 1] > largest_count) | (
            change[..., 2] > largest_count)
        if within is not None:
            differ &= (within[1:] & within[:-1]) if axis == 0 else (
                within[:, 1:] & within[:, :-1])
        if axis == 0:
            inner[1:] |= differ
            inner[:-1] |= differ
        else:
            inner[:, 1:] |= differ
            inner[:, :-1] |= differ
    return edges


def _label_stats(labels: np.ndarray) -> np.ndarray:
    """(M + 1, 4) int rows ``x, y, w, h`` of each label's bounding box in
    the (H, W) int32 image ``labels`` (as ``cv2.CC_STAT_*``; zeros for a
    number with no pixel)."""
    stats = np.zeros((int(labels.max()) + 1, 4), dtype=np.int64)
    for index, box in enumerate(ndimage.find_objects(labels)):
        if box is not None:
            stats[index + 1] = (box[1].start, box[0].start, box[1].stop - box[1].start,
                                box[0].stop - box[0].start)
    return stats


def _boundary_pairs(fragments: np.ndarray):
    """The 4-neighbour pixel pairs on the boundaries between fragments:
    per axis (rows, then columns), the flat indices of the first pixel of
    each pair (the second is the next pixel along the axis)."""
    height, width = fragments.shape
    index = np.arange(height * width).reshape(height, width)
    pairs = []
    for axis in (0, 1):
        first = fragments[:-1] if axis == 0 else fragments[:, :-1]
        second = fragments[1:] if axis == 0 else fragments[:, 1:]
        differ = (first != second) & (first > 0) & (second > 0)
        pairs.append((index[:-1] if axis == 0 else index[:, :-1])[differ])
    return pairs


def _local_planes(depth: np.ndarray, fragments: np.ndarray, at: np.ndarray,
                  radius_px: int) -> np.ndarray:
    """Each pixel of the (H, W) bool ``at`` given the depth plane of its own
    fragment around it: ``(z, dz/du, dz/dv)`` [m, m/px] fitted by least
    squares to the valid depth of that fragment's pixels in the
    ``2 * radius_px + 1`` square window centred on it, (H, W, 3) float64
    (NaN elsewhere). The slopes are held towards 0 by a ridge of one
    pixel's weight, so a strip one pixel wide still gets a level."""
    valid = valid_depth(depth)
    out = np.full(depth.shape + (3,), np.nan)
    size = (2 * radius_px + 1,) * 2
    height, width = depth.shape

    def window_sum(image):
        return cv2.boxFilter(image, -1, size, normalize=False, borderType=cv2.BORDER_CONSTANT)

    for index, box in enumerate(ndimage.find_objects(np.where(at, fragments, 0))):
        if box is None:
            continue
        fragment = index + 1
        rows = slice(max(box[0].start - radius_px, 0), min(box[0].stop + radius_px, height))
        cols = slice(max(box[1].start - radius_px, 0), min(box[1].stop + radius_px, width))
        own = fragments[rows, cols] == fragment
        weight = (own & valid[rows, cols]).astype(np.float64)
        z = np.where(weight > 0, depth[rows, cols], 0.0).astype(np.float64)
        v, u = np.mgrid[0:weight.shape[0], 0:weight.shape[1]].astype(np.float64)
        # Window sums of the weighted moments, then centred on each pixel.
        s, su, sv, sz = (window_sum(weight * a) for a in (1.0, u, v, z))
        suu, suv, svv, suz, svz = (window_sum(weight * a)
                                   for a in (u * u, u * v, v * v, u * z, v * z))
        solve = at[rows, cols] & own & (s > 0)
        u, v = u[solve], v[solve]
        s, su, sv, sz = s[solve], su[solve], sv[solve], sz[solve]
        cu, cv = su - u * s, sv - v * s
        normal = np.zeros((u.size, 3, 3))
        normal[:, 0, 0] = s
        normal[:, 0, 1] = normal[:, 1, 0] = cu
        normal[:, 0, 2] = normal[:, 2, 0] = cv
        normal[:, 1, 1] = suu[solve] - 2 * u * su + u * u * s + 1.0
        normal[:, 2, 2] = svv[solve] - 2 * v * sv + v * v * s + 1.0
        normal[:, 1, 2] = normal[:, 2, 1] = (suv[solve] - u * sv - v * su + u * v * s)
        rhs = np.stack([sz, suz[solve] - u * sz, svz[solve] - v * sz], axis=1)
        out[rows, cols][solve] = np.linalg.solve(normal, rhs[..., None])[..., 0]
    return out


def boundary_depth_steps(depth: np.ndarray, fragments: np.ndarray,
                         radius_px: int = COLOR_SPLIT_PLANE_RADIUS_PX
                         ) -> dict[tuple[int, int], tuple[float, int]]:
    """The depth step across each boundary between two fragments.

    At each pair of 4-neighbours ``p`` (fragment ``a``) and ``q`` (fragment
    ``b``), each side's local plane (:func:`_local_planes`, its own pixels
    only) is carried to the point between them; the step there is
    ``z_a - z_b``. A surface that continues across the boundary (a painted
    band, a fold of one object) gives steps about 0 however steep it is;
    an object lying on another, its height over the other.

    Parameters
    ----------
    depth : (H, W) float depth [m]; invalid readings ignored.
    fragments : (H, W) int32, 0 none, 1..F regions.

    Returns
    -------
    ``{(a, b): (|median step| [m], pixel pairs)}`` for ``a < b``, over the
    pairs where both sides have a plane.
    """
    depth = np.asarray(depth, dtype=np.float32)
    pairs = _boundary_pairs(fragments)
    at = np.zeros(fragments.size, dtype=bool)
    width = fragments.shape[1]
    for axis, first in enumerate(pairs):
        at[first] = True
        at[first + (width if axis == 0 else 1)] = True
    planes = _local_planes(depth, fragments, at.reshape(fragments.shape), radius_px)
    planes = planes.reshape(-1, 3)
    flat = fragments.ravel()
    keys, steps = [], []
    for axis, first in enumerate(pairs):
        second = first + (width if axis == 0 else 1)
        slope = 2 if axis == 0 else 1  # dz/dv down the rows, dz/du along them
        z_first = planes[first, 0] + 0.5 * planes[first, slope]
        z_second = planes[second, 0] - 0.5 * planes[second, slope]
        a, b = flat[first], flat[second]
        step = np.where(a < b, z_first - z_second, z_second - z_first)
        keys.append(np.stack([np.minimum(a, b), np.maximum(a, b)], axis=1))
        steps.append(step)
    keys, steps = np.concatenate(keys), np.concatenate(steps)
    measured = np.isfinite(steps)
    keys, steps = keys[measured], steps[measured]
    if steps.size == 0:
        return {}
    unique, inverse = np.unique(keys, axis=0, return_inverse=True)
    order = np.argsort(inverse.ravel(), kind="stable")
    groups = np.split(steps[order], np.cumsum(np.bincount(inverse.ravel()))[:-1])
    return {(int(a), int(b)): (abs(float(np.median(group))), group.size)
            for (a, b), group in zip(unique, groups, strict=True)}


def materials_differ(mean_a: np.ndarray, mean_b: np.ndarray) -> bool:
    """Whether two mean colours (3,) [0-255 RGB] are of different materials
    rather than one lit differently: their directions differ by at least
    ``MATERIAL_ANGLE_DEG``, or their brightness by a ratio of at least
    ``MATERIAL_BRIGHTNESS_RATIO``. One count is added to each channel so
    that black has a direction."""
    a, b = np.asarray(mean_a, float) + 1.0, np.asarray(mean_b, float) + 1.0
    cosine = float(a @ b) / (np.linalg.norm(a) * np.linalg.norm(b))
    angle = np.degrees(np.arccos(min(max(cosine, -1.0), 1.0)))
    ratio = max(a.sum(), b.sum()) / min(a.sum(), b.sum())
    return bool(angle >= MATERIAL_ANGLE_DEG or ratio >= MATERIAL_BRIGHTNESS_RATIO)


def split_color_boundaries(labels: np.ndarray, color: np.ndarray, depth: np.ndarray,
                           config: PlannerConfig) -> np.ndarray:
    """Splits each object label along colour boundaries that are also
    depth steps (objects lying on each other with a step under
    ``config.split_depth_step_m``).

    Each label is cut along colour edges (:func:`color_edges`, per-channel
    step ``config.split_color_edge_step``) into fragments of at least
    ``config.min_object_area_px`` pixels (smaller pieces and the edge
    pixels go to the nearest fragment of the label, as in
    :func:`split_touching_objects`). Two neighbouring fragments stay apart
    when the depth steps between them by at least
    ``config.split_color_depth_step_m`` (:func:`boundary_depth_steps`) and
    they are of different materials (:func:`materials_differ`); fragments
    are then joined again over the other boundaries measured on at least
    ``COLOR_SPLIT_MIN_BOUNDARY_PX`` pixel pairs, the smallest step first,
    never joining two groups that hold a pair kept apart. Labels are only
    ever split, never joined to another.

    Parameters
    ----------
    labels : (H, W) int32, 0 background, 1..M objects.
    color : (H, W, 3) uint8 RGB image.
    depth : (H, W) float depth [m].
    config : ``split_color_edge_step``, ``split_color_depth_step_m``,
        ``min_object_area_px``.

    Returns
    -------
    (H, W) int32 labels, 0 background, 1..M' objects numbered in the order
    a row-by-row scan from the top meets them.
    """
    labels = np.asarray(labels, dtype=np.int32)
    if labels.max(initial=0) == 0:
        return labels.copy()
    edges = color_edges(color, config.split_color_edge_step, within=labels > 0)
    stats = _label_stats(labels)
    fragments = _split_components(labels, stats, np.flatnonzero(stats[:, 2] > 0), edges,
                                  config.min_object_area_px)
    count = int(fragments.max()) + 1
    flat = fragments.ravel()
    owner = np.zeros(count, dtype=np.int32)
    owner[flat] = labels.ravel()
    # Only boundaries inside one label: the depth split's own stay.
    steps = {pair: step for pair, step in
             boundary_depth_steps(as_depth(depth, "depth"), fragments,
                                  COLOR_SPLIT_PLANE_RADIUS_PX).items()
             if owner[pair[0]] == owner[pair[1]]}
    area = np.bincount(flat, minlength=count)
    colors = np.asarray(color).reshape(-1, 3).astype(np.float64)
    means = np.stack([np.bincount(flat, colors[:, c], minlength=count) for c in range(3)],
                     axis=1) / np.maximum(area, 1)[:, None]
    apart = {pair for pair, (step, _) in steps.items()
             if step >= config.split_color_depth_step_m and materials_differ(*means[list(pair)])}
    # Union of fragments, the smallest step first; a group's members are
    # checked against the pairs kept apart before each join.
    root = np.arange(count)
    members = {fragment: {fragment} for fragment in range(count)}

    def find(fragment: int) -> int:
        while root[fragment] != fragment:
            root[fragment] = root[root[fragment]]
            fragment = int(root[fragment])
        return fragment

    for pair, (_, pairs_measured) in sorted(steps.items(), key=lambda item: item[1][0]):
        if pair in apart or pairs_measured < COLOR_SPLIT_MIN_BOUNDARY_PX:
            continue
        group_a, group_b = find(pair[0]), find(pair[1])
        if group_a == group_b or any((min(a, b), max(a, b)) in apart
                                     for a in members[group_a] for b in members[group_b]):
            continue
        root[group_a] = group_b
        members[group_b] |= members.pop(group_a)
    groups = np.array([find(fragment) for fragment in range(count)])
    merged = groups[fragments]
    # Renumber 1.. in scan order (0 stays the background: fragment 0's group).
    present, first_seen = np.unique(merged, return_index=True)
    kept = present > 0
    present, first_seen = present[kept], first_seen[kept]
    lookup = np.zeros(count, dtype=np.int32)
    lookup[present[np.argsort(first_seen)]] = np.arange(1, present.size + 1, dtype=np.int32)
    return lookup[merged]


def intersection_over_union(mask: np.ndarray, truth: np.ndarray) -> float:
    """IoU of two bool masks of one shape; 1.0 when both are empty."""
    if mask.shape != truth.shape:
        raise ValueError(f"masks differ in shape: {mask.shape} vs {truth.shape}")
    union = np.count_nonzero(mask | truth)
    if union == 0:
        return 1.0
    return np.count_nonzero(mask & truth) / union


def object_ious(labels: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Per true object, the IoU of the predicted object that overlaps it most.

    Parameters
    ----------
    labels, truth : (H, W) int label images of one shape, 0 = background,
        1..M predicted and 1..N true objects (labels need not be contiguous).

    Returns
    -------
    (N,) float: entry ``i`` for true object ``i + 1``; 0.0 where no
    predicted object overlaps it, and for a true label absent from ``truth``.
    """
    if labels.shape != truth.shape:
        raise ValueError(f"label images differ in shape: {labels.shape} vs {truth.shape}")
    labels = np.asarray(labels, dtype=np.int64).ravel()
    truth = np.asarray(truth, dtype=np.int64).ravel()
    if labels.min(initial=0) < 0 or truth.min(initial=0) < 0:
        raise ValueError("label images must hold labels >= 0")
    n_pred, n_true = int(labels.max(initial=0)) + 1, int(truth.max(initial=0)) + 1
    # overlap[t, p]: pixels of true object t labelled p.
    overlap = np.bincount(truth * n_pred + labels, minlength=n_true * n_pred).reshape(
        n_true, n_pred
    )
    true_area, pred_area = overlap.sum(axis=1), overlap.sum(axis=0)
    union = true_area[:, None] + pred_area[None, :] - overlap
    with np.errstate(invalid="ignore", divide="ignore"):
        iou = np.where(union > 0, overlap / np.maximum(union, 1), 0.0)
    iou[:, 0] = 0.0  # the background is never an object
    best = np.zeros(n_true - 1)
    for t in range(1, n_true):
        if true_area[t] > 0:
            best[t - 1] = iou[t, int(np.argmax(overlap[t, 1:])) + 1] if n_pred > 1 else 0.0
    return best
