"""How far the fingers open beyond a rectangle's width: the widths tried.

Two rules, each written here only:

- :func:`opening_extras`, the **opening to command**: a rectangle whose
  fingers clear at its own width opens by as much of the gripper's
  ``opening_margin_m`` as keeps both finger strips clear, within the
  gripper's maximum; ``OPENING_STEPS`` widths from that limit down to its
  own, the widest that clears wins (``ObjectScene.fingers_and_openings``
  on both kernel paths, and :meth:`ObjectScene.free_opening`).
- :func:`widening_extras`, the **widening until the fingers clear**
  (``finger_check="hidden"``): a rectangle whose fingers land at its own
  width is tried wider, by the margin in ``OPENING_STEPS - 1`` steps and
  within the gripper's maximum; the narrowest that clears replaces it
  (``fgm_drake.judge``).

numpy only: the compiled finger count (``_compiled.count_openings``) takes
the widths this module gives.
"""

from __future__ import annotations

import numpy as np

# Widths tried when the opening is widened beyond the rectangle.
OPENING_STEPS = 5
_STEPS = np.arange(float(OPENING_STEPS))


def opening_extras(width_m: np.ndarray, margin_m: float, max_opening_m: float) -> np.ndarray:
    """The widths beyond their own (R, OPENING_STEPS) [m] that rectangles
    ``width_m`` (R,) [m] are tried at for the opening to command, widest
    first: ``np.linspace(limit, 0, OPENING_STEPS)`` per rectangle, ``limit``
    the margin or what the gripper's maximum leaves of it; the last, 0, is
    the rectangle's own width."""
    limit = np.minimum(max_opening_m - width_m, margin_m)
    # j (0 - limit) / (steps - 1) + limit, as np.linspace computes it.
    extras = np.multiply.outer(limit / (1 - OPENING_STEPS), _STEPS)
    extras += limit[:, None]
    extras[:, -1] = 0.0
    return extras


def widening_extras(width_m: float, margin_m: float, max_opening_m: float) -> list[float]:
    """The widths beyond its own [m], narrowest first, that a rectangle
    ``width_m`` [m] wide whose fingers land is tried at:
    ``np.linspace(0, margin, OPENING_STEPS)`` without the 0, those within
    the gripper's maximum."""
    return [extra_m for extra_m in np.linspace(0.0, margin_m, OPENING_STEPS)[1:]
            if width_m + extra_m <= max_opening_m]
