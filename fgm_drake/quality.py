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

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from fgm_drake import kernels
from fgm_drake.camera import CameraIntrinsics
from fgm_drake.geometry import SupportPlane
from fgm_drake.rectangle import GraspRectangle, RectangleBatch

# Contacts are searched at this spacing along the closing line [px].
_STEP_PX = 1.0
# A normal this short (smoothed-mask gradient per pixel) is no normal.
_MIN_GRADIENT = 1e-3
# Sub-pixel bits of the polygon corners given to OpenCV.
_SHIFT_BITS = 4
# count_points_in_quads sorts by y too only when the x-ranges hold more
# points than this in all.
FEW_CANDIDATES = 1024


@dataclass(frozen=True)
class MaskWindow:
    """The object mask cropped to the part that matters, with its normals.

    ``origin_px`` (u, v) [px] is the top-left of the crop in the image. Pixels
    outside the crop are background. ``smooth`` (h, w) float32 is the
    Gaussian-smoothed mask; its gradient (as ``np.gradient`` takes it) is
    evaluated only at the pixels asked for.
    """

    mask: np.ndarray
    smooth: np.ndarray
    origin_px: tuple[int, int]
    # The mask with a background border one pixel wide, flattened, so a
    # lookup clamps indices instead of testing them.
    _padded: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        padded = np.zeros((self.mask.shape[0] + 2, self.mask.shape[1] + 2), bool)
        padded[1:-1, 1:-1] = self.mask
        object.__setattr__(self, "_padded", padded.ravel())

    @classmethod
    def from_crop(cls, crop: np.ndarray, origin_px: tuple[int, int], smoothing_px: float):
        """Wraps a crop (h, w) bool of the mask whose top-left pixel is
        ``origin_px``, with outward normals (-gradient of the smoothed mask).
        The crop must hold every object pixel plus ``3 * smoothing_px``."""
        smooth = cv2.GaussianBlur(
            crop.astype(np.float32), (0, 0), sigmaX=smoothing_px, borderType=cv2.BORDER_CONSTANT
        )
        return cls(crop, smooth, origin_px)

    @property
    def padded_mask(self) -> np.ndarray:
        """The mask with a background border one pixel wide, flattened
        ((h + 2) (w + 2),), as :meth:`padded_index` indexes it."""
        return self._padded

    def padded_index(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Indices into :attr:`padded_mask` of the pixels nearest columns ``u``
        and rows ``v`` (same shapes) [px]; every pixel off the crop maps onto
        its background border."""
        height, width = self.mask.shape
        # Column and row in the padded mask; as unsigned integers every
        # index off the crop, before it too, clamps onto the border.
        col = np.rint(u).astype(np.int64)
        col -= self.origin_px[0] - 1
        row = np.rint(v).astype(np.int64)
        row -= self.origin_px[1] - 1
        col = np.minimum(col.view(np.uint64), width + 1)
        row = np.minimum(row.view(np.uint64), height + 1)
        row *= width + 2
        row += col
        return row

    def normals_at(self, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Outward image normals (N, 2), unit length, at the pixels of
        :meth:`padded_index` ``index`` (N,), and whether each is defined (on
        the crop, and the gradient there is not ~0)."""
        height, width = self.mask.shape
        row, col = np.divmod(index.view(np.int64), width + 2)
        row -= 1
        col -= 1
        # Off the crop (the border) as unsigned is beyond its far side.
        inside = (row.view(np.uint64) < height) & (col.view(np.uint64) < width)
        if not inside.all():
            row, col = np.where(inside, row, 0), np.where(inside, col, 0)
        return self._normals(row, col, inside)

    def _normals(self, row: np.ndarray, col: np.ndarray, inside: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Normals and whether each is defined at crop pixels ``row``,
        ``col`` (N,) (0 where not ``inside``)."""
        height, width = self.smooth.shape
        flat = self.smooth.ravel()
        # np.gradient: central differences inside, one-sided at the edges.
        left, right = np.maximum(col - 1, 0), np.minimum(col + 1, width - 1)
        up, down = np.maximum(row - 1, 0), np.minimum(row + 1, height - 1)
        base = row * width
        n = np.empty((row.shape[0], 2), np.float32)
        n[:, 0] = flat[base + left] - flat[base + right]
        n[:, 0] /= (right - left).astype(np.float32)
        n[:, 1] = flat[up * width + col] - flat[down * width + col]
        n[:, 1] /= (down - up).astype(np.float32)
        length = np.sqrt((n * n).sum(axis=1))
        defined = inside & (length > _MIN_GRADIENT)
        return n / np.where(defined, length, 1.0)[:, None], defined


def _row_norms(x: np.ndarray) -> np.ndarray:
    """Euclidean norms (N,) of the rows of ``x`` (N, d), as np.linalg.norm(axis=1)."""
    return np.sqrt((x * x).sum(axis=1))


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


def _pair_coordinates(
    rect: GraspRectangle, n_pairs: int, rng: np.random.Generator
) -> np.ndarray:
    """Rectangle coordinates (2, 2, N) [px] of N pairs: ``[[s1, t1], [s3, t3]]``,
    ``(s1, t1)`` uniform in S1 and ``(s3, t3)`` in S3 (the nominal pair when
    N = 1)."""
    if n_pairs == 1:
        s = rect.width_px / 3.0
        return np.array([[[-s], [0.0]], [[s], [0.0]]])
    third = rect.width_px / 3.0
    half_w, half_h = rect.width_px / 2.0, rect.height_px / 2.0
    s1 = rng.uniform(-half_w, -half_w + third, n_pairs)
    s3 = rng.uniform(half_w - third, half_w, n_pairs)
    t1 = rng.uniform(-half_h, half_h, n_pairs)
    t3 = rng.uniform(-half_h, half_h, n_pairs)
    return np.array([[s1, t1], [s3, t3]])


@functools.lru_cache(maxsize=512)
def _seeded_draws(seed: tuple[int, ...], n_pairs: int) -> np.ndarray:
    """The 4 N standard uniforms (4, N) a fresh ``np.random.default_rng(seed)``
    gives first, read-only and kept: a plan's pairs are drawn from generators
    seeded ``(config.seed, K, component)``, the same numbers for every plan."""
    draws = np.random.default_rng(list(seed)).random(4 * n_pairs).reshape(4, n_pairs)
    draws.flags.writeable = False
    return draws


def _batch_draws(n_pairs: int, rngs: Sequence[np.random.Generator | tuple[int, ...]]
                 ) -> np.ndarray:
    """The standard uniforms (R, 4, N), read-only, of R rectangles' N pairs,
    rectangle ``r``'s from ``rngs[r]``: a generator, or the seed of a fresh
    one (whose draws are kept, :func:`_seeded_draws`, and so are the
    stacks of seeds alone)."""
    if all(isinstance(rng, tuple) for rng in rngs):
        return _stacked_seeded_draws(tuple(rngs), n_pairs)
    draws = np.stack([_seeded_draws(rng, n_pairs) if isinstance(rng, tuple)
                      else rng.random(4 * n_pairs).reshape(4, n_pairs) for rng in rngs])
    # Read-only as the kept ones: one signature of the compiled pair scores.
    draws.flags.writeable = False
    return draws


@functools.lru_cache(maxsize=256)
def _stacked_seeded_draws(seeds: tuple[tuple[int, ...], ...], n_pairs: int) -> np.ndarray:
    """:func:`_seeded_draws` of each seed, stacked (R, 4, N), read-only and
    kept: a plan's rectangles of one K have the same seeds every plan."""
    draws = np.stack([_seeded_draws(seed, n_pairs) for seed in seeds])
    draws.flags.writeable = False
    return draws


def _batch_pair_coordinates(rects: RectangleBatch, n_pairs: int,
                            rngs: Sequence[np.random.Generator | tuple[int, ...]]
                            ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_pair_coordinates` of R rectangles at once: ``s`` and ``t``
    (R, 2, N) [px], row 0 in S1 and row 1 in S3. Rectangle ``r`` draws from
    ``rngs[r]``, a generator or the seed of a fresh one (whose draws are
    kept, :func:`_seeded_draws`). ``Generator.uniform(low, high)`` is
    ``low + (high - low) * random()``, so the numbers are the same to the
    last bit as one rectangle's."""
    widths, heights = rects.widths_px, rects.heights_px
    if n_pairs == 1:
        s = np.empty((len(rects), 2, 1))
        s[:, 1, 0] = widths / 3.0
        s[:, 0, 0] = -s[:, 1, 0]
        return s, np.zeros_like(s)
    draws = _batch_draws(n_pairs, rngs)
    third = widths / 3.0
    half_w, half_h = widths / 2.0, heights / 2.0
    # Rows s1, s3, t1, t3, in the order _pair_coordinates draws them.
    low = np.empty((len(rects), 4, 1))
    high = np.empty_like(low)
    low[:, 0, 0] = -half_w
    high[:, 0, 0] = low[:, 0, 0] + third
    low[:, 1, 0] = half_w - third
    high[:, 1, 0] = half_w
    low[:, 2:, 0] = (-half_h)[:, None]
    high[:, 2:, 0] = half_h[:, None]
    local = (high - low) * draws
    local += low
    return local[:, :2], local[:, 2:]


def sample_contact_pairs(
    rect: GraspRectangle, n_pairs: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """N pairs ``p1`` uniform in S1 and ``p2`` uniform in S3, each (N, 2) [px].

    With N = 1 the one pair is the nominal one, the middles of S1 and S3 on
    the rectangle's centre line: S(R) without pose error.
    """
    (s1, t1), (s3, t3) = _pair_coordinates(rect, n_pairs, rng)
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
    contacts and normals are mapped into 3-D. One rectangle of
    :func:`batch_quality`.
    """
    p1, p2 = sample_contact_pairs(rect, n_pairs, rng)
    scores, contacts, missed = batch_pair_scores(
        RectangleBatch.of([rect]), p1[None], p2[None], window, plane,
        np.array([grasp_height_m], dtype=float), intrinsics, contact_model)
    return QualityResult(float(scores[0].mean()), scores[0], contacts[0], missed[0])


def batch_quality(
    rects: list[GraspRectangle] | RectangleBatch,
    window: MaskWindow,
    plane: SupportPlane,
    grasp_heights_m: np.ndarray,
    intrinsics: CameraIntrinsics,
    n_pairs: int,
    rngs: Sequence[np.random.Generator | tuple[int, ...]],
    contact_model: str = "line",
) -> np.ndarray:
    """S(R) (R,) of R rectangles at once, rectangle ``r`` at height
    ``grasp_heights_m[r]`` [m] with its pairs drawn from ``rngs[r]`` (a
    generator, or the seed of a fresh one): the same numbers as
    :func:`grasp_quality` on each one."""
    batch = rects if isinstance(rects, RectangleBatch) else RectangleBatch.of(rects)
    compiled = kernels.compiled()
    if compiled is not None and n_pairs > 1:
        # The pairs drawn and scored in one compiled loop, averaged in another.
        scores, _, _ = compiled.pair_scores_from_draws(
            batch.centers_px, batch.cos, batch.sin, batch.widths_px, batch.heights_px,
            _batch_draws(n_pairs, rngs), contact_model == "line", window.padded_mask,
            window.smooth, window.origin_px[0], window.origin_px[1], plane.normal_C,
            float(plane.offset_m), np.ascontiguousarray(grasp_heights_m, dtype=float),
            float(intrinsics.fx), float(intrinsics.fy), float(intrinsics.cx),
            float(intrinsics.cy))
        return compiled.row_means(scores)
    s, t = _batch_pair_coordinates(batch, n_pairs, rngs)
    pairs = batch.to_image(s, t)  # (R, 2, N, 2)
    scores, _, _ = batch_pair_scores(batch, pairs[:, 0], pairs[:, 1], window, plane,
                                     np.asarray(grasp_heights_m, dtype=float), intrinsics,
                                     contact_model, with_contacts=False)
    return scores.mean(axis=1)


def batch_pair_scores(
    rects: RectangleBatch,
    p1: np.ndarray,
    p2: np.ndarray,
    window: MaskWindow,
    plane: SupportPlane,
    grasp_heights_m: np.ndarray,
    intrinsics: CameraIntrinsics,
    contact_model: str = "line",
    with_contacts: bool = True,
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Eq. 23 for R rectangles and their N pairs ``p1``, ``p2`` (R, N, 2) [px].

    Returns the scores (R, N), the contacts (R, N, 2, 2) [px] (NaN where the
    pair missed; None unless ``with_contacts``) and which pairs missed (R, N).
    Each rectangle walks its lines with its own number of steps (its longest
    line in pixels), padded to the longest of all, so every rectangle gets
    the samples it would get alone.
    """
    n_rects, n_pairs = p1.shape[:2]
    compiled = kernels.compiled()
    if compiled is not None:
        scores, contacts, hit = compiled.pair_scores(
            rects.centers_px, rects.cos, rects.sin, rects.widths_px,
            np.ascontiguousarray(p1, dtype=float), np.ascontiguousarray(p2, dtype=float),
            contact_model == "line", window.padded_mask, window.smooth, window.origin_px[0],
            window.origin_px[1], plane.normal_C, float(plane.offset_m),
            np.ascontiguousarray(grasp_heights_m, dtype=float), float(intrinsics.fx),
            float(intrinsics.fy), float(intrinsics.cx), float(intrinsics.cy))
        return _scored(scores, contacts, hit, with_contacts)
    if contact_model == "line":
        s_p1 = rects.along(p1)
        s_p2 = rects.along(p2)
        span = s_p2 - s_p1  # > 0: S3 lies a third of the width beyond S1
        half_w = (rects.widths_px / 2.0)[:, None]
        direction = p2 - p1
        start = p1 - direction * ((s_p1 + half_w) / span)[..., None]
        end = p2 + direction * ((half_w - s_p2) / span)[..., None]
    else:
        start, end = p1, p2
    delta = end - start
    squared = delta * delta
    length = np.sqrt(squared[..., 0] + squared[..., 1])
    n_steps = np.ceil(length.max(axis=1) / _STEP_PX).astype(np.int64)
    n_steps += 1
    np.maximum(n_steps, 2, out=n_steps)
    flat = n_rects * n_pairs
    contacts, ends_index, hit = _walk_contacts(start, delta, n_steps, window)
    normals, defined = window.normals_at(ends_index)
    defined &= np.concatenate([hit, hit])
    # 3-D contacts, and normals as the difference of mapped points one pixel
    # apart, all in the grasp plane; one intersection for all four kinds.
    mapped = plane.intersect(np.concatenate([contacts, contacts + normals]),
                             np.tile(np.repeat(grasp_heights_m, n_pairs), 4),
                             intrinsics).reshape(4, flat, 3)
    c1_3d, c2_3d = mapped[0], mapped[1]
    n1_3d, n2_3d = mapped[2] - c1_3d, mapped[3] - c2_3d
    closing = c2_3d - c1_3d
    closing_length = _row_norms(closing)
    single = closing_length <= 1e-9
    if single.any():
        # A pair touching the object at a single point closes along its sampled line.
        heights = np.repeat(grasp_heights_m, n_pairs)[single]
        lines = plane.intersect(np.concatenate([end.reshape(flat, 2)[single],
                                                start.reshape(flat, 2)[single]]),
                                np.concatenate([heights, heights]), intrinsics)
        closing[single] = lines[:heights.shape[0]] - lines[heights.shape[0]:]
        closing_length = _row_norms(closing)
    closing /= closing_length[:, None]
    cos1 = np.abs(np.sum(closing * n1_3d, axis=1)) / np.maximum(_row_norms(n1_3d), 1e-12)
    cos2 = np.abs(np.sum(closing * n2_3d, axis=1)) / np.maximum(_row_norms(n2_3d), 1e-12)
    cos1 *= cos2
    scores = np.where(defined[:flat] & defined[flat:], cos1, 0.0).reshape(n_rects, n_pairs)
    return _scored(scores, contacts, hit, with_contacts)


def _scored(scores: np.ndarray, contacts: np.ndarray, hit: np.ndarray, with_contacts: bool
            ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """:func:`batch_pair_scores`' answer from the scores (R, N), the first
    and last contacts (2 R N, 2) [px] and whether each line hit (R N,)."""
    n_rects, n_pairs = scores.shape
    flat = n_rects * n_pairs
    missed = ~hit.reshape(n_rects, n_pairs)
    if not with_contacts:
        return scores, None, missed
    contacts = np.stack([contacts[:flat], contacts[flat:]], axis=1)
    contacts[~hit] = np.nan
    return scores, contacts.reshape(n_rects, n_pairs, 2, 2), missed


def _walk_contacts(start: np.ndarray, delta: np.ndarray, n_steps: np.ndarray,
                   window: MaskWindow) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The contact search of :func:`batch_pair_scores` in numpy (the twin of
    ``_compiled.walk_contacts``): the lines ``start + fraction * delta``
    (R, N, 2) [px], rectangle ``r`` sampled at ``n_steps[r]`` fractions
    ``j / (n - 1)`` (the last exactly 1), all samples at once. Returns the
    first and last sample on the object of every line (2 R N, 2) [px]
    (rows :R N the first), their :meth:`MaskWindow.padded_index` (2 R N,)
    and whether each line met the object (R N,)."""
    n_rects, n_pairs = start.shape[:2]
    longest = int(n_steps.max())
    # np.linspace(0, 1, n) per rectangle: j * (1 / (n - 1)), the last exactly 1.
    step_index = np.arange(longest, dtype=float)
    fraction = step_index * (1.0 / (n_steps - 1.0))[:, None]
    fraction.reshape(-1)[np.arange(0, n_rects * longest, longest) + (n_steps - 1)] = 1.0
    flat = n_rects * n_pairs
    # Sample pixels (R N, steps) along every line: start + fraction * delta.
    fraction = fraction[:, None, :]
    u = fraction * delta[..., 0, None]
    u += start[..., 0, None]
    u = u.reshape(flat, longest)
    v = fraction * delta[..., 1, None]
    v += start[..., 1, None]
    v = v.reshape(flat, longest)
    index = window.padded_index(u, v)
    on_object = window.padded_mask[index]
    if longest > n_steps.min():
        on_object.reshape(n_rects, n_pairs, longest)[...] &= (
            np.arange(longest) < n_steps[:, None])[:, None, :]
    hit = on_object.any(axis=1)
    first = np.argmax(on_object, axis=1)
    last = longest - 1 - np.argmax(on_object[:, ::-1], axis=1)
    # Contacts c1 (rows :flat) and c2 (rows flat:) [px], and their pixels,
    # through flat indices (numpy's fast one-index path).
    row_start = np.arange(0, flat * longest, longest)
    ends = np.concatenate([row_start + first, row_start + last])
    contacts = np.empty((2 * flat, 2))
    contacts[:, 0] = u.reshape(-1)[ends]
    contacts[:, 1] = v.reshape(-1)[ends]
    return contacts, index.reshape(-1)[ends], hit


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


def finger_strips_area(rects: RectangleBatch, finger_thickness_px: np.ndarray) -> np.ndarray:
    """The two finger strips' total area (R,) [px^2] of every rectangle, with
    thicknesses (R,) [px] (at least 1 px, as the strips are drawn)."""
    return 2.0 * np.maximum(finger_thickness_px, 1.0) * rects.heights_px


def batch_finger_strips(rects: RectangleBatch, finger_thickness_px: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """The corners (R, 2, 4, 2) [px] of every rectangle's two finger strips,
    as :func:`finger_strips_px` gives them, with thicknesses (R,) [px], and
    the two strips' total area (R,) [px^2]."""
    half_w, half_h = rects.widths_px / 2.0, rects.heights_px / 2.0
    thickness = np.maximum(finger_thickness_px, 1.0)
    outer = half_w + thickness
    s = np.empty((len(rects), 2, 4))
    s[:, 0, 0] = s[:, 0, 3] = half_w
    s[:, 0, 1] = s[:, 0, 2] = outer
    s[:, 1] = -s[:, 0]
    t = np.empty_like(s)
    t[..., :2] = -half_h[:, None, None]
    t[..., 2:] = half_h[:, None, None]
    return rects.to_image(s, t), finger_strips_area(rects, finger_thickness_px)


def count_points_above_in_quads(points: np.ndarray, corners: np.ndarray,
                                heights: np.ndarray, floor: np.ndarray,
                                xs: np.ndarray | None = None,
                                by_y: tuple[np.ndarray, np.ndarray]
                                | Callable[[], tuple[np.ndarray, np.ndarray]] | None = None,
                                grid: tuple | None = None) -> np.ndarray:
    """:func:`count_points_in_quads` counting point ``m`` for quadrilateral
    ``q`` only where ``heights[m] > floor[q]`` (heights (M,), floor (Q,),
    the same unit) -> (Q,).

    On the numba path one compiled loop (``_compiled.count_above_in_quads``)
    over the cells of each quadrilateral's box in the points' grid
    (``grid``, ``_compiled.grid_points``' of these points and heights, for
    a caller that keeps it, or made here), so the points need no order and
    ``xs`` and ``by_y`` (numpy's sorted axes) are not used."""
    compiled = kernels.compiled()
    if compiled is None:
        def above(quad: np.ndarray, point: np.ndarray) -> np.ndarray:
            return heights[point] > floor[quad]

        return count_points_in_quads(points, corners, above, xs, by_y)
    if grid is None:
        grid = compiled.grid_points(np.ascontiguousarray(points, dtype=float),
                                    np.ascontiguousarray(heights, dtype=float))
    starts, grid_xy, grid_heights, *axes = grid
    return compiled.count_above_in_quads(grid_xy, grid_heights, np.ascontiguousarray(corners),
                                         np.ascontiguousarray(floor, dtype=float), starts,
                                         *axes)


def count_points_in_quads(points: np.ndarray, corners: np.ndarray,
                          eligible: Callable[[np.ndarray, np.ndarray], np.ndarray],
                          xs: np.ndarray | None = None,
                          by_y: tuple[np.ndarray, np.ndarray]
                          | Callable[[], tuple[np.ndarray, np.ndarray]] | None = None
                          ) -> np.ndarray:
    """How many of ``points`` (M, 2), sorted by x, lie in each convex
    quadrilateral ``corners`` (Q, 4, 2), counting point ``m`` for
    quadrilateral ``q`` only where ``eligible(q, m)`` (integer arrays in,
    bool array out) -> (Q,). ``xs`` (M,) may give the points' x, contiguous;
    ``by_y`` the order (M,) that sorts the points by y and their y so sorted
    (or a function giving them, called only when the x-ranges hold more
    than ``FEW_CANDIDATES`` points in all).

    Each quadrilateral's x-range is a slice of the sorted points (two binary
    searches for all), or with ``by_y`` its y-range, whichever holds fewer
    points; the box (both ranges) and ``eligible`` then keep the exact edge
    test (that of :func:`points_in_convex_polygon`) to the few points near
    it, so the counts do not depend on the range scanned.
    """
    xs = np.ascontiguousarray(points[:, 0]) if xs is None else xs
    low, high = corners.min(axis=1), corners.max(axis=1)
    first = np.searchsorted(xs, low[:, 0], side="left")
    counts = np.searchsorted(xs, high[:, 0], side="right")
    counts -= first
    use_y = None
    if callable(by_y):
        by_y = by_y() if counts.sum() > FEW_CANDIDATES else None
    if by_y is not None:
        y_order, y_sorted = by_y
        first_y = np.searchsorted(y_sorted, low[:, 1], side="left")
        counts_y = np.searchsorted(y_sorted, high[:, 1], side="right")
        counts_y -= first_y
        use_y = counts_y < counts
        if use_y.any():
            first = np.where(use_y, first_y, first)
            counts = np.where(use_y, counts_y, counts)
        else:
            use_y = None
    quad = np.repeat(np.arange(corners.shape[0]), counts)
    # Positions first[q], first[q] + 1, ... of every quadrilateral q, in the
    # order of its range's axis; as indices of the points.
    skip = np.cumsum(counts)
    skip -= counts
    skip -= first
    index = np.arange(quad.shape[0])
    index -= np.repeat(skip, counts)
    if use_y is not None:
        index = np.where(use_y[quad], y_order[index], index)
    ys = points[:, 1]
    y = ys[index]
    keep = y >= low[:, 1][quad]
    keep &= y <= high[:, 1][quad]
    if use_y is not None:
        # Candidates from the y-range keep the x-range too: the box either
        # way (a flat strip's line beyond its ends is not in it).
        x = xs[index]
        keep &= x >= low[:, 0][quad]
        keep &= x <= high[:, 0][quad]
    keep &= eligible(quad, index)
    quad, index = quad[keep], index[keep]
    # The edge test, corner by corner: (4, P) arrays, the points' x and y
    # gathered once.
    x, y = xs[index], ys[index]
    corner_x = np.ascontiguousarray(corners[:, :, 0].T)  # (4, Q)
    corner_y = np.ascontiguousarray(corners[:, :, 1].T)
    edge_x = np.roll(corner_x, -1, axis=0) - corner_x
    edge_y = np.roll(corner_y, -1, axis=0) - corner_y
    cross = np.take(edge_x, quad, axis=1) * (y - np.take(corner_y, quad, axis=1))
    cross -= np.take(edge_y, quad, axis=1) * (x - np.take(corner_x, quad, axis=1))
    inside = (cross >= 0).all(axis=0) | (cross <= 0).all(axis=0)
    return np.bincount(quad[inside], minlength=corners.shape[0])
