"""Clearing a cluttered table: placement apart, the neighbour check, a
2-object scene end to end, and the clearing summary."""

import json
from pathlib import Path

import numpy as np
import pytest

from fgm_drake.models.dimensions import PAD_SIZE_M, PAD_Z0_M
from fgm_drake.systems.batch import run_batch
from fgm_drake.systems.clutter import (
    PLACEMENT_CLEARANCE_M,
    clearing_table,
    gripper_boxes_G,
    place_apart,
    points_in_gripper,
    run_scene,
    scene_objects,
)
from fgm_drake.systems.scenario import (
    ObjectPlacement,
    clearing_world,
    load_scenario,
    with_changes,
)
from fgm_drake.systems.station import MakeGraspStation
from fgm_drake.systems.trial_records import (
    SCENE,
    TrialSpec,
    first_trials,
    parse_trial_id,
    trial_specs,
)

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper.yaml"


@pytest.fixture(scope="module")
def clutter():
    return load_scenario(PAPER, "clutter")


def test_the_clutter_scenario_is_four_objects_a_scene_with_the_bin(clutter):
    assert clutter.objects_per_scene == 4 and clutter.scenes == 25
    specs = trial_specs(clutter)
    assert [s.id for s in specs[:2]] == ["fgm/scene/000", "fgm/scene/001"]
    assert len(specs) == 25
    assert parse_trial_id(clutter, "fgm/scene/024") == TrialSpec(SCENE, 0, 24)
    with pytest.raises(ValueError, match="scenes fgm/scene/000 to fgm/scene/024"):
        parse_trial_id(clutter, "fgm/scene/025")


def test_a_scene_draws_its_objects_without_replacement_and_repeatably(clutter):
    first, _ = scene_objects(clutter, 3)
    again, _ = scene_objects(clutter, 3)
    assert first == again and len(set(first)) == 4
    assert scene_objects(clutter, 4)[0] != first or scene_objects(clutter, 5)[0] != first


def test_a_scene_without_a_bin_or_with_too_few_objects_is_refused(clutter):
    with pytest.raises(ValueError, match="no model named 'bin'"):
        with_changes(clutter, directives=load_scenario(PAPER, "table2").directives)
    with pytest.raises(ValueError, match="objects_per_scene is 4 but objects names only 2"):
        with_changes(clutter, objects=["glue", "tape"])


def test_objects_are_placed_apart_by_their_collision_geometry(clutter):
    station = MakeGraspStation(clutter, ["screwdriver", "pliers", "scissors", "wrench"])
    context = station.create_context()
    place_apart(station, context, np.random.default_rng(0))
    query = station.scene_graph.get_query_output_port().Eval(
        station.scene_graph.GetMyContextFromRoot(context))
    inspector = station.scene_graph.model_inspector()
    body_of = {station.plant.GetBodyFrameIdOrThrow(o.body.index()): o.name
               for o in station.objects}
    closest: dict[tuple[str, str], float] = {}
    for pair in query.ComputeSignedDistancePairwiseClosestPoints(1.0):
        a = body_of.get(inspector.GetFrameId(pair.id_A))
        b = body_of.get(inspector.GetFrameId(pair.id_B))
        if a and b and a != b:
            key = tuple(sorted((a, b)))
            closest[key] = min(closest.get(key, np.inf), pair.distance)
    assert len(closest) == 6  # every pair of the four
    assert min(closest.values()) >= PLACEMENT_CLEARANCE_M


def test_a_region_too_small_for_the_objects_is_a_clear_error(clutter):
    cramped = with_changes(clutter, placement=ObjectPlacement(x_m=[0.68, 0.69], y_m=[0.2, 0.21]))
    station = MakeGraspStation(cramped, ["screwdriver", "pliers", "scissors", "wrench"])
    with pytest.raises(ValueError, match="no free spot for pliers"):
        place_apart(station, station.create_context(), np.random.default_rng(0))


def test_the_neighbour_check_counts_points_in_the_pads_and_palm_sweep():
    # Tool frame at the camera origin, approach +z: a point beside a pad,
    # one between the pads (the object itself), one between the pad's top
    # and the palm (in the sweep only) and one far aside.
    X_CG = np.eye(4)
    opening = 0.04
    beside_pad = [0.0, opening / 2 + PAD_SIZE_M[1] / 2, -0.01]
    between = [0.0, 0.0, -0.01]
    above_pad = [0.0, opening / 2 + PAD_SIZE_M[1] / 2, -PAD_SIZE_M[2] - PAD_Z0_M / 2]
    far_aside = [0.2, 0.0, -0.01]
    points = np.array([beside_pad, between, above_pad, far_aside])
    assert points_in_gripper(points, X_CG, opening, descent_m=0.10) == 2
    # Without the descent the point between pad and palm is free.
    assert points_in_gripper(points, X_CG, opening, descent_m=0.0) == 1
    boxes = gripper_boxes_G(opening, 0.1)
    assert len(boxes) == 3 and all(np.all(lo < hi) for lo, hi in boxes)


def test_a_two_object_scene_is_cleared_into_the_bin(clutter, tmp_path):
    pair = with_changes(clutter, objects=["glue", "mouse"], objects_per_scene=2, scenes=1)
    record = run_scene(pair, TrialSpec(SCENE, 0, 0), overlay_dir=tmp_path)
    data = record.to_json()
    json.dumps(data)
    assert data["id"] == "fgm/scene/000" and data["object"] == SCENE
    assert sorted(data["objects_placed"]) == ["glue", "mouse"]
    assert sorted(data["objects_cleared"]) == ["glue", "mouse"], data["picks"]
    assert data["outcome"] == "success"
    assert [p["outcome"] for p in data["picks"]] == ["success", "success"]
    assert all(p["k"] >= 1 and p["quality"] >= 0.7 and p["planning_ms"] > 0
               for p in data["picks"])
    assert (tmp_path / "fgm_scene_000.png").stat().st_size > 10_000


def test_a_clutter_batch_reports_the_clearing_table(clutter, tmp_path):
    pair = with_changes(clutter, objects=["glue", "mouse"], objects_per_scene=2, scenes=1)
    result = run_batch(pair, tmp_path)
    assert [r["id"] for r in result.records] == ["fgm/scene/000"]
    summary = (tmp_path / "summary.md").read_text()
    assert "# Clearing a cluttered table" in summary
    assert "| fgm | 1 | 2 | 2 | 100 | 1 | 100 | 1 |" in summary
    assert (tmp_path / "index.html").exists()


def test_the_clearing_table_counts_picks_per_object_cleared():
    records = [
        {"id": "fgm/scene/000", "object": SCENE, "planner": "fgm", "outcome": "not_cleared",
         "objects_placed": ["a", "b"], "objects_cleared": ["a"],
         "picks": [{"object": "a", "outcome": "missed", "reason": ""},
                   {"object": "a", "outcome": "success", "reason": ""},
                   {"object": "b", "outcome": "blocked", "reason": ""},
                   {"object": "b", "outcome": "collision", "reason": ""}]},
        {"id": "fgm/scene/001", "object": SCENE, "planner": "fgm", "outcome": "success",
         "objects_placed": ["c", "d"], "objects_cleared": ["c", "d"],
         "picks": [{"object": "c", "outcome": "success", "reason": ""},
                   {"object": "d", "outcome": "success", "reason": ""}]},
    ]
    _, rows = clearing_table(records)
    # 4 placed, 3 cleared, 5 picks moved for (blocked is not one), first
    # picks: a missed, b collided, c and d succeeded.
    assert rows == [["fgm", 2, 4, 3, 75.0, 1.67, 50.0, 1]]


def test_scene_specs_come_from_the_scenario_seed(clutter):
    other = with_changes(clutter, random_seed=clutter.random_seed + 1)
    assert any(scene_objects(clutter, n)[0] != scene_objects(other, n)[0] for n in range(5))
    assert [d.add_model.name for d in clearing_world() if d.add_model] == [
        "baxter_like", "table", "bin", "floor"]


def test_trials_flag_takes_the_first_scenes_of_a_clutter_scenario(clutter):
    """``--trials N``: the first N scenes here, the first N trials per object
    in a scenario of one object at a time."""
    assert [s.trial for s in trial_specs(first_trials(clutter, 2))] == [0, 1]
    assert [(s.object, s.trial) for s in trial_specs(first_trials(clutter, 1))] == [(SCENE, 0)]
    assert len(trial_specs(first_trials(clutter, 10_000))) == clutter.scenes
    table2 = load_scenario(PAPER, "table2")
    assert len(trial_specs(first_trials(table2, 3))) == 3 * len(table2.objects)
    with pytest.raises(ValueError, match="--trials must be >= 1"):
        first_trials(clutter, 0)


def test_objects_flag_on_a_clutter_scenario_is_a_clear_error(tmp_path, capsys):
    from fgm_drake.cli import main

    output = tmp_path / "never"
    assert main(["trials", str(PAPER), "--name", "clutter", "--objects", "tape",
                 "--output", str(output)]) == 2
    assert "--objects picks the objects of one-object trials" in capsys.readouterr().err
    assert not output.exists()


def _systems_imports(module: str) -> set[str]:
    """The ``fgm_drake.systems`` modules that ``systems/<module>.py`` imports
    anywhere in it (module level or inside a function)."""
    import ast

    tree = ast.parse((ROOT / "systems" / f"{module}.py").read_text())
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module] + [f"{node.module}.{alias.name}" for alias in node.names]
        elif isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        else:
            continue
        found.update(name.split(".")[2] for name in names
                     if name.startswith("fgm_drake.systems.") and len(name.split(".")) > 2)
    return found


def test_clutter_and_single_trials_share_the_play_without_importing_each_other():
    # Both play grasps through grasp_play; the runner alone imports both.
    assert {"grasp_play", "trial_records"} <= _systems_imports("clutter")
    assert not {"trials", "runner"} & _systems_imports("clutter")
    assert "grasp_play" in _systems_imports("trials")
    assert not {"clutter"} & _systems_imports("trials")
    assert not {"trials", "runner", "clutter"} & (_systems_imports("grasp_play")
                                                  | _systems_imports("trial_records"))
    assert {"trials", "clutter"} <= _systems_imports("runner")


def test_a_clutter_scene_record_has_none_of_a_piles_fields():
    # Objects placed apart keep their records as they were (systems/pile.py
    # adds these fields to piles alone).
    from fgm_drake.systems.clutter import SceneRecord, is_pile_record

    data = SceneRecord(id="fgm/scene/000", trial=0, planner="fgm", seed=1).to_json()
    assert not {"objects_lost", "pushes", "robot_time_s", "drop_s", "settled", "redraws",
                "touching"} & set(data)
    assert not is_pile_record(data)
