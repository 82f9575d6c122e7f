import json
import subprocess
import sys

import cv2
import numpy as np
import pytest
from cli_environment import cli_environment

from fgm_drake import intersection_over_union
from fgm_drake.cli import example_dir, main
from fgm_drake.io import read_color, read_depth, write_color, write_depth
from fgm_drake.synthetic import render


@pytest.fixture(scope="module")
def image_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("rgbd")
    scene = render("hammer", yaw_rad=0.6, depth_noise=True, seed=21)
    write_color(folder / "c.png", scene.color)
    write_color(folder / "bc.png", scene.background_color)
    write_depth(folder / "d.png", scene.depth)
    write_depth(folder / "bd.npy", scene.background_depth)
    return folder, scene


def _plan_args(folder, *extra):
    return [
        "plan", "--color", str(folder / "c.png"), "--depth", str(folder / "d.png"),
        "--background-color", str(folder / "bc.png"),
        "--background-depth", str(folder / "bd.npy"),
        "--intrinsics", "525,525,319.5,239.5", *extra,
    ]


def test_depth_files_round_trip_in_millimetres_and_npy(tmp_path):
    depth = np.array([[0.0, 0.8004, np.nan], [1.2, 0.5, 0.0]], np.float32)
    write_depth(tmp_path / "d.png", depth)
    raw = cv2.imread(str(tmp_path / "d.png"), cv2.IMREAD_ANYDEPTH)
    assert raw.dtype == np.uint16 and raw.tolist() == [[0, 800, 0], [1200, 500, 0]]
    np.testing.assert_allclose(read_depth(tmp_path / "d.png"), [[0, 0.8, 0], [1.2, 0.5, 0]])
    np.testing.assert_allclose(read_depth(tmp_path / "d.png", 0.0001), [[0, 0.08, 0],
                                                                        [0.12, 0.05, 0]])
    write_depth(tmp_path / "d.npy", depth)
    np.testing.assert_array_equal(read_depth(tmp_path / "d.npy"), depth)


def test_plan_command_writes_json_and_overlay(image_files, tmp_path, capsys):
    folder, scene = image_files
    out, overlay = tmp_path / "plan.json", tmp_path / "plan.png"
    assert main(_plan_args(folder, "--output", str(out), "--overlay", str(overlay))) == 0
    data = json.loads(out.read_text())
    assert data["found"] is True and data["k"] >= 1
    assert np.asarray(data["grasp"]["X_CG"]).shape == (4, 4)
    # The mask found from the files is the true object.
    assert data["mask_pixels"] == pytest.approx(scene.true_mask.sum(), rel=0.05)
    picture = read_color(overlay)
    assert picture.shape == scene.color.shape
    # The overlay draws the jaws in yellow and the opening in green.
    assert np.all(picture == (255, 255, 0), axis=2).sum() > 20
    assert np.all(picture == (0, 230, 0), axis=2).sum() > 20
    assert "grasp at K=" in capsys.readouterr().out


def test_plan_command_prints_json_without_output(image_files, capsys):
    folder, _ = image_files
    assert main(_plan_args(folder)) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["found"] is True
    assert "grasp at K=" in captured.err


@pytest.mark.parametrize(
    "change, message",
    [
        (("--color", "missing.png"), "does not exist"),
        (("--depth", "c.png"), "is 8-bit; depth needs 16-bit PNG"),
        (("--intrinsics", "525,525,nan,1"), "finite"),
    ],
)
def test_plan_command_reports_bad_files_clearly(image_files, capsys, change, message):
    folder, _ = image_files
    args = _plan_args(folder)
    flag, value = change
    args[args.index(flag) + 1] = value if flag == "--intrinsics" else str(folder / value)
    try:
        code = main(args)
    except SystemExit as exit_:  # argparse rejects bad intrinsics itself
        code = exit_.code
    assert code == 2
    assert message in capsys.readouterr().err


def test_depth_in_the_wrong_unit_is_a_clear_error(image_files, tmp_path, capsys):
    # Millimetres taken for metres would plan on an object a thousand times too large.
    folder, scene = image_files
    assert main(_plan_args(folder, "--depth-scale", "1")) == 2
    err = capsys.readouterr().err
    assert "reads a median 8" in err and "0.001 for millimetres" in err
    np.save(tmp_path / "mm.npy", scene.depth * 1000.0)
    args = _plan_args(folder)
    args[args.index("--depth") + 1] = str(tmp_path / "mm.npy")
    assert main(args) == 2
    assert "a .npy depth holds metres (divide millimetres by 1000)" in capsys.readouterr().err


def test_intrinsics_of_another_image_size_are_warned_of(image_files, capsys):
    # A principal point outside the image: intrinsics for another resolution
    # (or a crop's, shifted, which is why it is not an error).
    folder, _ = image_files
    args = _plan_args(folder)
    args[args.index("--intrinsics") + 1] = "1050,1050,959.5,539.5"
    assert main(args) == 0
    assert ("fgm-drake: warning: the principal point (cx, cy) = (959.5, 539.5) px lies "
            "outside the 640x480 px image" in capsys.readouterr().err)


def test_plan_output_into_a_closed_pipe_ends_quietly(image_files):
    folder, _ = image_files
    process = subprocess.Popen([sys.executable, "-m", "fgm_drake.cli", *_plan_args(folder)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               env=cli_environment())
    process.stdout.close()  # the reader is gone before the plan is printed (`| head`)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 141  # 128 + SIGPIPE, as the shell reports a closed pipe
    assert b"Traceback" not in err, err.decode()


def test_unreadable_image_file(tmp_path, capsys):
    (tmp_path / "junk.png").write_bytes(b"not an image")
    with pytest.raises(ValueError, match="cannot read"):
        read_color(tmp_path / "junk.png")
    with pytest.raises(ValueError, match="cannot read"):
        read_depth(tmp_path / "junk.png")


def test_demo_plans_the_bundled_tape(tmp_path, capsys):
    assert main(["demo", "--output", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "plan.json").read_text())
    assert data["found"] and data["k"] >= 2  # a tape roll is wider than the gripper
    printed = capsys.readouterr().out
    assert "too wide" in printed and str(tmp_path / "plan.png") in printed
    truth = read_color(example_dir() / "true_mask.png")[..., 0] > 127
    assert data["mask_pixels"] == pytest.approx(truth.sum(), rel=0.05)


def test_console_script_runs(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "fgm_drake.cli", "demo", "--output", str(tmp_path)],
        capture_output=True, text=True, check=False, env=cli_environment(),
    )
    assert result.returncode == 0, result.stderr
    assert "grasp at K=" in result.stdout


def test_iou_of_the_bundled_example_segmentation():
    from fgm_drake import segment

    folder = example_dir()
    mask = segment(read_color(folder / "color.png"), read_depth(folder / "depth.png"),
                   read_color(folder / "background_color.png"),
                   read_depth(folder / "background_depth.png"))
    truth = read_color(folder / "true_mask.png")[..., 0] > 127
    assert intersection_over_union(mask, truth) > 0.95


def test_version_and_the_demo_s_help(capsys):
    from importlib.metadata import version

    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out == f"fgm-drake {version('fgm-drake')}\n"
    with pytest.raises(SystemExit):
        main(["demo", "--help"])
    help_text = capsys.readouterr().out
    assert "Plan a grasp on the bundled RGB-D example" in help_text
    assert "plan.json and plan.png" in help_text


@pytest.mark.parametrize("command", ["plan", "demo", "show", "trials"])
def test_verbose_before_or_after_the_command(command):
    from fgm_drake.cli import build_parser

    parser = build_parser()
    required = {"plan": _plan_args(example_dir())[1:]}.get(command, [])
    for before, after, verbose in [([], [], False), (["-v"], [], True), ([], ["-v"], True),
                                   ([], ["--verbose"], True), (["-v"], ["-v"], True)]:
        args = parser.parse_args([*before, command, *required, *after])
        assert args.verbose is verbose, (before, command, after)


def test_demo_runs_with_verbose_after_the_command(tmp_path):
    assert main(["demo", "--output", str(tmp_path), "-v"]) == 0
    assert (tmp_path / "plan.json").is_file()


@pytest.fixture
def a_file(tmp_path):
    taken = tmp_path / "results.txt"
    taken.write_text("a user's file")
    return taken


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    (line,) = err.strip().splitlines()
    return line


def test_demo_into_a_file_or_under_one_ends_with_one_line_and_status_2(a_file, capsys):
    for output in (a_file, a_file / "sub", a_file / "sub" / "deeper"):
        assert main(["demo", "--output", str(output)]) == 2
        assert _one_error_line(capsys) == (
            f"fgm-drake: error: --output {output} is a file, or under one: give a folder")
    assert a_file.read_text() == "a user's file"


def test_plan_checks_both_destinations_before_writing_either(image_files, a_file, tmp_path,
                                                            capsys):
    folder, _ = image_files
    plan_json = tmp_path / "out" / "plan.json"
    cases = [
        (["--output", str(a_file / "plan.json")],
         f"--output {a_file / 'plan.json'} is under a file, {a_file}: give a path in a folder"),
        (["--output", str(plan_json), "--overlay", str(a_file / "sub" / "plan.png")],
         f"--overlay {a_file / 'sub' / 'plan.png'} is under a file, {a_file}: give a path "
         "in a folder"),
        (["--output", str(plan_json), "--overlay", str(tmp_path / "plan.xyz")],
         f"--overlay {tmp_path / 'plan.xyz'}: no image type is known by the name '.xyz': "
         "give a .png (or .jpg) file"),
        (["--output", str(tmp_path), "--overlay", str(tmp_path / "plan.png")],
         f"--output {tmp_path} is a folder: give a file's name"),
    ]
    for extra, message in cases:
        assert main(_plan_args(folder, *extra)) == 2
        assert _one_error_line(capsys) == f"fgm-drake: error: {message}"
        assert not plan_json.exists() and not (tmp_path / "out").exists()
        assert not (tmp_path / "plan.png").exists()
    assert a_file.read_text() == "a user's file"


def test_plan_into_a_folder_it_cannot_write_or_a_full_disk(image_files, tmp_path, capsys,
                                                           monkeypatch):
    # Tests run as root, whom a folder's mode does not stop: the two cases
    # are made by hand.
    import errno
    import os

    folder, _ = image_files
    output = tmp_path / "new" / "plan.json"
    monkeypatch.setattr(os, "access", lambda path, mode: False)
    assert main(_plan_args(folder, "--output", str(output))) == 2
    assert _one_error_line(capsys) == (
        f"fgm-drake: error: --output {output}: the folder {tmp_path} is not writable: give a "
        "path in a folder you can write in")
    monkeypatch.undo()

    def full(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(type(output), "write_text", full)
    assert main(_plan_args(folder, "--output", str(output))) == 2
    assert _one_error_line(capsys) == (
        f"fgm-drake: error: cannot write --output {output}: No space left on device")
