import math

import numpy as np
from conftest import filled_ellipse_mask

from fgm_drake.geometry import SupportPlane
from fgm_drake.quality import MaskWindow, finger_overlap_px, grasp_quality
from fgm_drake.rectangle import GraspRectangle, rectangle_from_gaussian
from fgm_drake.synthetic import KINECT

# The table 0.8 m straight in front of the camera; heights towards the camera.
PLANE = SupportPlane(np.array([0.0, 0.0, -1.0]), 0.8, fitted=True)


def _ellipse_setup(angle=0.0):
    mask = filled_ellipse_mask((480, 640), (320.0, 240.0), 60.0, 18.0, angle)
    return mask, MaskWindow.from_crop(mask, (0, 0), 2.0)


def _quality(rect, window, model="line", seed=0):
    return grasp_quality(rect, window, PLANE, 0.015, KINECT, 100,
                         np.random.default_rng(seed), model)


def test_grasp_across_the_minor_axis_is_nearly_antipodal():
    mask, window = _ellipse_setup()
    rect = GraspRectangle((320.0, 240.0), math.pi / 2, 2.5 * 18.0, 22.5)
    result = _quality(rect, window)
    assert result.quality > 0.9
    assert not result.missed.any()
    # The contacts are on the ellipse's boundary, above and below the centre.
    v = result.contacts_px[:, :, 1]
    assert (v[:, 0] < 240 - 14).all() and (v[:, 1] > 240 + 14).all()


def test_turned_and_shifted_rectangles_score_lower():
    mask, window = _ellipse_setup()
    across = _quality(GraspRectangle((320.0, 240.0), math.pi / 2, 45.0, 22.5), window).quality
    diagonal = _quality(GraspRectangle((320.0, 240.0), math.pi / 4, 45.0, 22.5), window).quality
    near_tip = _quality(GraspRectangle((372.0, 240.0), math.pi / 2, 45.0, 22.5), window).quality
    assert diagonal < across - 0.2
    assert near_tip < across - 0.1


def test_a_rectangle_off_the_object_scores_zero():
    _, window = _ellipse_setup()
    result = _quality(GraspRectangle((100.0, 100.0), 0.0, 40.0, 20.0), window)
    assert result.quality == 0.0 and result.missed.all()


def test_segment_model_scores_points_inside_the_object_themselves():
    # The rectangle's thirds lie partly inside the ellipse: with the paper's
    # literal reading those samples are their own contacts, with weak
    # normals, so the score drops below the line model's.
    _, window = _ellipse_setup()
    rect = GraspRectangle((320.0, 240.0), math.pi / 2, 45.0, 22.5)
    assert _quality(rect, window, "segment").quality < _quality(rect, window, "line").quality


def test_rectangle_from_gaussian_follows_eq_21_22():
    rect = rectangle_from_gaussian(np.array([10.0, 20.0]), np.diag([4.0, 100.0]))
    assert rect.width_px == 2.5 * 2 * 2.0 and rect.height_px == 5.0
    assert abs(math.remainder(rect.angle_rad, math.pi)) < 1e-12  # minor axis = u


def test_finger_strips_count_the_object_pixels_under_them():
    mask = np.zeros((100, 100), bool)
    mask[40:60, 10:90] = True  # a bar along u, 20 px tall
    window = MaskWindow.from_crop(mask, (0, 0), 2.0)
    # Closing along v, jaws outside the bar: free.
    free = GraspRectangle((50.0, 50.0), math.pi / 2, 30.0, 15.0)
    overlap, area = finger_overlap_px(free, window, 4.0)
    assert overlap == 0 and 2 * 4 * 15 <= area <= 2 * 6 * 17
    # Closing along u across the bar's length: the jaws land on it.
    landing = GraspRectangle((50.0, 50.0), 0.0, 30.0, 15.0)
    overlap, area = finger_overlap_px(landing, window, 4.0)
    # Two strips 4 px wide and 15 px long, both fully on the bar: every
    # pixel they rasterise to is an object pixel.
    everything = MaskWindow.from_crop(np.ones_like(mask), (0, 0), 2.0)
    assert overlap == finger_overlap_px(landing, everything, 4.0)[0]
    assert area == 2 * 4 * 15 and area <= overlap <= 2 * 6 * 17


def test_one_pair_is_the_nominal_pair_on_the_centre_line():
    from fgm_drake.quality import sample_contact_pairs

    rect = GraspRectangle((100.0, 50.0), 0.0, 60.0, 30.0)
    p1, p2 = sample_contact_pairs(rect, 1, np.random.default_rng(0))
    np.testing.assert_allclose(p1, [[80.0, 50.0]])
    np.testing.assert_allclose(p2, [[120.0, 50.0]])
    p1, p2 = sample_contact_pairs(rect, 500, np.random.default_rng(0))
    assert (p1[:, 0] >= 70).all() and (p1[:, 0] <= 90).all()
    assert (p2[:, 0] >= 110).all() and (p2[:, 0] <= 130).all()
    assert np.ptp(p1[:, 1]) > 25  # spread over the jaw length
