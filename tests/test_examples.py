"""The scripts in examples/ run as a user runs them: each in a fresh
interpreter, in an empty folder, and says and writes what it promises
(3-10 s each: marked slow, so ``make test`` runs them, not ``test-fast``)."""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_environment import cli_environment

from fgm_drake import CameraIntrinsics
from fgm_drake.cli import example_dir, run_plan
from fgm_drake.io import read_color, write_color, write_depth
from fgm_drake.synthetic import render

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run_example(name, cwd, *args, timeout=300):
    """Runs examples/<name> with this interpreter in ``cwd``; returns its stdout."""
    result = subprocess.run([sys.executable, str(EXAMPLES / name), *map(str, args)], cwd=cwd,
                            capture_output=True, text=True, env=cli_environment(),
                            timeout=timeout, check=False)
    assert result.returncode == 0, result.stdout + result.stderr
    return result.stdout


def test_every_example_has_a_docstring_saying_how_to_run_it():
    scripts = sorted(EXAMPLES.glob("*.py"))
    assert [p.name for p in scripts] == ["bring_your_object.py", "compose_diagram.py",
                                         "plan_from_images.py"]
    for script in scripts:
        source = script.read_text()
        assert source.startswith('"""'), script.name
        assert f"python examples/{script.name}" in source.split('"""')[1], script.name


@pytest.mark.slow
def test_plan_from_images_on_the_bundled_example(tmp_path):
    printed = run_example("plan_from_images.py", tmp_path, "--output", tmp_path / "out")
    # The same plan as the core's run_plan (what `fgm-drake demo` does).
    folder = example_dir()
    camera = json.loads((folder / "camera.json").read_text())
    plan, result = run_plan(
        color=folder / "color.png", depth=folder / "depth.png",
        background_color=folder / "background_color.png",
        background_depth=folder / "background_depth.png",
        intrinsics=CameraIntrinsics(camera["fx"], camera["fy"], camera["cx"], camera["cy"]),
        depth_scale=camera["depth_scale"])
    centre = plan.grasp.candidate.rectangle.center_px
    assert f"object mask: {result['mask_pixels']} pixels" in printed
    assert f"grasp found with K={plan.k} components" in printed
    assert f"centre {centre[0]:.1f}, {centre[1]:.1f} px" in printed
    assert f"open the gripper to {plan.grasp.opening_m * 1000:.1f} mm" in printed
    assert "X_CG =" in printed
    overlay = tmp_path / "out" / "overlay.png"
    assert f"wrote {overlay}" in printed
    picture = read_color(overlay)
    assert picture.shape == read_color(folder / "color.png").shape
    # The jaws are drawn in yellow.
    assert np.all(picture == (255, 255, 0), axis=2).sum() > 20


@pytest.mark.slow
def test_plan_from_images_on_files_of_your_own(tmp_path):
    scene = render("hammer", yaw_rad=0.6, seed=21)
    write_color(tmp_path / "c.png", scene.color)
    write_color(tmp_path / "bc.png", scene.background_color)
    write_depth(tmp_path / "d.png", scene.depth)
    write_depth(tmp_path / "bd.png", scene.background_depth)
    printed = run_example("plan_from_images.py", tmp_path, "--color", "c.png", "--depth", "d.png",
                          "--background-color", "bc.png", "--background-depth", "bd.png",
                          "--intrinsics", "525,525,319.5,239.5")
    pixels = int(re.search(r"object mask: (\d+) pixels", printed).group(1))
    assert pixels == pytest.approx(scene.true_mask.sum(), rel=0.05)
    assert "grasp found with K=" in printed
    # The default output folder, in the folder it ran in.
    assert read_color(tmp_path / "plan_output" / "overlay.png").shape == scene.color.shape


@pytest.mark.slow
@pytest.mark.sim
def test_compose_diagram_prints_a_gripper_pose_on_the_object(tmp_path):
    printed = run_example("compose_diagram.py", tmp_path)
    assert "grasp found with K=" in printed
    position = re.search(r"X_WG: position \[([-\d. ]+)\] m", printed).group(1)
    p_WG = np.array(position.split(), float)
    centre = np.array(re.search(r"centre in the world: \[([-\d. ]+)\] m",
                                printed).group(1).split(), float)
    # Between the fingertips on the tape (a ring 0.10 m across, 0.03 m high).
    assert np.linalg.norm(p_WG[:2] - centre[:2]) < 0.06
    assert centre[2] < p_WG[2] < centre[2] + 0.03
    # The gripper approaches straight down: its +z along the world's -z.
    matrix = re.search(r"X_WG =\n(.*)", printed, re.S).group(1)
    rows = [np.array(line.strip(" []").split(), float) for line in matrix.splitlines()[:3]]
    assert rows[2][2] == pytest.approx(-1.0, abs=0.02)


@pytest.mark.slow
@pytest.mark.sim
def test_bring_your_object_runs_a_trial_on_a_bar_it_makes(tmp_path):
    printed = run_example("bring_your_object.py", tmp_path, "--output", "out")
    urdf = tmp_path / "out" / "model" / "hex_bar.urdf"
    assert f"object: {Path('out') / 'model' / 'hex_bar.urdf'}" in printed
    assert urdf.is_file() and (urdf.parent / "hex_bar.obj").is_file()
    outcome = re.search(r"^fgm/hex_bar/000: (\w+)$", printed, re.M).group(1)
    # The trial ran to a verdict (not an error of the set-up or the physics).
    assert outcome not in ("error", "physics_error"), printed
    records = [json.loads(line) for line in
               (tmp_path / "out" / "trials" / "trials.jsonl").read_text().splitlines()]
    assert [(r["id"], r["outcome"]) for r in records] == [("fgm/hex_bar/000", outcome)]
    assert "## Outcomes" in printed and "| hex_bar |" in printed
    assert (tmp_path / "out" / "trials" / "index.html").is_file()
