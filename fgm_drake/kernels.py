"""Which implementation of the planner's hot loops runs: numpy or numba.

The planner core has two paths for its few heavy stages (S(R) with the
walk along its closing lines, the finger test's point-in-quadrilateral
counts, the rectangles' median heights, the mixture's EM iterations and
the support plane's fit):

- ``"numba"`` (the default when numba imports): compiled loops,
  ``fgm_drake/_compiled.py``, one call per stage instead of dozens of
  small array operations; early exits where numpy must compute every
  sample.
- ``"numpy"``: the array code, the reference the compiled loops are
  tested against (``tests/test_kernels.py``).

Both give the same plans (same K, verdicts, iterations and finger counts,
rectangles within 1e-6 px, S(R) within 1e-9). Given the same inputs, the
walk's contacts, the counts and the heights are the same to the last bit;
S(R), EM and the plane agree to rounding (numpy hands their small matrix
products to BLAS, which sums in its own order and fuses multiply-adds,
and its vector ``exp`` and ``log`` may differ from libm's in the last
bit), so the plans' numbers differ from about 1e-14 on.

The environment variable ``FGM_DRAKE_KERNELS=numpy|numba`` picks the path
when ``fgm_drake`` is first imported; :func:`use_kernels` switches it at
run time (tests, benchmarks). Without numba installed the numpy path runs.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from types import ModuleType

ENVIRONMENT_VARIABLE = "FGM_DRAKE_KERNELS"
CHOICES = ("numba", "numpy")

_active: str = "numpy"
_compiled: ModuleType | None = None


def _load_compiled() -> ModuleType | None:
    """``fgm_drake._compiled`` (imports numba), or None when numba is missing."""
    global _compiled
    if _compiled is None:
        try:
            from fgm_drake import _compiled as module
        except ImportError:
            return None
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
    """The active path: "numba" or "numpy"."""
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
    callers run their numpy code when this is None."""
    return _compiled if _active == "numba" else None


def _from_environment() -> None:
    choice = os.environ.get(ENVIRONMENT_VARIABLE, "numba").strip().lower() or "numba"
    if choice not in CHOICES:
        raise ValueError(f"{ENVIRONMENT_VARIABLE} must be one of {CHOICES}, got {choice!r}")
    if choice == "numba" and _load_compiled() is None:
        choice = "numpy"  # numba missing: the numpy path, silently
    use_kernels(choice)


_from_environment()
