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
- Instances: one per peak of the height above the plane with a deep saddle
  around it (:func:`split_by_height`); pieces of one object cut apart by a
  depth hole are joined again (:func:`join_across_holes`); what the edge of
  the view cuts, and the low pieces beside it, is structure, not an object
  (:func:`drop_edge_structure`).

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
# Hypotheses are scored on this many of the points; frames of more pixels
# than RANSAC_GRID_PX are sampled on every other row and column.
RANSAC_SCORE_POINTS = 1000
RANSAC_GRID_PX = 640 * 480
# Fewest valid pixels a plane is fitted to.
MIN_PLANE_PIXELS = 500
# A run of invalid depth becomes object where at least this share of the
# pixels around it are object (a shadow beside an object is about half).
HOLE_SURROUND_SHARE = 0.6
# Flying pixels: a reading this much nearer than the farthest and farther
# than the nearest of its 3 x 3 neighbours [m], both.
FLYING_STEP_M = 0.008


def connected_components(mask: np.ndarray, connectivity: int = 8
                         ) -> tuple[int, np.ndarray, np.ndarray]:
    """The connected components of a (H, W) uint8 mask (non-zero pixels):
    their count (the background, 0, included), the (H, W) int32 label image
    and each label's area (count,) int64 [px]. The labels and areas of
    ``cv2.connectedComponentsWithStats`` (the same algorithm), at a
    fraction of its time: its statistics pass costs several times the
    labelling."""
    count, labels = cv2.connectedComponents(mask, connectivity=connectivity)
    return count, labels, np.bincount(labels.ravel(), minlength=count)


def _nonzero(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.nonzero`` of a (H, W) bool mask, rows and columns (N,) int32 in
    its order (row after row), from OpenCV in a fraction of its time."""
    found = cv2.findNonZero(np.ascontiguousarray(mask).view(np.uint8))
    if found is None:
        return np.empty(0, np.int32), np.empty(0, np.int32)
    found = found.reshape(-1, 2)
    return found[:, 1], found[:, 0]


def components_with_boxes(mask: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """The 8-connected components of a (H, W) uint8 mask with their
    statistics: the count (the background, 0, included), the (H, W) int32
    label image and (count, 5) int32 ``cv2.CC_STAT_*`` rows (left, top,
    width, height, area [px]). The labels of ``cv2.connectedComponents``:
    the block-based algorithm (Grana's BBDT) numbers them alike, and
    gathers the statistics in less time than the default algorithm, or
    than labelling, counting areas and finding boxes one after another."""
    count, labels, stats, _ = cv2.connectedComponentsWithStatsWithAlgorithm(
        mask, 8, cv2.CV_32S, cv2.CCL_BBDT)
    return count, labels, stats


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

    def depth(self, shape: tuple[int, int], origin: tuple[int, int] = (0, 0)) -> np.ndarray:
        """The plane's depth [m] at every pixel of an (H, W) image, (H, W)
        float32; +inf where the plane lies behind the camera (its horizon
        and beyond). ``origin`` ``(u0, v0)`` [px]: the image is the part of
        the camera's frame from that pixel on (the same values as the whole
        frame's there)."""
        height, width = shape
        u0, v0 = origin
        u = np.arange(u0, u0 + width, dtype=np.float32) * np.float32(self.a)
        v = np.arange(v0, v0 + height, dtype=np.float32) * np.float32(self.b)
        inverse = v[:, None] + u[None, :] + np.float32(self.c)
        with np.errstate(divide="ignore"):
            return np.where(inverse > 0, 1.0 / inverse, np.float32(np.inf)).astype(
                np.float32, copy=False)


def _within_band(z: np.ndarray, inverse: np.ndarray) -> np.ndarray:
    """Whether depths ``z`` [m] lie within ``RANSAC_INLIER_M`` of a plane's
    depth ``1 / inverse`` [m] in front of the camera (``inverse`` > 0),
    elementwise (broadcast): ``|z - 1/w| < band`` as ``|z w - 1| < band w``,
    with no division."""
    return np.abs(z * inverse - 1.0) < RANSAC_INLIER_M * inverse


def fit_support_plane(
    depth: np.ndarray, within: np.ndarray | None = None, seed: int = 0, *,
    origin: tuple[int, int] = (0, 0), frame_size: int | None = None,
) -> InverseDepthPlane | None:
    """The dominant plane of a depth image (the table), or None.

    Parameters
    ----------
    depth : (H, W) float depth [m]; 0, NaN or inf where there is no reading.
    within : optional (H, W) bool: only these pixels are fitted.
    seed : the RANSAC draws' seed (the same image gives the same plane).
    origin, frame_size : ``depth`` is the part of a frame of ``frame_size``
        pixels (default its own) from pixel ``origin`` ``(u0, v0)`` [px] on,
        both even: the plane is the frame's, in its pixel coordinates, the
        one the whole frame gives when ``within`` holds no pixel outside
        the part.

    Returns
    -------
    The plane with the most pixels within ``RANSAC_INLIER_M`` [m] of it
    (depth along the ray) among ``RANSAC_ITERATIONS`` hypotheses through
    three of ``RANSAC_POINTS`` subsampled pixels (scored on
    ``RANSAC_SCORE_POINTS`` of them), refitted by least squares
    in inverse depth on its inliers, each weighted by ``z^2`` so that the
    fit minimises depth [m] rather than inverse-depth error; None when fewer
    than ``MIN_PLANE_PIXELS`` pixels have valid depth.
    """
    depth = np.asarray(depth, dtype=np.float32)
    # Every other pixel of a large frame is sample enough (and a quarter of
    # the work of finding them).
    step = 2 if (depth.size if frame_size is None else frame_size) > RANSAC_GRID_PX else 1
    valid = valid_depth(depth[::step, ::step])
    if within is not None:
        valid &= within[::step, ::step]
    rows, cols = _nonzero(valid)
    if rows.size * step * step < MIN_PLANE_PIXELS:
        return None
    rows, cols = rows * step, cols * step
    rng = np.random.default_rng(seed)
    pick = rng.choice(rows.size, size=min(RANSAC_POINTS, rows.size), replace=False)
    u, v = (cols[pick] + origin[0]).astype(float), (rows[pick] + origin[1]).astype(float)
    z = depth[rows[pick], cols[pick]].astype(float)
    uvw = np.column_stack([u, v, 1.0 / z])
    triples = rng.integers(0, u.size, size=(RANSAC_ITERATIONS, 3))
    design = np.column_stack([u, v, np.ones_like(u)])
    # Every hypothesis at once: the plane through each triple of points.
    systems = design[triples]  # (iterations, 3, 3)
    solvable = np.abs(np.linalg.det(systems)) >= 1e-9
    if not solvable.any():
        return None
    hypotheses = np.linalg.solve(systems[solvable], uvw[triples[solvable], 2][..., None])[..., 0]
    # Hypotheses are scored on the first points of the (random) pick.
    scored = slice(0, RANSAC_SCORE_POINTS)
    inverse = hypotheses @ design[scored].T  # (hypotheses, points) [1/m]
    inliers = _within_band(z[scored], inverse)
    # The first of the best, as a loop over the hypotheses would keep.
    best = hypotheses[int(np.argmax(np.count_nonzero(inliers, axis=1)))]
    coefficients = best
    for _ in range(2):
        # Weighted least squares on the inliers: an inverse-depth residual
        # dw is a depth residual of about z^2 dw.
        inlier = _within_band(z, design @ coefficients)
        if np.count_nonzero(inlier) < 3:
            break
        weight = z[inlier] ** 2
        coefficients, *_ = np.linalg.lstsq(design[inlier] * weight[:, None],
                                           uvw[inlier, 2] * weight, rcond=None)
    share = float(np.mean(_within_band(z, design @ coefficients)))
    return InverseDepthPlane(float(coefficients[0]), float(coefficients[1]),
                             float(coefficients[2]), share)


def flying_pixels(depth: np.ndarray, step_m: float = FLYING_STEP_M) -> np.ndarray:
    """(H, W) bool: readings that lie between a near edge and the far
    surface behind it, more than ``step_m`` [m] from both the nearest and
    the farthest valid reading of their 3 x 3 neighbourhood (a time-of-flight
    or stereo pixel that saw both). The near edge and the far surface
    themselves are never marked, nor is a steady slope (a pixel has a
    neighbour on its own surface)."""
    return _flying_and_valid(np.asarray(depth, dtype=np.float32), step_m)[0]


def _flying_and_valid(depth: np.ndarray, step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`flying_pixels` of ``depth`` (H, W) float32 [m], and its valid
    readings (:func:`fgm_drake.camera.valid_depth`), both (H, W) bool."""
    valid = valid_depth(depth)
    square = np.ones((3, 3), np.uint8)
    readings = np.where(valid, depth, np.float32(0))
    nearest = cv2.erode(np.where(valid, depth, np.float32(np.inf)), square)
    farthest = cv2.dilate(readings, square)
    flying = valid & (readings - nearest > step_m)
    flying &= farthest - readings > step_m
    return flying, valid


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
    kind = np.uint16 if count < 65535 else np.float32
    grown = cv2.dilate(runs.astype(kind), np.ones((3, 3), np.uint8))
    ring = (runs == 0) & (grown > 0)
    grown = grown.astype(np.int64) if kind is np.float32 else grown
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
    and then nothing is found); ``edge``: the image's border pixels and the
    workspace mask's outline (what touches them is cut by the view);
    ``plane_depth``: the plane's depth [m] at every pixel, (H, W) float32
    (:meth:`InverseDepthPlane.depth`; None with no plane).
    """

    foreground: np.ndarray
    measured: np.ndarray
    jumps: np.ndarray
    plane: InverseDepthPlane | None
    # The image's border pixels and the workspace's outline inside it.
    edge: np.ndarray
    plane_depth: np.ndarray | None = None


def _table_color_threshold(color: np.ndarray, on_plane: np.ndarray,
                           config: PlannerConfig) -> tuple[np.ndarray, float]:
    """The table's colour, the median of ``color`` (H, W, 3) uint8 over the
    ``on_plane`` (H, W) bool pixels, (3,) float32 [0, 255], and the distance
    from it (colour in [0, 1], as in Eq. 2) beyond which a pixel is not the
    table's: the larger of ``config.plane_color_threshold`` and three times
    the on-plane pixels' median distance (a textured or unevenly lit table)."""
    rows, cols = _nonzero(on_plane)
    step = max(1, rows.size // 20000)
    # (Read pixel by pixel: ``color`` may be a view of a larger image.)
    sample = color[rows[::step], cols[::step]].astype(np.float32)
    table = np.median(sample, axis=0)
    spread = float(np.median(np.linalg.norm(sample - table, axis=1))) / 255.0
    return table, max(config.plane_color_threshold, 3.0 * spread)


def plane_foreground(
    depth: np.ndarray,
    config: PlannerConfig,
    workspace: np.ndarray | None = None,
    color: np.ndarray | None = None,
    *,
    origin: tuple[int, int] = (0, 0),
    frame_size: int | None = None,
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
    origin, frame_size : the images are the part of a frame of
        ``frame_size`` pixels from pixel ``origin`` on (even; see
        :func:`fit_support_plane`): the plane is the frame's.
    """
    depth = as_depth(depth, "depth")
    if workspace is not None:
        workspace = as_mask(workspace, "workspace mask")
        require_same_shape({"depth": depth, "workspace mask": workspace})
    flying, readable = _flying_and_valid(np.asarray(depth, dtype=np.float32), FLYING_STEP_M)
    if depth.dtype != np.float32:
        readable = valid_depth(depth)  # the readings of the depth as given
    readable &= ~flying
    if workspace is not None:
        readable &= workspace
    plane = fit_support_plane(depth, readable, config.seed, origin=origin,
                              frame_size=frame_size)
    empty = np.zeros(depth.shape, dtype=bool)
    if plane is None:
        logger.info("no support plane: fewer than %d pixels with depth", MIN_PLANE_PIXELS)
        return PlaneForeground(empty, empty, empty, None, _edge(workspace, depth.shape))
    clean = np.where(readable, depth, np.float32(0))
    plane_depth = plane.depth(depth.shape, origin)
    # above_plane(clean, plane_depth, config) and its half-threshold twin,
    # from one height and one threshold image (``readable`` is where
    # ``clean`` is valid; halving a float32 is exact).
    with np.errstate(invalid="ignore"):
        height = plane_depth - clean
        threshold = np.float32(config.plane_min_height_m) + np.float32(
            config.plane_height_per_m2) * clean * clean
        measured = readable & (height > threshold)
    if color is not None and config.plane_color_threshold > 0:
        with np.errstate(invalid="ignore"):
            threshold *= np.float32(0.5)
            low = readable & (height > threshold)
            on_plane = readable & (np.abs(height) < 0.5 * RANSAC_INLIER_M)
        table, color_threshold = _table_color_threshold(color, on_plane, config)
        # Colour is compared only where it decides.
        rows, cols = _nonzero(low & ~measured)
        difference = color[rows, cols].astype(np.float32) - table
        unlike = np.einsum("ij,ij->i", difference, difference) > (255.0 * color_threshold) ** 2
        rows, cols = rows[unlike], cols[unlike]
        if rows.size:
            # A piece of the colour's pixels joins the object where one of
            # its pixels touches a measured one (8-connected): its piece of
            # the two together then holds a measured pixel. Read on the
            # bounding box of the colour's pixels, one pixel wider.
            top, left = max(int(rows.min()) - 1, 0), max(int(cols.min()) - 1, 0)
            box = (slice(top, int(rows.max()) + 2), slice(left, int(cols.max()) + 2))
            colour = np.zeros(measured[box].shape, dtype=np.uint8)
            colour[rows - top, cols - left] = 1
            count, pieces = cv2.connectedComponents(colour, connectivity=8)
            touching = cv2.dilate(measured[box].view(np.uint8), np.ones((3, 3), np.uint8))
            seeded = np.zeros(count, dtype=bool)
            seeded[pieces[rows - top, cols - left][touching[rows - top, cols - left] > 0]] = True
            take = seeded[pieces[rows - top, cols - left]]
            measured[rows[take], cols[take]] = True
    no_depth = ~readable if workspace is None else ~readable & workspace
    foreground = fill_depth_holes(measured, no_depth)
    logger.debug("support plane: %.0f %% of pixels within %.0f mm; %d above it",
                 100 * plane.inliers, 1000 * RANSAC_INLIER_M, int(np.count_nonzero(measured)))
    return PlaneForeground(foreground, measured, flying & foreground, plane,
                           _edge(workspace, depth.shape), plane_depth)


def _edge(workspace: np.ndarray | None, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) bool: the image's border pixels, and with a workspace mask
    (H, W) bool its pixels next to one outside it."""
    edge = np.zeros(shape, dtype=bool)
    edge[0, :] = edge[-1, :] = edge[:, 0] = edge[:, -1] = True
    if workspace is not None:
        inside = workspace.view(np.uint8)
        edge |= workspace & ~cv2.erode(inside, np.ones((3, 3), np.uint8),
                                       borderType=cv2.BORDER_REPLICATE).astype(bool)
    return edge


# Height levels of split_by_height [m]: from the first up by this factor.
FIRST_SPLIT_LEVEL_M = 0.008
SPLIT_LEVEL_FACTOR = 1.25
# Two peaks stay apart where the saddle between them is at most this share
# of the lower peak's height (a drill's handle between its body and battery
# dips less; two lying cans touch near the table).
SADDLE_SHARE = 0.5
# ... and where the lower peak rises at least this far above the saddle [m]
# (a lying bottle's 16 mm cap above the 8 mm shoulder joins the bottle).
MIN_PROMINENCE_M = 0.01


def height_above(depth: np.ndarray, plane_depth: np.ndarray,
                 measured: np.ndarray) -> np.ndarray:
    """(H, W) float32 depth below the plane's along each ray [m] (a height
    seen from the camera) on the ``measured`` pixels, 0 elsewhere."""
    with np.errstate(invalid="ignore"):
        return np.where(measured, plane_depth - depth, np.float32(0)).astype(np.float32)


# _mean_by_key counts keys in a table up to this size, else sorts them.
_KEY_TABLE_SIZE = 1 << 22


def _mean_by_key(key: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct values of ``key`` (N,) int64 >= 0, ascending, and the
    mean of ``values`` (N,) over each, in float64 (each sum taken in the
    arrays' order, as ``np.unique`` with ``np.bincount`` gives it)."""
    weights = values.astype(np.float64)
    if key.size and int(key.max()) < _KEY_TABLE_SIZE:
        counts = np.bincount(key)
        keys = np.flatnonzero(counts)
        return keys, np.bincount(key, weights=weights)[keys] / counts[keys]
    keys, inverse = np.unique(key, return_inverse=True)
    return keys, np.bincount(inverse, weights=weights) / np.bincount(inverse)


# Two objects that meet across a depth hole are one where the mean heights
# of their pixels just around the hole differ by less than this [m]: a
# drill's black chuck band has the chuck (3.7 cm) on one side and the body
# (about 4 cm) on the other; a shadow strip between a 16 cm box and a
# robot's 3 cm base joins nothing.
HOLE_JOIN_M = 0.015


def join_across_holes(labels: np.ndarray, heights: np.ndarray, holes: np.ndarray) -> np.ndarray:
    """``labels`` (H, W) int32 (0 none) with the labels that meet across a
    run of ``holes`` (H, W) bool at one height (``HOLE_JOIN_M``; heights
    (H, W) float32 [m] above the support) given one number, the lower of
    the two (numbers may then be missing)."""
    final = _hole_join_table(labels, heights, holes)
    return labels if final is None else final[labels]


def _hole_join_table(labels: np.ndarray, heights: np.ndarray,
                     holes: np.ndarray) -> np.ndarray | None:
    """:func:`join_across_holes` as a table: each label's new number,
    (labels.max() + 1,) int32; None where no label changes for want of
    two labels or of holes."""
    n_labels = int(labels.max(initial=0)) + 1
    if n_labels <= 2:
        return None
    count, runs = cv2.connectedComponents(holes.astype(np.uint8), connectivity=8)
    if count <= 1:
        return None
    # The ring pixels lie on labels: the rest is read on the labels'
    # bounding box, one pixel wider (the runs' numbers are the whole image's).
    x, y, w, h = cv2.boundingRect((labels > 0).view(np.uint8))
    box = (slice(max(y - 1, 0), y + h + 1), slice(max(x - 1, 0), x + w + 1))
    runs, inside, heights = runs[box], labels[box], heights[box]
    kind = np.uint16 if count < 65535 else np.float32
    grown = cv2.dilate(runs.astype(kind), np.ones((3, 3), np.uint8)).astype(np.int64)
    ring = (runs == 0) & (grown > 0) & (inside > 0)
    keys, mean = _mean_by_key(grown[ring] * n_labels + inside[ring], heights[ring])
    run_of, label_of = keys // n_labels, keys % n_labels
    root = np.arange(n_labels)

    def find(a: int) -> int:
        while root[a] != a:
            root[a] = root[root[a]]
            a = root[a]
        return a

    # Keys are sorted by run: each run's labels are one slice.
    starts = np.flatnonzero(np.r_[True, run_of[1:] != run_of[:-1]])
    ends = np.r_[starts[1:], run_of.size]
    for start, end in zip(starts, ends, strict=True):
        for i in range(start, end):
            for j in range(i + 1, end):
                if abs(mean[i] - mean[j]) < HOLE_JOIN_M:
                    a, b = find(int(label_of[i])), find(int(label_of[j]))
                    root[max(a, b)] = min(a, b)
    return np.array([find(a) for a in range(n_labels)], dtype=np.int32)


# drop_edge_structure: labels this close [px] are neighbours.
STRUCTURE_GAP_PX = 2


def drop_edge_structure(labels: np.ndarray, edge: np.ndarray,
                        heights: np.ndarray) -> np.ndarray:
    """``labels`` (H, W) int32 without those that touch the edge of the
    view (``edge`` (H, W) bool, :attr:`PlaneForeground.edge`): a robot's
    base, a shelf, an object the frame cuts (a grasp would be planned on
    the part of it in view); nor those within ``STRUCTURE_GAP_PX`` of a
    dropped one whose mean height is no more than ``MIN_PROMINENCE_M``
    above the mean height of the dropped one's pixels near them (the same
    structure, broken into pieces by holes and flying pixels).
    ``heights`` (H, W) float32 [m] above the support; an object standing
    on or beside the structure, rising well above it, stays."""
    dropped = _edge_structure(labels, edge, heights)
    if not dropped.any():
        return labels
    kept = np.arange(dropped.size, dtype=labels.dtype)
    kept[dropped] = 0
    return kept[labels]


def _edge_structure(labels: np.ndarray, edge: np.ndarray, heights: np.ndarray) -> np.ndarray:
    """:func:`drop_edge_structure` as a table: whether each label is
    dropped, (labels.max() + 1,) bool (0, none, never)."""
    n_labels = int(labels.max(initial=0)) + 1
    dropped = np.zeros(n_labels, dtype=bool)
    dropped[np.unique(labels[edge])] = True
    dropped[0] = False
    if not dropped.any():
        return dropped
    # Pairs of labels within STRUCTURE_GAP_PX of each other (a line of
    # flying pixels or holes between two pieces), as seen from each pixel
    # of one: the highest and the lowest other label around it.
    square = np.ones((2 * STRUCTURE_GAP_PX + 1,) * 2, np.uint8)
    x, y, w, h = cv2.boundingRect((labels > 0).view(np.uint8))
    box = (slice(max(y - STRUCTURE_GAP_PX, 0), y + h + STRUCTURE_GAP_PX),
           slice(max(x - STRUCTURE_GAP_PX, 0), x + w + STRUCTURE_GAP_PX))
    inside, inside_heights = labels[box], heights[box]
    # 16-bit labels: OpenCV's morphology takes them, and at half the bytes.
    kind = np.uint16 if n_labels < 65535 else np.float32
    narrow = inside.astype(kind)
    labelled = narrow > 0
    highest = cv2.dilate(narrow, square)
    lowest = cv2.erode(np.where(labelled, narrow, kind(n_labels)), square)
    sides, others, side_heights = [], [], []
    for around in (highest, lowest):
        # Around a labelled pixel the highest label is its own or higher,
        # the lowest its own or lower (and neither none): another label
        # is near where they differ from its own.
        meet = labelled & (around != narrow)
        sides.append(inside[meet])
        others.append(around[meet].astype(np.int64))
        side_heights.append(inside_heights[meet])
    side = np.concatenate(sides).astype(np.int64)
    if side.size == 0:
        return dropped
    # The mean height of label `side`'s pixels near label `other`.
    keys, boundary = _mean_by_key(side * n_labels + np.concatenate(others),
                                  np.concatenate(side_heights))
    key_side, key_other = keys // n_labels, keys % n_labels
    # A label's mean height: its highest pixel may be a flying one.
    # (Labels lie within the box: the sums over its labelled pixels, in the
    # image's order, are the image's.)
    which = inside[labelled]
    mean = np.bincount(which, weights=inside_heights[labelled].astype(np.float64),
                       minlength=n_labels) / np.maximum(np.bincount(which, minlength=n_labels),
                                                        1)
    while True:
        spread = dropped[key_side] & ~dropped[key_other] & (
            mean[key_other] <= boundary + MIN_PROMINENCE_M)
        if not spread.any():
            break
        dropped[key_other[spread]] = True
    return dropped


def _roots(parent: np.ndarray) -> np.ndarray:
    """For each seed (index of ``parent``, (N,) int, ``parent[s] == s`` for
    a seed that joined none), the seed it joined, directly or through
    others, (N,) int."""
    root = parent
    while True:
        up = root[root]
        if np.array_equal(up, root):
            return root
        root = up


# A seed is kept apart from another in its region only with at least this
# share of the image's pixels (460 px of a 1280 x 720 frame, 154 of a
# 640 x 480 one): a few flying pixels left on a can's rim or a bottle's cap
# stand high but are no object.
SPLIT_AREA_SHARE = 1 / 2000

# split_by_height works on an image at most this wide [px] (a 1280 x 720
# frame at half size: its seeds need not be exact to the pixel).
SPLIT_WIDTH_PX = 640


def _block_minimum(image: np.ndarray, step: int) -> np.ndarray:
    """(ceil(H / step), ceil(W / step)) float32: the lowest value of each
    ``step`` x ``step`` block of ``image`` (H, W) float32 (blocks cut by
    the image's edge: of their pixels inside it)."""
    height, width = image.shape
    padded = cv2.copyMakeBorder(image, 0, -height % step, 0, -width % step,
                                cv2.BORDER_CONSTANT, value=float(np.inf))
    lowest = padded[::step, ::step].copy()
    for row in range(step):
        for col in range(step):
            np.minimum(lowest, padded[row::step, col::step], out=lowest)
    return lowest


def split_by_height(heights: np.ndarray, min_area_px: int,
                    split_area_px: int | None = None, *,
                    frame_width_px: int | None = None) -> np.ndarray:
    """Seeds of the objects in a height image, (H, W) int32 (0 none).

    The pixels above each of a series of heights (``FIRST_SPLIT_LEVEL_M``
    up by ``SPLIT_LEVEL_FACTOR``) are taken from the top down, as a
    component tree: a region of at least ``min_area_px`` [px] with no seed
    becomes one, a region holding one seed becomes that seed, and a region
    holding several keeps apart those whose peak is at least ``1 /
    SADDLE_SHARE`` times its level and ``MIN_PROMINENCE_M`` above it (a
    deep saddle: two objects that touch near the table) and that has grown
    to ``split_area_px``; one with a lower peak or fewer pixels joins the
    highest of them (one object's two bumps; a few flying pixels left on a
    can's rim). A seed's peak is the highest height of its region when it
    appeared. Pixels below the first level, and those of regions holding
    several seeds, are left 0 for the caller to share out.

    Parameters
    ----------
    heights : (H, W) float32 height above the support [m] (0 where none).
    min_area_px : fewest pixels of a new seed [px], at full size (a
        component's only seed needs no more).
    split_area_px : fewest pixels [px], at full size, of a seed kept apart
        from another; default ``min_area_px`` or ``SPLIT_AREA_SHARE`` of
        the image's pixels, the larger.
    frame_width_px : the width [px] of the frame ``heights`` is part of
        (default its own): the seeds are found at the frame's scale.
    """
    out = np.zeros(heights.shape, dtype=np.int32)
    raised = heights > FIRST_SPLIT_LEVEL_M
    if not raised.any():
        return out
    x, y, w, h = cv2.boundingRect(raised.view(np.uint8))
    crop = heights[y:y + h, x:x + w]
    step = max(1, -(-(frame_width_px or heights.shape[1]) // SPLIT_WIDTH_PX))
    # Each block's lowest height: a gap between two objects stays open.
    small = _block_minimum(crop, step) if step > 1 else np.ascontiguousarray(crop)
    # A 3 x 3 median: a peak is the top of an object, not its noisiest pixel.
    small = cv2.medianBlur(small, 3)
    min_area = max(1, min_area_px // (step * step))
    if split_area_px is None:
        split_area_px = max(min_area_px, int(SPLIT_AREA_SHARE * heights.size))
    split_area = max(min_area, split_area_px // (step * step))
    top = float(small.max(initial=0.0))
    levels = []
    level = FIRST_SPLIT_LEVEL_M
    while level < top:
        levels.append(level)
        level *= SPLIT_LEVEL_FACTOR
    seeds = np.zeros(small.shape, dtype=np.int32)
    # Per seed: its peak [m], one of its pixels (row, column of ``small``),
    # what it joined (seed 0 is none).
    peaks, pixel_rows, pixel_cols, parent = [0.0], [0], [0], [0]
    for level in reversed(levels):
        above = (small > level).view(np.uint8)
        # The pixels above a high level are few: each level is labelled on
        # their bounding box.
        bx, by, bw, bh = cv2.boundingRect(above)
        if bw == 0:
            continue
        box = (slice(by, by + bh), slice(bx, bx + bw))
        # 8-connected regions are at most one a 2 x 2 block: 16-bit labels
        # number them when the box has fewer blocks, and OpenCV's histogram
        # then counts their areas (exactly: float32 counts to 2^24).
        narrow = -(-bw // 2) * -(-bh // 2) < 65535
        count, regions = cv2.connectedComponents(
            above[box], connectivity=8, ltype=cv2.CV_16U if narrow else cv2.CV_32S)
        if count <= 1:
            continue
        areas = (cv2.calcHist([regions], [0], None, [count], [0, count]).ravel().astype(
            np.int64) if narrow else np.bincount(regions.ravel(), minlength=count))
        parents = np.asarray(parent)
        alive = np.flatnonzero(parents == np.arange(parents.size))[1:]
        # A seed lies within one region of every lower level.
        region_of = regions[np.asarray(pixel_rows)[alive] - by,
                            np.asarray(pixel_cols)[alive] - bx]
        held_count = np.bincount(region_of, minlength=count)
        owner = np.zeros(count, dtype=np.int32)
        alone = held_count[region_of] == 1
        owner[region_of[alone]] = alive[alone]
        shared = np.flatnonzero(held_count > 1)
        if shared.size:
            # Each seed's pixels so far, those of the seeds it took in
            # included (theirs keep their own number until regrown).
            # (Every seed pixel so far lies above this level: in its box.)
            own = np.bincount(seeds[box].ravel(), minlength=parents.size)
            area = np.bincount(_roots(parents), weights=own, minlength=parents.size)
        for region in shared:
            held = sorted(alive[region_of == region].tolist(), key=lambda s: -peaks[s])
            kept = [s for s in held if peaks[s] * SADDLE_SHARE >= level
                    and peaks[s] - level >= MIN_PROMINENCE_M
                    and area[s] >= split_area] or held[:1]
            for seed in held:
                if seed not in kept:
                    parent[seed] = kept[0]
            if len(kept) == 1:
                owner[region] = kept[0]
        fresh = areas >= min_area
        fresh[0] = False
        fresh[region_of] = False
        new = np.flatnonzero(fresh)
        first_new = len(peaks)
        owner[new] = np.arange(first_new, first_new + new.size)
        grow = owner[regions]
        np.copyto(seeds[box], grow, where=grow > 0)
        if new.size:
            # The new seeds' pixels, in row-major order, grouped by seed.
            at = np.flatnonzero(grow >= first_new)
            which = grow.ravel()[at]
            order = np.argsort(which, kind="stable")
            at, which = at[order], which[order]
            starts = np.flatnonzero(np.r_[True, which[1:] != which[:-1]])
            # Each one's peak (a region may have stood above higher levels
            # too small to seed) and its first pixel.
            region_peaks = np.maximum.reduceat(small[box].ravel()[at], starts)
            first_rows, first_cols = np.divmod(at[starts], bw)
            peaks.extend(region_peaks.astype(float).tolist())
            pixel_rows.extend((first_rows + by).tolist())
            pixel_cols.extend((first_cols + bx).tolist())
            parent.extend(range(first_new, first_new + new.size))
    # Seeds that joined another take its number.
    seeds = _roots(np.asarray(parent)).astype(np.int32)[seeds]
    big = cv2.resize(seeds, (small.shape[1] * step, small.shape[0] * step),
                     interpolation=cv2.INTER_NEAREST)[:h, :w]
    out[y:y + h, x:x + w] = np.where(crop > FIRST_SPLIT_LEVEL_M, big, 0)
    return out
