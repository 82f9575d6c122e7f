"""The paper's rules, each pinned at its boundary with literal numbers.

- Eq. 25: a rectangle is feasible only when ``S(R) > tau``, strictly, with
  ``tau = 0.7``: a rectangle scoring exactly tau is rejected, one a float
  above it is accepted; its width may equal the gripper's opening, not
  exceed it; fingers on no object pixel pass the paper's zero overlap.
- Eq. 23-24: the pairs are drawn over the whole outer thirds S1 and S3;
  one pair is the nominal one at -w/3 and w/3.
- Sect. 4.2: the planner's m, tol, max_iter and reg_covar reach its fit.
- Eq. 3: ``||w * (I4 - B4)||_2 > tau`` with the paper's weights, 0.6 for
  each colour channel and 0.4 for depth, on both kernel paths; pixels whose
  distance is worked out by hand fall on the side the weights put them, and
  swapped weights (0.4 / 0.6) flip some of them; a pixel exactly at tau
  stays out (Eq. 2 and 3 alike).
- Sect. 5 (lift it up and keep it stable): ``judge_lift``'s 10 cm success
  rise with both fingers on the object, and its 2 cm "not lifted" line.

The numbers are literals, not the modules' constants, so a changed constant
fails here. Each test was checked against a hand-made single-point bug
(``q > tau`` -> ``q >= tau``; ``width <= opening`` -> ``<``; the overlap's
``<=`` -> ``<``; a third of the width -> a quarter; a mixture setting not
passed on; the foreground's ``>`` -> ``>=``; ``LIFT_SUCCESS_M`` 0.10 -> 0.01;
``NOT_LIFTED_M`` 0.02 -> 0.01; the weights swapped in ``PlannerConfig`` and,
separately, in each path). The tests of the width, the overlap, the thirds,
the mixture settings and the pixel at tau were added for mutants that
survived mutmut 3.10 run over search.py, quality.py, segmentation.py's Eq.
2-3 functions and judge_lift with the numpy kernels (issue 29, item 7).
"""

import math
import sys

import numpy as np
import pytest
from conftest import filled_ellipse_mask

from fgm_drake import GripperSpec, PlannerConfig, plan_grasp
from fgm_drake import scene as scene_module
from fgm_drake.kernels import kernels
from fgm_drake.quality import _batch_pair_coordinates, sample_contact_pairs
from fgm_drake.rectangle import GraspRectangle, RectangleBatch
from fgm_drake.segmentation import _foreground, foreground_distance
from fgm_drake.synthetic import KINECT

PATHS = ["numpy", "numba"]


def _have_numba() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.fixture(params=PATHS)
def path(request):
    """Runs the test on each kernel path (numba skipped when not installed)."""
    if request.param == "numba" and not _have_numba():
        pytest.skip("numba is not installed")
    with kernels(request.param):
        yield request.param


# --- Eq. 25: S(R) > tau --------------------------------------------------------

def _ellipse_scene():
    """A flat ellipse 3 cm tall on a table 0.8 m away: K = 1 is narrow enough
    and its fingers land clear, so only S(R) decides."""
    mask = filled_ellipse_mask((480, 640), (300.0, 250.0), 45.0, 14.0, 0.5)
    depth = np.full(mask.shape, 0.8, np.float32)
    depth[mask] = 0.77
    return mask, depth


def test_a_rectangle_scoring_exactly_tau_is_rejected_and_one_a_float_above_accepted(path):
    mask, depth = _ellipse_scene()
    config = PlannerConfig(k_max=1)
    q = plan_grasp(mask, depth, KINECT, config=config).candidates[0].quality
    assert 0.7 < q < 1.0
    at_tau = plan_grasp(mask, depth, KINECT, config=config.replace(quality_threshold=q))
    assert not at_tau.found
    (candidate,) = at_tau.candidates
    assert candidate.quality == q
    assert candidate.rejected.startswith("quality S(R) = ")
    below = config.replace(quality_threshold=math.nextafter(q, -math.inf))
    just_above = plan_grasp(mask, depth, KINECT, config=below)
    assert just_above.found and just_above.candidates[0].rejected is None
    assert just_above.grasp.candidate.quality == q


@pytest.mark.parametrize("score, feasible", [(0.7, False), (math.nextafter(0.7, 1.0), True),
                                             (0.69, False), (0.71, True)])
def test_the_default_tau_is_the_papers_0_7(monkeypatch, score, feasible):
    """Every rectangle scores ``score`` (S(R) replaced): at the paper's
    tau = 0.7 exactly it is rejected, a float above it accepted."""

    def every_rectangle_scores(batch, window, plane, top, intrinsics, n_pairs, rngs,
                               contact_model):
        return np.full(len(rngs), score)

    monkeypatch.setattr(scene_module, "batch_quality", every_rectangle_scores)
    mask, depth = _ellipse_scene()
    plan = plan_grasp(mask, depth, KINECT, config=PlannerConfig(k_max=1))
    assert plan.candidates[0].quality == score
    assert plan.found is feasible
    if not feasible:
        assert plan.candidates[0].rejected == f"quality S(R) = {score:.3f} <= 0.70"


def test_a_rejected_quality_moves_on_to_k_plus_1(path):
    """No rectangle of K = 1 above tau: the search fits K = 2 (Sect. 4.3)."""
    mask, depth = _ellipse_scene()
    config = PlannerConfig(k_max=1)
    q = plan_grasp(mask, depth, KINECT, config=config).candidates[0].quality
    plan = plan_grasp(mask, depth, KINECT, config=config.replace(k_max=2, quality_threshold=q))
    assert [fit.k for fit in plan.fits] == [1, 2]
    assert plan.candidates[0].k == 1 and plan.candidates[0].rejected is not None
    assert {c.k for c in plan.candidates[1:]} == {2}
    if plan.found:
        assert plan.k == 2 and plan.grasp.candidate.quality > q


def test_a_rectangle_as_wide_as_the_gripper_opens_is_feasible_a_float_wider_is_not(path):
    """Eq. 25's first rule: the width is *at most* the maximum opening."""
    mask, depth = _ellipse_scene()
    config = PlannerConfig(k_max=1)
    width = plan_grasp(mask, depth, KINECT, config=config).candidates[0].width_m
    exactly = plan_grasp(mask, depth, KINECT, GripperSpec(max_opening_m=width), config)
    assert exactly.found and exactly.candidates[0].width_m == width
    narrower = GripperSpec(max_opening_m=math.nextafter(width, -math.inf))
    too_wide = plan_grasp(mask, depth, KINECT, narrower, config)
    assert not too_wide.found
    assert too_wide.candidates[0].rejected.startswith("too wide: ")


def test_fingers_on_no_object_pixel_pass_the_papers_zero_overlap(path):
    """Eq. 25's second rule as the paper states it (no object pixel under a
    finger, ``max_finger_overlap=0``): a rectangle whose finger strips cover
    0 object pixels is feasible."""
    mask, depth = _ellipse_scene()
    plan = plan_grasp(mask, depth, KINECT, config=PlannerConfig(k_max=1, max_finger_overlap=0.0))
    assert plan.candidates[0].finger_overlap_px == 0
    assert plan.found and plan.candidates[0].rejected is None


# --- Eq. 23-24: pairs drawn in S1 and S3, the outer thirds ---------------------

def test_pairs_fill_the_outer_thirds_s1_and_s3():
    """A rectangle 60 px wide and 30 px long at (100, 50), closing along u:
    S1 is u in [70, 90], S3 u in [110, 130], both the whole jaw length v in
    [35, 65]; 2000 draws reach within 0.5 px of every edge."""
    rect = GraspRectangle((100.0, 50.0), 0.0, 60.0, 30.0)
    p1, p2 = sample_contact_pairs(rect, 2000, np.random.default_rng(1))
    batch = RectangleBatch.of([rect])
    s, t = _batch_pair_coordinates(batch, 2000, [(0, 1, 0)])
    b1, b2 = batch.to_image(s, t)[0]
    for first, third in ((p1, p2), (b1, b2)):
        for pixels, (low, high) in ((first, (70.0, 90.0)), (third, (110.0, 130.0))):
            assert low <= pixels[:, 0].min() < low + 0.5
            assert high - 0.5 < pixels[:, 0].max() <= high
            assert 35.0 <= pixels[:, 1].min() < 35.5
            assert 64.5 < pixels[:, 1].max() <= 65.0


def test_one_pair_of_a_batch_is_the_nominal_pair():
    """N = 1: the middles of S1 and S3 on the centre line, s = -w/3 and w/3."""
    batch = RectangleBatch.of([GraspRectangle((100.0, 50.0), 0.0, 60.0, 30.0),
                               GraspRectangle((10.0, 20.0), 0.3, 30.0, 15.0)])
    s, t = _batch_pair_coordinates(batch, 1, [(0,), (1,)])
    np.testing.assert_allclose(s[:, :, 0], [[-20.0, 20.0], [-10.0, 10.0]])
    np.testing.assert_array_equal(t, np.zeros((2, 2, 1)))


# --- Sect. 4.2: the fit the planner makes uses the planner's settings ----------

@pytest.mark.parametrize("setting", [dict(max_iter=1), dict(tol=1e-9), dict(fuzziness=1.5),
                                     dict(reg_covar=50.0)], ids=str)
def test_the_planners_mixture_settings_reach_the_fit(setting):
    """m, tol, max_iter and reg_covar given to the planner change its K = 2
    fit (the defaults, m = 1.2, tol 1e-3, 100 iterations and 1e-3 px^2,
    converge in 2 iterations here): the fit is seeded, so one that ignored
    the setting would be the default's to the last bit."""
    mask, depth = _ellipse_scene()
    config = PlannerConfig(k_min=2, k_max=2)
    default = plan_grasp(mask, depth, KINECT, config=config).fits[0]
    changed = plan_grasp(mask, depth, KINECT, config=config.replace(**setting)).fits[0]
    assert (changed.n_iter != default.n_iter
            or np.abs(changed.covariances - default.covariances).max() > 1e-6)
    if "max_iter" in setting:
        assert changed.n_iter == 1 and not changed.converged


# --- Eq. 3: ||w * (I4 - B4)|| > tau ----------------------------------------------

BACKGROUND_GREY = 127
TABLE_M = 0.8


def _pixels(cases):
    """One row of pixels against a grey (127) table 0.8 m away: each case is
    (colour change per channel [0-255], depth change [m] or None for an
    invalid reading, background depth valid)."""
    n = len(cases)
    background_color = np.full((1, n, 3), BACKGROUND_GREY, np.uint8)
    background_depth = np.full((1, n), TABLE_M, np.float32)
    color = background_color.copy()
    depth = background_depth.copy()
    for i, (change, depth_change, background_valid) in enumerate(cases):
        color[0, i] = np.array(BACKGROUND_GREY) + np.array(change)
        depth[0, i] = np.nan if depth_change is None else TABLE_M - depth_change
        if not background_valid:
            background_depth[0, i] = 0.0
    return color, depth, background_color, background_depth


def _eq3(change, depth_change, background_valid, color_weight=0.6, depth_weight=0.4,
         depth_scale_m=0.01):
    """Eq. 3's distance worked out by hand."""
    colour_sq = sum((c / 255.0) ** 2 for c in change)
    d = 0.0 if depth_change is None or not background_valid else min(
        abs(depth_change) / depth_scale_m, 1.0)
    return math.sqrt(color_weight**2 * colour_sq + depth_weight**2 * d**2)


# (colour change, depth change [m], background depth valid), Eq. 3 distance
# with w = 0.6 / 0.4 and D' = |change| / 1 cm, the verdict at tau = 0.3, and
# the verdict with the weights swapped.
EQ3_CASES = [
    # colour only: 0.6 * 128/255 = 0.3012 > 0.3; 0.4 * 128/255 = 0.201
    (((128, 0, 0), 0.0, True), True, False),
    # 0.6 * 127/255 = 0.2988
    (((127, 0, 0), 0.0, True), False, False),
    # darker counts as lighter: 0.6 * sqrt(2) * 100/255 = 0.333; swapped 0.222
    (((-100, -100, 0), 0.0, True), True, False),
    # depth only: 0.4 * 0.76 = 0.304; swapped 0.6 * 0.76 = 0.456
    (((0, 0, 0), 0.0076, True), True, True),
    # 0.4 * 0.74 = 0.296 stays out; swapped 0.444 is in
    (((0, 0, 0), 0.0074, True), False, True),
    # a hole as deep counts as a bump as tall
    (((0, 0, 0), -0.0076, True), True, True),
    # the L2 norm over the channels: 0.6 * sqrt(2) * 92/255 = 0.3061 (the
    # largest channel alone: 0.216)
    (((92, 92, 0), 0.0, True), True, False),
    # 0.6 * sqrt(3) * 71/255 = 0.2894 (the channels' sum: 0.501)
    (((71, 71, 71), 0.0, True), False, False),
    # colour and depth together: 0.6 * 115/255 = 0.271 and 0.4 * 0.6 = 0.24
    # alone stay out, sqrt(0.271^2 + 0.24^2) = 0.362 is in
    (((115, 0, 0), 0.006, True), True, True),
    (((115, 0, 0), 0.0, True), False, False),
    (((0, 0, 0), 0.006, True), False, True),
    # invalid depth in the image or the background: only colour counts
    (((0, 0, 0), None, True), False, False),
    (((128, 0, 0), None, True), True, False),
    (((0, 0, 0), 0.05, False), False, False),
    (((128, 0, 0), 0.05, False), True, False),
]


def test_eq3_distance_is_the_hand_worked_one():
    cases = [case for case, _, _ in EQ3_CASES]
    images = _pixels(cases)
    distance = foreground_distance(*images, PlannerConfig())
    np.testing.assert_allclose(distance[0], [_eq3(*case) for case in cases], rtol=1e-5)
    # D' is capped at one depth scale: 5 cm weighs as 1 cm.
    capped = foreground_distance(*_pixels([((0, 0, 0), 0.05, True)]), PlannerConfig())
    assert capped[0, 0] == pytest.approx(0.4, rel=1e-6)


def test_eq3_verdicts_follow_the_papers_weights(path):
    cases = [case for case, _, _ in EQ3_CASES]
    expected = [verdict for _, verdict, _ in EQ3_CASES]
    assert [_eq3(*case) > 0.3 for case in cases] == expected  # the table's arithmetic
    foreground = _foreground(*_pixels(cases), PlannerConfig())
    assert foreground[0].tolist() == expected


def test_eq3_with_the_weights_swapped_flips_verdicts(path):
    """Colour 0.4 and depth 0.6 (the paper's weights swapped) would keep a
    pixel of a 7.4 mm height change and drop one of colour change 128/255:
    the verdicts above tell the two apart."""
    cases = [case for case, _, _ in EQ3_CASES]
    swapped = [verdict for _, _, verdict in EQ3_CASES]
    assert [_eq3(*case, color_weight=0.4, depth_weight=0.6) > 0.3 for case in cases] == swapped
    config = PlannerConfig().replace(color_weight=0.4, depth_weight=0.6)
    assert _foreground(*_pixels(cases), config)[0].tolist() == swapped
    assert swapped != [verdict for _, verdict, _ in EQ3_CASES]


@pytest.mark.parametrize("segmentation", ["rgbd", "color"])
def test_a_pixel_exactly_at_tau_is_background(segmentation):
    """Eq. 2 and 3 keep pixels whose distance *exceeds* tau: with tau set to
    a pixel's own distance (a float32, so exactly), it stays out, and one
    float32 below it, it is in. On the numpy path, whose distances
    ``foreground_distance`` gives; the compiled path returns only verdicts."""
    images = _pixels([((128, 0, 0), 0.0, True)])
    config = PlannerConfig(segmentation=segmentation)
    distance = foreground_distance(*images, config)[0, 0]
    assert distance == pytest.approx(0.6 * 128 / 255 if segmentation == "rgbd" else 128 / 255,
                                     rel=1e-6)
    name = "rgbd_threshold" if segmentation == "rgbd" else "color_threshold"
    below = float(np.nextafter(distance, np.float32(-np.inf)))
    with kernels("numpy"):
        assert not _foreground(*images, config.replace(**{name: float(distance)}))[0, 0]
        assert _foreground(*images, config.replace(**{name: below}))[0, 0]


def test_eq3_caps_the_depth_term_at_one_depth_scale(path):
    """A 5 cm rise weighs as 1 cm (0.4): under a threshold of 0.45 it stays out."""
    cases = [((0, 0, 0), 0.05, True), ((0, 0, 0), 0.011, True), ((0, 0, 0), 0.009, True)]
    config = PlannerConfig().replace(rgbd_threshold=0.39)
    assert _foreground(*_pixels(cases), config)[0].tolist() == [True, True, False]
    config = PlannerConfig().replace(rgbd_threshold=0.45)
    assert _foreground(*_pixels(cases), config)[0].tolist() == [False, False, False]


def test_eq2_colour_only_ignores_depth(path):
    """Eq. 2, unweighted, at the project's tau_color = 0.12 (the paper gives
    none): 31/255 = 0.1216 is in, 30/255 = 0.1176 out, depth never counts."""
    cases = [((31, 0, 0), 0.0, True), ((30, 0, 0), 0.0, True), ((0, 0, 0), 0.05, True),
             ((-31, 0, 0), 0.0, True)]
    config = PlannerConfig(segmentation="color")
    assert _foreground(*_pixels(cases), config)[0].tolist() == [True, False, False, True]


# --- judge_lift: lifted 10 cm and held with both fingers ------------------------

@pytest.fixture(scope="module")
def judge_lift():
    pytest.importorskip("pydrake")
    from fgm_drake.systems.grasp_play import judge_lift

    return judge_lift


@pytest.mark.parametrize("rise_at_lift, rise, fingers, outcome", [
    (0.10, 0.10, 2, "success"),
    (0.12, 0.10, 2, "success"),
    (0.0999, 0.0999, 2, "slipped"),
    (0.12, 0.0999, 2, "slipped"),
    # one finger left on it: not held, however high
    (0.15, 0.15, 1, "slipped"),
    (0.15, 0.15, 0, "slipped"),
    # the 2 cm line: the object did not come up / fell back
    (0.0199, 0.0199, 2, "missed"),
    (0.0199, 0.0, 1, "missed"),
    (0.02, 0.0199, 2, "dropped"),
    (0.08, 0.0, 0, "dropped"),
    (0.02, 0.02, 2, "slipped"),
    (0.08, 0.02, 1, "slipped"),
])
def test_judge_lift_outcomes(judge_lift, rise_at_lift, rise, fingers, outcome):
    assert judge_lift(rise_at_lift, rise, fingers, 3.0)[0] == outcome


def test_judge_lift_reasons_give_the_rises_in_cm(judge_lift):
    assert judge_lift(0.12, 0.104, 2, 3.0) == ("success", "lifted 10.4 cm and held for 3 s")
    assert judge_lift(0.0194, 0.0, 2, 3.0) == (
        "missed", "the gripper rose without the object (it rose 1.9 cm)")
    assert judge_lift(0.09, 0.01, 0, 3.0) == (
        "dropped", "lifted 9.0 cm, then fell during the 3 s hold")
    assert judge_lift(0.09, 0.05, 1, 3.0) == (
        "slipped", "the object rose only 5.0 cm (of 10) with 1 finger(s) on it")


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-q"]))
