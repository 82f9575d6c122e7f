"""A picture of a plan, like the paper's Fig. 8.

Drawn on the colour image (or on the mask): the mask outline, every
Gaussian's ellipse (2 standard deviations), every candidate rectangle
(red when rejected, orange when feasible but not chosen), and the chosen
grasp with its opening in green and its jaws in yellow (the paper's Fig. 1
colours), with a caption of K, S(R) and the opening.

A 5 cm object a metre from a Kinect covers about 25 x 15 of the frame's
640 x 480 pixels, too few to read the rectangles. So the picture (the same
size as the frame) shows the object cropped with a margin and scaled up,
drawn at the picture's resolution, and the whole frame as a small inset in
the top-right corner with the crop marked on it.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from fgm_drake.grasp_plan import GraspPlan

# Colours in RGB.
_OUTLINE = (0, 255, 255)
_ELLIPSE = (80, 160, 255)
_REJECTED = (230, 40, 40)
_FEASIBLE = (255, 160, 0)
_OPENING = (0, 230, 0)
_JAWS = (255, 255, 0)
_INSET_FRAME = (255, 255, 255)
_SHIFT_BITS = 4
# The crop leaves this share of the object's size free on each side, plus
# _CROP_PAD_PX pixels, so that rectangles and jaws beyond the silhouette show.
_CROP_MARGIN = 0.35
_CROP_PAD_PX = 8.0
# The crop is never narrower than this [px]: the zoom is at most 640 / 40,
# 16x, so a 2 cm object (about 10 px at 1 m) becomes about 170 px.
_MIN_CROP_WIDTH_PX = 40.0
# Width of the whole-frame inset, as a share of the picture's width.
_INSET_SHARE = 0.25


def _fixed(points: np.ndarray) -> np.ndarray:
    return np.rint(np.asarray(points) * (1 << _SHIFT_BITS)).astype(np.int32)


def _draw_rectangle(image: np.ndarray, corners: np.ndarray, color, thickness: int) -> None:
    cv2.polylines(image, [_fixed(corners)], True, color, thickness, cv2.LINE_AA, _SHIFT_BITS)


def draw_caption(image: np.ndarray, text: str, origin: tuple[int, int], scale: float,
                 thickness: int) -> None:
    """White ``text`` with a black outline ``thickness`` px wide around
    every stroke, so that it reads on any background; drawn into ``image``
    (uint8 RGB) in place.

    The outline is the text's own anti-aliased strokes widened (dilated),
    not the text drawn again thicker: OpenCV (5.1) draws any thickness
    from 2 up as one bold weight, spaced wider than thickness 1 (8 px wider
    over a 45-letter caption at scale 0.55). Drawn so, the outline drifted
    off the text along the line, and its end, "(zoom 2.4x)", was
    unreadable; at twice the frame size it was no wider than the text."""
    text_alpha = np.zeros(image.shape[:2], np.uint8)
    cv2.putText(text_alpha, text, origin, cv2.FONT_HERSHEY_SIMPLEX, scale, 255, thickness,
                cv2.LINE_AA)
    # A disc of radius thickness + 0.5 px (at 1 px, all 8 neighbours).
    offsets = np.arange(-thickness, thickness + 1)
    disc = (offsets[:, None] ** 2 + offsets[None, :] ** 2 <= (thickness + 0.5) ** 2)
    outline_alpha = cv2.dilate(text_alpha, disc.astype(np.uint8))
    for alpha, rgb in ((outline_alpha, (0, 0, 0)), (text_alpha, (255, 255, 255))):
        rows, cols = np.nonzero(alpha)
        if rows.size == 0:
            continue
        box = np.s_[rows.min():rows.max() + 1, cols.min():cols.max() + 1]
        weight = alpha[box][..., None].astype(np.float32) / 255.0
        blended = image[box] * (1.0 - weight) + np.asarray(rgb, np.float32) * weight
        image[box] = np.rint(blended).astype(np.uint8)


def focus_region(
    plan: GraspPlan, mask: np.ndarray
) -> tuple[float, float, float, float] | None:
    """The crop ``(u0, v0, width, height)`` [px] that shows the object, its
    rectangles and a margin, with the frame's aspect ratio; None when there
    is no object or it already fills the frame."""
    frame_h, frame_w = mask.shape
    v, u = np.nonzero(mask)
    if u.size == 0:
        return None
    points = [np.stack([u, v], axis=1).astype(float)]
    points += [c.rectangle.corners() for c in plan.candidates]
    points = np.concatenate(points)
    lo = np.clip(points.min(axis=0), 0, [frame_w - 1, frame_h - 1])
    hi = np.clip(points.max(axis=0) + 1, 1, [frame_w, frame_h])
    size = hi - lo
    width, height = size + 2 * (_CROP_MARGIN * size.max() + _CROP_PAD_PX)
    width = max(width, height * frame_w / frame_h, _MIN_CROP_WIDTH_PX)
    height = width * frame_h / frame_w
    if width >= frame_w:
        return None
    center = (lo + hi) / 2
    u0 = float(np.clip(center[0] - width / 2, 0, frame_w - width))
    v0 = float(np.clip(center[1] - height / 2, 0, frame_h - height))
    return u0, v0, float(width), float(height)


def _draw_inset(image: np.ndarray, frame: np.ndarray, region, thickness: int) -> None:
    """The whole frame, small, in the top-right corner, with the crop marked."""
    height, width = image.shape[:2]
    inset_w = max(16, round(width * _INSET_SHARE))
    inset_h = max(12, round(inset_w * frame.shape[0] / frame.shape[1]))
    scale = inset_w / frame.shape[1]
    inset = cv2.resize(frame, (inset_w, inset_h), interpolation=cv2.INTER_AREA)
    u0, v0, crop_w, crop_h = (c * scale for c in region)
    corner_a = tuple(int(c) for c in _fixed((u0, v0)))
    corner_b = tuple(int(c) for c in _fixed((u0 + crop_w, v0 + crop_h)))
    cv2.rectangle(inset, corner_a, corner_b, _JAWS, thickness, cv2.LINE_AA, _SHIFT_BITS)
    gap = 6 * thickness
    x1, y0 = width - gap, gap
    image[y0:y0 + inset_h, x1 - inset_w:x1] = inset
    cv2.rectangle(image, (x1 - inset_w - 1, y0 - 1), (x1, y0 + inset_h), _INSET_FRAME,
                  thickness)


def draw_plan(
    plan: GraspPlan, mask: np.ndarray, color: np.ndarray | None = None, *, zoom: bool = True
) -> np.ndarray:
    """The overlay, (H, W, 3) uint8 RGB, the size of the frame.

    Parameters
    ----------
    plan : what :func:`fgm_drake.plan_grasp` returned for ``mask``.
    mask : (H, W) bool object mask.
    color : optional (H, W, 3) uint8 RGB image to draw on; else the mask.
    zoom : crop around the object (see :func:`focus_region`) and scale the
        crop up to the frame's size, with the whole frame as an inset; when
        False (or when there is no object), draw on the whole frame.
    """
    if color is None:
        frame = np.where(mask[..., None], 200, 40).astype(np.uint8).repeat(3, axis=2)
    else:
        frame = np.ascontiguousarray(color, dtype=np.uint8)
    frame_h, frame_w = frame.shape[:2]
    line = max(1, round(max(frame_h, frame_w) / 640))
    region = focus_region(plan, mask) if zoom else None
    if region is None:
        zoom_factor, origin = 1.0, np.zeros(2)
        image = frame.copy()
    else:
        zoom_factor, origin = frame_w / region[2], np.array(region[:2])
        to_picture = np.array([[zoom_factor, 0.0, -zoom_factor * origin[0]],
                               [0.0, zoom_factor, -zoom_factor * origin[1]]])
        image = cv2.warpAffine(frame, to_picture, (frame_w, frame_h), flags=cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_REPLICATE)

    def to_picture_px(uv: np.ndarray) -> np.ndarray:
        """Frame pixels (u, v) to picture pixels."""
        return (np.asarray(uv, dtype=float) - origin) * zoom_factor

    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    outline = [_fixed(to_picture_px(c.reshape(-1, 2))).reshape(-1, 1, 2) for c in contours]
    cv2.polylines(image, outline, True, _OUTLINE, line, cv2.LINE_AA, _SHIFT_BITS)

    for fit in plan.fits:
        for mean, covariance in zip(fit.means, fit.covariances, strict=True):
            eigenvalues, eigenvectors = np.linalg.eigh(covariance)
            axes = 2.0 * np.sqrt(np.maximum(eigenvalues[::-1], 0.0)) * zoom_factor
            angle = math.degrees(math.atan2(eigenvectors[1, 1], eigenvectors[0, 1]))
            center = tuple(int(c) for c in _fixed(to_picture_px(mean)))
            cv2.ellipse(image, center, tuple(int(a) for a in _fixed(axes)), angle, 0, 360,
                        _ELLIPSE, line, cv2.LINE_AA, _SHIFT_BITS)
    chosen = plan.grasp.candidate if plan.grasp is not None else None
    for candidate in plan.candidates:
        if candidate is not chosen:
            _draw_rectangle(image, to_picture_px(candidate.rectangle.corners()),
                            _FEASIBLE if candidate.feasible else _REJECTED, line)

    if chosen is not None:
        rect = chosen.rectangle
        corners = to_picture_px(rect.corners())
        width_sides = [corners[[0, 1]], corners[[3, 2]]]
        cv2.polylines(image, _fixed(width_sides), False, _OPENING, 2 * line, cv2.LINE_AA,
                      _SHIFT_BITS)
        jaws = [to_picture_px(jaw) for jaw in rect.jaw_segments()]
        cv2.polylines(image, _fixed(jaws), False, _JAWS, 3 * line, cv2.LINE_AA, _SHIFT_BITS)
        caption = (
            f"K={plan.k}  S(R)={chosen.quality:.2f}  opening={plan.grasp.opening_m * 1000:.0f} mm"
        )
    else:
        caption = f"no feasible grasp up to K={plan.k}"
    if region is not None:
        _draw_inset(image, frame, region, line)
        caption += f"  (zoom {zoom_factor:.1f}x)"
    draw_caption(image, caption, (8, 20 * line), 0.55 * line, line)
    return image
