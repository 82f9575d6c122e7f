"""The peers in grasp trials: the same seeded draws and views as ours, their
ranked grasps tried by IK in order, their records in our records' fields."""

from pathlib import Path

import pytest

from fgm_drake.cli import main
from fgm_drake.systems.contact_graspnet import PEERS_PYTHON_VARIABLE, peers_environment_missing
from fgm_drake.systems.runner import TrialRunner
from fgm_drake.systems.scenario import load_scenario
from fgm_drake.systems.trial_records import TrialSpec

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper.yaml"
TABLE2 = load_scenario(PAPER, "table2")
GLUE = TABLE2.object_labels().index("glue")
# What every trial's record says about its grasp, ours or a peer's.
GRASP_FIELDS = ("planner", "found", "quality", "planning_ms", "opening_m", "X_WG", "outcome")


@pytest.fixture(scope="module")
def glue_trials():
    """The first glue trial of table2 run by fgm and by the antipodal peer,
    and the antipodal one again in a fresh runner."""
    with TrialRunner(TABLE2) as runner:
        fgm = runner.run(TrialSpec("glue", GLUE, 0, "fgm")).to_json()
        antipodal = runner.run(TrialSpec("glue", GLUE, 0, "antipodal")).to_json()
    with TrialRunner(TABLE2) as runner:
        again = runner.run(TrialSpec("glue", GLUE, 0, "antipodal")).to_json()
    return fgm, antipodal, again


def test_an_antipodal_trial_grasps_the_glue_and_records_our_fields(glue_trials):
    fgm, antipodal, _ = glue_trials
    assert antipodal["outcome"] == "success", antipodal["reason"]
    assert antipodal["id"] == "antipodal/glue/000"
    for name in GRASP_FIELDS:
        assert antipodal.get(name) is not None, name
        assert fgm.get(name) is not None, name
    assert antipodal["planner"] == "antipodal" and antipodal["found"]
    assert 1 <= antipodal["candidates_tried"] <= antipodal["candidates"]
    assert 0.0 <= antipodal["quality"] <= 1.0
    assert 0.0 < antipodal["opening_m"] <= TABLE2.gripper.max_opening_m
    # Ours keeps its record as before: no peer fields.
    assert "candidates" not in fgm and "candidates_tried" not in fgm


def test_a_peer_plans_on_the_same_draws_and_is_repeatable(glue_trials):
    fgm, antipodal, again = glue_trials
    assert antipodal["object_pose"] == fgm["object_pose"]
    assert antipodal["calibration_error"] == fgm["calibration_error"]
    assert antipodal["X_WG"] == again["X_WG"]
    assert antipodal["outcome"] == again["outcome"]


def test_contact_graspnet_without_its_environment_stops_before_the_batch(
        tmp_path, monkeypatch, capsys):
    monkeypatch.setenv(PEERS_PYTHON_VARIABLE, str(tmp_path / "no-venv" / "bin" / "python"))
    output = tmp_path / "results"
    code = main(["trials", str(PAPER), "--name", "table2", "--planners", "fgm",
                 "contact_graspnet", "--objects", "glue", "--trials", "1",
                 "--output", str(output), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "make peers" in err and "Traceback" not in err
    assert not output.exists(), "a rejected batch wrote its results folder"


@pytest.mark.slow
@pytest.mark.peers
@pytest.mark.skipif(peers_environment_missing() is not None,
                    reason="Contact-GraspNet's environment .venv-peers is missing "
                           "(`make peers`, ~5 GB)")
def test_a_contact_graspnet_trial_is_repeatable_with_one_worker_per_runner():
    spec = TrialSpec("glue", GLUE, 0, "contact_graspnet")
    with TrialRunner(TABLE2) as runner:
        first = runner.run(spec).to_json()
        worker = runner.peer("contact_graspnet")._worker
        second = runner.run(spec).to_json()
        assert runner.peer("contact_graspnet")._worker is worker, "one worker per runner"
    assert worker._process.poll() is not None, "closing the runner ends its worker"
    assert first["outcome"] != "error", first.get("traceback")
    for name in GRASP_FIELDS:
        assert first.get(name) is not None, name
    assert first["found"] and 1 <= first["candidates_tried"] <= first["candidates"]
    assert first["X_WG"] == second["X_WG"] and first["quality"] == second["quality"]
