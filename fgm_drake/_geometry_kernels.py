"""The compiled loops of the planner's geometry (``fgm_drake.kernels``, the
contract in ``fgm_drake/_compiled.py``): the scene's set-up (its pixels,
points, support plane and heights, ``fgm_drake/scene.py`` and
``fgm_drake/geometry.py``), the rectangles' heights, widths, finger strips,
finger counts and openings (``scene.py``), S(R) with the walk along its
closing lines (``fgm_drake/quality.py``), the pose, and the round
components' minor axes (``fgm_drake/rectangle.py``). They call one another,
so they live in one file: numba's cache notices a change to the file of
the function it compiled, not to another file whose functions it calls.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _padded_index(u: float, v: float, origin_u: int, origin_v: int, height: int,
                  width: int) -> int:
    """``MaskWindow.padded_index`` of one pixel: the index into the padded
    mask ((height + 2) (width + 2),) of the pixel nearest (u, v) [px],
    clamped onto the border (the far one, as numpy's unsigned view does)
    when off the crop."""
    if not (u == u and v == v):  # NaN: numpy's cast gives INT64_MIN, off the crop
        return (height + 1) * (width + 2) + width + 1
    col = np.int64(np.rint(u)) - (origin_u - 1)
    row = np.int64(np.rint(v)) - (origin_v - 1)
    if col < 0 or col > width + 1:
        col = width + 1
    if row < 0 or row > height + 1:
        row = height + 1
    return row * (width + 2) + col


@numba.njit(cache=True, nogil=True)
def walk_contacts(start: np.ndarray, delta: np.ndarray, n_steps: np.ndarray, n_pairs: int,
                  padded: np.ndarray, origin_u: int, origin_v: int, height: int,
                  width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The contact search of ``quality.batch_pair_scores``: each line
    ``start + fraction * delta`` (F = R N lines, (F, 2) [px]; line ``f``
    belongs to rectangle ``f // n_pairs`` and is sampled at that
    rectangle's ``n_steps`` (R,) fractions ``j / (n - 1)``, the last
    exactly 1) is searched from each end for its first and last object
    pixel of the padded mask ``padded`` ((height + 2) (width + 2),) bool,
    whose crop starts at pixel (origin_u, origin_v).

    Returns the contacts (2F, 2) [px] (rows :F the first, F: the last
    sample on the object), their padded-mask indices (2F,) and whether
    each line met the object (F,). A line that missed gets numpy's
    ``argmax`` answers: its sample 0 and its sample ``max(n_steps) - 1``.
    """
    n_lines = start.shape[0]
    longest = 0
    for r in range(n_steps.shape[0]):
        longest = max(longest, n_steps[r])
    contacts = np.empty((2 * n_lines, 2))
    index = np.empty(2 * n_lines, np.int64)
    hit = np.zeros(n_lines, np.bool_)
    # Each line's samples' padded-mask indices, all at once (a loop without
    # exits, which vectorises), then searched from each end.
    at_sample = np.empty(longest, np.int64)
    for f in range(n_lines):
        n = n_steps[f // n_pairs]
        inverse = 1.0 / (np.float64(n) - 1.0)
        su, sv, du, dv = start[f, 0], start[f, 1], delta[f, 0], delta[f, 1]
        for j in range(n):
            fraction = 1.0 if j == n - 1 else np.float64(j) * inverse
            at_sample[j] = _padded_index(fraction * du + su, fraction * dv + sv, origin_u,
                                         origin_v, height, width)
        first = -1
        for j in range(n):
            if padded[at_sample[j]]:
                first = j
                fraction = 1.0 if j == n - 1 else np.float64(j) * inverse
                contacts[f, 0], contacts[f, 1] = fraction * du + su, fraction * dv + sv
                index[f] = at_sample[j]
                break
        if first < 0:
            # numpy's argmax of an all-False row: sample 0, and the last of the longest.
            for end, j in ((f, 0), (n_lines + f, longest - 1)):
                fraction = 1.0 if j == n - 1 else np.float64(j) * inverse
                u = fraction * du + su
                v = fraction * dv + sv
                contacts[end, 0], contacts[end, 1] = u, v
                index[end] = _padded_index(u, v, origin_u, origin_v, height, width)
            continue
        hit[f] = True
        for j in range(n - 1, first - 1, -1):
            if padded[at_sample[j]]:
                fraction = 1.0 if j == n - 1 else np.float64(j) * inverse
                contacts[n_lines + f, 0] = fraction * du + su
                contacts[n_lines + f, 1] = fraction * dv + sv
                index[n_lines + f] = at_sample[j]
                break
    return contacts, index, hit


@numba.njit(cache=True, nogil=True)
def _bucket(value: float, low: float, scale: float, n_buckets: int) -> int:
    """The bucket of ``value`` among ``n_buckets`` of width 1 / ``scale``
    from ``low`` (clamped to the first and last), non-decreasing in the
    value: the values in [a, b] all lie in buckets ``_bucket(a) ..
    _bucket(b)``."""
    position = (value - low) * scale
    if not position >= 0.0:  # below, or NaN
        return 0
    if position >= n_buckets - 1:
        return n_buckets - 1
    return np.int64(position)


@numba.njit(cache=True, nogil=True)
def grid_points(points: np.ndarray, heights: np.ndarray) -> tuple:
    """The finger test's points (M, 2) [any unit] with their heights (M,)
    in a grid of about M / 4 cells over their bounding box, by counting
    (no comparison sort). Returns the cells' first positions (C + 1,) in
    the points reordered cell by cell, row after row of cells (so a row's
    cells from x-cell a to b are one run), those points (M, 2) and heights
    (M,), and the grid: lowest x, x-cells per unit, x-cells, the same
    along y."""
    n = points.shape[0]
    low_x, high_x, low_y, high_y = np.inf, -np.inf, np.inf, -np.inf
    for m in range(n):
        low_x, high_x = min(low_x, points[m, 0]), max(high_x, points[m, 0])
        low_y, high_y = min(low_y, points[m, 1]), max(high_y, points[m, 1])
    span_x, span_y = high_x - low_x, high_y - low_y
    n_cells = max(n // 4, 1)
    # Square cells: columns in proportion to the box's width.
    if span_x > 0 and span_y > 0:
        n_x = min(max(np.int64(np.sqrt(n_cells * span_x / span_y) + 0.5), 1), n_cells)
    else:
        n_x = n_cells if span_x > 0 else 1
    n_y = max(n_cells // n_x, 1)
    scale_x = n_x / span_x if span_x > 0 else 0.0
    scale_y = n_y / span_y if span_y > 0 else 0.0
    starts = np.zeros(n_x * n_y + 1, np.int64)
    cell = np.empty(n, np.int64)
    for m in range(n):
        cell[m] = (_bucket(points[m, 1], low_y, scale_y, n_y) * n_x
                   + _bucket(points[m, 0], low_x, scale_x, n_x))
        starts[cell[m] + 1] += 1
    for c in range(n_x * n_y):
        starts[c + 1] += starts[c]
    filled = starts[:-1].copy()
    grid_xy = np.empty((n, 2))
    grid_heights = np.empty(n)
    for m in range(n):
        position = filled[cell[m]]
        filled[cell[m]] += 1
        grid_xy[position, 0], grid_xy[position, 1] = points[m, 0], points[m, 1]
        grid_heights[position] = heights[m]
    return starts, grid_xy, grid_heights, low_x, scale_x, n_x, low_y, scale_y, n_y


@numba.njit(cache=True, nogil=True)
def count_above_in_quads(grid_xy: np.ndarray, grid_heights: np.ndarray, corners: np.ndarray,
                         floor: np.ndarray, starts: np.ndarray, low_x: float, scale_x: float,
                         n_x: int, low_y: float, scale_y: float, n_y: int) -> np.ndarray:
    """``quality.count_points_in_quads`` with the eligibility
    ``heights[m] > floor[q]``: how many of the points lie in each convex
    quadrilateral (corners (Q, 4, 2) in order, either way round) above
    ``floor[q]`` -> counts (Q,). The points come in :func:`grid_points`'
    grid (``grid_xy``, ``grid_heights``, ``starts`` and the grid's
    numbers); each quadrilateral scans the cells of its bounding box and
    counts, as numpy does, the points in that box above the floor and
    inside by the edge test (the same counts, in another order)."""
    n_quads = corners.shape[0]
    out = np.zeros(n_quads, np.int64)
    edge_x = np.empty(4)
    edge_y = np.empty(4)
    for q in range(n_quads):
        low_qx = high_qx = corners[q, 0, 0]
        low_qy = high_qy = corners[q, 0, 1]
        for c in range(1, 4):
            low_qx, high_qx = min(low_qx, corners[q, c, 0]), max(high_qx, corners[q, c, 0])
            low_qy, high_qy = min(low_qy, corners[q, c, 1]), max(high_qy, corners[q, c, 1])
        for c in range(4):
            following = (c + 1) % 4
            edge_x[c] = corners[q, following, 0] - corners[q, c, 0]
            edge_y[c] = corners[q, following, 1] - corners[q, c, 1]
        first_x = _bucket(low_qx, low_x, scale_x, n_x)
        last_x = _bucket(high_qx, low_x, scale_x, n_x)
        first_y = _bucket(low_qy, low_y, scale_y, n_y)
        last_y = _bucket(high_qy, low_y, scale_y, n_y)
        inside = 0
        for row in range(first_y, last_y + 1):
            for position in range(starts[row * n_x + first_x], starts[row * n_x + last_x + 1]):
                x, y = grid_xy[position, 0], grid_xy[position, 1]
                if not (x >= low_qx and x <= high_qx and y >= low_qy and y <= high_qy
                        and grid_heights[position] > floor[q]):
                    continue
                positive = True
                negative = True
                for c in range(4):
                    cross = (edge_x[c] * (y - corners[q, c, 1])
                             - edge_y[c] * (x - corners[q, c, 0]))
                    positive &= cross >= 0
                    negative &= cross <= 0
                if positive or negative:
                    inside += 1
        out[q] = inside
    return out


# quality._MIN_GRADIENT as numpy compares it with the float32 gradient
# length (NEP 50: the Python float is taken as float32).
_MIN_GRADIENT_F32 = np.float32(1e-3)


@numba.njit(cache=True, nogil=True)
def _normal_at(index: int, smooth: np.ndarray, height: int, width: int
               ) -> tuple[np.float32, np.float32, bool]:
    """``MaskWindow.normals_at`` of one padded-mask index: the outward unit
    normal (float32, as numpy computes it from the float32 smoothed mask
    ``smooth`` (height, width)) and whether it is defined."""
    row = index // (width + 2) - 1
    col = index % (width + 2) - 1
    inside = 0 <= row < height and 0 <= col < width
    if not inside:
        row, col = 0, 0
    left, right = max(col - 1, 0), min(col + 1, width - 1)
    up, down = max(row - 1, 0), min(row + 1, height - 1)
    n0 = (smooth[row, left] - smooth[row, right]) / np.float32(right - left)
    n1 = (smooth[up, col] - smooth[down, col]) / np.float32(down - up)
    length = np.sqrt(n0 * n0 + n1 * n1)
    defined = inside and length > _MIN_GRADIENT_F32
    if not defined:
        length = np.float32(1.0)
    return n0 / length, n1 / length, defined


@numba.njit(cache=True, nogil=True)
def _on_plane(u: float, v: float, height_m: float, normal: np.ndarray, offset_m: float,
              fx: float, fy: float, cx: float, cy: float) -> tuple[float, float, float]:
    """``SupportPlane.intersect`` of one pixel: where its ray meets the plane
    ``height_m`` above the support [m]. The ray's dot product with the
    normal is summed in order (numpy's matrix-vector product may round it
    otherwise, by an ulp)."""
    r0 = (u - cx) / fx
    r1 = (v - cy) / fy
    along = r0 * normal[0] + r1 * normal[1] + normal[2]
    if abs(along) < 1e-9:
        along = -1e-9
    scale = (height_m - offset_m) / along
    return r0 * scale, r1 * scale, scale


@numba.njit(cache=True, nogil=True)
def pair_scores(centers: np.ndarray, cos: np.ndarray, sin: np.ndarray, widths: np.ndarray,
                p1: np.ndarray, p2: np.ndarray, line_model: bool, padded: np.ndarray,
                smooth: np.ndarray, origin_u: int, origin_v: int, normal: np.ndarray,
                offset_m: float, grasp_heights_m: np.ndarray, fx: float, fy: float, cx: float,
                cy: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``quality.batch_pair_scores`` in one loop: Eq. 23 for R rectangles
    (``centers`` (R, 2) [px], closing axes ``cos``, ``sin`` (R,), widths
    (R,) [px]) and their N pairs ``p1``, ``p2`` (R, N, 2) [px]: the closing
    lines (from the short sides when ``line_model``, else from p1 to p2),
    the walk of :func:`walk_contacts`, the normals of the float32 smoothed
    mask ``smooth`` at the contacts, and the cosines in the grasp planes
    ``grasp_heights_m`` (R,) above the support plane (``normal`` (3,),
    ``offset_m``) of the camera (fx, fy, cx, cy) [px].

    Returns the scores (R, N), the contacts (2 R N, 2) [px] (rows :R N the
    first) and whether each line met the object (R N,). The lines, the
    contacts and whether each normal is defined are numpy's to the last
    bit; the scores agree to rounding (see :func:`_on_plane`).
    """
    n_rects, n_pairs = p1.shape[0], p1.shape[1]
    height, width = smooth.shape
    n_lines = n_rects * n_pairs
    start = np.empty((n_lines, 2))
    end = np.empty((n_lines, 2))
    delta = np.empty((n_lines, 2))
    n_steps = np.empty(n_rects, np.int64)
    for r in range(n_rects):
        half_w = widths[r] / 2.0
        longest = 0.0
        for j in range(n_pairs):
            f = r * n_pairs + j
            a_u, a_v, b_u, b_v = p1[r, j, 0], p1[r, j, 1], p2[r, j, 0], p2[r, j, 1]
            if line_model:
                s_a = (a_u - centers[r, 0]) * cos[r] + (a_v - centers[r, 1]) * sin[r]
                s_b = (b_u - centers[r, 0]) * cos[r] + (b_v - centers[r, 1]) * sin[r]
                span = s_b - s_a
                d_u, d_v = b_u - a_u, b_v - a_v
                back = (s_a + half_w) / span
                ahead = (half_w - s_b) / span
                start_u, start_v = a_u - d_u * back, a_v - d_v * back
                end_u, end_v = b_u + d_u * ahead, b_v + d_v * ahead
            else:
                start_u, start_v, end_u, end_v = a_u, a_v, b_u, b_v
            start[f, 0], start[f, 1] = start_u, start_v
            end[f, 0], end[f, 1] = end_u, end_v
            delta[f, 0], delta[f, 1] = end_u - start_u, end_v - start_v
            length = np.sqrt(delta[f, 0] * delta[f, 0] + delta[f, 1] * delta[f, 1])
            # np.max: NaN wins.
            if length > longest or length != length:
                longest = length if longest == longest else longest
        steps = np.int64(np.ceil(longest)) + 1
        n_steps[r] = max(steps, 2)
    contacts, index, hit = walk_contacts(start, delta, n_steps, n_pairs, padded, origin_u,
                                         origin_v, height, width)
    scores = np.zeros((n_rects, n_pairs))
    for f in range(n_lines):
        r = f // n_pairs
        h = grasp_heights_m[r]
        first_u, first_v = contacts[f, 0], contacts[f, 1]
        last_u, last_v = contacts[n_lines + f, 0], contacts[n_lines + f, 1]
        n1_u, n1_v, defined1 = _normal_at(index[f], smooth, height, width)
        n2_u, n2_v, defined2 = _normal_at(index[n_lines + f], smooth, height, width)
        if not (hit[f] and defined1 and defined2):
            continue  # a miss, or no normal at a contact: the pair scores 0
        c1x, c1y, c1z = _on_plane(first_u, first_v, h, normal, offset_m, fx, fy, cx, cy)
        c2x, c2y, c2z = _on_plane(last_u, last_v, h, normal, offset_m, fx, fy, cx, cy)
        m1x, m1y, m1z = _on_plane(first_u + np.float64(n1_u), first_v + np.float64(n1_v), h,
                                  normal, offset_m, fx, fy, cx, cy)
        m2x, m2y, m2z = _on_plane(last_u + np.float64(n2_u), last_v + np.float64(n2_v), h,
                                  normal, offset_m, fx, fy, cx, cy)
        n1x, n1y, n1z = m1x - c1x, m1y - c1y, m1z - c1z
        n2x, n2y, n2z = m2x - c2x, m2y - c2y, m2z - c2z
        ax, ay, az = c2x - c1x, c2y - c1y, c2z - c1z
        closing_length = np.sqrt(ax * ax + ay * ay + az * az)
        if closing_length <= 1e-9:
            # Touching at a single point: closing along the sampled line.
            ex, ey, ez = _on_plane(end[f, 0], end[f, 1], h, normal, offset_m, fx, fy, cx, cy)
            sx, sy, sz = _on_plane(start[f, 0], start[f, 1], h, normal, offset_m, fx, fy,
                                   cx, cy)
            ax, ay, az = ex - sx, ey - sy, ez - sz
            closing_length = np.sqrt(ax * ax + ay * ay + az * az)
        ax, ay, az = ax / closing_length, ay / closing_length, az / closing_length
        norm1 = max(np.sqrt(n1x * n1x + n1y * n1y + n1z * n1z), 1e-12)
        norm2 = max(np.sqrt(n2x * n2x + n2y * n2y + n2z * n2z), 1e-12)
        cos1 = abs(ax * n1x + ay * n1y + az * n1z) / norm1
        cos2 = abs(ax * n2x + ay * n2y + az * n2z) / norm2
        scores[r, f % n_pairs] = cos1 * cos2
    return scores, contacts, hit


@numba.njit(cache=True, nogil=True)
def _select(values: np.ndarray, k: int) -> float:
    """The k-th smallest of ``values`` (n,), which it reorders so that
    ``values[:k]`` holds the smaller ones (Numerical Recipes' ``select``:
    partitions about the median of three, with sentinels)."""
    low, high = 0, values.shape[0] - 1
    while high > low + 1:
        middle = (low + high) >> 1
        values[middle], values[low + 1] = values[low + 1], values[middle]
        if values[low] > values[high]:
            values[low], values[high] = values[high], values[low]
        if values[low + 1] > values[high]:
            values[low + 1], values[high] = values[high], values[low + 1]
        if values[low] > values[low + 1]:
            values[low], values[low + 1] = values[low + 1], values[low]
        i, j = low + 1, high
        pivot = values[low + 1]
        while True:
            i += 1
            while values[i] < pivot:
                i += 1
            j -= 1
            while values[j] > pivot:
                j -= 1
            if j < i:
                break
            values[i], values[j] = values[j], values[i]
        values[low + 1] = values[j]
        values[j] = pivot
        if j >= k:
            high = j - 1
        if j <= k:
            low = i
    if high == low + 1 and values[high] < values[low]:
        values[low], values[high] = values[high], values[low]
    return values[k]


@numba.njit(cache=True, nogil=True)
def _median_in_place(values: np.ndarray) -> float:
    """:func:`median` of ``values`` (n,), which it reorders (scratch)."""
    n = values.shape[0]
    middle = n // 2
    high = _select(values, middle)
    if n % 2:
        return high
    low = values[0]
    for i in range(1, middle):
        low = max(low, values[i])
    return (low + high) / 2.0


@numba.njit(cache=True, nogil=True)
def median(values: np.ndarray) -> float:
    """``np.median`` of values (n,) without NaN, n >= 1 (the same number):
    the upper middle by selection, and for an even count the largest
    below it."""
    return _median_in_place(values.copy())


@numba.njit(cache=True, nogil=True)
def median_heights(uv: np.ndarray, heights: np.ndarray, centers: np.ndarray, cos: np.ndarray,
                   sin: np.ndarray, widths: np.ndarray, rect_heights: np.ndarray) -> np.ndarray:
    """The median height (R,) [m] of the object points inside each of R
    rectangles (``centers`` (R, 2), closing axes ``cos``, ``sin`` (R,),
    ``widths`` and ``rect_heights`` (R,) [px]), of all points where none is
    inside: the points' pixels ``uv`` (M, 2) [px] and their heights (M,)
    [m], in any order. Each median is selected from the heights inside
    (:func:`median`, ``np.median``'s numbers; ``ObjectScene._median_heights``
    reads the same off the heights sorted)."""
    n_rects = centers.shape[0]
    n_points = uv.shape[0]
    inside = np.empty(n_points)
    medians = np.empty(n_rects)
    for r in range(n_rects):
        half_w, half_h = widths[r] / 2, rect_heights[r] / 2
        c, s_ = cos[r], sin[r]
        u0, v0 = centers[r, 0], centers[r, 1]
        count = 0
        for m in range(n_points):
            du = uv[m, 0] - u0
            dv = uv[m, 1] - v0
            # Branch-free: every height is written, and kept by counting it.
            inside[count] = heights[m]
            count += (abs(du * c + dv * s_) <= half_w) & (abs(du * -s_ + dv * c) <= half_h)
        medians[r] = _median_in_place(inside[:count]) if count > 0 else median(heights)
    return medians


@numba.njit(cache=True, nogil=True)
def fit_plane(points: np.ndarray, min_points: int) -> tuple[np.ndarray, float, bool]:
    """``geometry.fit_plane`` in one loop: the least-squares plane through
    points (N, 3) [m] and once more through those within three robust
    spreads of it; returns the normal (3,) facing the camera, the offset
    [m] and whether there were at least ``min_points`` points each time.

    The centroid is summed row after row and the residuals' median
    selected exactly (:func:`median`'s), as numpy's; the scatter matrix is summed in point order
    (numpy's ``A.T @ A`` goes to BLAS, which sums in its own), so the plane
    agrees with numpy's to rounding. The eigenvectors come from LAPACK's
    ``syevd``, as numpy's.
    """
    n = points.shape[0]
    normal = np.zeros(3)
    offset = 0.0
    keep = np.ones(n, np.bool_)
    residual = np.empty(n)
    for _ in range(2):
        count = 0
        centroid = np.zeros(3)
        for m in range(n):
            if keep[m]:
                count += 1
                for i in range(3):
                    centroid[i] += points[m, i]
        if count < min_points:
            return normal, offset, False
        for i in range(3):
            centroid[i] /= count
        scatter = np.zeros((3, 3))
        for m in range(n):
            if keep[m]:
                d0 = points[m, 0] - centroid[0]
                d1 = points[m, 1] - centroid[1]
                d2 = points[m, 2] - centroid[2]
                scatter[0, 0] += d0 * d0
                scatter[0, 1] += d0 * d1
                scatter[0, 2] += d0 * d2
                scatter[1, 1] += d1 * d1
                scatter[1, 2] += d1 * d2
                scatter[2, 2] += d2 * d2
        scatter[1, 0], scatter[2, 0], scatter[2, 1] = scatter[0, 1], scatter[0, 2], scatter[1, 2]
        _, vectors = np.linalg.eigh(scatter)
        normal = vectors[:, 0].copy()
        # Face the camera (origin): the height of the origin is positive.
        facing = -(normal[0] * centroid[0] + normal[1] * centroid[1] + normal[2] * centroid[2])
        if facing < 0:
            normal = -normal
        offset = -(normal[0] * centroid[0] + normal[1] * centroid[1] + normal[2] * centroid[2])
        for m in range(n):
            residual[m] = abs(points[m, 0] * normal[0] + points[m, 1] * normal[1]
                              + points[m, 2] * normal[2] + offset)
        # The spread of the points fitted (all of them at first).
        spread = 1.4826 * _median_in_place(residual[keep]) + 1e-4
        for m in range(n):
            keep[m] = residual[m] < 3.0 * spread
    return normal, offset, True


@numba.njit(cache=True, nogil=True)
def finger_strip_corners(centers: np.ndarray, cos: np.ndarray, sin: np.ndarray,
                         widths: np.ndarray, rect_heights: np.ndarray, thickness_px: np.ndarray,
                         top_m: np.ndarray, normal: np.ndarray, offset_m: float,
                         basis: np.ndarray, fx: float, fy: float, cx: float, cy: float
                         ) -> np.ndarray:
    """The finger strips of ``ObjectScene.finger_overlaps`` in the support
    plane: for each of R rectangles (``centers`` (R, 2), closing axes
    ``cos``, ``sin``, ``widths``, ``rect_heights`` (R,) [px]) its two
    strips (``quality.batch_finger_strips``, ``thickness_px`` (R,)), their
    corners mapped onto the plane ``top_m`` (R,) [m] above the support
    (``normal`` (3,), ``offset_m``) and expressed in its axes ``basis``
    (3, 2) -> (2 R, 4, 2) [m]. The image corners are numpy's to the last
    bit; the plane coordinates agree to rounding (:func:`_on_plane`, and
    the basis product summed in order)."""
    n_rects = centers.shape[0]
    corners = np.empty((2 * n_rects, 4, 2))
    for r in range(n_rects):
        half_w, half_h = widths[r] / 2.0, rect_heights[r] / 2.0
        outer = half_w + max(thickness_px[r], 1.0)
        for strip in range(2):
            sign = 1.0 if strip == 0 else -1.0
            for c in range(4):
                s = sign * (half_w if c == 0 or c == 3 else outer)
                t = -half_h if c < 2 else half_h
                u = centers[r, 0] + s * cos[r] + t * -sin[r]
                v = centers[r, 1] + s * sin[r] + t * cos[r]
                px, py, pz = _on_plane(u, v, top_m[r], normal, offset_m, fx, fy, cx, cy)
                for axis in range(2):
                    corners[2 * r + strip, c, axis] = (px * basis[0, axis] + py * basis[1, axis]
                                                       + pz * basis[2, axis])
    return corners


@numba.njit(cache=True, nogil=True)
def closing_widths(centers: np.ndarray, cos: np.ndarray, sin: np.ndarray, widths: np.ndarray,
                   heights_m: np.ndarray, normal: np.ndarray, offset_m: float, fx: float,
                   fy: float, cx: float, cy: float) -> np.ndarray:
    """``ObjectScene.widths_m`` in one loop: each of R rectangles' width
    [m] between the ends of its closing axis (``centers`` (R, 2), ``cos``,
    ``sin``, ``widths`` (R,) [px]) mapped onto the plane ``heights_m``
    (R,) [m] above the support (``normal`` (3,), ``offset_m``) -> (R,).
    The ends' pixels are numpy's to the last bit; the widths agree to
    rounding (:func:`_on_plane`)."""
    n_rects = centers.shape[0]
    out = np.empty(n_rects)
    for r in range(n_rects):
        half = widths[r] / 2
        ends = np.empty((2, 3))
        for e in range(2):
            s = -half if e == 0 else half
            u = centers[r, 0] + s * cos[r] + 0.0 * -sin[r]
            v = centers[r, 1] + s * sin[r] + 0.0 * cos[r]
            ends[e, 0], ends[e, 1], ends[e, 2] = _on_plane(u, v, heights_m[r], normal,
                                                           offset_m, fx, fy, cx, cy)
        d0, d1, d2 = ends[1, 0] - ends[0, 0], ends[1, 1] - ends[0, 1], ends[1, 2] - ends[0, 2]
        out[r] = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    return out


@numba.njit(cache=True, nogil=True)
def pair_scores_from_draws(centers: np.ndarray, cos: np.ndarray, sin: np.ndarray,
                           widths: np.ndarray, rect_heights: np.ndarray, draws: np.ndarray,
                           line_model: bool, padded: np.ndarray, smooth: np.ndarray,
                           origin_u: int, origin_v: int, normal: np.ndarray, offset_m: float,
                           grasp_heights_m: np.ndarray, fx: float, fy: float, cx: float,
                           cy: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`pair_scores` of the pairs ``quality._batch_pair_coordinates``
    makes from the standard uniforms ``draws`` (R, 4, N) (rows s1, s3, t1,
    t3: ``low + (high - low) * draw`` in S1, S3 and across), mapped into
    the image as ``RectangleBatch.to_image`` maps them (the same pixels to
    the last bit)."""
    n_rects, n_pairs = draws.shape[0], draws.shape[2]
    p1 = np.empty((n_rects, n_pairs, 2))
    p2 = np.empty((n_rects, n_pairs, 2))
    low = np.empty(4)
    high = np.empty(4)
    for r in range(n_rects):
        third = widths[r] / 3.0
        half_w, half_h = widths[r] / 2.0, rect_heights[r] / 2.0
        low[0], high[0] = -half_w, -half_w + third
        low[1], high[1] = half_w - third, half_w
        low[2], high[2] = -half_h, half_h
        low[3], high[3] = -half_h, half_h
        c, s_ = cos[r], sin[r]
        for j in range(n_pairs):
            s1 = (high[0] - low[0]) * draws[r, 0, j] + low[0]
            s3 = (high[1] - low[1]) * draws[r, 1, j] + low[1]
            t1 = (high[2] - low[2]) * draws[r, 2, j] + low[2]
            t3 = (high[3] - low[3]) * draws[r, 3, j] + low[3]
            p1[r, j, 0] = centers[r, 0] + s1 * c + t1 * -s_
            p1[r, j, 1] = centers[r, 1] + s1 * s_ + t1 * c
            p2[r, j, 0] = centers[r, 0] + s3 * c + t3 * -s_
            p2[r, j, 1] = centers[r, 1] + s3 * s_ + t3 * c
    return pair_scores(centers, cos, sin, widths, p1, p2, line_model, padded, smooth, origin_u,
                       origin_v, normal, offset_m, grasp_heights_m, fx, fy, cx, cy)


@numba.njit(cache=True, nogil=True)
def hidden_points(points: np.ndarray, heights: np.ndarray, normal: np.ndarray,
                  basis: np.ndarray, step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """``ObjectScene.hidden_points`` in one loop: behind each visible point
    (N, 3) [m] at ``heights`` (N,) [m] above the support (``normal`` (3,)),
    samples down its camera ray every ``step_m`` of height, in the order
    numpy gives them (point by point, top down), as plane coordinates
    (M, 2) [m] in ``basis`` (3, 2) and heights (M,) [m]. The heights are
    numpy's to the last bit; the coordinates agree to rounding (the dot
    products summed in order, where numpy's matrix products go to BLAS)."""
    n = points.shape[0]
    fall = np.empty(n)
    steps = np.zeros(n, np.int64)
    total = 0
    for i in range(n):
        # How fast the height falls per unit of ray parameter t, at p (1 + t).
        fall[i] = -(points[i, 0] * normal[0] + points[i, 1] * normal[1]
                    + points[i, 2] * normal[2])
        count = np.int64(np.floor(max(heights[i], 0.0) / step_m))
        if fall[i] > 1e-9 and count > 0:
            steps[i] = count
            total += count
    in_plane = np.empty((total, 2))
    sample_heights = np.empty(total)
    m = 0
    for i in range(n):
        for k in range(1, steps[i] + 1):
            drop = k * step_m
            sample_heights[m] = heights[i] - drop
            scale = 1.0 + drop / fall[i]
            x, y, z = points[i, 0] * scale, points[i, 1] * scale, points[i, 2] * scale
            in_plane[m, 0] = x * basis[0, 0] + y * basis[1, 0] + z * basis[2, 0]
            in_plane[m, 1] = x * basis[0, 1] + y * basis[1, 1] + z * basis[2, 1]
            m += 1
    return in_plane, sample_heights


@numba.njit(cache=True, nogil=True)
def scene_pixels(mask: np.ndarray, depth: np.ndarray, exclude: np.ndarray, origin_u: int,
                 origin_v: int, ring_inner: int, ring_outer: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``ObjectScene``'s pass over its crop (mask (h, w) bool, depth (h, w)
    float64 [m], whose top-left pixel is (origin_u, origin_v)): the mask's
    pixels (M, 2) ``(u, v)`` [px] in the image with their depths (M,) [m],
    row after row (np.nonzero's order); which of them have valid depth
    (flat indices (V,) into those M); and the pixels (N, 2) ``(u, v)``
    [px] with valid depth and their depths (N,) of the ring around the mask
    (``scene._ring_points``): chessboard distance to the mask in
    (ring_inner, ring_outer], not where ``exclude`` (h, w) is set (a (0, 0)
    array: nowhere). A pixel's chessboard distance is at most r where the
    (2 r + 1)-square around it holds a mask pixel, so the ring is read
    off the mask's summed-area table: the same pixels as
    ``cv2.distanceTransform(DIST_C, 3)`` gives."""
    h, w = mask.shape
    # The mask's summed-area table: table[r, c] counts mask[:r, :c].
    table = np.zeros((h + 1, w + 1), np.int32)
    n_mask = 0
    for r in range(h):
        run = np.int32(0)
        for c in range(w):
            run += np.int32(mask[r, c])
            table[r + 1, c + 1] = table[r, c + 1] + run
        n_mask += run
    excluding = exclude.shape[0] > 0
    mask_uv = np.empty((n_mask, 2))
    mask_depth = np.empty(n_mask)
    with_depth = np.empty(n_mask, np.int64)
    ring_uv = np.empty((h * w - n_mask, 2))
    ring_depth = np.empty(h * w - n_mask)
    m = 0
    n_valid = 0
    n_ring = 0
    for r in range(h):
        inner_r0, inner_r1 = max(r - ring_inner, 0), min(r + ring_inner + 1, h)
        outer_r0, outer_r1 = max(r - ring_outer, 0), min(r + ring_outer + 1, h)
        for c in range(w):
            z = depth[r, c]
            valid = np.isfinite(z) and z > 0
            if mask[r, c]:
                mask_uv[m, 0] = c + origin_u
                mask_uv[m, 1] = r + origin_v
                mask_depth[m] = z
                if valid:
                    with_depth[n_valid] = m
                    n_valid += 1
                m += 1
                continue
            if not valid or (excluding and exclude[r, c]):
                continue
            c0, c1 = max(c - ring_outer, 0), min(c + ring_outer + 1, w)
            if (table[outer_r1, c1] - table[outer_r0, c1] - table[outer_r1, c0]
                    + table[outer_r0, c0]) == 0:
                continue  # no mask pixel within ring_outer
            c0, c1 = max(c - ring_inner, 0), min(c + ring_inner + 1, w)
            if (table[inner_r1, c1] - table[inner_r0, c1] - table[inner_r1, c0]
                    + table[inner_r0, c0]) > 0:
                continue  # a mask pixel within ring_inner
            ring_uv[n_ring, 0] = c + origin_u
            ring_uv[n_ring, 1] = r + origin_v
            ring_depth[n_ring] = z
            n_ring += 1
    return (mask_uv, mask_depth, with_depth[:n_valid].copy(), ring_uv[:n_ring].copy(),
            ring_depth[:n_ring].copy())


@numba.njit(cache=True, nogil=True)
def _back_project(uv: np.ndarray, depth_m: np.ndarray, index: np.ndarray, fx: float, fy: float,
                  cx: float, cy: float) -> np.ndarray:
    """``camera.back_project_pixels`` of the pixels ``uv[index]`` (numbers
    [px]) at ``depth_m[index]`` [m] -> (len(index), 3) [m], numpy's numbers."""
    points = np.empty((index.shape[0], 3))
    for i in range(index.shape[0]):
        j = index[i]
        d = depth_m[j]
        points[i, 0] = (uv[j, 0] - cx) / fx * d
        points[i, 1] = (uv[j, 1] - cy) / fy * d
        points[i, 2] = 1.0 * d
    return points


@numba.njit(cache=True, nogil=True)
def scene_points(mask_uv: np.ndarray, mask_depth: np.ndarray, object_index: np.ndarray,
                 ring_uv: np.ndarray, ring_depth: np.ndarray, ring_index: np.ndarray,
                 fx: float, fy: float, cx: float, cy: float, min_plane_points: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, bool, np.ndarray]:
    """The object's and the ring's 3-D points and the support plane of
    ``ObjectScene``: the object pixels ``mask_uv[object_index]`` (n, 2)
    [px], their points (n, 3) [m]; the plane through the ring points
    ``ring_uv[ring_index]`` (``fit_plane``; normal (3,), offset [m],
    whether it was fitted); and, when it was, the object points' heights
    above it (n,) [m] (``geometry.support_plane_and_heights``'s; its sort
    for their median is :func:`median`'s selection in :func:`scene_from_pixels`). The points
    are numpy's to the last bit; the heights agree to rounding (summed in
    order, where numpy's matrix product goes to BLAS)."""
    n = object_index.shape[0]
    object_uv = np.empty((n, 2))
    for i in range(n):
        object_uv[i, 0] = mask_uv[object_index[i], 0]
        object_uv[i, 1] = mask_uv[object_index[i], 1]
    object_points = _back_project(mask_uv, mask_depth, object_index, fx, fy, cx, cy)
    normal, offset, fitted = np.zeros(3), 0.0, False
    if ring_index.shape[0] >= min_plane_points:
        ring_points = _back_project(ring_uv, ring_depth, ring_index, fx, fy, cx, cy)
        normal, offset, fitted = fit_plane(ring_points, min_plane_points)
    heights = np.empty(n)
    if fitted:
        for i in range(n):
            heights[i] = (object_points[i, 0] * normal[0] + object_points[i, 1] * normal[1]
                          + object_points[i, 2] * normal[2]) + offset
    return object_uv, object_points, normal, offset, fitted, heights


@numba.njit(cache=True, nogil=True)
def scene_in_plane(object_points: np.ndarray, heights: np.ndarray, normal: np.ndarray,
                   hidden: bool, hidden_step_m: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The rest of ``ObjectScene``'s set-up, given its support plane
    (``normal`` (3,)): the plane's axes (3, 2) (``scene._plane_basis``'s, to
    rounding: numpy's ``e1 @ e1`` may be summed otherwise), the object
    points (n, 3) [m] in them (n, 2) [m], the visible surface's centroid
    there (2,) [m] (each point weighted by its depth squared, summed in
    order), and the points the finger test counts (the object's, and
    with ``hidden`` the samples of the space behind them,
    :func:`hidden_points`) in the plane (F, 2) [m] with their heights (F,)
    [m]. The coordinates agree with numpy's to rounding (sums in order,
    where its matrix products go to BLAS)."""
    n = object_points.shape[0]
    if abs(normal[0]) < 0.9:
        helper = np.array([1.0, 0.0, 0.0])
    else:
        helper = np.array([0.0, 1.0, 0.0])
    e1 = np.array([normal[1] * helper[2] - normal[2] * helper[1],
                   normal[2] * helper[0] - normal[0] * helper[2],
                   normal[0] * helper[1] - normal[1] * helper[0]])
    e1 /= np.sqrt(e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2])
    basis = np.empty((3, 2))
    basis[:, 0] = e1
    basis[0, 1] = normal[1] * e1[2] - normal[2] * e1[1]
    basis[1, 1] = normal[2] * e1[0] - normal[0] * e1[2]
    basis[2, 1] = normal[0] * e1[1] - normal[1] * e1[0]
    in_plane = np.empty((n, 2))
    weighted = np.zeros(2)
    total = 0.0
    for i in range(n):
        x, y, z = object_points[i, 0], object_points[i, 1], object_points[i, 2]
        in_plane[i, 0] = x * basis[0, 0] + y * basis[1, 0] + z * basis[2, 0]
        in_plane[i, 1] = x * basis[0, 1] + y * basis[1, 1] + z * basis[2, 1]
        area = z ** 2
        weighted[0] += area * in_plane[i, 0]
        weighted[1] += area * in_plane[i, 1]
        total += area
    centroid = weighted / total
    if not hidden:
        return basis, in_plane, centroid, in_plane, heights
    hidden_in_plane, hidden_heights = hidden_points(object_points, heights, normal, basis,
                                                    hidden_step_m)
    m = hidden_in_plane.shape[0]
    finger_points = np.empty((n + m, 2))
    finger_heights = np.empty(n + m)
    finger_points[:n] = in_plane
    finger_points[n:] = hidden_in_plane
    finger_heights[:n] = heights
    finger_heights[n:] = hidden_heights
    return basis, in_plane, centroid, finger_points, finger_heights


@numba.njit(cache=True, nogil=True)
def _count_strips(centers, cos, sin, widths, rect_heights, narrow, extras, px_per_m, top,
                  fingertips, wanted, hits, areas, normal, offset_m, basis, fx, fy, cx, cy,
                  grid, pixels_per_point, finger_thickness_m, finger_margin_m):
    """The finger test of :func:`count_openings` at the widths
    ``wanted[i, j]`` (n_narrow, steps) not yet counted (``hits`` -1) of the
    narrow rectangles ``narrow`` (their rows of ``extras`` [m] beyond their
    own width, at ``px_per_m``): writes the object's pixels under both
    strips and the strips' area [px] into ``hits`` and ``areas``, counting
    the points of :func:`grid_points`' ``grid``."""
    n_narrow, n_steps = wanted.shape
    n_quads = 0
    for i in range(n_narrow):
        for j in range(n_steps):
            if wanted[i, j] and hits[i, j] < 0:
                n_quads += 1
    if n_quads == 0:
        return
    which = np.empty((n_quads, 2), np.int64)
    q_centers = np.empty((n_quads, 2))
    q_cos, q_sin = np.empty(n_quads), np.empty(n_quads)
    q_widths, q_heights = np.empty(n_quads), np.empty(n_quads)
    q_thickness, q_top = np.empty(n_quads), np.empty(n_quads)
    floor = np.empty(2 * n_quads)
    q = 0
    for i in range(n_narrow):
        r = narrow[i]
        for j in range(n_steps):
            if not wanted[i, j] or hits[i, j] >= 0:
                continue
            which[q, 0], which[q, 1] = i, j
            q_centers[q, 0], q_centers[q, 1] = centers[r, 0], centers[r, 1]
            q_cos[q], q_sin[q] = cos[r], sin[r]
            q_widths[q] = extras[i, j] * px_per_m[i] + widths[r]
            q_heights[q] = rect_heights[r]
            q_thickness[q] = finger_thickness_m * px_per_m[i]
            q_top[q] = top[r]
            floor[2 * q] = floor[2 * q + 1] = fingertips[r] - finger_margin_m
            q += 1
    corners = finger_strip_corners(q_centers, q_cos, q_sin, q_widths, q_heights, q_thickness,
                                   q_top, normal, offset_m, basis, fx, fy, cx, cy)
    starts, grid_xy, grid_heights, low_x, scale_x, n_x, low_y, scale_y, n_y = grid
    counts = count_above_in_quads(grid_xy, grid_heights, corners, floor, starts, low_x,
                                  scale_x, n_x, low_y, scale_y, n_y)
    for q in range(n_quads):
        i, j = which[q, 0], which[q, 1]
        areas[i, j] = np.int64(np.rint(2.0 * max(q_thickness[q], 1.0) * q_heights[q]))
        hits[i, j] = np.int64(np.rint((counts[2 * q] + counts[2 * q + 1]) * pixels_per_point))


@numba.njit(cache=True, nogil=True)
def scene_from_pixels(mask_uv: np.ndarray, mask_depth: np.ndarray, object_index: np.ndarray,
                      ring_uv: np.ndarray, ring_depth: np.ndarray, ring_index: np.ndarray,
                      fx: float, fy: float, cx: float, cy: float, min_plane_points: int,
                      hidden: bool, hidden_step_m: float) -> tuple:
    """The rest of ``ObjectScene``'s compiled set-up after
    :func:`scene_pixels` and the subsamples (which numpy draws, as
    ``scene._subsample`` does on the numpy path): :func:`scene_points` of the
    object pixels ``mask_uv[object_index]`` and the ring pixels
    ``ring_uv[ring_index]``; the object's median height above the fitted
    plane (:func:`median`); and, when a plane was fitted,
    :func:`scene_in_plane` in it (the caller redoes that with its stand-in
    plane when it rejects this one).

    Returns the object's pixels (n, 2) [px] and points (n, 3) [m], the
    plane (normal (3,), offset [m], fitted), the median height [m] and the
    heights (n,) [m], and :func:`scene_in_plane`'s five outputs (zeros and
    empty arrays when not fitted)."""
    basis, centroid = np.zeros((3, 2)), np.zeros(2)
    in_plane, finger_points, finger_heights = np.empty((0, 2)), np.empty((0, 2)), np.empty(0)
    object_uv, object_points, normal, offset, fitted, heights = scene_points(
        mask_uv, mask_depth, object_index, ring_uv, ring_depth, ring_index, fx, fy, cx, cy,
        min_plane_points)
    median_height = 0.0
    if fitted:
        median_height = median(heights)
        basis, in_plane, centroid, finger_points, finger_heights = scene_in_plane(
            object_points, heights, normal, hidden, hidden_step_m)
    return (object_uv, object_points, normal, offset, fitted, median_height, heights, basis,
            in_plane, centroid, finger_points, finger_heights)


@numba.njit(cache=True, nogil=True)
def heights_and_widths(centers: np.ndarray, cos: np.ndarray, sin: np.ndarray,
                       widths: np.ndarray, rect_heights: np.ndarray, object_uv: np.ndarray,
                       object_heights: np.ndarray, normal: np.ndarray, offset_m: float,
                       fx: float, fy: float, cx: float, cy: float, grasp_depth_m: float,
                       min_clearance_m: float, max_opening_m: float) -> tuple:
    """The first measures of ``ObjectScene.measure`` of R rectangles
    (``centers`` (R, 2), ``cos``, ``sin``, ``widths``, ``rect_heights`` (R,)
    [px]) in one call: their top and fingertip heights (R,) [m]
    (``ObjectScene.heights``: :func:`median_heights`), their widths (R,)
    [m] (:func:`closing_widths`) and the indices of those no wider than the
    gripper opens (n,)."""
    top = np.maximum(median_heights(object_uv, object_heights, centers, cos, sin, widths,
                                    rect_heights), 0.0)
    fingertips = np.maximum(top - grasp_depth_m, min_clearance_m)
    width_m = closing_widths(centers, cos, sin, widths, top, normal, offset_m, fx, fy, cx, cy)
    return top, fingertips, width_m, np.flatnonzero(width_m <= max_opening_m)


@numba.njit(cache=True, nogil=True)
def count_openings(centers: np.ndarray, cos: np.ndarray, sin: np.ndarray,
                   widths: np.ndarray, rect_heights: np.ndarray, top: np.ndarray,
                   fingertips: np.ndarray, width_m: np.ndarray, narrow: np.ndarray,
                   extras: np.ndarray, normal: np.ndarray, offset_m: float,
                   basis: np.ndarray, fx: float, fy: float, cx: float, cy: float,
                   grid_starts: np.ndarray, grid_xy: np.ndarray, grid_heights: np.ndarray,
                   low_x: float, scale_x: float, n_x: int, low_y: float, scale_y: float,
                   n_y: int, pixels_per_point: float, finger_thickness_m: float,
                   finger_margin_m: float, max_overlap: float) -> tuple:
    """The 3-D finger test of ``ObjectScene.measure`` (``finger_check``
    "points" or "hidden") for the rectangles ``narrow`` (n,) of R
    (``centers`` (R, 2), ``cos``, ``sin``, ``widths``, ``rect_heights`` (R,)
    [px]) with their ``top``, ``fingertips`` and ``width_m`` (R,) [m]: the
    objects' pixels under the finger strips and the strips' area (R,) [px]
    at each one's own width, and the opening (R,) [m] it would command
    (``ObjectScene.fingers_and_openings``'s numbers: the widest of the
    widths ``extras`` (n, steps) [m] beyond its own,
    ``fgm_drake.opening.opening_extras``, whose strips clear, counted in
    two batches, :func:`_count_strips`: each rectangle's own width and the
    widest first, the widths between only where the widest lands); 0, 0
    and NaN for the others. The finger test counts the points of the
    :func:`grid_points` grid. The same numbers as numpy's stages, to
    rounding where theirs are."""
    n_rects = centers.shape[0]
    overlap = np.zeros(n_rects, np.int64)
    strip_area = np.zeros(n_rects, np.int64)
    openings = np.full(n_rects, np.nan)
    n_narrow, opening_steps = extras.shape
    if n_narrow == 0:
        return overlap, strip_area, openings
    grid = (grid_starts, grid_xy, grid_heights, low_x, scale_x, n_x, low_y, scale_y, n_y)
    px_per_m = np.empty(n_narrow)
    for i in range(n_narrow):
        r = narrow[i]
        px_per_m[i] = widths[r] / width_m[r] if width_m[r] > 0 else 0.0
    # The opening is the widest that clears, so the widest and its own come
    # first; the ones between only for the rectangles whose widest lands.
    hits = np.full((n_narrow, opening_steps), -1, np.int64)
    areas = np.zeros((n_narrow, opening_steps), np.int64)
    wanted = np.zeros((n_narrow, opening_steps), np.bool_)
    for i in range(n_narrow):
        wanted[i, 0] = wanted[i, opening_steps - 1] = True
    for phase in range(2):
        if phase == 1:
            for i in range(n_narrow):
                if hits[i, 0] > max_overlap * areas[i, 0]:
                    for j in range(1, opening_steps - 1):
                        wanted[i, j] = True
        _count_strips(centers, cos, sin, widths, rect_heights, narrow, extras, px_per_m, top,
                      fingertips, wanted, hits, areas, normal, offset_m, basis, fx, fy, cx, cy,
                      grid, pixels_per_point, finger_thickness_m, finger_margin_m)
    for i in range(n_narrow):
        r = narrow[i]
        widest = -1
        for j in range(opening_steps):
            if hits[i, j] >= 0 and hits[i, j] <= max_overlap * areas[i, j]:
                widest = j
                break
        last = opening_steps - 1
        overlap[r], strip_area[r] = hits[i, last], areas[i, last]
        openings[r] = width_m[r] + (extras[i, widest] if widest >= 0 else 0.0)
    return overlap, strip_area, openings


@numba.njit(cache=True, nogil=True)
def grasp_pose(center_u: float, center_v: float, cos: float, sin: float, top_m: float,
               fingertips_m: float, normal: np.ndarray, offset_m: float, fx: float, fy: float,
               cx: float, cy: float) -> np.ndarray:
    """``ObjectScene.pose`` in one loop: ``X_CG`` (4, 4) of a rectangle
    centred at (center_u, center_v) [px] closing along (cos, sin), its top
    ``top_m`` and fingertips ``fingertips_m`` [m] above the support
    (``normal`` (3,), ``offset_m``). The same numbers to rounding
    (:func:`_on_plane`; the dot products summed in order)."""
    top = _on_plane(center_u, center_v, top_m, normal, offset_m, fx, fy, cx, cy)
    minus = _on_plane(center_u - cos, center_v - sin, top_m, normal, offset_m, fx, fy, cx, cy)
    plus = _on_plane(center_u + cos, center_v + sin, top_m, normal, offset_m, fx, fy, cx, cy)
    drop = top_m - fingertips_m
    z = np.array([-normal[0], -normal[1], -normal[2]])
    y = np.array([plus[0] - minus[0], plus[1] - minus[1], plus[2] - minus[2]])
    along = y[0] * z[0] + y[1] * z[1] + y[2] * z[2]
    for i in range(3):
        y[i] -= along * z[i]
    length = np.sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2])
    for i in range(3):
        y[i] /= length
    X_CG = np.eye(4)
    X_CG[0, 0] = y[1] * z[2] - y[2] * z[1]
    X_CG[1, 0] = y[2] * z[0] - y[0] * z[2]
    X_CG[2, 0] = y[0] * z[1] - y[1] * z[0]
    for i in range(3):
        X_CG[i, 1] = y[i]
        X_CG[i, 2] = z[i]
        X_CG[i, 3] = top[i] - drop * normal[i]
    return X_CG


_LOW_BITS = np.uint64(0x0101010101010101)


@numba.njit(cache=True, nogil=True)
def mask_extent(words: np.ndarray) -> tuple[int, int, int, int, int]:
    """The object pixels of a mask and their bounding box, as
    ``cv2.countNonZero`` and ``cv2.boundingRect`` give them:
    ``(count, u_min, v_min, width, height)`` [px] (all 0 for an empty
    mask). The mask (H, W) bool comes as its bytes read eight at a time,
    ``words`` (H, W / 8) uint64, little-endian (the caller checks): a
    row's words are OR-ed to find the rows with object pixels, eight
    pixels per step, where a loop over the bytes would take several times
    longer."""
    height, n_words = words.shape
    count = 0
    u_min, v_min, u_max, v_max = 8 * n_words, height, -1, -1
    for v in range(height):
        any_set = np.uint64(0)
        for i in range(n_words):
            any_set |= words[v, i]
        if any_set == 0:
            continue
        v_min = min(v_min, v)
        v_max = v
        first = last = -1
        for i in range(n_words):
            word = words[v, i]
            if word != 0:
                # One bit per non-zero byte, then their sum in the top byte.
                ones = word | (word >> np.uint64(4))
                ones |= ones >> np.uint64(2)
                ones |= ones >> np.uint64(1)
                ones &= _LOW_BITS
                count += np.int64((ones * _LOW_BITS) >> np.uint64(56))
                if first < 0:
                    first = i
                last = i
        for b in range(8):
            if (words[v, first] >> np.uint64(8 * b)) & np.uint64(0xFF):
                u_min = min(u_min, 8 * first + b)
                break
        for b in range(7, -1, -1):
            if (words[v, last] >> np.uint64(8 * b)) & np.uint64(0xFF):
                u_max = max(u_max, 8 * last + b)
                break
    if count == 0:
        return 0, 0, 0, 0, 0
    return count, u_min, v_min, u_max - u_min + 1, v_max - v_min + 1


@numba.njit(cache=True, nogil=True)
def row_means(values: np.ndarray) -> np.ndarray:
    """``values.mean(axis=1)`` of an (R, N) float64 array, each row summed in
    order (numpy sums pairwise): the same means to rounding."""
    n_rows, n = values.shape
    means = np.empty(n_rows)
    for r in range(n_rows):
        total = 0.0
        for j in range(n):
            total += values[r, j]
        means[r] = total / n
    return means


@numba.njit(cache=True, nogil=True)
def minor_axes(covariances: np.ndarray) -> np.ndarray:
    """Each of K covariances' (K, 2, 2) smallest eigenvalue and its
    eigenvector, ``(value, x, y)`` (K, 3), from LAPACK's ``syevd`` as
    ``np.linalg.eigh`` takes them (``rectangle.rectangles_from_gaussians``)."""
    k = covariances.shape[0]
    out = np.empty((k, 3))
    for i in range(k):
        values, vectors = np.linalg.eigh(np.ascontiguousarray(covariances[i]))
        out[i, 0], out[i, 1], out[i, 2] = values[0], vectors[0, 0], vectors[1, 0]
    return out
