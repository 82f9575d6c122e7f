"""The planner's hot loops compiled with numba (``fgm_drake.kernels``), in
three files by stage, which this module gathers: ``_geometry_kernels.py``
(the scene, the rectangles' measures and S(R)), ``_mixture_kernels.py``
(the mixture's fits) and ``_image_kernels.py`` (segmentation and the
simulated Kinect's noise). No loop of one file calls a loop of another:
numba's cache notices a change to the file of the function it compiled,
not to the files of the functions it calls.

Each function is the loop form of a numpy stage, named in its docstring.
The contract is numpy's numbers within stated tolerances, not its bits
(``fgm_drake.kernels`` states them): numba compiles for the host CPU and
numpy's matrix products (BLAS), its vector ``exp`` and ``log`` and its
sums are each CPU's own, so neither path's last bits are the same on
every machine. The loops keep numpy's order of operations where that is
free (``a * b + c`` is not fused: numba compiles without fast-math, so
LLVM neither contracts nor reorders; ``np.rint``'s round-half-even; the
same integers), sum in plain order, and take every random draw from the
caller, who makes it with numpy (the subsamples, the k-means++ start,
the pairs). Where a docstring says "to the last bit", the stage is
elementwise: a few correctly rounded IEEE operations per value in
numpy's order, no sum, ``exp``, ``log`` or BLAS, which give the same bits
on any x86-64; elsewhere "to rounding". ``tests/test_kernels.py`` checks
every function against its numpy twin, within the tolerance each test
states. ``cache=True``
keeps the machine code in ``__pycache__`` (or numba's per-user cache when
that is read-only; ``fgm_drake.kernels`` handles neither being writable),
so only the first process in an environment compiles.
"""

from __future__ import annotations

from fgm_drake._geometry_kernels import (  # noqa: F401 - the kernels, by name
    _back_project,
    _bucket,
    _count_strips,
    _median_in_place,
    _normal_at,
    _on_plane,
    _padded_index,
    _select,
    closing_widths,
    count_above_in_quads,
    count_openings,
    finger_strip_corners,
    fit_plane,
    grasp_pose,
    grid_points,
    heights_and_widths,
    hidden_points,
    mask_extent,
    median,
    median_heights,
    minor_axes,
    pair_scores,
    pair_scores_from_draws,
    row_means,
    scene_from_pixels,
    scene_in_plane,
    scene_pixels,
    scene_points,
    walk_contacts,
)
from fgm_drake._image_kernels import (  # noqa: F401 - the kernels, by name
    kinect_noise,
    rgbd_foreground,
)
from fgm_drake._mixture_kernels import (  # noqa: F401 - the kernels, by name
    _column_sums,
    _e_step_any,
    _e_step_two,
    _moment_sums,
    _moment_sums_two,
    _weighted_log_probs,
    exp_into,
    fit_mixture,
    fit_mixture_from_kmeans,
    kmeans_plus_plus_start,
    log_into,
    single_gaussian,
)
