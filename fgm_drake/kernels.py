"""Which implementation of the planner's hot loops runs: numpy or numba.

The planner core has two paths for its heavy stages (S(R) with the walk
along its closing lines, the finger strips and their point-in-quadrilateral
counts, the rectangles' median heights and widths, the samples of the
hidden space, the support plane's fit, and the mixture's k-means++ start
and EM iterations; beside them the simulated Kinect's depth noise):

- ``"numba"`` (the default when numba imports): compiled loops,
  ``fgm_drake/_compiled.py``, which gathers them from three files by stage
  (``_geometry_kernels.py``, ``_mixture_kernels.py``,
  ``_image_kernels.py``), one call per stage instead of dozens of
  small array operations; early exits where numpy must compute every
  sample, and a grid filled by counting where numpy sorts.
- ``"numpy"``: the array code, the reference the compiled loops are
  tested against (``tests/test_kernels.py``).

The numpy path is the reference. Both give the same plans: the same K,
verdicts (found or not, the reason, each candidate rejected or kept), chosen
rectangle, EM iterations and finger counts; their numbers agree within
tolerances that hold on any x86-64 CPU: rectangles within 1e-6 px (and
rad), the mixture's fits (weights, means, covariances) and S(R) within
1e-9 relative, widths, heights, openings and the support plane within
1e-9 m, and the pose ``X_CG`` within 1e-6 m (``tests/test_kernels.py``,
``tests/test_reference_plans.py``). Not to the last bit: numba compiles
for the host CPU, and numpy's matrix products (BLAS), its vector ``exp``
and ``log`` and its sums round in each CPU's own order, so the last bits
of either path differ from one CPU to another (the paths agree to 1e-12
or closer). What comparisons decide (the walk's contact pixels, the
finger counts, the k-means++ labels, the verdicts) is the same unless a
value lies within rounding of its threshold, as on none of the tested
views. Every random draw is made by numpy (the subsamples of the scene,
the k-means++ start, the pairs) and handed to the compiled loops, so
both paths use the same draws.

The environment variable ``FGM_DRAKE_KERNELS=numpy|numba`` picks the path
when ``fgm_drake`` is first imported; :func:`use_kernels` switches it at
run time (tests, benchmarks). numba is imported at the first plan on its
path; without numba installed the numpy path runs. This module imports no
stage of the planner: loading every kernel ahead of a plan's clock is
``fgm_drake/compile_kernels.py``'s.
"""

from __future__ import annotations

import atexit
import contextlib
import logging
import os
import shutil
import sys
import tempfile
from collections.abc import Iterator
from types import ModuleType

logger = logging.getLogger(__name__)

ENVIRONMENT_VARIABLE = "FGM_DRAKE_KERNELS"
CHOICES = ("numba", "numpy")

_active: str = "numpy"
_compiled: ModuleType | None = None
# fgm_drake._compiled and the files by stage it gathers.
_COMPILED_MODULES = ("fgm_drake._compiled", "fgm_drake._geometry_kernels",
                     "fgm_drake._mixture_kernels", "fgm_drake._image_kernels")


def _load_compiled() -> ModuleType | None:
    """``fgm_drake._compiled`` (imports numba), or None when numba is missing.

    numba keeps the machine code beside the module (``__pycache__``) or,
    where that is read-only, in its per-user cache (``~/.cache/numba``);
    with neither writable (a read-only install, no home) it would refuse
    ``cache=True``, so the code is then kept in a temporary directory for
    this process only (compiled afresh by every process, some 10-40 s on
    a 2-core machine; ``NUMBA_CACHE_DIR`` names a cache to keep instead)."""
    global _compiled
    if _compiled is None:
        try:
            import numba.core.config
        except ImportError:
            return None
        try:
            from fgm_drake import _compiled as module
        except RuntimeError as error:
            if "cannot cache" not in str(error):
                raise
            for name in _COMPILED_MODULES:
                sys.modules.pop(name, None)
            cache = tempfile.mkdtemp(prefix="fgm_drake-numba-")
            atexit.register(shutil.rmtree, cache, ignore_errors=True)
            numba.core.config.CACHE_DIR = cache
            logger.warning("no writable numba cache (%s); the planner's kernels are compiled "
                           "for this process only (set NUMBA_CACHE_DIR to keep them)", error)
            from fgm_drake import _compiled as module
        _compiled = module
    return _compiled


def use_kernels(name: str) -> str:
    """Makes ``name`` ("numba" or "numpy") the active path; returns the one
    active before. ValueError for another name, ImportError for "numba"
    without numba."""
    global _active
    if name not in CHOICES:
        raise ValueError(f"kernels must be one of {CHOICES}, got {name!r}")
    if name == "numba" and _load_compiled() is None:
        raise ImportError("FGM_DRAKE_KERNELS=numba needs numba (pip install numba)")
    previous, _active = _active, name
    return previous


def active_kernels() -> str:
    """The active path: "numba" or "numpy" (numpy also when numba was asked
    for, by default, but is not installed)."""
    compiled()
    return _active


@contextlib.contextmanager
def kernels(name: str) -> Iterator[None]:
    """Runs the block with the ``name`` path active, then restores the one before."""
    previous = use_kernels(name)
    try:
        yield
    finally:
        use_kernels(previous)


def compiled() -> ModuleType | None:
    """The compiled kernels module when the numba path is active, else None:
    callers run their numpy code when this is None. The first call on the
    numba path imports numba and the kernels (about half a second); with
    numba missing the numpy path runs from then on."""
    global _active
    if _active != "numba":
        return None
    if _compiled is None and _load_compiled() is None:
        _active = "numpy"
    return _compiled


def _from_environment() -> None:
    """The path ``FGM_DRAKE_KERNELS`` asks for (numba when unset), not loaded yet."""
    global _active
    choice = os.environ.get(ENVIRONMENT_VARIABLE, "numba").strip().lower() or "numba"
    if choice not in CHOICES:
        raise ValueError(f"{ENVIRONMENT_VARIABLE} must be one of {CHOICES}, got {choice!r}")
    _active = choice


_from_environment()

