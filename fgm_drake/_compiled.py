"""The planner's hot loops compiled with numba (``fgm_drake.kernels``).

Each function is the loop form of a numpy stage and gives its numbers:
the same floating-point operations in the same order (``a * b + c`` is
never fused: numba compiles without fast-math, so LLVM does not contract
it), ``np.rint``'s round-half-even, and the same integers. The numpy twin
of each is named in its docstring; ``tests/test_kernels.py`` checks them
against each other. ``cache=True`` keeps the machine code in
``__pycache__`` (or numba's per-user cache when that is read-only), so
only the first process on a machine compiles.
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
    for f in range(n_lines):
        n = n_steps[f // n_pairs]
        inverse = 1.0 / (np.float64(n) - 1.0)
        su, sv, du, dv = start[f, 0], start[f, 1], delta[f, 0], delta[f, 1]
        first = -1
        for j in range(n):
            fraction = 1.0 if j == n - 1 else np.float64(j) * inverse
            u = fraction * du + su
            v = fraction * dv + sv
            at = _padded_index(u, v, origin_u, origin_v, height, width)
            if padded[at]:
                first = j
                contacts[f, 0], contacts[f, 1], index[f] = u, v, at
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
            fraction = 1.0 if j == n - 1 else np.float64(j) * inverse
            u = fraction * du + su
            v = fraction * dv + sv
            at = _padded_index(u, v, origin_u, origin_v, height, width)
            if padded[at]:
                contacts[n_lines + f, 0], contacts[n_lines + f, 1] = u, v
                index[n_lines + f] = at
                break
    return contacts, index, hit


@numba.njit(cache=True, nogil=True)
def count_above_in_quads(points: np.ndarray, heights: np.ndarray,
                         corners: np.ndarray, floor: np.ndarray, first: np.ndarray,
                         counts: np.ndarray, use_y: np.ndarray, y_order: np.ndarray
                         ) -> np.ndarray:
    """The loop of ``quality.count_points_in_quads`` with the eligibility
    ``heights[m] > floor[q]``: of the points (M, 2) [any unit],
    those at positions ``first[q] ..`` (``counts[q]`` of them) of the
    x order, or of the y order ``y_order`` where ``use_y[q]``, that lie in
    quadrilateral ``q``'s y-range and inside it by the edge test (convex,
    corners (Q, 4, 2) in order, either way round) and above ``floor[q]``
    -> counts (Q,)."""
    n_quads = corners.shape[0]
    out = np.zeros(n_quads, np.int64)
    edge_x = np.empty(4)
    edge_y = np.empty(4)
    for q in range(n_quads):
        low_y = min(min(corners[q, 0, 1], corners[q, 1, 1]),
                    min(corners[q, 2, 1], corners[q, 3, 1]))
        high_y = max(max(corners[q, 0, 1], corners[q, 1, 1]),
                     max(corners[q, 2, 1], corners[q, 3, 1]))
        for c in range(4):
            following = (c + 1) % 4
            edge_x[c] = corners[q, following, 0] - corners[q, c, 0]
            edge_y[c] = corners[q, following, 1] - corners[q, c, 1]
        by_y = use_y[q]
        total = 0
        for position in range(first[q], first[q] + counts[q]):
            m = y_order[position] if by_y else position
            y = points[m, 1]
            if not (y >= low_y and y <= high_y and heights[m] > floor[q]):
                continue
            x = points[m, 0]
            positive = True
            negative = True
            for c in range(4):
                cross = edge_x[c] * (y - corners[q, c, 1]) - edge_y[c] * (x - corners[q, c, 0])
                positive &= cross >= 0
                negative &= cross <= 0
            if positive or negative:
                total += 1
        out[q] = total
    return out
