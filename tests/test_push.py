"""Pushing when no grasp is free (issue 31, item 4) and the pick order that
prefers objects on top and free of neighbours (item 3): the rules on made-up
points, the push motion's checks, and two touching boxes pushed apart in
the simulation until one can be picked."""

from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from fgm_drake.models.dimensions import TABLE_TOP_Z_M
from fgm_drake.systems import grasp_play
from fgm_drake.systems.clutter import (
    FIXTURE,
    PUSH_AWAY_M,
    PUSH_CLEARANCE_M,
    PUSH_STANDOFF_M,
    _ClearingRun,
    heap_position,
    per_pile_table,
    pile_table,
    push_choices,
    push_count,
)
from fgm_drake.systems.motion import (
    PUSH_HEIGHT_M,
    PUSH_MAX_LENGTH_M,
    TOOL_FRAME,
    max_joint_speed_ratio,
    plan_push,
)
from fgm_drake.systems.scenario import RobotControl, load_scenario, with_changes
from fgm_drake.systems.station import home_positions, make_robot_plant
from fgm_drake.systems.trial_records import SCENE, TrialSpec

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper.yaml"


def _slab(x0, x1, y0, y1, z, step=0.005):
    """(N, 3) points [m] on a horizontal rectangle at height z."""
    xs, ys = np.meshgrid(np.arange(x0, x1 + 1e-9, step), np.arange(y0, y1 + 1e-9, step))
    return np.column_stack([xs.ravel(), ys.ravel(), np.full(xs.size, z)])


def _two_slabs(low_z=0.79, high_z=0.81):
    """Two 12 x 4 cm tops side by side along y, touching at y = 0.20: label
    1 the lower (y 0.16-0.20), label 2 the higher (y 0.20-0.24)."""
    one = _slab(0.62, 0.74, 0.16, 0.195, low_z)
    two = _slab(0.62, 0.74, 0.205, 0.24, high_z)
    return np.vstack([one, two]), np.r_[np.full(len(one), 1), np.full(len(two), 2)]


def test_the_pick_order_puts_an_object_beside_a_higher_neighbour_after_it():
    points, labels = _two_slabs()
    # The lower slab lies beside a neighbour 2 cm higher: under it; the
    # higher one is beside the lower, not under it.
    assert heap_position(points, labels, 1) == (True, True)
    assert heap_position(points, labels, 2) == (False, True)
    # Moved apart, neither is beside anything.
    apart = points + np.where(labels[:, None] == 2, [0.0, 0.05, 0.0], 0.0)
    assert heap_position(apart, labels, 1) == (False, False)
    # Alone in view: on top and free.
    assert heap_position(points[labels == 1], labels[labels == 1], 1) == (False, False)


def test_a_push_slides_the_object_out_from_beside_its_neighbour():
    points, labels = _two_slabs()
    choices = push_choices(points, labels, [1], PUSH_MAX_LENGTH_M)
    assert len(choices) == 3 and all(c.label == 1 and c.neighbour == 2 for c in choices)
    across, away = choices[:2], choices[2]
    for choice in across:
        # Across the line between the centroids (along x), through the
        # object's centroid (y 0.1775), the fingertips PUSH_HEIGHT_M up.
        assert abs(choice.direction_W[0]) == pytest.approx(1.0)
        assert choice.p_WStart[1] == pytest.approx(0.1775)
        assert choice.p_WStart[2] == pytest.approx(TABLE_TOP_Z_M + PUSH_HEIGHT_M)
        # It starts PUSH_STANDOFF_M before the object and pushes its middle
        # (x 0.68) PUSH_CLEARANCE_M past the neighbour's far side (0.06 m on).
        near_side = 0.62 if choice.direction_W[0] > 0 else 0.74
        assert choice.p_WStart[0] == pytest.approx(near_side - choice.direction_W[0]
                                                   * PUSH_STANDOFF_M)
        assert choice.length_m == pytest.approx(PUSH_STANDOFF_M + 0.06 + PUSH_CLEARANCE_M)
    # Last, straight away from the neighbour (-y), from the gap's side.
    assert away.direction_W == pytest.approx([0.0, -1.0, 0.0], abs=1e-6)
    assert away.p_WStart[1] == pytest.approx(0.195 + PUSH_STANDOFF_M)
    assert away.length_m == pytest.approx(PUSH_STANDOFF_M + PUSH_AWAY_M)
    # Capped at the longest push asked for.
    assert all(c.length_m == 0.05 for c in push_choices(points, labels, [1, 2], 0.05))
    # Nothing beside it: nothing to push from.
    assert push_choices(points[labels == 1], labels[labels == 1], [1], 0.2) == []
    # Beside a fixture (a wall at y = 0.21), only away from it.
    wall = _slab(0.5, 0.9, 0.21, 0.21, 0.80)
    (beside_wall,) = push_choices(points[labels == 1], labels[labels == 1], [1], 0.2, wall)
    assert beside_wall.neighbour == FIXTURE
    assert beside_wall.direction_W == pytest.approx([0.0, -1.0, 0.0], abs=1e-6)


def test_a_push_through_the_heap_starts_before_what_lies_behind_the_object():
    points, labels = _two_slabs()
    # A third object 2 cm behind the lower slab along +x (x 0.56-0.60):
    # the fingers cannot come down between them.
    third = _slab(0.56, 0.60, 0.165, 0.19, 0.79)
    points, labels = np.vstack([points, third]), np.r_[labels, np.full(len(third), 3)]
    choices = push_choices(points, labels, [1], PUSH_MAX_LENGTH_M)
    assert len(choices) == 4
    through = choices[3]
    assert through.direction_W == pytest.approx([1.0, 0.0, 0.0], abs=1e-6)
    # It starts before the third object and moves the slab as far as the
    # push across does (its middle 3 cm past the neighbour's far side).
    assert through.p_WStart[0] == pytest.approx(0.56 - PUSH_STANDOFF_M)
    assert through.length_m == pytest.approx(0.62 - 0.56 + PUSH_STANDOFF_M + 0.06
                                             + PUSH_CLEARANCE_M)
    plain = next(c for c in choices[:2] if c.direction_W[0] > 0)
    assert plain.p_WStart[0] == pytest.approx(0.62 - PUSH_STANDOFF_M)


def test_bad_push_settings_are_clear_errors():
    clutter = load_scenario(PAPER, "clutter")
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="control.max_pushes must be a whole number >= 0"):
            with_changes(clutter, control=RobotControl(max_pushes=bad))
    plant, control = make_robot_plant(), RobotControl()
    start = np.array([0.68, 0.18, TABLE_TOP_Z_M + PUSH_HEIGHT_M])
    with pytest.raises(ValueError, match="direction must be a horizontal unit vector"):
        plan_push(plant, home_positions(), start, np.array([0.0, 0.0, 1.0]), 0.1, control,
                  home_positions())
    with pytest.raises(ValueError, match="direction must be a horizontal unit vector"):
        plan_push(plant, home_positions(), start, np.array([2.0, 0.0, 0.0]), 0.1, control,
                  home_positions())
    with pytest.raises(ValueError, match=r"length must be in \(0, 0.2\] m"):
        plan_push(plant, home_positions(), start, np.array([1.0, 0.0, 0.0]), 0.5, control,
                  home_positions())


def test_a_push_motion_is_straight_low_and_within_the_speed_limits():
    plant, control = make_robot_plant(), RobotControl()
    start = np.array([0.66, 0.18, TABLE_TOP_Z_M + PUSH_HEIGHT_M])
    direction = np.array([1.0, 0.0, 0.0])
    motion = plan_push(plant, home_positions(), start, direction, 0.10, control,
                       home_positions())
    assert max_joint_speed_ratio(motion, plant, control) <= 1.0 + 1e-6
    context = plant.CreateDefaultContext()
    tool = plant.GetFrameByName(TOOL_FRAME)
    t0 = motion.trajectory.start_time()
    along = []
    for t in np.linspace(t0 + motion.approach_end_s, t0 + motion.push_end_s, 30):
        plant.SetPositions(context, motion.trajectory.value(t).ravel())
        X_WG = tool.CalcPoseInWorld(context)
        p = X_WG.translation()
        # Fingertips 1.5 cm above the table (within 3 mm), on the line, closed.
        assert p[2] - TABLE_TOP_Z_M == pytest.approx(PUSH_HEIGHT_M, abs=0.003)
        assert p[1] == pytest.approx(start[1], abs=0.003)
        assert np.all(motion.trajectory.value(t).ravel()[7:9] < 1e-3)
        # The approach points down.
        assert X_WG.rotation().matrix()[:, 2] @ [0, 0, -1] == pytest.approx(1.0, abs=1e-3)
        along.append(p[0] - start[0])
    assert along[0] == pytest.approx(0.0, abs=0.003) and along[-1] == pytest.approx(0.10,
                                                                                  abs=0.003)
    # At the push's speed, not faster: 10 cm in at least 2 s.
    assert motion.push_end_s - motion.approach_end_s >= 0.10 / 0.05 - 1e-9
    assert motion.trajectory.value(motion.trajectory.end_time()).ravel() == pytest.approx(
        home_positions())


def test_push_counts_read_new_and_old_records():
    base = {"id": "fgm/scene/000", "object": SCENE, "planner": "fgm", "outcome": "success",
            "objects_placed": ["a"], "objects_cleared": ["a"], "objects_lost": [],
            "robot_time_s": 10.0, "picks": [{"object": "a", "outcome": "success",
                                             "reason": ""}]}
    push = {"after_pick": 0, "object": "a", "neighbour": "b", "start_W": [0.6, 0.2, 0.775],
            "direction_W": [1.0, 0.0, 0.0], "length_m": 0.1, "outcome": "pushed",
            "reason": "", "duration_s": 8.0, "moved": ["a"]}
    new = {**base, "pushes": [push, push]}
    old = {**base, "id": "fgm/scene/001", "pushes": 1}
    assert [push_count(r) for r in (new, old, base)] == [2, 1, 0]
    columns, rows = pile_table([new, old])
    assert dict(zip(columns, rows[0], strict=True))["pushes"] == 3
    assert [row[7] for row in per_pile_table([new, old])[1]] == [2, 1]


BOX_SDF = """<?xml version="1.0"?>
<sdf version="1.10"><model name="{name}"><link name="{name}">
  <inertial><mass>0.15</mass><inertia><ixx>3e-5</ixx><iyy>2e-4</iyy><izz>2e-4</izz>
  <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia><pose>0 0 {half} 0 0 0</pose></inertial>
  <visual name="v"><pose>0 0 {half} 0 0 0</pose><geometry><box><size>0.12 0.04 {height}</size>
  </box></geometry><material><diffuse>{colour} 1</diffuse></material></visual>
  <collision name="c"><pose>0 0 {half} 0 0 0</pose><geometry><box>
  <size>0.12 0.04 {height}</size></box></geometry></collision>
</link></model></sdf>"""


def _boxes(tmp_path):
    """Two 12 x 4 cm boxes (too long to grasp end to end: the gripper opens
    10 cm), 4 and 5 cm tall, red and blue."""
    files = []
    for name, height, colour in (("low_box", 0.04, "0.8 0.1 0.1"),
                                 ("tall_box", 0.05, "0.1 0.2 0.8")):
        path = tmp_path / f"{name}.sdf"
        path.write_text(BOX_SDF.format(name=name, height=height, half=height / 2,
                                       colour=colour))
        files.append(str(path))
    return files


@pytest.mark.slow
def test_two_boxes_too_close_for_a_finger_are_pushed_apart_and_one_is_then_picked(
        tmp_path):
    clutter = load_scenario(PAPER, "clutter")
    scenario = with_changes(clutter, objects=_boxes(tmp_path), objects_per_scene=2, scenes=1)
    run = _ClearingRun(scenario, TrialSpec(SCENE, 0, 0), None, None)
    station = run.station
    context = station.simulation_context()
    simulator = Simulator(station, context)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    simulator.Initialize()
    # Side by side along y, their long sides 1 cm apart: every grasp closes
    # across a box (along y), and one finger (1 cm thick, kept 5 mm clear)
    # comes down on the other box. (Touching, the view's segments merge the
    # two today: splitting them is item 2 of issue 31.)
    for index, y in enumerate((0.18, 0.23)):
        station.set_object_pose(context, RigidTransform([0.68, y, TABLE_TOP_Z_M + 0.0005]),
                                run.names.index(("low_box", "tall_box")[index]))
    grasp_play.settle_objects(station, simulator)
    station.capture_background(context, 1, label=False)

    def gap() -> float:
        return float(np.linalg.norm(station.object_pose(context, 0).translation()[:2]
                                    - station.object_pose(context, 1).translation()[:2]))

    before = gap()
    assert before == pytest.approx(0.05, abs=0.005)
    pick, executed = run._pick_once(simulator, [0, 1], first=False)
    assert not executed and pick.outcome in ("blocked", "no_grasp"), pick
    push = run._push_once(simulator, 0)
    assert push is not None and push["outcome"] == "pushed", push
    assert push["object"] in run.names and push["neighbour"] in run.names
    assert push["object"] != push["neighbour"]
    assert np.linalg.norm(push["direction_W"]) == pytest.approx(1.0, abs=1e-3)
    assert abs(push["direction_W"][0]) > 0.9  # across the line between them
    assert 0.05 < push["length_m"] <= PUSH_MAX_LENGTH_M
    assert push["start_W"][2] == pytest.approx(TABLE_TOP_Z_M + PUSH_HEIGHT_M)
    assert push["object"] in push["moved"]
    # Further apart, and the robot back home.
    assert gap() > before + 0.04, gap()
    assert station.robot_positions(context) == pytest.approx(home_positions(), abs=0.02)
    # Now a grasp is free: the next look picks a box into the bin.
    pick, executed = run._pick_once(simulator, [0, 1], first=False)
    assert executed and pick.outcome == "success", pick
