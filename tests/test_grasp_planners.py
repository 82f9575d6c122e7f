"""The common planner interface, ours behind it, and the two peers on rendered views."""

import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform

from fgm_drake.models.dimensions import TABLE_TOP_Z_M
from fgm_drake.systems.antipodal import AntipodalConfig, AntipodalGraspPlanner
from fgm_drake.systems.contact_graspnet import (
    PANDA_GRIPPER_DEPTH_M,
    PEERS_PYTHON_VARIABLE,
    WORKER_SCRIPT,
    X_PG,
    ContactGraspNetConfig,
    ContactGraspNetPlanner,
    ContactGraspNetWorker,
    PeersEnvironmentMissing,
    panda_to_tool_frame,
    peers_environment_missing,
    peers_python,
)
from fgm_drake.systems.grasp_planners import (
    GRASP_PLANNERS,
    GraspPlanner,
    GripperBoxes,
    closing_line_depth_m,
    make_grasp_planner,
    observation_from_setup,
)
from fgm_drake.systems.scenario import load_scenario
from fgm_drake.systems.station import MakeGraspStation
from fgm_drake.systems.trial_records import TrialSpec
from fgm_drake.systems.trials import setup_trial

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = load_scenario(ROOT / "scenarios" / "paper.yaml", "table2")


def _planned(name: str, trial: int = 0):
    """The first trial's views of ``name`` (no physics: placed, not settled)
    and their observation."""
    index = SCENARIO.object_labels().index(name)
    setup = setup_trial(MakeGraspStation(SCENARIO, SCENARIO.objects[index]),
                        TrialSpec(name, index, trial), simulate=False)
    return setup, observation_from_setup(setup)


@pytest.fixture(scope="module")
def glue():
    return _planned("glue")


@pytest.fixture(scope="module")
def flashlight():
    return _planned("flashlight")


def _lowest_gripper_z_m(X_WG: RigidTransform, opening_m: float) -> float:
    corners_G = GripperBoxes().corners(opening_m)
    return float(np.min((X_WG @ corners_G.T)[2]))


@pytest.mark.parametrize("view", ["glue", "flashlight"])
def test_antipodal_grasps_across_the_object_clear_of_the_table(view, request):
    planned, observation = request.getfixturevalue(view)
    planner = make_grasp_planner("antipodal", SCENARIO)
    assert isinstance(planner, GraspPlanner)
    grasps = planner.plan(observation)
    assert grasps.found, grasps.reason
    assert 0 < grasps.planning_ms < 5000
    scores = [g.score for g in grasps]
    assert scores == sorted(scores, reverse=True) and 0 < scores[0] <= 1
    best = grasps.best
    X_WG = observation.X_WC @ best.X_CG
    assert 0 < best.opening_m <= SCENARIO.gripper.max_opening_m
    assert closing_line_depth_m(planned.station, planned.context, X_WG, best.opening_m) > 0.003
    assert _lowest_gripper_z_m(X_WG, best.opening_m) >= TABLE_TOP_Z_M + 0.0019
    # From above, within the configured tilt.
    assert -X_WG.rotation().matrix()[2, 2] >= np.cos(AntipodalConfig().max_tilt_rad) - 1e-9


def test_antipodal_is_repeatable_for_a_seed_and_changes_with_it(glue):
    _, trial_observation = glue
    observation = replace(trial_observation, seed=None)  # the configured seed draws
    first = AntipodalGraspPlanner(SCENARIO.gripper, AntipodalConfig(seed=3)).plan(observation)
    again = AntipodalGraspPlanner(SCENARIO.gripper, AntipodalConfig(seed=3)).plan(observation)
    other = AntipodalGraspPlanner(SCENARIO.gripper, AntipodalConfig(seed=4)).plan(observation)
    assert [g.score for g in first] == [g.score for g in again]
    np.testing.assert_array_equal(first.best.X_CG.GetAsMatrix4(),
                                  again.best.X_CG.GetAsMatrix4())
    assert [g.score for g in first] != [g.score for g in other]
    # A trial's own seed, on its observation, wins over the configured one.
    assert trial_observation.seed is not None
    seeded = AntipodalGraspPlanner(SCENARIO.gripper, AntipodalConfig(seed=4)).plan(
        replace(observation, seed=3))
    assert [g.score for g in seeded] == [g.score for g in first]


def test_antipodal_with_an_empty_mask_reports_no_object(glue):
    _, observation = glue
    empty = replace(observation, mask=np.zeros_like(observation.mask))
    grasps = make_grasp_planner("antipodal", SCENARIO).plan(empty)
    assert not grasps.found and "no object in view" in grasps.reason


def test_fgm_behind_the_interface_gives_the_station_target(glue):
    planned, observation = glue
    grasps = make_grasp_planner("fgm", SCENARIO).plan(observation)
    plan = planned.plan
    assert grasps.found and grasps.details.grasp is not None
    assert grasps.best.score == pytest.approx(plan.grasp.candidate.quality)
    assert grasps.best.opening_m == pytest.approx(plan.grasp.opening_m)
    X_WG = planned.station.X_WG(planned.context)
    np.testing.assert_allclose((observation.X_WC @ grasps.best.X_CG).GetAsMatrix4(),
                               X_WG.GetAsMatrix4(), atol=1e-12)
    assert grasps.planning_ms == pytest.approx(grasps.details.timing_ms["total"])


def test_fgm_folds_the_table_plane_correction_into_X_CG(glue):
    planned, observation = glue
    corrected = make_grasp_planner(
        "fgm", load_scenario(ROOT / "scenarios" / "paper.yaml",
                             "table2_calibration_error_table_plane"))
    X_WCb_tilted = observation.X_WC @ RigidTransform([0.0, 0.004, 0.006])
    tilted = replace(observation, X_WC=X_WCb_tilted)
    grasps = corrected.plan(tilted)
    plain = make_grasp_planner("fgm", SCENARIO).plan(tilted)
    # The believed camera was 6 mm off along its axis; the table puts the
    # target back at the true one's height.
    true_z = (observation.X_WC @ plain.best.X_CG).translation()[2]
    assert (X_WCb_tilted @ grasps.best.X_CG).translation()[2] == pytest.approx(true_z, abs=1e-3)
    assert abs((X_WCb_tilted @ plain.best.X_CG).translation()[2] - true_z) > 0.002


def test_every_planner_name_is_known_and_others_are_refused():
    assert GRASP_PLANNERS[:3] == ("fgm", "single_gaussian", "exhaustive")
    with pytest.raises(ValueError, match="unknown grasp planner 'graspit'; choose from fgm"):
        make_grasp_planner("graspit", SCENARIO)
    single = make_grasp_planner("single_gaussian", SCENARIO)
    assert single.name == "single_gaussian" and single._config.k_max == 1


def test_panda_grasp_frame_maps_to_our_tool_frame():
    # The Panda closes along its x and approaches along its z, its
    # fingertips 0.1034 m out; ours closes along y and has its origin there.
    R_PG = X_PG.rotation().matrix()
    np.testing.assert_allclose(R_PG[:, 1], [1, 0, 0])
    np.testing.assert_allclose(R_PG[:, 2], [0, 0, 1])
    np.testing.assert_allclose(X_PG.translation(), [0, 0, 0.1034])
    assert np.linalg.det(R_PG) == pytest.approx(1.0)


def _panda_grasp(contact_W, approach_W, closing_W, width_m) -> RigidTransform:
    """A Panda grasp as Contact-GraspNet builds it (``build_6d_grasps``):
    x the closing direction, z the approach, origin = contact
    - 0.1034 approach + width / 2 closing."""
    x = np.asarray(closing_W, float) / np.linalg.norm(closing_W)
    z = np.asarray(approach_W, float) - (np.asarray(approach_W, float) @ x) * x
    z /= np.linalg.norm(z)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, np.cross(z, x), z
    T[:3, 3] = np.asarray(contact_W) - PANDA_GRIPPER_DEPTH_M * z + width_m / 2 * x
    return RigidTransform(T)


def test_a_known_panda_grasp_puts_its_contact_on_our_pad_part_way_up():
    contact = np.array([0.6, 0.3, TABLE_TOP_Z_M + 0.03])
    approach = np.array([0.3, 0.0, -1.0])  # 17 degrees from straight down
    X_WP = _panda_grasp(contact, approach, [0.0, 1.0, 0.0], 0.05)
    X_WG = panda_to_tool_frame(X_WP, 0.02)
    R_WG = X_WG.rotation().matrix()
    np.testing.assert_allclose(R_WG[:, 1], [0, 1, 0], atol=1e-12)  # we close along y
    np.testing.assert_allclose(R_WG[:, 2], approach / np.linalg.norm(approach), atol=1e-12)
    assert np.linalg.det(R_WG) == pytest.approx(1.0)
    # The contact on our -y pad's line (the Panda's finger at -width/2 along
    # its x), 2 cm up from the fingertips: the grasp's middle is 2.5 cm
    # beyond it along the closing direction.
    np.testing.assert_allclose(X_WG.inverse() @ contact, [0.0, -0.025, -0.02], atol=1e-12)
    # With no depth, our fingertips at the Panda's, as X_PG has them.
    np.testing.assert_allclose(panda_to_tool_frame(X_WP, 0.0).GetAsMatrix4(),
                               (X_WP @ X_PG).GetAsMatrix4(), atol=1e-12)


def _box_points(centre_xy, size, n=25):
    """The visible points of a box on the table: its top and its +x side."""
    sx, sy, sz = size
    u, v = np.meshgrid(np.linspace(-0.5, 0.5, n), np.linspace(-0.5, 0.5, n))
    top = np.column_stack([centre_xy[0] + sx * u.ravel(), centre_xy[1] + sy * v.ravel(),
                           np.full(u.size, TABLE_TOP_Z_M + sz)])
    side = np.column_stack([np.full(u.size, centre_xy[0] + sx / 2), centre_xy[1] + sy * u.ravel(),
                            TABLE_TOP_Z_M + sz * (v.ravel() + 0.5)])
    return np.concatenate([top, side])


def test_a_top_edge_contact_becomes_a_grasp_across_the_box_below_its_top():
    # A 4 cm wide, 3 cm tall box; the network's contact on its top edge
    # (as on our views: the head camera sees the tops), closing across it,
    # its width at the clamp (on our views the width head sits at its limits).
    box = _box_points((0.6, 0.3), (0.10, 0.04, 0.03))
    contact = np.array([0.6, 0.28, TABLE_TOP_Z_M + 0.03])
    X_WP = _panda_grasp(contact, [0.0, 0.0, -1.0], [0.0, 1.0, 0.0], 0.08)
    planner = ContactGraspNetPlanner(SCENARIO.gripper, ContactGraspNetConfig())
    X_WG, opening = planner._our_grasp(X_WP, 0.08, box, TABLE_TOP_Z_M)
    p_WG = X_WG.translation()
    # Centred on the box's points between the pads, opened by the margin.
    assert p_WG[1] == pytest.approx(0.3, abs=1e-9)
    assert opening == pytest.approx(0.04 + SCENARIO.gripper.opening_margin_m)
    # The fingertips below the top, the contact up the pads, clear of the table.
    assert TABLE_TOP_Z_M + SCENARIO.gripper.min_clearance_m <= p_WG[2] < TABLE_TOP_Z_M + 0.02
    assert _lowest_gripper_z_m(X_WG, opening) >= TABLE_TOP_Z_M + 0.0019
    # The old mapping put our fingertips on the contact's level: on the top.
    old = ContactGraspNetPlanner(SCENARIO.gripper, ContactGraspNetConfig(
        contact_depth_m=0.0, centre_on_points=False))
    X_WG_old, _ = old._our_grasp(X_WP, 0.04, box, TABLE_TOP_Z_M)
    assert X_WG_old.translation()[2] == pytest.approx(TABLE_TOP_Z_M + 0.03)


def test_a_grasp_wider_than_our_opening_or_from_below_is_refused():
    planner = ContactGraspNetPlanner(SCENARIO.gripper, ContactGraspNetConfig())
    wide = _box_points((0.6, 0.3), (0.15, 0.15, 0.03))
    contact = np.array([0.6, 0.225, TABLE_TOP_Z_M + 0.03])
    X_WP = _panda_grasp(contact, [0.0, 0.0, -1.0], [0.0, 1.0, 0.0], 0.08)
    assert planner._our_grasp(X_WP, 0.08, wide, TABLE_TOP_Z_M) is None
    box = _box_points((0.6, 0.3), (0.10, 0.04, 0.03))
    sideways = _panda_grasp(np.array([0.6, 0.28, TABLE_TOP_Z_M + 0.03]), [1.0, 0.0, -0.2],
                            [0.0, 1.0, 0.0], 0.04)
    assert planner._our_grasp(sideways, 0.04, box, TABLE_TOP_Z_M) is None


def test_contact_graspnet_without_its_environment_says_run_make_peers(glue, monkeypatch):
    _, observation = glue
    monkeypatch.setenv(PEERS_PYTHON_VARIABLE, str(ROOT / "no-such-venv" / "bin" / "python"))
    assert "run `make peers`" in peers_environment_missing()
    with pytest.raises(PeersEnvironmentMissing, match="run `make peers`"):
        ContactGraspNetPlanner(SCENARIO.gripper).plan(observation)


@pytest.mark.slow
@pytest.mark.peers
@pytest.mark.skipif(peers_environment_missing() is not None,
                    reason="Contact-GraspNet's environment .venv-peers is missing "
                           "(`make peers`, ~5 GB)")
def test_contact_graspnet_grasps_the_rendered_glue_repeatably(glue):
    planned, observation = glue
    with make_grasp_planner("contact_graspnet", SCENARIO) as planner:
        grasps = planner.plan(observation)
        again = planner.plan(observation)
    assert grasps.found, grasps.reason
    assert grasps.details["network_grasps"] >= len(grasps)
    np.testing.assert_array_equal([g.score for g in grasps], [g.score for g in again])
    for grasp in grasps:
        X_WG = observation.X_WC @ grasp.X_CG
        assert _lowest_gripper_z_m(X_WG, grasp.opening_m) >= TABLE_TOP_Z_M + 0.0019
        assert 0.02 <= grasp.opening_m <= SCENARIO.gripper.max_opening_m
    # The network's contact (a point of the object's cloud, mostly on its
    # top) sits part-way up our pads, and the pads are centred on the
    # object's points: the line between them, 5 mm above the fingertips,
    # crosses the glue's true geometry.
    best = grasps.best
    X_WG = observation.X_WC @ best.X_CG
    assert closing_line_depth_m(planned.station, planned.context, X_WG, best.opening_m,
                                0.005) > 0.0


@pytest.mark.slow
@pytest.mark.peers
@pytest.mark.skipif(peers_environment_missing() is not None,
                    reason="Contact-GraspNet's environment .venv-peers is missing "
                           "(`make peers`, ~5 GB)")
def test_the_networks_grasps_follow_the_convention_our_mapping_assumes():
    # A synthetic scene: a 6 x 4 x 3 cm box on a table, in a z-up frame off
    # the origin (the worker mean-centres it and moves the poses back).
    rng = np.random.default_rng(0)
    table = np.column_stack([rng.uniform(0.3, 0.9, 4000), rng.uniform(0.0, 0.6, 4000),
                             np.full(4000, TABLE_TOP_Z_M)])
    box = _box_points((0.6, 0.3), (0.06, 0.04, 0.03), n=30)
    points = np.concatenate([table, box])
    on_box = np.arange(len(points)) >= len(table)
    worker = ContactGraspNetWorker(ContactGraspNetConfig())
    try:
        reply = worker.infer(points, on_box, seed=0, threshold=0.0)
    finally:
        worker.close()
    poses, contacts, widths = reply["poses"], reply["contacts"], reply["widths_m"]
    assert len(poses) > 0
    # Each contact is a point of the box's cloud (float32 sent).
    nearest = np.min(np.linalg.norm(contacts[:, None] - box[None], axis=2), axis=1)
    assert nearest.max() < 1e-5
    for T, contact, width in zip(poses, contacts, widths, strict=True):
        R = T[:3, :3]
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-5)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-5)
        # The contact on the fingertip line (z the approach), half the width
        # from its middle along the closing direction x: against x for a
        # width >= 0, along it where the forward pass built the pose with
        # a negative one (it clamps to [-limit, limit / 2]).
        offset = T[:3, 3] + PANDA_GRIPPER_DEPTH_M * T[:3, 2] - contact
        along = float(offset @ T[:3, 0])
        np.testing.assert_allclose(offset, along * T[:3, 0], atol=1e-5)
        assert abs(along) == pytest.approx(width / 2, abs=1e-5)
        # Ours: the contact on a pad's line (y = -along), 2 cm up from our
        # fingertips.
        X_WG = panda_to_tool_frame(RigidTransform(T), 0.02)
        np.testing.assert_allclose(X_WG.inverse() @ contact, [0.0, -along, -0.02], atol=1e-5)
    # The widths it returns are cut at 0 and at half the forward limit.
    assert np.all((reply["network_widths_m"] >= 0) & (reply["network_widths_m"] <= 0.04 + 1e-6))


_POINT_OPS_CHECK = """
import sys
import numpy as np
import torch
sys.path.insert(0, sys.argv[1])
import contact_graspnet_worker as worker

rng = np.random.default_rng(0)
x = rng.uniform(-0.2, 0.2, (3000, 3))
y = x[rng.choice(3000, 200, replace=False)]
tx, ty = torch.as_tensor(x), torch.as_tensor(y)
# Ball query: the first 64 neighbours by index, as the GPU kernel keeps them.
row, col = worker.radius(tx, ty, 0.05, max_num_neighbors=64).numpy()
for i in range(len(y)):
    inside = np.nonzero(np.linalg.norm(x - y[i], axis=1) < 0.05)[0][:64]
    assert np.array_equal(np.sort(col[row == i]), inside), i
# knn_interpolate: inverse squared distance over the 3 nearest.
features = rng.normal(size=(3000, 4))
got = worker.knn_interpolate(torch.as_tensor(features), tx, ty, k=3).numpy()
d2 = ((y[:, None] - x[None]) ** 2).sum(-1)
near = np.argsort(d2, axis=1)[:, :3]
w = 1 / np.take_along_axis(d2, near, 1).clip(1e-16)
want = (features[near] * w[..., None]).sum(1) / w.sum(1, keepdims=True)
assert np.allclose(got, want)
# Farthest point sampling: each pick is the point farthest from those before.
torch.manual_seed(0)
picked = worker.fps(tx, None, ratio=0.01).numpy()
assert len(picked) == 30 and len(set(picked)) == 30
for k in range(1, len(picked)):
    nearest = np.min(np.linalg.norm(x[:, None] - x[picked[:k]][None], axis=2), axis=1)
    assert np.isclose(nearest[picked[k]], nearest.max())
print("ok")
"""


@pytest.mark.peers
@pytest.mark.skipif(peers_environment_missing() is not None,
                    reason="Contact-GraspNet's environment .venv-peers is missing "
                           "(`make peers`, ~5 GB)")
def test_the_workers_pure_torch_point_ops_match_brute_force():
    result = subprocess.run([str(peers_python()), "-c", _POINT_OPS_CHECK,
                             str(WORKER_SCRIPT.parent)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0 and result.stdout.strip() == "ok", result.stderr[-2000:]
