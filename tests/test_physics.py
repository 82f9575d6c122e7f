"""Simulations that blow up are seen (fgm_drake.systems.physics), and the
failures of a trial's steps are made here, not waited for: a real Drake
simulation whose state is poisoned with NaN, or a step that raises."""

from pathlib import Path

import numpy as np
import pytest
from pydrake.multibody.math import SpatialVelocity
from pydrake.systems.analysis import Simulator

from fgm_drake.systems import clutter as clutter_module
from fgm_drake.systems import grasp_play
from fgm_drake.systems.batch_report import outcome_table
from fgm_drake.systems.clutter import pick_outcome_table, run_scene
from fgm_drake.systems.physics import PHYSICS_ERROR, PhysicsError, advance_to
from fgm_drake.systems.runner import TrialRunner
from fgm_drake.systems.scenario import load_scenario, with_changes
from fgm_drake.systems.trial_records import OUTCOMES, SCENE, TrialSpec

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper.yaml"
SOAP = str(ROOT / "tests" / "data" / "soap_bar.sdf")


def _poison(station, context, index: int = 0) -> str:
    """Gives object ``index`` a NaN angular velocity, as a diverged contact
    solve leaves it; returns the body's scoped name."""
    body = station.objects[index].body
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    station.plant.SetFreeBodySpatialVelocity(
        plant_context, body, SpatialVelocity(w=[np.nan, 0.0, 0.0], v=[0.0, 0.0, 0.0]))
    return body.scoped_name().to_string()


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(PAPER, "default")


@pytest.fixture(scope="module")
def soap(scenario):
    """The default scenario with a bar too slippery to hold: its first
    attempt is always ``missed``, a failed lift that is tried again."""
    return with_changes(scenario, objects=[SOAP], max_attempts=3)


def test_a_non_finite_state_stops_the_simulation_with_the_phase_time_and_body(scenario):
    station = TrialRunner(scenario).station(TrialSpec("glue", 0, 0))
    context = station.create_context()
    simulator = Simulator(station, context)
    simulator.Initialize()
    advance_to(simulator, station.plant, 0.02, "settling")  # a finite state passes
    name = _poison(station, context)
    with pytest.raises(PhysicsError) as caught:
        advance_to(simulator, station.plant, 0.1, "settling")
    error = caught.value
    assert error.phase == "settling" and 0.02 <= error.time_s <= 0.1
    assert name in error.bodies and "baxter_like" not in " ".join(error.bodies)
    assert error.to_json() == {"phase": "settling", "time_s": error.time_s,
                               "bodies": error.bodies}
    assert f"during the settling at t = {error.time_s:.3f} s" in str(error)


def test_other_simulation_errors_are_not_physics_errors(scenario):
    station = TrialRunner(scenario).station(TrialSpec("glue", 0, 0))
    simulator = Simulator(station, station.create_context())
    simulator.Initialize()

    def refuse(context):
        raise RuntimeError("a bug, not a blow-up")

    simulator.set_monitor(refuse)
    with pytest.raises(RuntimeError, match="a bug") as caught:
        advance_to(simulator, station.plant, 0.1, "hold")
    assert not isinstance(caught.value, PhysicsError)


def test_a_trial_that_blows_up_on_the_approach_is_a_physics_error(scenario, monkeypatch):
    approach_from = grasp_play.approach_from

    def blow_up(station, simulator, motion, t0, target=0):
        _poison(station, simulator.get_context(), target)
        return approach_from(station, simulator, motion, t0, target)

    monkeypatch.setattr(grasp_play, "approach_from", blow_up)
    record = TrialRunner(scenario).run(TrialSpec("glue", 0, 0)).to_json()
    assert record["outcome"] == PHYSICS_ERROR
    assert record["physics_error"]["attempt"] == 0
    assert record["physics_error"]["phase"] == "approach"
    assert any("glue" in body for body in record["physics_error"]["bodies"])
    assert "blew up during the approach" in record["reason"]
    assert "traceback" not in record  # not a bug of ours
    assert PHYSICS_ERROR in OUTCOMES
    columns, rows = outcome_table([record])
    assert rows[0][columns.index(PHYSICS_ERROR)] == 1


def test_a_retry_that_raises_leaves_the_first_attempt_standing(soap, monkeypatch):
    go_home = grasp_play.go_home
    calls = []

    def crash(station, simulator):
        calls.append(simulator.get_context().get_time())
        raise RuntimeError("injected: the way home failed")

    monkeypatch.setattr(grasp_play, "go_home", crash)
    record = TrialRunner(soap).run(TrialSpec(soap.objects[0], 0, 0)).to_json()
    monkeypatch.setattr(grasp_play, "go_home", go_home)
    assert len(calls) == 1  # a crashed retry ends the retries
    assert record["outcome"] == "missed"  # the first attempt stands
    first, second = record["attempts"]
    assert first["outcome"] == "missed"
    assert second["outcome"] == "error"
    assert second["reason"] == "RuntimeError: injected: the way home failed"
    assert record["success_within_attempts"] is False
    assert "physics_error" not in record


def test_a_retry_that_blows_up_is_its_physics_error_and_the_first_attempt_stands(
        soap, monkeypatch):
    go_home = grasp_play.go_home

    def blow_up(station, simulator):
        _poison(station, simulator.get_context())
        go_home(station, simulator)

    monkeypatch.setattr(grasp_play, "go_home", blow_up)
    record = TrialRunner(soap).run(TrialSpec(soap.objects[0], 0, 0)).to_json()
    assert record["outcome"] == "missed"
    assert [a["outcome"] for a in record["attempts"]] == ["missed", PHYSICS_ERROR]
    assert record["physics_error"]["attempt"] == 1
    assert record["physics_error"]["phase"] == "return home"
    assert record["success_within_attempts"] is False


def test_a_scene_that_blows_up_keeps_its_picks_and_says_where(monkeypatch):
    clutter = load_scenario(PAPER, "clutter")
    pair = with_changes(clutter, objects=["glue", "mouse"], objects_per_scene=2, scenes=1)
    play = clutter_module._ClearingRun._play
    plays = []

    def second_pick_blows_up(self, simulator, motion, target, pick):
        plays.append(target)
        if len(plays) == 2:
            _poison(self.station, simulator.get_context(), target)
        return play(self, simulator, motion, target, pick)

    monkeypatch.setattr(clutter_module._ClearingRun, "_play", second_pick_blows_up)
    record = run_scene(pair, TrialSpec(SCENE, 0, 0)).to_json()
    assert record["outcome"] == PHYSICS_ERROR
    assert [p["outcome"] for p in record["picks"]] == ["success", PHYSICS_ERROR]
    assert len(record["objects_cleared"]) == 1
    assert record["physics_error"]["pick"] == 1
    assert record["physics_error"]["phase"] in ("approach", "lift", "hold")
    columns, rows = pick_outcome_table([record])
    assert rows[0][columns.index(PHYSICS_ERROR)] == 1 and rows[0][columns.index("error")] == 0
