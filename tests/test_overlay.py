"""Plan pictures stay legible for objects from 2 to 20 cm across: the
object is cropped with a margin and scaled up, the whole frame an inset."""

import math

import cv2
import numpy as np
import pytest
from conftest import filled_ellipse_mask

from fgm_drake import plan_grasp
from fgm_drake.overlay import draw_caption, draw_plan, focus_region
from fgm_drake.planner import GraspPlan
from fgm_drake.synthetic import KINECT

DISTANCE_M = 1.0  # the Kinect's distance to the objects in the paper's setup
FRAME = (480, 640)
JAWS = (255, 255, 0)


def _object(length_m, width_m, center_px=(400.0, 200.0)):
    """A filled ellipse of that size on a table at 1 m, its top 2 cm up."""
    to_px = KINECT.fx / DISTANCE_M
    mask = filled_ellipse_mask(FRAME, center_px, length_m * to_px / 2,
                               width_m * to_px / 2, math.radians(25))
    depth = np.full(FRAME, DISTANCE_M, np.float32)
    depth[mask] = DISTANCE_M - 0.02
    color = np.full((*FRAME, 3), 150, np.uint8)
    color[mask] = (120, 40, 160)
    return mask, depth, color


def _outline_extent(picture, inset_from_u):
    """Width and height [px] of the drawn (cyan, anti-aliased) mask outline,
    left of the inset."""
    r, g, b = (picture[:, :inset_from_u, i].astype(int) for i in range(3))
    v, u = np.nonzero((r < 90) & (g > 200) & (b > 200))
    return (u.max() - u.min(), v.max() - v.min()) if u.size else (0, 0)


@pytest.mark.parametrize("length_m, width_m", [(0.02, 0.01), (0.06, 0.03), (0.20, 0.04)])
def test_the_object_fills_the_picture_and_the_frame_is_an_inset(length_m, width_m):
    mask, depth, color = _object(length_m, width_m)
    plan = plan_grasp(mask, depth, KINECT)
    assert plan.found
    picture = draw_plan(plan, mask, color)
    assert picture.shape == (*FRAME, 3)
    inset_from_u = FRAME[1] - FRAME[1] // 4 - 12
    width, height = _outline_extent(picture, inset_from_u)
    # In the whole frame the object is 10-105 px long; here the 2 cm one
    # comes out over 100 px, the 20 cm one over a third of the picture.
    assert max(width, height) > max(100, length_m / 0.2 * FRAME[1] / 3)
    # Nothing of the grasp is cut off: the jaws lie inside the picture, clear of its edges.
    jaws_v, jaws_u = np.nonzero(np.all(picture == JAWS, axis=2)[:, :inset_from_u])
    assert jaws_u.size > 100
    assert jaws_u.min() > 5 and jaws_u.max() < FRAME[1] - 5
    assert jaws_v.min() > 30 and jaws_v.max() < FRAME[0] - 5  # below the caption
    # The inset: the whole frame, small, framed in white at the top right,
    # with the crop marked on it in yellow.
    inset = picture[:FRAME[0] // 3, inset_from_u:]
    assert np.all(inset == (255, 255, 255), axis=2).sum() > 2 * (160 + 120)
    r, g, b = (inset[..., i].astype(int) for i in range(3))
    assert ((r > 200) & (g > 200) & (b < 90)).sum() > 10


def test_without_zoom_or_object_the_whole_frame_is_drawn():
    mask, depth, color = _object(0.05, 0.02)
    plan = plan_grasp(mask, depth, KINECT)
    whole = draw_plan(plan, mask, color, zoom=False)
    width, _ = _outline_extent(whole, FRAME[1])
    assert width == pytest.approx(0.05 * KINECT.fx * math.cos(math.radians(25)), abs=6)
    empty = np.zeros(FRAME, bool)
    nothing = GraspPlan.nothing("no object in view")
    assert focus_region(nothing, empty) is None
    assert draw_plan(nothing, empty, color).shape == (*FRAME, 3)


def test_the_crop_keeps_the_frame_aspect_and_stays_inside_it():
    mask, depth, _ = _object(0.20, 0.04, center_px=(600.0, 25.0))  # at the top-right corner
    plan = plan_grasp(mask, depth, KINECT)
    u0, v0, width, height = focus_region(plan, mask)
    assert width / height == pytest.approx(FRAME[1] / FRAME[0])
    assert u0 >= 0 and v0 >= 0 and u0 + width <= FRAME[1] + 1e-9 and v0 + height <= FRAME[0]


def _white_far_from_black(picture, background, thickness=1):
    """The number of white (text) pixels, and the share of them with no
    dark (outline) pixel within ``thickness + 1`` px: white that meets the
    background directly. A stroke is about ``thickness + 1`` px wide, its
    outline ``thickness`` px, so each white pixel of an outlined text has
    outline that close."""
    grey = picture.min(axis=2)
    size = 2 * (thickness + 1) + 1
    darkest_around = cv2.erode(grey, np.ones((size, size), np.uint8))
    white = grey >= 230
    return int(white.sum()), float(np.mean(darkest_around[white] > background - 60))


@pytest.mark.parametrize("thickness", [1, 2, 3])
def test_the_caption_s_outline_follows_the_text_letter_for_letter(thickness):
    # Drawn as the text again, thicker, the outline drifted along the line
    # (OpenCV spaces bolder letters wider) and "(zoom 2.4x)" was unreadable
    # (docs/plan_overlay.png): 10 % of the white met the background at
    # thickness 1; at 2 and 3 (OpenCV draws 2, 6 and 9 alike) the white
    # covered the whole outline, and all of it did.
    caption = "K=2  S(R)=0.94  opening=78 mm  (zoom 2.4x)"
    image = np.full((40 * thickness, 460 * thickness, 3), 150, np.uint8)
    draw_caption(image, caption, (8, 20 * thickness), 0.55 * thickness, thickness)
    white, bare = _white_far_from_black(image, 150, thickness)
    assert white > 300 * thickness
    assert bare < 0.01


def test_the_plan_picture_s_caption_is_outlined():
    mask, depth, color = _object(0.06, 0.03)
    color[:] = 150
    plan = plan_grasp(mask, depth, KINECT)
    picture = draw_plan(plan, mask, color)
    caption = picture[:30, :FRAME[1] - FRAME[1] // 4 - 12]
    white, bare = _white_far_from_black(caption, 150)
    assert white > 300 and bare < 0.01
