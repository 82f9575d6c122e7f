"""The simulation commands' malloc (fgm_drake.allocator): tcmalloc preloaded
by a restart of the command, the same trial records as with the system's."""

import json
import os
import subprocess
import sys

import pytest

from fgm_drake import allocator
from fgm_drake.systems.results import without_clocks

TCMALLOC = allocator.find_allocator({allocator.ENVIRONMENT_VARIABLE: "auto"})
needs_tcmalloc = pytest.mark.skipif(
    TCMALLOC is None or "tcmalloc" not in TCMALLOC.name,
    reason="no tcmalloc on this machine (.ci/run installs Debian's libtcmalloc-minimal4)")


def _trial(tmp_path, name: str, malloc: str) -> tuple[subprocess.CompletedProcess, dict]:
    """One default-scenario trial of the glue through the command line, as
    a user runs it, with FGM_DRAKE_MALLOC=malloc."""
    environ = allocator.child_environment(malloc)
    output = tmp_path / name
    result = subprocess.run(
        [sys.executable, "-m", "fgm_drake.cli", "-v", "trials", "--name", "default",
         "--objects", "glue", "--trials", "1", "--output", str(output), "--no-progress"],
        capture_output=True, text=True, check=False, env=environ, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    (record,) = [json.loads(line) for line in (output / "trials.jsonl").read_text().splitlines()]
    return result, record


@needs_tcmalloc
def test_trials_restart_with_tcmalloc_and_give_the_same_records(tmp_path):
    fast, fast_record = _trial(tmp_path, "tcmalloc", "auto")
    plain, plain_record = _trial(tmp_path, "system", "system")
    # What the command's own process had mapped (read from /proc/self/maps).
    assert "memory allocator: tcmalloc (" in fast.stderr
    assert "memory allocator: system" in plain.stderr
    assert fast_record["outcome"] == "success"
    assert fast_record.keys() == plain_record.keys()
    assert without_clocks(fast_record) == without_clocks(plain_record)


def test_an_unknown_choice_is_a_clear_error_and_nothing_runs(tmp_path):
    environ = dict(os.environ, **{allocator.ENVIRONMENT_VARIABLE: "tcmallok"})
    output = tmp_path / "never"
    result = subprocess.run(
        [sys.executable, "-m", "fgm_drake.cli", "trials", "--name", "default",
         "--output", str(output)],
        capture_output=True, text=True, check=False, env=environ, timeout=300)
    assert result.returncode == 2
    assert "FGM_DRAKE_MALLOC='tcmallok' is not one of auto, system" in result.stderr
    assert "Traceback" not in result.stderr
    assert not output.exists()


def test_choices(tmp_path):
    assert allocator.find_allocator({allocator.ENVIRONMENT_VARIABLE: "system"}) is None
    library = tmp_path / "libmine.so"
    library.write_bytes(b"")
    assert allocator.find_allocator({allocator.ENVIRONMENT_VARIABLE: str(library)}) == library
    with pytest.raises(ValueError, match="nor a file"):
        allocator.find_allocator({allocator.ENVIRONMENT_VARIABLE: str(tmp_path / "missing.so")})
    # This process (pytest) was not restarted, so it runs the C library's malloc,
    # unless the one running the tests preloaded a known allocator.
    if "LD_PRELOAD" not in os.environ:
        assert allocator.active_allocator() == "system"



NOTE = "fgm-drake: note: trials run about 1.1-1.2x faster with tcmalloc"


@pytest.fixture
def no_allocator_installed(monkeypatch):
    """This process as on a machine where ``auto`` finds no allocator."""
    monkeypatch.setenv(allocator.ENVIRONMENT_VARIABLE, "auto")
    monkeypatch.setattr(allocator, "find_allocator", lambda environ=None: None)
    monkeypatch.setattr(allocator, "active_allocator", lambda: "system")


def test_the_note_on_tcmalloc_comes_with_v_after_a_run_that_succeeded(
        no_allocator_installed, monkeypatch, capsys):
    from fgm_drake.cli import main
    from fgm_drake.systems import commands

    def trials_that_succeed(args):
        print("the batch's output")
        return 0

    monkeypatch.setattr(commands, "run_trials_command", trials_that_succeed)
    assert main(["-v", "trials", "--no-progress"]) == 0
    captured = capsys.readouterr()
    assert captured.out == "the batch's output\n"
    assert captured.err.count(NOTE) == 1
    assert captured.err.rstrip().splitlines()[-1].startswith(NOTE)
    assert "apt install libtcmalloc-minimal4" in captured.err
    # Without -v, or with the choice made, there is no note.
    assert main(["trials", "--no-progress"]) == 0
    assert NOTE not in capsys.readouterr().err
    monkeypatch.setenv(allocator.ENVIRONMENT_VARIABLE, "system")
    assert main(["-v", "trials", "--no-progress"]) == 0
    assert NOTE not in capsys.readouterr().err


@pytest.mark.parametrize("verbose", [[], ["-v"]])
def test_the_note_on_tcmalloc_never_comes_with_an_error(
        no_allocator_installed, tmp_path, capsys, verbose):
    from fgm_drake.cli import main

    output = tmp_path / "never"
    code = main([*verbose, "trials", "--name", "no_such_scenario", "--output", str(output)])
    err = capsys.readouterr().err
    assert code == 2
    assert NOTE not in err
    errors = [line for line in err.splitlines() if not line.startswith("INFO ")]
    assert errors[0].startswith("fgm-drake: error: ") and "no scenario 'no_such_scenario'" in (
        errors[0])
    assert not output.exists()
