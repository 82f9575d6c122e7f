"""Meshcat: a real headless Chromium draws the scene, live and from saved HTML."""

import shutil
import subprocess
import sys

import cv2
import numpy as np
import pytest
from cli_environment import cli_environment
from test_scenarios import ROOT

from fgm_drake.systems.meshcat_view import make_meshcat, show_view
from fgm_drake.systems.scenario import load_scenario
from fgm_drake.systems.station import MakeGraspStation
from fgm_drake.systems.trial_records import TrialSpec
from fgm_drake.systems.trials import setup_trial

BROWSER = next((b for b in ("chromium", "chromium-browser", "google-chrome")
                if shutil.which(b)), None)
needs_browser = pytest.mark.skipif(
    BROWSER is None, reason="no Chromium on this machine (.ci/run installs Debian's chromium)")


def screenshot(url, path, tmp_path):
    """Headless Chromium, WebGL through SwiftShader, no network beyond localhost."""
    command = [
        BROWSER, "--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        f"--user-data-dir={tmp_path / 'chromium-profile'}", "--window-size=900,600",
        "--virtual-time-budget=8000", f"--screenshot={path}", url,
    ]
    subprocess.run(command, check=True, capture_output=True, timeout=120)
    image = cv2.imread(str(path))
    assert image is not None, "Chromium wrote no screenshot"
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def drawn(image):
    """How much of a screenshot is scene: distinct colours and the share of
    the green gripper target the view draws."""
    colours = len(np.unique(image.reshape(-1, 3) // 8, axis=0))
    r, g, b = (image[..., i].astype(int) for i in range(3))
    green = np.mean((g > 120) & (g > r + 50) & (g > b + 50))
    return colours, green


@pytest.fixture(scope="module")
def shown():
    scenario = load_scenario(ROOT / "scenarios" / "paper.yaml", "default")
    meshcat = make_meshcat()
    planned = setup_trial(MakeGraspStation(scenario, "glue", meshcat=meshcat),
                          TrialSpec("glue", 0, 0), simulate=False, labels=True)
    show_view(meshcat, planned.station, planned.context, planned.view, planned.plan)
    return meshcat, planned


def test_meshcat_listens_on_localhost_only(shown):
    meshcat, _ = shown
    assert meshcat.web_url().startswith("http://localhost:")


@pytest.mark.browser
@needs_browser
def test_live_meshcat_page_draws_the_scene(shown, tmp_path):
    meshcat, planned = shown
    assert planned.plan.found
    image = screenshot(meshcat.web_url(), tmp_path / "live.png", tmp_path)
    colours, green = drawn(image)
    assert colours > 200, "the page is a blank canvas"
    assert green > 0.001, "the gripper target is not drawn"
    # Delete what the view drew (point cloud, plan, gripper target): the
    # same page must then look different and lose the green target.
    meshcat.Delete("/fgm")
    empty = screenshot(meshcat.web_url(), tmp_path / "empty.png", tmp_path)
    assert drawn(empty)[1] < green / 10
    changed = np.abs(empty.astype(int) - image.astype(int)).max(axis=2) > 30
    assert changed.mean() > 0.005


@pytest.mark.browser
@needs_browser
def test_show_command_saves_html_that_opens_without_a_server(tmp_path):
    html = tmp_path / "scene.html"
    result = subprocess.run(
        [sys.executable, "-m", "fgm_drake.cli", "show", "--object", "mouse", "--no-wait",
         "--html", str(html)],
        capture_output=True, text=True, timeout=300, check=False, env=cli_environment(),
    )
    assert result.returncode == 0, result.stderr
    assert "mouse: grasp at K=" in result.stdout and f"wrote {html}: the scene" in result.stdout
    # The server is gone when the command ends: its address is not printed.
    assert "Meshcat: http" not in result.stdout
    assert html.stat().st_size > 100_000
    image = screenshot(html.as_uri(), tmp_path / "static.png", tmp_path)
    colours, green = drawn(image)
    assert colours > 200 and green > 0.001


def test_with_html_the_commands_say_where_the_pages_are_not_a_server_that_is_gone(
        tmp_path, capsys, caplog):
    from fgm_drake.cli import main

    def announced():
        return [r for r in caplog.records if "Meshcat listening" in r.getMessage()]

    html = tmp_path / "scene.html"
    assert main(["show", "--object", "mouse", "--no-wait", "--html", str(html)]) == 0
    out = capsys.readouterr().out
    assert f"wrote {html}: the scene as a self-contained page" in out
    assert "Meshcat: http" not in out and html.stat().st_size > 100_000
    assert not announced(), "Drake logged the address of a server that is gone"

    output = tmp_path / "batch"
    assert main(["trials", "--name", "default", "--objects", "glue", "--trials", "1",
                 "--output", str(output), "--no-progress", "--html"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"HTML replays: {output / 'replays'}/<trial>.html, one "
                          "self-contained page per trial")
    assert "Meshcat: http" not in out and not announced()
    assert (output / "replays" / "fgm_glue_000.html").is_file()
    # Live, the server's address is worth printing.
    make_meshcat(announce=True)
    assert announced()
