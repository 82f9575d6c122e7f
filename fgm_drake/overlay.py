"""A picture of a plan, like the paper's Fig. 8.

Drawn on the colour image (or on the mask): the mask outline, every
Gaussian's ellipse (2 standard deviations), every candidate rectangle
(red when rejected, orange when feasible but not chosen), and the chosen
grasp with its opening in green and its jaws in yellow (the paper's Fig. 1
colours), with a caption of K, S(R) and the opening.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from fgm_drake.planner import GraspPlan
from fgm_drake.rectangle import GraspRectangle

# Colours in RGB.
_OUTLINE = (0, 255, 255)
_ELLIPSE = (80, 160, 255)
_REJECTED = (230, 40, 40)
_FEASIBLE = (255, 160, 0)
_OPENING = (0, 230, 0)
_JAWS = (255, 255, 0)
_SHIFT_BITS = 4


def _fixed(points: np.ndarray) -> np.ndarray:
    return np.rint(np.asarray(points) * (1 << _SHIFT_BITS)).astype(np.int32)


def _draw_rectangle(image: np.ndarray, rect: GraspRectangle, color, thickness: int) -> None:
    cv2.polylines(
        image, [_fixed(rect.corners())], True, color, thickness, cv2.LINE_AA, _SHIFT_BITS
    )


def draw_plan(
    plan: GraspPlan, mask: np.ndarray, color: np.ndarray | None = None
) -> np.ndarray:
    """The overlay, (H, W, 3) uint8 RGB.

    Parameters
    ----------
    plan : what :func:`fgm_drake.plan_grasp` returned for ``mask``.
    mask : (H, W) bool object mask.
    color : optional (H, W, 3) uint8 RGB image to draw on; else the mask.
    """
    if color is None:
        image = np.where(mask[..., None], 200, 40).astype(np.uint8).repeat(3, axis=2)
    else:
        image = np.ascontiguousarray(color, dtype=np.uint8).copy()
    scale = max(1, round(max(image.shape[:2]) / 640))

    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(image, contours, -1, _OUTLINE, scale, cv2.LINE_AA)

    for fit in plan.fits:
        for mean, covariance in zip(fit.means, fit.covariances, strict=True):
            eigenvalues, eigenvectors = np.linalg.eigh(covariance)
            axes = 2.0 * np.sqrt(np.maximum(eigenvalues[::-1], 0.0))
            angle = math.degrees(math.atan2(eigenvectors[1, 1], eigenvectors[0, 1]))
            center = tuple(int(c) for c in _fixed(mean))
            cv2.ellipse(image, center, tuple(int(a) for a in _fixed(axes)), angle, 0, 360,
                        _ELLIPSE, 1, cv2.LINE_AA, _SHIFT_BITS)
    chosen = plan.grasp.candidate if plan.grasp is not None else None
    for candidate in plan.candidates:
        if candidate is not chosen:
            _draw_rectangle(
                image, candidate.rectangle, _FEASIBLE if candidate.feasible else _REJECTED, 1
            )

    if chosen is not None:
        rect = chosen.rectangle
        corners = rect.corners()
        width_sides = [corners[[0, 1]], corners[[3, 2]]]
        cv2.polylines(image, _fixed(width_sides), False, _OPENING, 2 * scale, cv2.LINE_AA,
                      _SHIFT_BITS)
        cv2.polylines(image, _fixed(rect.jaw_segments()), False, _JAWS, 3 * scale, cv2.LINE_AA,
                      _SHIFT_BITS)
        caption = (
            f"K={plan.k}  S(R)={chosen.quality:.2f}  opening={plan.grasp.opening_m * 1000:.0f} mm"
        )
    else:
        caption = f"no feasible grasp up to K={plan.k}"
    cv2.putText(image, caption, (8, 20 * scale), cv2.FONT_HERSHEY_SIMPLEX, 0.55 * scale,
                (0, 0, 0), 3 * scale, cv2.LINE_AA)
    cv2.putText(image, caption, (8, 20 * scale), cv2.FONT_HERSHEY_SIMPLEX, 0.55 * scale,
                (255, 255, 255), scale, cv2.LINE_AA)
    return image
