"""Bad input ends `trials` and `show` at once: exit status 2, one or two
lines naming the file, the field or object and what to do, nothing written."""

import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_environment import cli_environment

from fgm_drake.cli import main
from fgm_drake.systems import runner, validation
from fgm_drake.systems.batch import run_batch
from fgm_drake.systems.scenario import load_scenario, with_changes
from fgm_drake.systems.validation import ScenarioError, validate_scenario

ROOT = Path(__file__).resolve().parents[1]
# Rejecting a scenario builds each object's station once (about 0.15 s each).
REJECT_WITHIN_S = 10.0

TWO_BODIES_SDF = """<?xml version="1.0"?>
<sdf version="1.10"><model name="pair">
  <link name="a"><inertial><mass>0.1</mass></inertial></link>
  <link name="b"><inertial><mass>0.1</mass></inertial></link>
</model></sdf>
"""

# The robot, the table, the bin and the floor of scenarios/paper.yaml's
# clutter scenario (a scene clears the table into the bin).
CLUTTER_DIRECTIVES = """  directives:
  - add_model: {{name: baxter_like, file: package://fgm_drake_models/baxter_like/baxter_like.sdf}}
  - add_weld: {{parent: world, child: baxter_like::base}}
  - add_model: {{name: table, file: package://fgm_drake_models/table/table.sdf}}
  - add_weld: {{parent: world, child: table::table, X_PC: {{translation: [0.75, 0.20, 0.0]}}}}
  - add_model: {{name: bin, file: package://fgm_drake_models/bin/bin.sdf}}
  - add_weld: {{parent: world, child: bin::bin, X_PC: {{translation: [0.66, 0.58, 0.76]}}}}
  - add_model: {{name: floor, file: package://fgm_drake_models/floor/floor.sdf}}
  - add_weld: {{parent: world, child: floor::floor}}
"""

# (scenario text, what the message must say). {dir} is the test's folder.
BAD_SCENARIOS = {
    "unknown object": ("mine:\n  objects: [glue, banana]\n",
                       ["s.yaml", "objects[1] 'banana'", "unknown object 'banana'",
                        "give one of clip"]),
    # A scene draws from every object of the list, so every one is checked,
    # not only those of the trials' specs (the first, for scenes).
    "unknown object in a clutter scenario": (
        "mine:\n  objects: [glue, tape, banana]\n  objects_per_scene: 2\n  scenes: 1\n"
        + CLUTTER_DIRECTIVES,
        ["s.yaml", "objects[2] 'banana'", "unknown object 'banana'", "give one of clip"]),
    "missing model file": ("mine:\n  objects: [glue, {dir}/nothing.sdf]\n",
                           ["s.yaml", "objects[1]", "nothing.sdf does not exist"]),
    "unreadable model file": ("mine:\n  objects: [{dir}/broken.sdf]\n",
                              ["s.yaml", "objects[0]", "broken.sdf", "XML",
                               "fix the model file or remove the entry"]),
    "not one free body": ("mine:\n  objects: [{dir}/pair.sdf]\n",
                          ["s.yaml", "objects[0]", "exactly one body", "it has 2",
                           "fix the model file or remove the entry"]),
    "placement off the table": ("mine:\n  objects: [glue]\n  placement: {{x_m: [0.2, 0.3]}}\n",
                                ["s.yaml", "scenario 'mine'", "puts objects off the table",
                                 "spans x"]),
    "value of the wrong type": ("mine:\n  objects: [glue]\n  planner: {{k_max: many}}\n",
                                ["s.yaml", "scenario 'mine'", "planner.k_max", "'many'"]),
    "value out of range": ("mine:\n  objects: [glue]\n  trials_per_object: 0\n",
                           ["s.yaml", "scenario 'mine'", "trials_per_object must be >= 1"]),
    "duplicated key": ("mine:\n  objects: [glue]\n  trials_per_object: 2\n"
                       "  trials_per_object: 3\n",
                       ["s.yaml, lines 3 and 4", "'mine.trials_per_object' is given twice",
                        "keep one"]),
    "YAML syntax error": ("mine:\n  objects: [glue\n  trials_per_object: 2\n",
                          ["s.yaml, line 3, column 20: YAML syntax error",
                           "expected ',' or ']'"]),
}


@pytest.fixture
def folder(tmp_path):
    (tmp_path / "pair.sdf").write_text(TWO_BODIES_SDF)
    (tmp_path / "broken.sdf").write_text('<sdf version="1.10"><model name="x"><link name="a">')
    return tmp_path


@pytest.mark.parametrize("case", list(BAD_SCENARIOS))
def test_a_bad_scenario_ends_trials_at_once_with_status_2(case, folder, capsys):
    text, expected = BAD_SCENARIOS[case]
    scenario_file = folder / "s.yaml"
    scenario_file.write_text(text.format(dir=folder))
    output = folder / "results"
    start = time.perf_counter()
    code = main(["trials", str(scenario_file), "--name", "mine", "--output", str(output),
                 "--no-progress"])
    elapsed = time.perf_counter() - start
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("fgm-drake: error: ")
    for piece in expected:
        assert piece in err, err
    assert len(err.strip().splitlines()) <= 2, err
    assert "Traceback" not in err
    assert not output.exists(), "a rejected batch wrote its results folder"
    assert elapsed < REJECT_WITHIN_S


def test_an_output_that_is_a_file_ends_trials_at_once_with_status_2(tmp_path, capsys):
    taken = tmp_path / "results.txt"
    taken.write_text("a user's file")
    for output in (taken, taken / "sub"):
        start = time.perf_counter()
        code = main(["trials", "--name", "default", "--trials", "1", "--output", str(output),
                     "--no-progress"])
        err = capsys.readouterr().err
        assert code == 2, err
        assert err.strip() == f"fgm-drake: error: --output {output} is a file, or under one: " \
            "give a folder"
        assert time.perf_counter() - start < REJECT_WITHIN_S
    assert taken.read_text() == "a user's file"
    # From Python, after the scenario's check, before any trial.
    with pytest.raises(ValueError, match=r"the batch's output .*results.txt is a file"):
        run_batch(_default_with(objects=["glue"], trials_per_object=1), taken, progress=False)


@pytest.mark.parametrize("command", ["trials", "show"])
def test_a_file_of_one_scenario_needs_no_name_and_one_of_several_lists_them(
        command, tmp_path, capsys):
    # Each file's scenarios name an unknown object, so that the command ends
    # at once, saying which scenario it took.
    scenario_file = tmp_path / "s.yaml"
    for text, expected in [
            ("mine:\n  objects: [banana]\n", "s.yaml, scenario 'mine', objects[0] 'banana'"),
            ("_shared: {trials_per_object: 1}\nmine:\n  objects: [banana]\n",
             "s.yaml, scenario 'mine', objects[0] 'banana'"),
            ("mine:\n  objects: [banana]\ndefault:\n  objects: [kiwi]\n",
             "s.yaml, scenario 'default', objects[0] 'kiwi'"),
            ("mine:\n  objects: [banana]\nyours:\n  objects: [kiwi]\n",
             f"{scenario_file} holds 2 scenarios: choose one with --name (mine, yours)")]:
        scenario_file.write_text(text)
        code = main([command, str(scenario_file), *(["--no-wait"] if command == "show" else
                                                    ["--output", str(tmp_path / "out")])])
        err = capsys.readouterr().err
        assert code == 2, err
        assert err.startswith("fgm-drake: error: ") and expected in err, err
    assert not (tmp_path / "out").exists()


def test_show_rejects_a_bad_object_before_starting_meshcat(folder, capsys):
    scenario_file = folder / "s.yaml"
    scenario_file.write_text(f"mine:\n  objects: [{folder}/pair.sdf]\n")
    code = main(["show", str(scenario_file), "--name", "mine", "--no-wait"])
    captured = capsys.readouterr()
    assert code == 2
    assert "objects[0]" in captured.err and "exactly one body" in captured.err
    assert "Meshcat" not in captured.out + captured.err


def test_the_console_script_prints_one_line_and_no_traceback(tmp_path):
    scenario_file = tmp_path / "s.yaml"
    scenario_file.write_text("mine:\n\tobjects: [glue]\n")
    result = subprocess.run(
        [sys.executable, "-m", "fgm_drake.cli", "trials", str(scenario_file), "--name", "mine",
         "--output", str(tmp_path / "out")], capture_output=True, text=True, timeout=60,
        env=cli_environment())
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"fgm-drake: error: {scenario_file}, line 2, column 1: YAML syntax error: found "
        "character '\\t' that cannot start any token"]
    assert not (tmp_path / "out").exists()


def test_validate_scenario_checks_only_the_objects_asked_for():
    scenario = load_scenario(ROOT / "scenarios" / "paper.yaml", "default")
    scenario.objects = ["glue", "banana"]
    validate_scenario(scenario, objects=["glue"])  # builds glue's station, no error
    with pytest.raises(ScenarioError, match=r"^mine.yaml, objects\[1\] 'banana': unknown"):
        validate_scenario(scenario, source="mine.yaml")



def _default_with(**changes):
    return with_changes(load_scenario(ROOT / "scenarios" / "paper.yaml", "default"), **changes)


@pytest.mark.parametrize("workers", [1, 2])
def test_a_batch_run_from_python_rejects_a_bad_object_before_any_trial(tmp_path, workers):
    # run_batch validates as the command line does: the mistake is one clear
    # error, not every trial's "error" record after the good objects ran.
    scenario = _default_with(objects=["glue", "banana"], trials_per_object=1)
    start = time.monotonic()
    with pytest.raises(ScenarioError, match=r"^the scenario, objects\[1\] 'banana': unknown"):
        run_batch(scenario, tmp_path / "out", workers=workers, progress=False)
    assert time.monotonic() - start < REJECT_WITHIN_S
    assert not (tmp_path / "out").exists()


def test_a_batch_run_from_python_runs_on_the_stations_it_validated(tmp_path, monkeypatch):
    built = {"validation": [], "runner": []}

    def counting(module, key):
        make = module.MakeGraspStation

        def wrapped(scenario, spec, **kwargs):
            built[key].append(spec)
            return make(scenario, spec, **kwargs)

        monkeypatch.setattr(module, "MakeGraspStation", wrapped)

    counting(validation, "validation")
    counting(runner, "runner")
    result = run_batch(_default_with(objects=["glue"], trials_per_object=1), tmp_path,
                       progress=False, overlays=False)
    assert [r["id"] for r in result.records] == ["fgm/glue/000"]
    assert result.records[0]["outcome"] != "error", result.records[0]
    assert built == {"validation": ["glue"], "runner": []}
