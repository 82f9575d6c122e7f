"""Scenario files load, build, and reject bad input with clear errors."""

from pathlib import Path

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed

from fgm_drake.systems.scenario import Scenario, load_scenario, scenario_names, with_changes
from fgm_drake.systems.station import MakeGraspStation
from fgm_drake.systems.trial_records import TrialSpec
from fgm_drake.systems.trials import setup_trial

ROOT = Path(__file__).resolve().parents[1]
SCENARIO_FILES = sorted((ROOT / "scenarios").glob("*.yaml"))
ALL_SCENARIOS = [(f, name) for f in SCENARIO_FILES for name in scenario_names(f)]


def test_the_paper_scenarios_exist():
    names = scenario_names(ROOT / "scenarios" / "paper.yaml")
    assert {"default", "table1", "table2", "table2_calibration_error"} <= set(names)
    table2 = load_scenario(ROOT / "scenarios" / "paper.yaml", "table2")
    assert table2.objects == ["tape", "screwdriver", "glue", "mouse", "pliers", "scissors",
                              "stapler", "flashlight", "clip", "pen", "wrench"]
    assert table2.trials_per_object == 10
    error = load_scenario(ROOT / "scenarios" / "paper.yaml", "table2_calibration_error")
    assert error.calibration_error.translation_sigma_m == 0.005
    assert error.calibration_error.rotation_sigma_deg == 1.0


@pytest.mark.parametrize("filename, name", ALL_SCENARIOS,
                         ids=[f"{f.stem}:{n}" for f, n in ALL_SCENARIOS])
def test_every_scenario_loads_and_builds(filename, name):
    scenario = load_scenario(filename, name)
    station = MakeGraspStation(scenario, scenario.objects[0])
    context = station.create_context()
    view = station.capture(context)
    assert view.color.shape == (scenario.camera.height, scenario.camera.width, 3)
    assert station.get_name() == f"grasp_station_{station.object.name}"


def _write(tmp_path, text):
    path = tmp_path / "s.yaml"
    path.write_text(text)
    return path


def test_unknown_key_is_named(tmp_path):
    path = _write(tmp_path, "mine:\n  objects: [glue]\n  trails_per_object: 3\n")
    with pytest.raises(ValueError, match="trails_per_object"):
        load_scenario(path, "mine")


def test_unknown_nested_key_is_named(tmp_path):
    path = _write(tmp_path, "mine:\n  planner: {fuzzyness: 2.0}\n")
    with pytest.raises(ValueError, match="fuzzyness"):
        load_scenario(path, "mine")


def test_a_duplicated_key_is_named_with_both_lines(tmp_path):
    # YAML itself keeps the last value without a word.
    path = _write(tmp_path, "mine:\n  objects: [glue]\n  trials_per_object: 2\n"
                            "  planner: {k_max: 3}\n  trials_per_object: 5\n")
    with pytest.raises(ValueError) as error:
        load_scenario(path, "mine")
    assert str(error.value) == (
        f"{path}, lines 3 and 5: the key 'mine.trials_per_object' is given twice (the second "
        "would replace the first); keep one")
    # Nested, on one line, or in another scenario of the file: the same.
    path = _write(tmp_path, "mine:\n  objects: [glue]\n  planner: {k_max: 3, k_max: 4}\n")
    with pytest.raises(ValueError, match=r"line 3, columns 13 and 23: the key "
                                         r"'mine.planner.k_max' is given twice"):
        load_scenario(path, "mine")
    path = _write(tmp_path, "mine:\n  objects: [glue]\nother:\n  objects: [tape]\n"
                            "  objects: [glue]\n")
    with pytest.raises(ValueError, match=r"lines 4 and 5: the key 'other.objects'"):
        scenario_names(path)


def test_a_key_that_overrides_a_merged_one_is_no_duplicate(tmp_path):
    # The paper's scenarios share their setup so (scenarios/paper.yaml).
    path = _write(tmp_path, "_setup: &setup\n  trials_per_object: 2\n  planner: {k_max: 3}\n"
                            "mine:\n  <<: *setup\n  objects: [glue]\n  trials_per_object: 4\n"
                            "yours:\n  <<: *setup\n  objects: [tape]\n")
    assert load_scenario(path, "mine").trials_per_object == 4
    assert load_scenario(path, "mine").planner.k_max == 3
    assert load_scenario(path, "yours").trials_per_object == 2


def test_bad_planner_value_is_named(tmp_path):
    path = _write(tmp_path, "mine:\n  planner: {mixture: kmeans}\n")
    with pytest.raises(ValueError, match="mixture must be one of"):
        load_scenario(path, "mine")


def test_calibration_correction_is_checked(tmp_path):
    path = _write(tmp_path, "mine:\n  calibration_error: {correction: icp}\n")
    with pytest.raises(ValueError, match="correction must be one of 'none', 'table_plane', "
                                         "'self_calibration', got 'icp'"):
        load_scenario(path, "mine")
    path = _write(tmp_path, "mine:\n  calibration_error: {correction: self_calibration}\n")
    assert load_scenario(path, "mine").calibration_error.correction == "self_calibration"
    corrected = load_scenario(ROOT / "scenarios" / "paper.yaml",
                              "table2_calibration_error_corrected")
    assert corrected.calibration_error.correction == "self_calibration"
    paper = load_scenario(ROOT / "scenarios" / "paper.yaml", "table2_calibration_error")
    assert paper.calibration_error.correction == "none"


def test_unknown_scenario_and_missing_file(tmp_path):
    path = _write(tmp_path, "mine:\n  objects: [glue]\n")
    with pytest.raises(ValueError, match="no scenario 'yours'; it has mine"):
        load_scenario(path, "yours")
    with pytest.raises(ValueError, match="does not exist"):
        load_scenario(tmp_path / "none.yaml", "mine")


def test_missing_model_file_and_unknown_object():
    scenario = load_scenario(ROOT / "scenarios" / "paper.yaml", "default")
    with pytest.raises(ValueError, match="object model file .*nothing.sdf does not exist"):
        MakeGraspStation(scenario, "/tmp/nothing.sdf")
    with pytest.raises(ValueError, match="unknown object 'banana': give one of clip"):
        MakeGraspStation(scenario, "banana")


def test_any_sdf_file_can_be_the_object(tmp_path):
    model = tmp_path / "block.sdf"
    model.write_text("""<?xml version="1.0"?>
<sdf version="1.10"><model name="block"><link name="block">
  <inertial><mass>0.1</mass><inertia><ixx>1e-5</ixx><iyy>1e-5</iyy><izz>1e-5</izz>
  <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia><pose>0 0 0.015 0 0 0</pose></inertial>
  <visual name="v"><pose>0 0 0.015 0 0 0</pose><geometry><box><size>0.08 0.03 0.03</size>
  </box></geometry><material><diffuse>0.1 0.7 0.2 1</diffuse></material></visual>
  <collision name="c"><pose>0 0 0.015 0 0 0</pose><geometry><box>
  <size>0.08 0.03 0.03</size></box></geometry></collision>
</link></model></sdf>""")
    scenario = load_scenario(ROOT / "scenarios" / "paper.yaml", "default")
    planned = setup_trial(MakeGraspStation(scenario, str(model)), TrialSpec("block", 0, 0),
                          simulate=False)
    assert planned.station.object.name == "block"
    assert planned.plan.found and planned.plan.k == 1


def test_object_placed_off_the_table():
    scenario = load_scenario(ROOT / "scenarios" / "paper.yaml", "default")
    scenario.placement.x_m = [0.2, 0.3]
    with pytest.raises(ValueError, match="puts objects off the table"):
        MakeGraspStation(scenario, "glue")


def test_camera_that_sees_no_object_gives_a_clean_no_grasp():
    scenario = load_scenario(ROOT / "scenarios" / "paper.yaml", "default")
    # Turn the camera to look up at the sky.
    scenario.camera.X_PB.rotation.deg = np.array([0.0, 0.0, 0.0])
    planned = setup_trial(MakeGraspStation(scenario, "glue"), TrialSpec("glue", 0, 0),
                          simulate=False)
    assert not planned.plan.found
    assert planned.plan.grasp is None
    assert "no object in view" in planned.plan.reason
    assert planned.station.port("grasp_to_gripper_pose.found").Eval(planned.context)[0] == 0.0


def test_with_changes_validates():
    scenario = load_scenario(ROOT / "scenarios" / "paper.yaml", "default")
    with pytest.raises(ValueError, match="trials_per_object must be >= 1"):
        with_changes(scenario, trials_per_object=0)


def test_a_scenario_that_names_only_its_objects_sees_them():
    # The defaults are the paper's setup: the head camera looks at the table.
    scenario = yaml_load_typed(schema=Scenario, data="objects: [glue]\n", defaults=Scenario())
    paper = load_scenario(ROOT / "scenarios" / "paper.yaml", "table2")
    assert scenario.camera.X_PB.GetDeterministicValue().IsNearlyEqualTo(
        paper.camera.X_PB.GetDeterministicValue(), 1e-12)
    assert scenario.planner.finger_check == paper.planner.finger_check == "hidden"
    assert scenario.planner.selection == paper.planner.selection == "hold"
    station = MakeGraspStation(scenario, "glue")
    context = station.create_context()
    station.set_object_pose(context, station.resting_pose(0.68, 0.2, 0.5))
    assert station.object_mask(station.capture(context)).sum() > 200
