"""Objects as they are (issue 32): widths judged on what the pads close on,
a palm that must clear tall neighbours, and the top layer of a tall or
hollow object, on synthetic views with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fgm_drake import PlannerConfig, plan_grasp
from fgm_drake.config import GripperSpec
from fgm_drake.rectangle import RectangleBatch, rectangles_from_gaussians
from fgm_drake.scene import GRIP_CLEARANCE_M, ObjectScene
from fgm_drake.search import _single_gaussian
from fgm_drake.synthetic import Footprint, Placement, box, ellipse, hole, render, render_objects

# Our setup's rules (scenarios/paper.yaml), with the paper's and each alone.
OURS = PlannerConfig(finger_check="hidden", selection="hold", round_turns=12,
                     width_rule="grip", palm_check=True, top_layer_depth_m=0.025)
PAPER_WIDTHS = OURS.replace(width_rule="ellipse", top_layer_depth_m=0.0)


def _square(side_m: float, height_m: float) -> Footprint:
    return Footprint(f"square_{side_m}", (box(0, 0, side_m, side_m),), height_m, (40, 90, 200))


@pytest.mark.parametrize("side_m", [0.075, 0.08, 0.09])
def test_grip_width_is_the_side_of_a_square_not_its_ellipse(side_m: float) -> None:
    """The K = 1 rectangle of a square box's top, too wide for the gripper
    (the paper's Eq. 21 width is about 1.45 times the side), refitted to
    what the pads close on, is the side plus the clearance on either side."""
    scene_view = render(_square(side_m, 0.05), tilt_rad=0.4, yaw_rad=0.3, depth_noise=True,
                        seed=2)
    scene = ObjectScene.from_mask(scene_view.true_mask, scene_view.depth,
                                  scene_view.intrinsics, config=OURS)
    mean, covariance = _single_gaussian(scene.points_px, OURS.reg_covar)
    (paper,) = rectangles_from_gaussians(mean[None], covariance[None], OURS.width_scale,
                                         OURS.height_ratio)
    (source, gripped), = scene.grip_rectangles([paper], OURS)
    assert source == 0
    measured = scene.measure(RectangleBatch.of([paper, gripped]), OURS)
    paper_m, grip_m = measured.width_m.tolist()
    # Across the square's sides (the minor axis of a square is any axis: the
    # closing line may cross it up to the diagonal's length).
    assert side_m + 2 * GRIP_CLEARANCE_M - 0.004 <= grip_m
    assert grip_m <= side_m * math.sqrt(2) + 2 * GRIP_CLEARANCE_M + 0.004
    assert paper_m > 1.3 * side_m


def test_a_rectangle_the_paper_accepts_stands_and_a_refused_one_is_refitted() -> None:
    """A 4 cm box's K = 1 rectangle is feasible as it is: the plan under the
    grip rule is the paper's; a 12 x 7.5 cm box's is too wide across its
    short side (Eq. 21: 10.8 cm) and its refit (8.5 cm) wins."""
    view = render(_square(0.04, 0.05), tilt_rad=0.4, depth_noise=True, seed=2)
    paper = plan_grasp(view.true_mask, view.depth, view.intrinsics, config=PAPER_WIDTHS)
    ours = plan_grasp(view.true_mask, view.depth, view.intrinsics, config=OURS)
    assert paper.found and ours.candidates == paper.candidates
    brick = Footprint("brick", (box(0, 0, 0.12, 0.075),), 0.05, (40, 90, 200))
    view = render(brick, tilt_rad=0.4, yaw_rad=0.5, depth_noise=True, seed=2)
    ours = plan_grasp(view.true_mask, view.depth, view.intrinsics, config=OURS)
    assert ours.found, ours.reason
    too_wide, refit = ours.candidates[:2]
    assert too_wide.rejected.startswith("too wide") and refit.feasible
    assert (too_wide.k, too_wide.component) == (refit.k, refit.component) == (1, 0)


def test_an_8_cm_box_is_grasped_under_the_grip_rule_and_refused_under_the_paper_s() -> None:
    view = render(_square(0.08, 0.06), tilt_rad=0.4, depth_noise=True, seed=4)
    paper = plan_grasp(view.true_mask, view.depth, view.intrinsics, config=PAPER_WIDTHS)
    ours = plan_grasp(view.true_mask, view.depth, view.intrinsics, config=OURS)
    assert not paper.found and "too wide" in paper.reason
    assert ours.found, ours.reason
    gripper = GripperSpec()
    assert 0.08 <= ours.grasp.opening_m <= gripper.max_opening_m
    assert ours.grasp.candidate.width_m < 0.08 * math.sqrt(2) + 2 * GRIP_CLEARANCE_M


def _cup_view(tilt_rad: float):
    """A cup 12 cm across (too wide to grasp across), 8 cm tall, its wall
    6 mm thick, with a 6 mm bottom: the whole cup is the object's mask."""
    wall = Footprint("cup_wall", (ellipse(0, 0, 0.06, 0.06), hole(ellipse(0, 0, 0.054, 0.054))),
                     0.08, (200, 60, 60))
    bottom = Footprint("cup_bottom", (ellipse(0, 0, 0.054, 0.054),), 0.006, (200, 60, 60))
    return render_objects([Placement(wall), Placement(bottom)], tilt_rad=tilt_rad,
                          depth_noise=True, seed=3)


@pytest.mark.parametrize("tilt_rad", [0.0, 0.5])
def test_a_cup_too_wide_to_grasp_across_is_grasped_by_its_wall(tilt_rad: float) -> None:
    view = _cup_view(tilt_rad)
    plan = plan_grasp(view.true_labels > 0, view.depth, view.intrinsics, config=OURS)
    assert plan.found, plan.reason
    X_WG = view.X_WC @ plan.grasp.X_CG
    # The grasp's centre on the wall (radius 5.4-6 cm) at the wall's top,
    # closing across it: one finger inside the cup, one outside.
    radius_m = math.hypot(X_WG[0, 3], X_WG[1, 3])
    assert 0.048 <= radius_m <= 0.066
    closing_W = X_WG[:3, 1]
    radial_W = X_WG[:3, 3] * np.array([1.0, 1.0, 0.0]) / radius_m
    assert abs(closing_W @ radial_W) > math.cos(math.radians(30))
    assert plan.grasp.candidate.width_m < 0.05
    assert 0.05 <= X_WG[2, 3] <= 0.08


def test_a_palm_over_a_tall_neighbour_is_refused() -> None:
    """A low bar with a 20 cm tall box 4 cm beside it: every grasp across
    the bar puts the palm (15 cm along the closing line) over the box."""
    bar = Footprint("bar", (box(0, 0, 0.10, 0.02),), 0.02, (200, 40, 40))
    tower = Footprint("tower", (box(0, 0, 0.10, 0.03),), 0.20, (40, 200, 40))
    view = render_objects([Placement(bar), Placement(tower, y_m=0.045)], depth_noise=True,
                          seed=5)
    mask, neighbour = view.true_labels == 1, view.true_labels == 2
    without = plan_grasp(mask, view.depth, view.intrinsics,
                         config=OURS.replace(palm_check=False), obstacles=neighbour)
    assert without.found, without.reason
    refused = plan_grasp(mask, view.depth, view.intrinsics, config=OURS, obstacles=neighbour)
    assert not refused.found
    assert "palm meets the object" in refused.reason


def test_the_top_layer_keeps_the_top_and_drops_what_lies_lower() -> None:
    view = _cup_view(0.5)
    mask = view.true_labels > 0
    scene = ObjectScene.from_mask(mask, view.depth, view.intrinsics, config=OURS)
    layer = scene.top_layer(mask, view.depth, 0.025)
    assert not layer[view.true_labels == 2].any()
    wall = view.true_labels == 1
    assert layer[wall].mean() > 0.95


def test_grip_settings_are_checked() -> None:
    with pytest.raises(ValueError, match="width_rule"):
        PlannerConfig(width_rule="measured")
    with pytest.raises(ValueError, match="palm_check"):
        PlannerConfig(palm_check="yes")
    with pytest.raises(ValueError, match="top_layer_depth_m"):
        PlannerConfig(top_layer_depth_m=-0.01)
    with pytest.raises(ValueError, match="finger_length_m"):
        GripperSpec(finger_length_m=0.0)


def _spatula_view():
    """A spatula lying flat: a 6 x 8 cm blade and a neck 3 mm thick, a
    handle 2.2 x 12 cm and 16 mm thick (the concave set's spatula)."""
    blade = Footprint("blade", (box(-0.065, 0, 0.08, 0.06), box(-0.01, 0, 0.03, 0.015)),
                      0.003, (220, 120, 20))
    handle = Footprint("handle", (box(0.055, 0, 0.12, 0.022),), 0.016, (220, 120, 20))
    return render_objects([Placement(blade), Placement(handle)], tilt_rad=0.5,
                          depth_noise=True, seed=7)


def _held_m(scene: ObjectScene, candidate) -> float:
    """What the pads of ``candidate``'s grasp hold of the object's side [m]."""
    (held,) = scene.held_heights(RectangleBatch.of([candidate.rectangle]),
                                 np.array([candidate.top_height_m]),
                                 np.array([candidate.fingertip_height_m]))
    return float(held)


def test_a_thin_blade_comes_after_a_handle_the_pads_can_hold() -> None:
    view = _spatula_view()
    mask = view.true_labels > 0
    held = OURS.replace(min_grip_height_m=0.0025)
    scene = ObjectScene.from_mask(mask, view.depth, view.intrinsics, config=held)
    plan = plan_grasp(mask, view.depth, view.intrinsics, config=held)
    assert plan.found, plan.reason
    grasp = plan.grasp.candidate
    assert _held_m(scene, grasp) >= 0.0025
    # The grasp is on the handle: 16 mm tall, the fingertips 2 mm above the table.
    assert _held_m(scene, grasp) > 0.01
    X_WG = view.X_WC @ plan.grasp.X_CG
    assert X_WG[0, 3] > 0.0
    # Without the rule the search keeps a grasp the pads hold by about 1 mm
    # (its first feasible K holds one; the handle comes later).
    thin = plan_grasp(mask, view.depth, view.intrinsics, config=OURS).grasp.candidate
    assert _held_m(scene, thin) < 0.0025


def test_a_part_too_thin_everywhere_is_still_tried() -> None:
    plate = Footprint("plate", (box(0, 0, 0.12, 0.05),), 0.003, (220, 120, 20))
    view = render(plate, tilt_rad=0.5, depth_noise=True, seed=8)
    held = OURS.replace(min_grip_height_m=0.0025)
    plan = plan_grasp(view.true_mask, view.depth, view.intrinsics, config=held)
    same = plan_grasp(view.true_mask, view.depth, view.intrinsics, config=OURS)
    assert plan.found and same.found
    assert plan.grasp.candidate == same.grasp.candidate
