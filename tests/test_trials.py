"""Grasp trials end to end, and batches that resume, in parallel and on Dask."""

import copy
import json
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from fgm_drake import GripperSpec
from fgm_drake.systems.batch import attempts_table, load_results, run_batch
from fgm_drake.systems.grasp_play import transfer_kinematically
from fgm_drake.systems.motion import Unreachable, max_joint_speed_ratio, plan_grasp_motion
from fgm_drake.systems.runner import TrialRunner
from fgm_drake.systems.scenario import CalibrationError, Scenario, load_scenario, with_changes
from fgm_drake.systems.station import home_positions, make_robot_plant
from fgm_drake.systems.trial_records import OUTCOMES, TrialSpec, parse_trial_id, trial_specs
from fgm_drake.systems.trials import setup_trial

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper.yaml"


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(PAPER, "default")


def test_an_easy_object_is_grasped_lifted_and_held(scenario):
    record = TrialRunner(scenario).run(TrialSpec("glue", 0, 0)).to_json()
    assert record["outcome"] == "success", record["reason"]
    assert record["rise_at_hold_end_m"] >= 0.10
    assert record["fingers_holding"] == 2
    assert record["found"] and record["k"] == 1
    json.dumps(record)  # every field is JSON-ready


def test_an_object_too_slippery_to_hold_is_judged_missed(scenario):
    soap = with_changes(scenario, objects=[str(ROOT / "tests" / "data" / "soap_bar.sdf")])
    record = TrialRunner(soap).run(TrialSpec(soap.objects[0], 0, 0)).to_json()
    assert record["found"], "the planner finds the bar easy"
    assert record["outcome"] == "missed"
    assert "rose without the object" in record["reason"]


def test_calibration_error_makes_the_fingers_hit_the_object(scenario):
    # 3 cm of camera calibration error: the gripper comes down off target.
    off = with_changes(scenario, calibration_error=CalibrationError(translation_sigma_m=0.03))
    record = TrialRunner(off).run(TrialSpec("glue", 0, 0)).to_json()
    assert record["outcome"] == "collision"
    assert "touched glue" in record["reason"] and "on the approach" in record["reason"]
    error = np.asarray(record["calibration_error"]["xyz"])
    assert np.linalg.norm(error) > 0.01


def test_the_approach_check_does_not_depend_on_sampled_output_ports():
    # This clip trial's finger grazes the clip at the approach's last step:
    # a check reading the current state (live ports, naively) calls it a
    # collision; the state at the step's start (what sampled ports report,
    # and the records were judged on) does not.
    scenario = load_scenario(PAPER, "table2_calibration_error")
    assert not scenario.plant_config.use_sampled_output_ports
    # The graze was found with the simulated first move; pinned to it.
    scenario.control.transfer = "simulated"
    sampled = copy.deepcopy(scenario)
    sampled.plant_config.use_sampled_output_ports = True
    spec = TrialSpec("clip", scenario.object_labels().index("clip"), 2)
    live_record = TrialRunner(scenario).run(spec).to_json()
    sampled_record = TrialRunner(sampled).run(spec).to_json()
    assert live_record["outcome"] == "success", live_record["reason"]
    for key in ("outcome", "reason", "sim_time_s", "tool_error_at_grasp_m",
                "rise_at_hold_end_m", "fingers_holding", "object_pose", "X_WG"):
        assert live_record[key] == sampled_record[key], key


def test_no_grasp_when_the_object_is_wider_than_the_gripper(scenario):
    # The 2.5 cm glue stick in a 2 cm gripper: no part of it is narrower
    # (the tape roll's wall would be: the grip rule grasps it there).
    narrow = with_changes(scenario, gripper=GripperSpec(max_opening_m=0.02))
    record = TrialRunner(narrow).run(TrialSpec("glue", 0, 0)).to_json()
    assert record["outcome"] == "no_grasp"
    assert "no feasible grasp" in record["reason"]


def test_ik_reports_an_unreachable_target_and_respects_speed_limits(scenario):
    plant = make_robot_plant()
    far = RigidTransform([2.0, 0.0, 0.8])
    with pytest.raises(Unreachable, match="pre-grasp"):
        plan_grasp_motion(plant, home_positions(), far, 0.05, scenario.control, 0.1)
    down = RigidTransform(RotationMatrix(np.diag([1.0, -1.0, -1.0])), [0.68, 0.2, 0.78])
    motion = plan_grasp_motion(plant, home_positions(), down, 0.05, scenario.control, 0.1)
    assert max_joint_speed_ratio(motion, plant, scenario.control) <= 1.0
    assert motion.approach_end_s < motion.close_end_s < motion.lift_end_s < motion.hold_end_s
    assert motion.hold_end_s - motion.lift_end_s == pytest.approx(3.0)
    # The trajectory ends where IK put the tool: above the target by the lift.
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, motion.trajectory.value(motion.hold_end_s)[:, 0])
    tool = plant.GetFrameByName("left_gripper_tool").CalcPoseInWorld(context)
    np.testing.assert_allclose(tool.translation(), [0.68, 0.2, 0.78 + 0.15], atol=0.002)


def test_a_pre_grasp_ik_misses_from_home_is_found_from_other_starts(scenario):
    # A grasp on a cup (concave development set, trial 5): a vertical
    # approach the arm reaches, but IK started from home fails for both turns.
    plant = make_robot_plant()
    X_WG = RigidTransform(RollPitchYaw(np.radians([-179.97, -0.139, -4.65])),
                          [0.69365, 0.14585, 0.80303])
    without = replace(scenario.control, ik_restarts=0)
    with pytest.raises(Unreachable, match="pre-grasp"):
        plan_grasp_motion(plant, home_positions(), X_WG, 0.1, without, 0.1)
    motion = plan_grasp_motion(plant, home_positions(), X_WG, 0.1, scenario.control, 0.1)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, motion.trajectory.value(motion.lift_end_s)[:, 0])
    tool = plant.GetFrameByName("left_gripper_tool").CalcPoseInWorld(context)
    np.testing.assert_allclose(tool.translation(), X_WG.translation() + [0, 0, 0.15],
                               atol=0.002)
    # The same starts each time: the same motion.
    again = plan_grasp_motion(plant, home_positions(), X_WG, 0.1, scenario.control, 0.1)
    np.testing.assert_array_equal(again.trajectory.value(again.lift_end_s),
                                  motion.trajectory.value(motion.lift_end_s))


def test_ik_restart_settings_are_checked(scenario):
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="ik_restarts must be a whole number"):
            with_changes(scenario, control=replace(scenario.control, ik_restarts=bad))


def test_the_grasp_motion_takes_the_turn_the_full_search_takes(scenario, monkeypatch):
    # plan_grasp_motion stops planning a turn once its joints move more than
    # the other turn's whole path; planning both turns in full (the search
    # before that) chooses the same turn and waypoints, on targets where
    # either turn wins, with fewer IK solves.
    import fgm_drake.systems.motion as motion_module

    plant = make_robot_plant()
    q_home = home_positions()
    solves = {"count": 0}
    solve_ik = motion_module._solve_ik

    def counted(*arguments):
        solves["count"] += 1
        return solve_ik(*arguments)

    monkeypatch.setattr(motion_module, "_solve_ik", counted)
    down = RotationMatrix(np.diag([1.0, -1.0, -1.0]))
    chosen, full_solves, pruned_solves = set(), 0, 0
    for yaw_deg in range(-180, 180, 30):
        R = down @ RotationMatrix.MakeZRotation(np.radians(yaw_deg))
        X_WG = RigidTransform(R, [0.68, 0.2, 0.78])
        solves["count"] = 0
        motion = plan_grasp_motion(plant, q_home, X_WG, 0.05, scenario.control, 0.1)
        pruned_solves += solves["count"]
        solves["count"] = 0
        full = []
        for i, turn in enumerate((0.0, np.pi)):
            X_WG_turned = X_WG @ RigidTransform(RollPitchYaw(0, 0, turn), np.zeros(3))
            X_WPre = motion_module._pregrasp_pose(X_WG_turned, scenario.control)
            pregrasp = counted(plant, X_WPre, q_home, 0.025)
            waypoints = motion_module._waypoints(plant, q_home, pregrasp, X_WPre, X_WG_turned,
                                                 0.025, scenario.control)
            full.append((motion_module._joint_motion([q_home, waypoints[0], *waypoints[1],
                                                      *waypoints[2]]), i, waypoints))
        full_solves += solves["count"]
        _, turn, waypoints = min(full, key=lambda entry: entry[:2])
        chosen.add(turn)
        X_WG_turned = X_WG @ RigidTransform(RollPitchYaw(0, 0, turn * np.pi), np.zeros(3))
        expected = motion_module._time_motion(q_home, *waypoints, 0.025, plant,
                                              scenario.control, X_WG_turned)
        assert motion.X_WG_target.IsExactlyEqualTo(expected.X_WG_target), yaw_deg
        times = expected.trajectory.get_segment_times()
        assert motion.trajectory.get_segment_times() == times
        for t in times:
            np.testing.assert_array_equal(motion.trajectory.value(t),
                                          expected.trajectory.value(t))
    assert chosen == {0, 1}
    assert pruned_solves < full_solves


def test_trial_ids_round_trip_and_are_checked(scenario):
    specs = trial_specs(scenario, ("fgm", "single_gaussian"))
    assert len(specs) == 2 * len(scenario.objects) * scenario.trials_per_object
    assert len({s.id for s in specs}) == len(specs)
    assert parse_trial_id(scenario, specs[3].id) == specs[3]
    with pytest.raises(ValueError, match="planner/object/number"):
        parse_trial_id(scenario, "glue-3")
    with pytest.raises(ValueError, match="not in the scenario"):
        parse_trial_id(scenario, "fgm/banana/000")
    with pytest.raises(ValueError, match="beyond"):
        parse_trial_id(scenario, "fgm/glue/099")


def _small(scenario):
    return with_changes(scenario, objects=["glue", "mouse"], trials_per_object=2)


def test_a_killed_batch_resumes_with_every_trial_once(tmp_path, scenario):
    command = [sys.executable, "-m", "fgm_drake.cli", "trials", str(PAPER), "--name",
               "default", "--objects", "glue", "mouse", "--output", str(tmp_path),
               "--workers", "2", "--no-progress"]
    results = tmp_path / "trials.jsonl"
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and process.poll() is None:
        if results.exists() and results.read_text().count("\n") >= 1:
            break
        time.sleep(0.2)
    process.send_signal(signal.SIGKILL)
    process.wait()
    first = load_results(results)
    assert 1 <= len(first) < 4, "the kill came too late to test resuming"
    # A line cut short by the kill is dropped on resume, not fatal.
    with results.open("a") as stream:
        stream.write('{"id": "fgm/mouse/001", "outc')
    finished = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert finished.returncode == 0, finished.stderr
    records = load_results(results)
    ids = [r["id"] for r in records]
    assert sorted(ids) == sorted({"fgm/glue/000", "fgm/glue/001", "fgm/mouse/000",
                                  "fgm/mouse/001"})
    assert [r["id"] for r in records[: len(first)]] == [r["id"] for r in first]
    assert f"skipped {len(first)} already in" in finished.stdout
    assert (tmp_path / "summary.md").exists() and (tmp_path / "summary.csv").exists()
    assert (tmp_path / "success_per_object.png").stat().st_size > 10_000
    assert len(list((tmp_path / "overlays").glob("*.png"))) == 4


def test_a_batch_runs_on_a_dask_local_cluster(tmp_path, scenario):
    distributed = pytest.importorskip("dask.distributed")
    small = with_changes(scenario, objects=["glue"], trials_per_object=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            result = run_batch(small, tmp_path, scheduler=client, progress=False)
    outcomes = [(r["id"], r["outcome"], r.get("reason")) for r in result.records]
    assert sorted(r["id"] for r in result.records) == ["fgm/glue/000", "fgm/glue/001"], outcomes
    assert all(r["outcome"] == "success" for r in result.records), outcomes
    # The same trial run alone gives the same draw and the same outcome.
    alone = TrialRunner(small).run(TrialSpec("glue", 0, 1)).to_json()
    batch = next(r for r in result.records if r["id"] == "fgm/glue/001")
    assert alone["object_pose"] == batch["object_pose"]
    assert alone["outcome"] == batch["outcome"]
    summary = (tmp_path / "summary.csv").read_text().splitlines()
    assert summary[0].startswith("object,fgm success %")
    assert summary[1].startswith("glue,100")


def test_killing_a_batch_leaves_no_worker_behind(tmp_path):
    command = [sys.executable, "-m", "fgm_drake.cli", "trials", str(PAPER), "--name",
               "default", "--objects", "glue", "mouse", "--output", str(tmp_path),
               "--workers", "2", "--no-progress"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    results = tmp_path / "trials.jsonl"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and not (results.exists() and results.read_text()):
        time.sleep(0.2)
    listing = subprocess.run(["pgrep", "-P", str(process.pid), "-f", "spawn_main"],
                             capture_output=True, text=True).stdout
    workers = [int(pid) for pid in listing.split()]
    assert workers, "the batch started no workers"
    process.send_signal(signal.SIGKILL)
    process.wait()

    def running(pid):
        status = Path(f"/proc/{pid}/status")
        return status.exists() and "zombie" not in status.read_text().lower()

    deadline = time.monotonic() + 10
    while any(running(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not [pid for pid in workers if running(pid)], "workers outlived the killed batch"


def test_an_unreachable_dask_scheduler_is_a_clear_error(tmp_path, scenario):
    pytest.importorskip("dask.distributed")
    small = with_changes(scenario, objects=["glue"], trials_per_object=1)
    with pytest.raises(ValueError, match="cannot reach the Dask scheduler at 'tcp://127.0.0.1:9'"):
        run_batch(small, tmp_path, scheduler="tcp://127.0.0.1:9", progress=False)


def test_a_faster_first_move_shortens_only_the_transfer(scenario):
    plant = make_robot_plant()
    down = RigidTransform(RotationMatrix(np.diag([1.0, -1.0, -1.0])), [0.68, 0.2, 0.78])
    slow = plan_grasp_motion(plant, home_positions(), down, 0.05, scenario.control, 0.1)
    fast_control = replace(scenario.control, transfer_velocity_fraction=1.0)
    fast = plan_grasp_motion(plant, home_positions(), down, 0.05, fast_control, 0.1)
    assert 0.0 < fast.transfer_end_s < slow.transfer_end_s < slow.approach_end_s
    # The rest of the motion keeps its timing.
    assert fast.approach_end_s - fast.transfer_end_s == pytest.approx(
        slow.approach_end_s - slow.transfer_end_s)
    assert fast.hold_end_s - fast.approach_end_s == pytest.approx(
        slow.hold_end_s - slow.approach_end_s)
    assert max_joint_speed_ratio(fast, plant, fast_control) <= 1.0
    # Judged by the slower limits everywhere, the first move is too fast.
    assert max_joint_speed_ratio(fast, plant, scenario.control) > 1.0
    with pytest.raises(ValueError, match="transfer_velocity_fraction"):
        with_changes(scenario, control=replace(scenario.control,
                                               transfer_velocity_fraction=1.5)).validate()


def _paper_selection(scenario):
    """The scenario with the paper's grasp selection, under which table2's
    scissors fail (the scenarios' "hold" grasps them on the blades)."""
    return with_changes(scenario, planner=scenario.planner.replace(selection="paper"))


def test_a_failed_lift_is_tried_again_up_to_max_attempts(tmp_path):
    # table2's scissors/000 drops on its first attempt with the paper's
    # selection (blade-heavy, held across the loops at full opening): with
    # two attempts the robot looks again and re-plans.
    table2 = _paper_selection(load_scenario(PAPER, "table2"))
    twice = with_changes(table2, max_attempts=2)
    spec = parse_trial_id(twice, "fgm/scissors/000")
    record = TrialRunner(twice).run(spec).to_json()
    once = TrialRunner(table2).run(spec).to_json()
    assert "attempts" not in once  # one attempt: records as they always were
    assert record["outcome"] == once["outcome"] == "dropped"  # the first attempt counts
    first, second = record["attempts"]
    assert first["outcome"] == "dropped" and first["X_WG"] == once["X_WG"]
    assert second["found"] and second["outcome"] in OUTCOMES
    assert second["object_pose"] != first["object_pose"]  # planned on the new view
    assert record["success_within_attempts"] == (second["outcome"] == "success")
    columns, rows = attempts_table([record, once | {"planner": "single_gaussian"}])
    assert rows == [["fgm", 0.0, 100.0 if record["success_within_attempts"] else 0.0, 2, 2]]


def test_max_attempts_must_be_positive():
    with pytest.raises(ValueError, match="max_attempts must be >= 1"):
        Scenario(max_attempts=0).validate()


def _motion_of(setup):
    station, context = setup.station, setup.context
    X_WG = station.X_WG(context)
    motion = station.grasp_motion(station.robot_positions(context), X_WG,
                                  setup.plan.grasp.opening_m)
    station.start_robot_trajectory(context, motion.trajectory)
    return motion


def test_a_kinematic_first_move_ends_on_the_trajectory_with_the_object_left_be(scenario):
    station = TrialRunner(scenario).station(TrialSpec("glue", 0, 0))
    setup = setup_trial(station, TrialSpec("glue", 0, 0))
    context, motion = setup.context, _motion_of(setup)
    X_WO = station.object_pose(context)
    end_s = context.get_time() + motion.transfer_end_s
    assert transfer_kinematically(station, setup.simulator, motion.trajectory, end_s) is None
    assert context.get_time() == end_s
    plant_context = station.plant.GetMyContextFromRoot(context)
    np.testing.assert_array_equal(station.robot_positions(context),
                                  motion.trajectory.value(end_s).ravel())
    np.testing.assert_array_equal(station.plant.GetVelocities(plant_context, station.robot),
                                  motion.trajectory.EvalDerivative(end_s, 1).ravel())
    assert station.object_pose(context).IsExactlyEqualTo(X_WO)
    # The simulation goes on from there to the grasp.
    setup.simulator.AdvanceTo(end_s + 0.1)
    assert context.get_time() == pytest.approx(end_s + 0.1)


def test_a_kinematic_first_move_stops_at_what_it_touches(scenario):
    station = TrialRunner(scenario).station(TrialSpec("glue", 0, 0))
    setup = setup_trial(station, TrialSpec("glue", 0, 0))
    context, motion = setup.context, _motion_of(setup)
    start_s = context.get_time()
    middle_s = start_s + motion.transfer_end_s / 2
    # The glue stick put where the left finger passes half-way.
    probe = station.plant.CreateDefaultContext()
    station.plant.SetPositions(probe, station.robot, motion.trajectory.value(middle_s).ravel())
    finger = station.plant.GetBodyByName("left_gripper_l_finger", station.robot)
    p_WF = finger.EvalPoseInWorld(probe).translation()
    station.set_object_pose(context, RigidTransform(p_WF))
    touched = transfer_kinematically(station, setup.simulator, motion.trajectory,
                                     start_s + motion.transfer_end_s)
    assert touched is not None and "touched glue" in touched, touched
    assert start_s < context.get_time() <= middle_s + 1e-9


def test_a_trial_with_a_kinematic_first_move_grasps_as_the_simulated_one(scenario):
    # Each move named, whichever the scenario's default is.
    simulated, kinematic = copy.deepcopy(scenario), copy.deepcopy(scenario)
    simulated.control.transfer, kinematic.control.transfer = "simulated", "kinematic"
    spec = TrialSpec("glue", 0, 0)
    simulated_record = TrialRunner(simulated).run(spec).to_json()
    kinematic_record = TrialRunner(kinematic).run(spec).to_json()
    assert kinematic_record["outcome"] == simulated_record["outcome"] == "success"
    assert kinematic_record["sim_time_s"] == pytest.approx(simulated_record["sim_time_s"])
    assert kinematic_record["tool_error_at_grasp_m"] == pytest.approx(
        simulated_record["tool_error_at_grasp_m"], abs=1e-4)


def test_an_unknown_transfer_is_a_clear_error(scenario):
    control = replace(scenario.control, transfer="teleport")
    with pytest.raises(ValueError, match="scenario.control.transfer must be one of simulated, "
                                         "kinematic, got 'teleport'"):
        with_changes(scenario, control=control)


def test_a_runner_takes_the_stations_that_validation_built(scenario):
    # `fgm-drake trials` on one worker hands its checked stations on instead
    # of building each twice; the trial is the same as on a station of its own.
    from fgm_drake.systems.results import without_clocks
    from fgm_drake.systems.validation import validate_scenario

    stations = validate_scenario(scenario, objects=[scenario.objects[0]])
    spec = TrialSpec("glue", 0, 1)
    runner = TrialRunner(scenario)
    runner.adopt_stations({0: stations[0]})
    assert runner.station(spec) is stations[0]
    adopted = runner.run(spec).to_json()
    assert without_clocks(adopted) == without_clocks(TrialRunner(scenario).run(spec).to_json())
