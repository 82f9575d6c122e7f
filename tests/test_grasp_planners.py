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
    PEERS_PYTHON_VARIABLE,
    WORKER_SCRIPT,
    X_PG,
    ContactGraspNetPlanner,
    PeersEnvironmentMissing,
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
from fgm_drake.systems.trials import TrialSpec, setup_trial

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
    _, observation = glue
    first = AntipodalGraspPlanner(SCENARIO.gripper, AntipodalConfig(seed=3)).plan(observation)
    again = AntipodalGraspPlanner(SCENARIO.gripper, AntipodalConfig(seed=3)).plan(observation)
    other = AntipodalGraspPlanner(SCENARIO.gripper, AntipodalConfig(seed=4)).plan(observation)
    assert [g.score for g in first] == [g.score for g in again]
    np.testing.assert_array_equal(first.best.X_CG.GetAsMatrix4(),
                                  again.best.X_CG.GetAsMatrix4())
    assert [g.score for g in first] != [g.score for g in other]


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


def test_contact_graspnet_without_its_environment_says_run_make_peers(glue, monkeypatch):
    _, observation = glue
    monkeypatch.setenv(PEERS_PYTHON_VARIABLE, str(ROOT / "no-such-venv" / "bin" / "python"))
    assert "run `make peers`" in peers_environment_missing()
    with pytest.raises(PeersEnvironmentMissing, match="run `make peers`"):
        ContactGraspNetPlanner(SCENARIO.gripper).plan(observation)


@pytest.mark.slow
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
    # The network puts its contact, a point of the object's cloud, on the
    # line between the Panda's fingertips (its fixed gripper depth), where
    # our fingertips now are: that line passes within the depth noise and
    # quantisation (a few mm at 1 m) of the object's true surface. (Whether
    # it crosses the object is the network's business: benchmarks/peers.py.)
    best = grasps.best
    X_WG = observation.X_WC @ best.X_CG
    assert closing_line_depth_m(planned.station, planned.context, X_WG, best.opening_m,
                                0.0) > -0.005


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


@pytest.mark.skipif(peers_environment_missing() is not None,
                    reason="Contact-GraspNet's environment .venv-peers is missing "
                           "(`make peers`, ~5 GB)")
def test_the_workers_pure_torch_point_ops_match_brute_force():
    result = subprocess.run([str(peers_python()), "-c", _POINT_OPS_CHECK,
                             str(WORKER_SCRIPT.parent)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0 and result.stdout.strip() == "ok", result.stderr[-2000:]
