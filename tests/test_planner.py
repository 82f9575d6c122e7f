import json
import math

import numpy as np
import pytest
from conftest import filled_ellipse_mask

from fgm_drake import CameraIntrinsics, GripperSpec, PlannerConfig, plan_grasp, segment
from fgm_drake.camera import back_project_pixels
from fgm_drake.synthetic import KINECT, Footprint, Placement, box, render_objects

TABLE_DEPTH_M = 0.8
OBJECT_HEIGHT_M = 0.03


def _flat_scene(mask):
    """Top-down depth: a table at 0.8 m and the object's top 3 cm above it."""
    depth = np.full(mask.shape, TABLE_DEPTH_M, np.float32)
    depth[mask] = TABLE_DEPTH_M - OBJECT_HEIGHT_M
    return depth


def _axis_angle_deg(a, b):
    """Angle between two sign-free axes given as angles [rad], in degrees."""
    d = abs(math.remainder(a - b, math.pi))
    return math.degrees(d)


def _plan_synthetic(scene_cache, shape, **kwargs):
    scene = scene_cache(shape, depth_noise=True, **kwargs)
    mask = segment(scene.color, scene.depth, scene.background_color, scene.background_depth)
    return scene, mask, plan_grasp(mask, scene.depth, scene.intrinsics)


def test_filled_ellipse_plans_k1_across_its_minor_axis_with_width_5_sigma():
    major_angle = math.radians(30)
    mask = filled_ellipse_mask((480, 640), (300.0, 250.0), 45.0, 14.0, major_angle)
    plan = plan_grasp(mask, _flat_scene(mask), KINECT)
    assert plan.found and plan.k == 1
    rect = plan.grasp.candidate.rectangle
    # Closing along the minor axis, 90 degrees from the major one.
    assert _axis_angle_deg(rect.angle_rad, major_angle + math.pi / 2) < 1.0
    v, u = np.nonzero(mask)
    points = np.stack([u, v], axis=1).astype(float)
    minor_sigma = math.sqrt(np.linalg.eigvalsh(np.cov(points.T, bias=True))[0])
    assert rect.width_px == pytest.approx(5.0 * minor_sigma, rel=0.01)
    assert rect.height_px == pytest.approx(rect.width_px / 2)
    # 600 of ~2000 pixels are sampled: the mean is within its standard error.
    np.testing.assert_allclose(rect.center_px, (300.0, 250.0), atol=2.0)
    assert plan.grasp.candidate.quality > 0.85
    assert plan.iterations == {1: 0}
    every_pixel = plan_grasp(mask, _flat_scene(mask), KINECT,
                             config=PlannerConfig(max_points=mask.size))
    np.testing.assert_allclose(every_pixel.grasp.candidate.rectangle.center_px, (300.0, 250.0),
                               atol=1e-6)


def test_gripper_pose_is_top_down_at_the_grasp_depth():
    mask = filled_ellipse_mask((480, 640), (300.0, 250.0), 45.0, 14.0, 0.3)
    gripper = GripperSpec(grasp_depth_m=0.012)
    plan = plan_grasp(mask, _flat_scene(mask), KINECT, gripper)
    X_CG = np.asarray(plan.grasp.X_CG)
    R = X_CG[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    # Approach (+z of G) along the camera axis, into the table.
    np.testing.assert_allclose(R[:, 2], [0, 0, 1], atol=1e-6)
    # Fingertips 12 mm below the top surface.
    expected_depth = TABLE_DEPTH_M - OBJECT_HEIGHT_M + 0.012
    assert X_CG[2, 3] == pytest.approx(expected_depth, abs=1e-4)
    # Straight below the top surface seen at the rectangle centre, closing
    # along its axis.
    rect = plan.grasp.candidate.rectangle
    top_depth = TABLE_DEPTH_M - OBJECT_HEIGHT_M
    p_top = back_project_pixels(np.array([rect.center_px]), np.array([top_depth]), KINECT)[0]
    np.testing.assert_allclose(X_CG[:3, 3], p_top + [0.0, 0.0, 0.012], atol=1e-9)
    assert _axis_angle_deg(math.atan2(R[1, 1], R[0, 1]), rect.angle_rad) < 1e-6
    # Opening: the rectangle's width in metres at that depth, plus the full
    # margin, since nothing else is near.
    width_m = rect.width_px * top_depth / KINECT.fx
    assert plan.grasp.candidate.width_m == pytest.approx(width_m, rel=1e-6)
    assert plan.grasp.opening_m == pytest.approx(width_m + gripper.opening_margin_m, rel=1e-6)


def test_tilted_camera_fits_the_table_and_approaches_along_its_normal(scene_cache):
    scene, mask, plan = _plan_synthetic(
        scene_cache, "glue", tilt_rad=math.radians(25), x_m=0.02, yaw_rad=0.5, seed=11
    )
    assert plan.found and plan.support_plane.fitted
    R_WC, p_WC = scene.X_WC[:3, :3], scene.X_WC[:3, 3]
    table_normal_C = R_WC.T @ np.array([0.0, 0.0, 1.0])
    assert np.degrees(np.arccos(plan.support_plane.normal_C @ table_normal_C)) < 1.0
    X_CG = np.asarray(plan.grasp.X_CG)
    p_WG = R_WC @ X_CG[:3, 3] + p_WC
    z_WG = R_WC @ X_CG[:3, 2]
    np.testing.assert_allclose(z_WG, [0, 0, -1], atol=0.02)
    # The glue stick (2.6 cm tall, centred at x = 2 cm) is gripped 1.5 cm below its top.
    np.testing.assert_allclose(p_WG[:2], [0.02, 0.0], atol=0.006)
    assert p_WG[2] == pytest.approx(0.026 - 0.015, abs=0.003)


def test_ring_wider_than_the_gripper_needs_more_than_one_component(scene_cache):
    _, _, plan = _plan_synthetic(scene_cache, "ring", seed=12)
    assert plan.candidates[0].k == 1
    assert plan.candidates[0].rejected.startswith("too wide")
    assert plan.found and plan.k >= 2
    assert plan.grasp.opening_m <= GripperSpec().max_opening_m


def test_opening_margin_stops_where_the_fingers_would_land():
    # A bar to grasp (20 px tall, along u) and a second bar 14 px above it:
    # across the first, the upper finger may open only until it would land
    # on the second; with the second bar gone it opens by the full margin.
    from fgm_drake.planner import Candidate, ObjectScene
    from fgm_drake.rectangle import GraspRectangle

    mask = np.zeros((480, 640), bool)
    mask[230:250, 200:400] = True
    obstacle = np.zeros_like(mask)
    obstacle[203:216, 200:400] = True
    config, gripper = PlannerConfig(), GripperSpec()
    top_depth = TABLE_DEPTH_M - OBJECT_HEIGHT_M
    rect = GraspRectangle((300.0, 240.0), math.pi / 2, 26.0, 13.0)
    width_m = rect.width_px * top_depth / KINECT.fx
    candidate = Candidate(1, 0, rect, width_m, 0.9, 0, OBJECT_HEIGHT_M,
                          OBJECT_HEIGHT_M - gripper.grasp_depth_m, None)
    openings = []
    for scene_mask in (mask | obstacle, mask):
        scene = ObjectScene.from_mask(scene_mask, _flat_scene(scene_mask), KINECT, gripper,
                                      config)
        openings.append(scene.free_opening(candidate, config))
    limited, free = openings
    assert free == pytest.approx(width_m + gripper.opening_margin_m)
    assert width_m <= limited < free
    # The upper finger's outer face stays below the obstacle (row 216).
    px_per_m = KINECT.fx / top_depth
    upper_outer_row = 240.0 - limited * px_per_m / 2 - gripper.finger_thickness_m * px_per_m
    assert upper_outer_row >= 216 - 1


@pytest.mark.parametrize("shape", ["L", "T"])
def test_l_and_t_shapes_are_grasped_across_one_arm(scene_cache, shape):
    scene, mask, plan = _plan_synthetic(scene_cache, shape, seed=13)
    assert plan.found and plan.k >= 2
    rect = plan.grasp.candidate.rectangle
    u, v = (int(round(c)) for c in rect.center_px)
    assert mask[v, u], "the grasp centre lies on the object"
    # Arms lie along the image axes (yaw 0, top-down camera): the closing
    # direction is perpendicular to the arm under the grasp.
    column_run = mask[:, u].sum()
    row_run = mask[v, :].sum()
    arm_along_u = row_run > column_run
    expected = math.pi / 2 if arm_along_u else 0.0
    assert _axis_angle_deg(rect.angle_rad, expected) < 10.0


def test_object_wider_than_the_gripper_everywhere_gives_no_grasp_with_reasons(scene_cache):
    config = PlannerConfig(k_max=4)
    scene = scene_cache("wide_disc", seed=14)
    mask = segment(scene.color, scene.depth, scene.background_color, scene.background_depth)
    plan = plan_grasp(mask, scene.depth, scene.intrinsics, config=config)
    assert not plan.found and plan.grasp is None and plan.k == 4
    assert len(plan.candidates) == 1 + 2 + 3 + 4
    assert all(c.rejected for c in plan.candidates)
    assert "no feasible grasp for K = 1..4" in plan.reason
    data = plan.to_dict()
    assert data["found"] is False and data["grasp"] is None
    assert all(c["rejected"] for c in data["candidates"])


def test_plan_dict_is_json_ready_and_complete(scene_cache):
    _, _, plan = _plan_synthetic(scene_cache, "hammer", seed=15)
    data = json.loads(json.dumps(plan.to_dict()))
    assert data["found"] is True and data["k"] == plan.k
    grasp = data["grasp"]
    for key in ("center_px", "angle_rad", "width_px", "height_px", "quality", "opening_m",
                "X_CG"):
        assert key in grasp
    assert np.asarray(grasp["X_CG"]).shape == (4, 4)
    assert len(data["candidates"]) == sum(range(1, plan.k + 1))
    assert set(data["iterations"]) == {str(k) for k in range(1, plan.k + 1)}
    assert data["timing_ms"]["total"] > 0


def test_plans_are_deterministic_for_a_seed(scene_cache):
    scene = scene_cache("scissors", depth_noise=True, seed=16)
    mask = segment(scene.color, scene.depth, scene.background_color, scene.background_depth)
    config = PlannerConfig(seed=3)
    a = plan_grasp(mask, scene.depth, scene.intrinsics, config=config).to_dict()
    b = plan_grasp(mask, scene.depth, scene.intrinsics, config=config).to_dict()
    a.pop("timing_ms"), b.pop("timing_ms")
    assert a == b


@pytest.mark.parametrize("mixture", ["em", "fuzzy"])
@pytest.mark.parametrize("init", ["kmeans++", "split"])
def test_every_mixture_setting_plans_the_ring(scene_cache, mixture, init):
    scene = scene_cache("ring", depth_noise=True, seed=12)
    mask = segment(scene.color, scene.depth, scene.background_color, scene.background_depth)
    plan = plan_grasp(mask, scene.depth, scene.intrinsics,
                      config=PlannerConfig(mixture=mixture, init=init))
    assert plan.found and plan.k >= 2


def test_bad_inputs_are_named():
    mask = filled_ellipse_mask((480, 640), (300.0, 250.0), 45.0, 14.0, 0.0)
    depth = _flat_scene(mask)
    with pytest.raises(ValueError, match="same size"):
        plan_grasp(mask, depth[:, :-1], KINECT)
    with pytest.raises(ValueError, match="float metres"):
        plan_grasp(mask, (depth * 1000).astype(np.uint16), KINECT)
    with pytest.raises(ValueError, match="bool"):
        plan_grasp(mask.astype(float) * 0.5, depth, KINECT)
    with pytest.raises(ValueError, match=r"shape \(H, W\)"):
        plan_grasp(mask[..., None].repeat(3, 2), depth, KINECT)
    with pytest.raises(ValueError, match="no valid pixel"):
        plan_grasp(mask, np.zeros_like(depth), KINECT)
    with pytest.raises(ValueError, match="0 object pixels"):
        plan_grasp(np.zeros_like(mask), depth, KINECT)
    holes = depth.copy()
    holes[mask] = np.nan
    with pytest.raises(ValueError, match="covers no pixel with valid depth"):
        plan_grasp(mask, holes, KINECT)
    with pytest.raises(ValueError, match="intrinsics are for 320x240"):
        plan_grasp(mask, depth, CameraIntrinsics(525, 525, 160, 120, 320, 240))
    with pytest.raises(ValueError, match="k_min"):
        PlannerConfig(k_min=3, k_max=2)
    with pytest.raises(ValueError, match="fuzziness must be > 1"):
        PlannerConfig(fuzziness=1.0)
    with pytest.raises(ValueError, match="mixture must be one of"):
        PlannerConfig(mixture="kmeans")
    with pytest.raises(ValueError, match="selection must be one of"):
        PlannerConfig(selection="best")


def test_hidden_check_sees_the_space_behind_the_object():
    # A bar 3 cm tall far right of the image centre, seen straight down: the
    # camera's rays graze past its right side, so the space there, down to
    # the table, is hidden. A finger just right of the bar may land in it;
    # one just left of it sees free table.
    from fgm_drake.planner import ObjectScene
    from fgm_drake.rectangle import GraspRectangle, RectangleBatch

    mask = np.zeros((480, 640), bool)
    mask[200:280, 560:580] = True
    gripper = GripperSpec()
    rect = RectangleBatch.of([GraspRectangle((570.0, 240.0), 0.0, 22.0, 13.0)])
    finger_px = np.array([gripper.finger_thickness_m * KINECT.fx
                          / (TABLE_DEPTH_M - OBJECT_HEIGHT_M)])
    top = np.array([OBJECT_HEIGHT_M])
    fingertips = top - gripper.grasp_depth_m
    overlaps = {}
    for check in ("points", "hidden"):
        config = PlannerConfig(finger_check=check)
        scene = ObjectScene.from_mask(mask, _flat_scene(mask), KINECT, gripper, config)
        overlaps[check], area = scene.finger_overlaps(rect, finger_px, top, fingertips, check)
    assert overlaps["points"][0] == 0
    assert overlaps["hidden"][0] > 0.03 * area[0]


def test_hidden_samples_lie_on_the_camera_rays_down_to_the_support():
    from fgm_drake.scene import HIDDEN_STEP_M, ObjectScene

    mask = np.zeros((480, 640), bool)
    mask[200:280, 560:580] = True
    depth = _flat_scene(mask)
    scene = ObjectScene.from_mask(mask, depth, KINECT, GripperSpec(),
                                  PlannerConfig(finger_check="hidden"))
    u, v = scene.object_uv.T.astype(int)
    points = back_project_pixels(scene.object_uv, depth[v, u], KINECT)
    in_plane, heights = scene.hidden_points(points)
    # Every 3 mm of height below each 3 cm top, down to the table (10 each).
    per_point = int(round(OBJECT_HEIGHT_M / HIDDEN_STEP_M))
    assert len(heights) == per_point * len(points)
    assert heights.min() == pytest.approx(0.0, abs=1e-6)
    assert heights.max() == pytest.approx(OBJECT_HEIGHT_M - HIDDEN_STEP_M, abs=1e-6)
    # Each sample is its point pushed along the camera ray to that height.
    first = points[0]
    k = np.arange(1, per_point + 1)
    t = k * HIDDEN_STEP_M / -(first @ scene.plane.normal_C)
    expected = (first[None] * (1 + t)[:, None]) @ scene.plane_basis
    np.testing.assert_allclose(in_plane[:per_point], expected, atol=1e-9)
    np.testing.assert_allclose(heights[:per_point],
                               scene.object_heights[0] - k * HIDDEN_STEP_M, atol=1e-9)


def test_hidden_check_opens_wider_rather_than_give_up():
    # The bar of the test above, planned whole: with the hidden space
    # counted, the first rectangle's far finger would land in it, so the
    # planner opens the rectangle wider until both fingers clear.
    mask = np.zeros((480, 640), bool)
    mask[200:280, 560:580] = True
    plans = {check: plan_grasp(mask, _flat_scene(mask), KINECT, GripperSpec(),
                               PlannerConfig(finger_check=check))
             for check in ("points", "hidden")}
    assert plans["points"].found and plans["hidden"].found
    seen, hidden = (plans[c].grasp.candidate for c in ("points", "hidden"))
    assert hidden.k == seen.k == 1
    assert seen.width_m < hidden.width_m <= seen.width_m + GripperSpec().opening_margin_m
    assert hidden.finger_overlap_px == 0


@pytest.mark.parametrize(("gap_m", "clear"), [(0.004, False), (0.03, True)])
def test_a_neighbour_under_a_finger_makes_the_grasp_infeasible(gap_m, clear):
    # A 3 cm wide bar and a taller wall beside it, along the bar's closing
    # direction: 4 mm apart a finger would come down on the wall.
    bar = Footprint("bar", (box(0.0, 0.0, 0.08, 0.03),), 0.04, (200, 60, 60))
    wall = Footprint("wall", (box(0.0, 0.0, 0.12, 0.03),), 0.10, (60, 60, 200))
    scene = render_objects([Placement(bar), Placement(wall, y_m=0.03 + gap_m)],
                           tilt_rad=0.3, distance_m=0.8)
    labels = scene.true_labels
    config = PlannerConfig(finger_check="hidden")
    alone = plan_grasp(labels == 1, scene.depth, scene.intrinsics, config=config)
    beside = plan_grasp(labels == 1, scene.depth, scene.intrinsics, config=config,
                        obstacles=labels == 2)
    assert alone.found
    assert beside.found == clear
    if clear:
        np.testing.assert_allclose(beside.grasp.X_CG, alone.grasp.X_CG)
    else:
        assert "finger lands" in beside.reason
    with pytest.raises(ValueError, match="obstacles must be bool"):
        plan_grasp(labels == 1, scene.depth, scene.intrinsics, obstacles=labels)


def test_hold_selection_passes_over_a_grasp_at_full_opening(scene_cache):
    # The synthetic pliers: K = 1 closes across the spread handles at the
    # gripper's full opening; "hold" looks two K further and takes a
    # narrower grasp, while the default stays the paper's.
    scene = scene_cache("pliers", seed=0, depth_noise=True)
    mask = segment(scene.color, scene.depth, scene.background_color, scene.background_depth)
    gripper = GripperSpec()
    plans = {selection: plan_grasp(mask, scene.depth, scene.intrinsics, gripper,
                                   PlannerConfig(finger_check="hidden", selection=selection))
             for selection in ("paper", "hold")}
    default = plan_grasp(mask, scene.depth, scene.intrinsics, gripper,
                         PlannerConfig(finger_check="hidden"))
    assert default.to_dict()["grasp"] == plans["paper"].to_dict()["grasp"]
    paper, hold = plans["paper"], plans["hold"]
    assert paper.k == 1 and paper.grasp.opening_m == pytest.approx(gripper.max_opening_m)
    assert hold.found and hold.k == hold.grasp.candidate.k >= 2
    assert hold.grasp.opening_m < gripper.max_opening_m - 0.01
    assert max(c.k for c in hold.candidates) == 1 + PlannerConfig().hold_extra_k
    assert hold.reason.startswith("holding grasp at K = ")


@pytest.mark.parametrize("selection", ["hold", "hold_centroid"])
def test_hold_selection_keeps_a_single_components_grasp(selection):
    # An ellipse well within the gripper: every K's rectangles leave a
    # margin, K = 1 closes through the centroid, so both rules keep it.
    mask = filled_ellipse_mask((480, 640), (300.0, 250.0), 45.0, 14.0, 0.3)
    paper = plan_grasp(mask, _flat_scene(mask), KINECT)
    hold = plan_grasp(mask, _flat_scene(mask), KINECT,
                      config=PlannerConfig(selection=selection))
    assert hold.grasp.candidate.k == paper.grasp.candidate.k == 1
    assert hold.to_dict()["grasp"] == paper.to_dict()["grasp"]


def test_centroid_offset_is_the_closing_lines_distance_from_the_centroid():
    from fgm_drake.planner import ObjectScene
    from fgm_drake.rectangle import GraspRectangle, RectangleBatch

    mask = filled_ellipse_mask((480, 640), (300.0, 250.0), 45.0, 14.0, 0.0)
    config = PlannerConfig(max_points=mask.size)
    scene = ObjectScene.from_mask(mask, _flat_scene(mask), KINECT, GripperSpec(), config)
    # Closing along v (angle 90 deg) through the centre, and 20 px along u off it.
    rects = RectangleBatch.of([GraspRectangle((300.0, 250.0), math.pi / 2, 40.0, 20.0),
                               GraspRectangle((320.0, 250.0), math.pi / 2, 40.0, 20.0)])
    offsets = scene.centroid_offsets_m(rects, np.full(2, OBJECT_HEIGHT_M))
    metres_per_px = (TABLE_DEPTH_M - OBJECT_HEIGHT_M) / KINECT.fx
    assert offsets[0] == pytest.approx(0.0, abs=0.3 * metres_per_px)
    assert offsets[1] == pytest.approx(20 * metres_per_px, rel=0.02)


def test_turned_rectangles_are_as_wide_as_eq21_along_their_own_axes():
    from fgm_drake.rectangle import axis_ratios, rectangle_from_gaussian, turned_rectangles

    sigma_minor, sigma_major = 10.0, 12.0
    covariance = np.diag([sigma_major ** 2, sigma_minor ** 2])
    rect = rectangle_from_gaussian(np.array([300.0, 200.0]), covariance)
    np.testing.assert_allclose(axis_ratios(np.stack([covariance, np.diag([4.0, 0.0])])),
                               [sigma_minor / sigma_major, 0.0])
    turned = turned_rectangles(rect, covariance, 4)
    assert len(turned) == 3
    assert [t.center_px for t in turned] == [rect.center_px] * 3
    for j, t in enumerate(turned, start=1):
        assert _axis_angle_deg(t.angle_rad, rect.angle_rad) == pytest.approx(
            min(45.0 * j, 180.0 - 45.0 * j))
        axis = t.closing_axis
        assert t.width_px == pytest.approx(2.5 * 2 * math.sqrt(axis @ covariance @ axis))
        assert t.height_px == pytest.approx(0.5 * t.width_px)
    # Turned by 90 deg, it closes along the major axis.
    assert turned[1].width_px == pytest.approx(2.5 * 2 * sigma_major)
    assert turned_rectangles(rect, covariance, 1) == []


def test_a_round_outline_is_grasped_along_a_turned_axis_when_its_own_lands():
    # A 5 x 5.4 cm block with a taller neighbour 1 cm off each side: the
    # block's Gaussian is round (axis ratio 0.93), and a rectangle along a
    # side lands a finger on a neighbour at every K. Turned rectangles
    # find the diagonal.
    block = Footprint("block", (box(0.0, 0.0, 0.05, 0.054),), 0.03, (200, 60, 60))
    post = Footprint("post", (box(0.0, 0.0, 0.03, 0.03),), 0.06, (60, 60, 200))
    scene = render_objects(
        [Placement(block)]
        + [Placement(post, x_m=dx, y_m=dy) for dx, dy in
           ((0.05, 0.0), (-0.05, 0.0), (0.0, 0.052), (0.0, -0.052))],
        distance_m=0.8)
    labels = scene.true_labels
    plans = {turns: plan_grasp(labels == 1, scene.depth, scene.intrinsics,
                               config=PlannerConfig(finger_check="hidden", round_turns=turns),
                               obstacles=labels > 1)
             for turns in (1, 12)}
    assert not plans[1].found
    assert "finger lands" in plans[1].reason
    turned = plans[12]
    assert turned.found and turned.k == 1
    # Twelve rectangles of the one round component at K = 1, the paper's first.
    k1 = [c for c in turned.candidates if c.k == 1]
    assert len(k1) == 12 and {c.component for c in k1} == {0}
    assert k1[0].rectangle == plans[1].candidates[0].rectangle
    # The block's sides lie along the image axes: the grasp is diagonal.
    angle = turned.grasp.candidate.rectangle.angle_rad
    assert min(_axis_angle_deg(angle, math.pi / 4), _axis_angle_deg(angle, -math.pi / 4)) < 16.0


def test_round_turns_and_ratio_are_checked():
    with pytest.raises(ValueError, match="round_turns"):
        PlannerConfig(round_turns=0)
    with pytest.raises(ValueError, match="round_axis_ratio"):
        PlannerConfig(round_axis_ratio=1.5)


def test_the_support_plane_is_fitted_around_the_neighbours_not_on_them():
    # A block with two low neighbours 1 cm off a side and an end, seen
    # straight down (low enough for the fingers to pass over): a plane
    # fitted to the ring of pixels around the block takes in their tops and
    # tilts by 5 deg, and the approach with it. Given as obstacles, they are
    # left out.
    from fgm_drake.scene import ObjectScene

    block = Footprint("block", (box(0.0, 0.0, 0.08, 0.03),), 0.03, (200, 60, 60))
    slab = Footprint("slab", (box(0.0, 0.0, 0.08, 0.04),), 0.012, (60, 60, 200))
    scene = render_objects([Placement(block), Placement(slab, y_m=0.045),
                            Placement(slab, x_m=0.10)], distance_m=0.9)
    labels = scene.true_labels
    table_normal_C = scene.X_WC[:3, :3].T @ np.array([0.0, 0.0, 1.0])

    def plane_error_deg(obstacles):
        measured = ObjectScene.from_mask(labels == 1, scene.depth, scene.intrinsics,
                                         obstacles=obstacles)
        return math.degrees(math.acos(min(1.0, abs(measured.plane.normal_C @ table_normal_C))))

    assert plane_error_deg(None) > 4.0
    assert plane_error_deg(labels > 1) < 0.5
    plan = plan_grasp(labels == 1, scene.depth, scene.intrinsics, obstacles=labels > 1)
    assert plan.found
    approach_C = plan.grasp.X_CG[:3, 2]
    assert math.degrees(math.acos(-approach_C @ table_normal_C)) < 0.5
