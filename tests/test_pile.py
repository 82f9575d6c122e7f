"""Clearing a pile: the scenario, objects dropped into a heap (and redrawn
when they fall off the table), a 3-object heap cleared end to end, and the
pile's records and summary."""

import json
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from fgm_drake.models.dimensions import TABLE_TOP_X_M, TABLE_TOP_Z_M
from fgm_drake.systems import pile
from fgm_drake.systems.clutter import (
    _on_table,
    clearing_summary,
    clearing_table,
    per_pile_table,
    pile_table,
    run_scene,
    scene_objects,
)
from fgm_drake.systems.scenario import ObjectPlacement, load_scenario, with_changes
from fgm_drake.systems.station import MakeGraspStation
from fgm_drake.systems.trial_records import SCENE, TrialSpec, trial_specs

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper.yaml"


@pytest.fixture(scope="module")
def piles():
    return load_scenario(PAPER, "pile")


def _tight(scenario, objects, **placement):
    """``scenario`` cut to one pile of ``objects``, dropped over a small region."""
    where = dict(x_m=[0.66, 0.70], y_m=[0.18, 0.22], arrangement="dropped",
                 drop_height_m=[0.03, 0.06])
    where.update(placement)
    return with_changes(scenario, objects=list(objects), objects_per_scene=len(objects),
                        scenes=1, placement=ObjectPlacement(**where))


def test_the_pile_scenario_drops_ten_table2_objects_over_a_small_region(piles):
    assert piles.objects_per_scene == 10 and piles.scenes == 20
    assert piles.objects == load_scenario(PAPER, "table2").objects
    placement = piles.placement
    assert placement.arrangement == "dropped"
    assert placement.drop_height_m == [0.05, 0.25]
    assert np.diff(placement.x_m)[0] == pytest.approx(0.20)
    assert np.diff(placement.y_m)[0] == pytest.approx(0.20)
    assert [s.id for s in trial_specs(piles)][:2] == ["fgm/scene/000", "fgm/scene/001"]
    first, _ = scene_objects(piles, 0)
    assert len(set(first)) == 10 and first == scene_objects(piles, 0)[0]
    # The clutter scenario keeps placing its objects apart.
    assert load_scenario(PAPER, "clutter").placement.arrangement == "apart"


def test_bad_pile_settings_are_clear_errors(piles):
    with pytest.raises(ValueError, match="arrangement must be one of 'apart', 'dropped'"):
        with_changes(piles, placement=ObjectPlacement(arrangement="heap"))
    with pytest.raises(ValueError, match=r"drop_height_m must be \[min, max\]"):
        with_changes(piles, placement=ObjectPlacement(arrangement="dropped",
                                                      drop_height_m=[0.2, 0.1]))
    with pytest.raises(ValueError, match=r"drop_height_m must be \[min, max\]"):
        with_changes(piles, placement=ObjectPlacement(arrangement="dropped",
                                                      drop_height_m=[-0.01, 0.1]))
    table2 = load_scenario(PAPER, "table2")
    with pytest.raises(ValueError, match="set objects_per_scene >= 2"):
        with_changes(table2, placement=ObjectPlacement(arrangement="dropped"))


def test_drop_poses_are_seeded_and_above_what_lies_beneath(piles):
    scenario = _tight(piles, ["mouse", "tape"])
    station = MakeGraspStation(scenario, scenario.objects)
    context = station.create_context()
    for index in range(2):
        station.set_object_pose(context, pile.waiting_pose(station, index), index)
    first = pile.sample_drop_pose(station, context, np.random.default_rng(5), 0, [])
    again = pile.sample_drop_pose(station, context, np.random.default_rng(5), 0, [])
    assert first.IsExactlyEqualTo(again)
    # Its lowest point 3-6 cm above the table ...
    station.set_object_pose(context, first, 0)
    lower, upper = pile._world_box(station, context, 0)
    assert 0.03 <= lower[2] - TABLE_TOP_Z_M <= 0.06
    # ... and the next one's above the first, which lies under it.
    second = pile.sample_drop_pose(station, context, np.random.default_rng(6), 1, [0])
    station.set_object_pose(context, second, 1)
    assert pile._world_box(station, context, 1)[0][2] >= upper[2] + 0.03 - 1e-9


def test_waiting_objects_rest_apart_on_the_floor_out_of_the_cameras_view(piles):
    scenario = _tight(piles, ["mouse", "tape", "wrench"])
    station = MakeGraspStation(scenario, scenario.objects)
    context = station.create_context()
    for index in range(3):
        station.set_object_pose(context, pile.waiting_pose(station, index), index)
    boxes = [pile._world_box(station, context, index) for index in range(3)]
    assert all(lo[2] == pytest.approx(pile._WAITING_GAP_M) for lo, _ in boxes)
    assert all(boxes[i][1][1] < boxes[i + 1][0][1] for i in range(2))  # apart along y
    view = station.capture(context)
    assert not np.isin(view.label, [o.render_label for o in station.objects]).any()


def _simulator(station, scenario):
    context = station.simulation_context()
    simulator = Simulator(station, context)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    simulator.Initialize()
    return simulator


def test_an_object_that_falls_off_the_table_while_dropping_is_dropped_again(piles):
    scenario = _tight(piles, ["mouse", "tape"])
    station = MakeGraspStation(scenario, scenario.objects)
    simulator = _simulator(station, scenario)
    # The mouse's first drop is beyond the table's far edge: it falls to
    # the floor, and is drawn again over the region.
    calls = []

    def over_the_edge_first(station, context, rng, index, below):
        calls.append(index)
        if len(calls) == 1:
            return RigidTransform([TABLE_TOP_X_M[1] + 0.15, 0.2, TABLE_TOP_Z_M + 0.05])
        return pile.sample_drop_pose(station, context, rng, index, below)

    result = pile.drop_pile(station, simulator, np.random.default_rng(0), _on_table,
                            sample_pose=over_the_edge_first)
    assert calls == [0, 1, 0]
    assert [(r.object, r.redraw) for r in result.redraws] == [("mouse", 1)]
    assert result.redraws[0].p_WO[2] < TABLE_TOP_Z_M - 0.5  # it lay on the floor
    context = simulator.get_context()
    assert all(_on_table(station.object_pose(context, i).translation()) for i in range(2))
    assert result.drop_s > 3 * pile.DROP_INTERVAL_S


def test_a_fall_that_blows_the_simulation_up_is_undone_and_drawn_again(piles):
    scenario = _tight(piles, ["mouse", "tape"])
    station = MakeGraspStation(scenario, scenario.objects)
    simulator = _simulator(station, scenario)
    context = simulator.get_context()
    # The mouse's first drop puts it at a non-finite position: the state
    # stops being finite at once, as after a real blow-up.
    calls = []

    def non_finite_first(station, context, rng, index, below):
        calls.append(index)
        if len(calls) == 1:
            return RigidTransform([np.nan, 0.2, TABLE_TOP_Z_M + 0.05])
        return pile.sample_drop_pose(station, context, rng, index, below)

    start_s = context.get_time()
    result = pile.drop_pile(station, simulator, np.random.default_rng(0), _on_table,
                            sample_pose=non_finite_first)
    assert calls == [0, 0, 1]
    assert [(r.object, r.redraw) for r in result.redraws] == [("mouse", 1)]
    assert result.redraws[0].reason.startswith("blew up (the simulation blew up during the "
                                               "dropping")
    # The state before the failed drop came back: time went on from there.
    assert all(_on_table(station.object_pose(context, i).translation()) for i in range(2))
    assert np.all(np.isfinite(station.plant.GetPositions(
        station.plant.GetMyContextFromRoot(context))))
    assert context.get_time() - start_s == pytest.approx(result.drop_s)


def test_an_object_that_keeps_falling_off_gives_the_pile_up(piles, monkeypatch):
    monkeypatch.setattr(pile, "MAX_REDRAWS_PER_OBJECT", 1)
    monkeypatch.setattr(pile, "PILE_SETTLE_MAX_S", 1.0)
    scenario = _tight(piles, ["mouse", "tape"])
    station = MakeGraspStation(scenario, scenario.objects)
    simulator = _simulator(station, scenario)

    def always_over_the_edge(station, context, rng, index, below):
        if index == 1:
            return RigidTransform([TABLE_TOP_X_M[1] + 0.15, 0.2, TABLE_TOP_Z_M + 0.05])
        return pile.sample_drop_pose(station, context, rng, index, below)

    with pytest.raises(RuntimeError, match=r"the pile cannot be made: tape was dropped again "
                                           r"2 times \(off the table, .* move scenario.placement"):
        pile.drop_pile(station, simulator, np.random.default_rng(0), _on_table,
                       sample_pose=always_over_the_edge)


@pytest.mark.slow
def test_a_three_object_heap_is_dropped_and_cleared_into_the_bin(piles, tmp_path):
    scenario = _tight(piles, ["mouse", "pliers", "scissors"])
    record = run_scene(scenario, TrialSpec(SCENE, 0, 0), overlay_dir=tmp_path)
    data = record.to_json()
    json.dumps(data)
    placed = data["objects_placed"]
    assert sorted(placed) == ["mouse", "pliers", "scissors"]
    # A heap: at least two of them touch once it has settled.
    assert data["touching"] and all(set(pair) <= set(placed) for pair in data["touching"])
    assert data["drop_s"] > 3 * pile.DROP_INTERVAL_S and isinstance(data["settled"], bool)
    # Every object is in the bin, knocked off, or left after failed picks.
    cleared, lost = set(data["objects_cleared"]), set(data["objects_lost"])
    assert not cleared & lost and cleared | lost <= set(placed)
    picks = [p for p in data["picks"] if p["outcome"] not in ("no_grasp", "blocked",
                                                               "unreachable")]
    assert sum(p["outcome"] == "success" for p in picks) == len(cleared)
    assert len(cleared) >= 2, data["picks"]
    assert data["outcome"] == ("success" if len(cleared) == 3 else "not_cleared")
    # Pushes, when a look found nothing to pick: each with where, which
    # way, how far and what moved; at most control.max_pushes.
    assert isinstance(data["pushes"], list)
    assert len(data["pushes"]) <= scenario.control.max_pushes
    for push in data["pushes"]:
        assert {"start_W", "direction_W", "length_m", "moved", "outcome"} <= set(push)
        assert data["picks"][push["after_pick"]]["outcome"] in ("no_grasp", "blocked",
                                                                "unreachable")
    assert 0 < data["robot_time_s"] < data["sim_time_s"]
    # Pictures of the heap at the first look (with the plans) and at the end.
    assert (tmp_path / "fgm_scene_000.png").stat().st_size > 10_000
    assert (tmp_path / "fgm_scene_000_end.png").stat().st_size > 10_000
    columns, rows = per_pile_table([data])
    assert rows[0][:4] == ["fgm/scene/000", 3, len(cleared), len(lost)]


def _pile_record(scene, placed, cleared, lost, outcomes, robot_s):
    return {"id": f"fgm/scene/{scene:03d}", "object": SCENE, "planner": "fgm",
            "outcome": "success" if len(cleared) == len(placed) else "not_cleared",
            "objects_placed": placed, "objects_cleared": cleared, "objects_lost": lost,
            "pushes": 0, "robot_time_s": robot_s, "redraws": [], "touching": [["a", "b"]],
            "picks": [{"object": o, "outcome": out, "reason": ""} for o, out in outcomes]}


def test_the_pile_tables_count_lost_objects_pick_success_and_picks_per_hour():
    records = [
        _pile_record(0, ["a", "b", "c"], ["a", "b"], ["c"],
                     [("a", "success"), ("c", "collision"), ("-", "blocked"),
                      ("b", "success")], 60.0),
        _pile_record(1, ["d", "e"], ["d", "e"], [],
                     [("d", "missed"), ("d", "success"), ("e", "success")], 30.0),
    ]
    columns, rows = pile_table(records)
    # 5 placed, 4 cleared, 1 lost; 6 picks moved for (blocked is a look),
    # 4 into the bin in 90 s of robot time: 160 an hour.
    assert dict(zip(columns, rows[0], strict=True)) == {
        "planner": "fgm", "piles": 2, "objects placed": 5, "objects cleared": 4,
        "objects lost": 1, "cleared %": 80.0, "picks": 6, "pick success %": 66.7,
        "pushes": 0, "robot time h": 0.025, "picks per hour": 160}
    _, per_pile = per_pile_table(records)
    assert per_pile == [
        ["fgm/scene/000", 3, 2, 1, 3, 2, 1, 0, 0, 1, 60.0, "not_cleared"],
        ["fgm/scene/001", 2, 2, 0, 3, 2, 0, 0, 0, 1, 30.0, "success"]]
    summary = clearing_summary(records)
    assert summary.startswith("# Clearing a pile")
    assert "- `fgm/scene/000`: c\n" in summary
    assert "| fgm | 2 | 5 | 4 | 80 | 1.5 |" in summary  # the clearing table follows


def test_a_clutter_summary_has_no_pile_tables():
    records = [{"id": "fgm/scene/000", "object": SCENE, "planner": "fgm",
                "outcome": "success", "objects_placed": ["a"], "objects_cleared": ["a"],
                "picks": [{"object": "a", "outcome": "success", "reason": ""}]}]
    summary = clearing_summary(records)
    assert summary.startswith("# Clearing a cluttered table")
    assert "pile" not in summary
    assert pile_table(records) == (pile_table([])[0], [])
    assert clearing_table(records)[1] == [["fgm", 1, 1, 1, 100.0, 1.0, 100.0, 1]]


def test_an_object_on_the_heap_in_the_bin_is_in_the_bin():
    from fgm_drake.models.dimensions import BIN_OUTER_SIZE_M, BIN_WELD_XYZ
    from fgm_drake.systems.clutter import BIN_HEAP_ABOVE_RIM_M, _in_bin

    x, y, z = BIN_WELD_XYZ
    rim = z + BIN_OUTER_SIZE_M[2]
    assert _in_bin(np.array([x, y, z + 0.03]))
    # On the objects already in it, 3 cm above the rim (a full bin) ...
    assert _in_bin(np.array([x + 0.05, y, rim + 0.03]))
    # ... but not held high above it, nor beside it.
    assert not _in_bin(np.array([x, y, rim + BIN_HEAP_ABOVE_RIM_M + 0.01]))
    assert not _in_bin(np.array([x + BIN_OUTER_SIZE_M[0], y, z + 0.03]))


def test_a_merged_segment_stays_while_one_of_its_objects_is_still_tried():
    from fgm_drake.systems.clutter import _Candidate, still_to_clear

    merged = _Candidate(1, 3, None, None, covers=(3, 5))   # pliers (3) with a screwdriver (5)
    alone = _Candidate(2, 4, None, None, covers=(4,))
    unknown = _Candidate(3, None, None, None)
    # The pliers failed twice (not active); the screwdriver in their segment has not.
    assert still_to_clear([merged, alone, unknown], active=[4, 5]) == [merged, alone, unknown]
    assert still_to_clear([merged, alone, unknown], active=[4]) == [alone, unknown]
    # A segment recorded without what it covers is its own object's.
    assert still_to_clear([_Candidate(4, 3, None, None)], active=[5]) == []
