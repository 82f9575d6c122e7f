"""The numpy core stands alone, and a plain (non-editable) install works."""

import subprocess
import sys
from pathlib import Path

import pytest
from cli_environment import cli_environment

ROOT = Path(__file__).resolve().parents[1]


def test_core_never_imports_pydrake():
    code = (
        "import sys, fgm_drake, fgm_drake.cli, fgm_drake.synthetic, fgm_drake.overlay, "
        "fgm_drake.io\n"
        "assert not [m for m in sys.modules if m.startswith('pydrake')], 'pydrake imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_the_core_commands_run_without_loading_drake(tmp_path):
    # The parser holds the simulation's commands too; only running one loads Drake.
    code = (
        "import contextlib, io, sys\n"
        "from fgm_drake.cli import main\n"
        "for command in ('show', 'trials'):\n"
        "    with contextlib.redirect_stdout(io.StringIO()) as help_text:\n"
        "        try:\n"
        "            main([command, '--help'])\n"
        "        except SystemExit as exit_:\n"
        "            assert exit_.code == 0\n"
        "    assert help_text.getvalue().startswith(f'usage: fgm-drake {command}')\n"
        f"assert main(['demo', '--output', {str(tmp_path)!r}]) == 0\n"
        "assert not [m for m in sys.modules if m.startswith('pydrake')], 'pydrake imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, env=cli_environment())


@pytest.mark.parametrize("command", ["show", "trials"])
def test_without_drake_the_simulation_commands_say_what_they_need(command):
    # sys.modules["pydrake"] = None is how Python marks a module as not importable.
    code = (
        "import sys\n"
        "sys.modules['pydrake'] = None\n"
        "from fgm_drake.cli import main\n"
        f"sys.exit(main([{command!r}]))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            env=cli_environment())
    assert result.returncode == 2
    assert result.stderr.strip() == (
        f"fgm-drake: error: fgm-drake {command} simulates in Drake, and pydrake is not "
        "installed: pip install 'drake==1.58.*' (plan and demo need no Drake)")


@pytest.mark.slow
@pytest.mark.sim  # imports the station
def test_plain_install_is_importable_from_any_directory(tmp_path):
    target = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
         "--target", str(target), str(ROOT)],
        check=True,
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    code = (
        "import fgm_drake, pathlib; from fgm_drake.cli import example_dir\n"
        f"assert pathlib.Path(fgm_drake.__file__).is_relative_to({str(target)!r})\n"
        "assert (example_dir() / 'color.png').is_file()\n"
        "from fgm_drake.cli import main, default_scenario_file\n"
        "assert main(['demo', '--output', 'out']) == 0\n"
        "from fgm_drake.models import package_xml\n"
        f"assert package_xml().is_relative_to({str(target)!r}) and package_xml().is_file()\n"
        "from fgm_drake.systems.station import object_catalogue, MakeGraspStation\n"
        "from fgm_drake.systems.scenario import load_scenario\n"
        "assert len(object_catalogue()) == 13\n"
        "scenario = load_scenario(default_scenario_file(), 'table2')\n"
        "MakeGraspStation(scenario, 'tape')\n"
    )
    env = {"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"}
    subprocess.run([sys.executable, "-c", code], cwd=elsewhere, env=env, check=True)


@pytest.mark.sim  # loads every public name, pydrake with them
def test_the_systems_package_hands_on_its_public_names_without_loading_drake():
    code = (
        "import sys, importlib\n"
        "import fgm_drake.systems as systems\n"
        "assert not [m for m in sys.modules if m.startswith('pydrake')], 'pydrake imported'\n"
        "from fgm_drake.systems import (RgbdSegmenter, FuzzyGmmGraspPlanner, GraspToGripperPose,\n"
        "    KinectDepthNoise, MakeGraspStation, load_scenario, Scenario, validate_scenario,\n"
        "    TrialRunner, run_batch)\n"
        "from fgm_drake.systems import perception, station, scenario\n"
        "assert FuzzyGmmGraspPlanner is perception.FuzzyGmmGraspPlanner\n"
        "assert MakeGraspStation is station.MakeGraspStation and Scenario is scenario.Scenario\n"
        "for name in systems.__all__:\n"
        "    assert getattr(systems, name) is not None, name\n"
        "assert 'MakeGraspStation' in dir(systems)\n"
        "try:\n"
        "    systems.NoSuchThing\n"
        "except AttributeError as error:\n"
        "    assert 'NoSuchThing' in str(error)\n"
        "else:\n"
        "    raise AssertionError('unknown names must raise AttributeError')\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    # A submodule imported first (the command line's way in) meets no cycle.
    subprocess.run([sys.executable, "-c", "import fgm_drake.systems.commands"], check=True)
