"""Every object in view on real camera frames, with no background image.

Frames (each with the objects a person counts in it, a pixel on each, in
the frame folder's ``objects.json``):

- GraspNet-1Billion's example scene (``graspnet/graspnet-baseline``,
  ``doc/example_data/``: RealSense D435, 1280 x 720, millimetre PNG depth,
  ``meta.mat`` intrinsics), planned without and with its workspace mask.
  Its licence forbids copying it into this repository: give its folder with
  ``--graspnet DIR`` or ``FGM_DRAKE_GRASPNET_EXAMPLE``
  (tests/data/graspnet_example/README.md); without it the row says so.
- A Primesense frame of clutter from Berkeley AUTOLAB's ``gqcnn``
  (``tests/data/gqcnn_clutter``, 640 x 480).

Per frame: objects counted, labels found, objects found alone (the label
at the object's pixel holds no other counted object's pixel and no other
label has it: neither merged nor missing), labels on no counted object,
grasps found, and the planning time of the whole frame (segment and plan
every object, :func:`fgm_drake.plan_scene`), the median of ``--repeats``
runs after one warm-up, single-threaded, wall and CPU time, with the
machine's load average.
With ``--sim-trials N`` (default 2; 0 skips it), the same on simulated
Table 2 views (scenario ``table2`` of scenarios/paper.yaml, the first N
trials of each object: the object dropped at the trial's pose and settled,
the Kinect-like camera's noisy view and its background view), planned both
ways, with the background pair (paper Eq. 3) and without: per way, the
views whose true object is one label of its own (IoU >= 0.8 against the
render's label image), labels on nothing, grasps found and the median
time. This part needs Drake.

With ``--baseline REV`` (default ``4244a30``, before the speed-ups of
issue 33's goal; ``none`` skips it), the same frames are also timed with
the package as it was at git revision REV (``git archive`` into the
temporary folder, run in a child process), frame by frame in turn with
the current code, so that both see the same load; and the time of each
stage of the segmentation and planning (CPU ms a frame, from wrappers
around the stages' functions, in separate runs) for both.

Writes the Primesense frame's overlay into ``docs/real_frames.png``,
``benchmarks/results/real_frames.md`` and the time figures of
``docs/real_frames.md`` (between its ``real_frames.py`` markers).
GraspNet's overlay is a derivative of its image, which its licence
forbids distributing: it goes to
``--private-overlays`` (default: the system's temporary folder), never into
the repository. Usage::

    python benchmarks/real_frames.py [--graspnet DIR] [--repeats 9] [--private-overlays DIR]
        [--baseline REV]
"""

from __future__ import annotations

import argparse
import collections
import functools
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import header, load_average, markdown_table, save, single_threaded  # noqa: E402

single_threaded()

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from fgm_drake import draw_scene, plan_scene, read_camera_file  # noqa: E402
from fgm_drake.io import read_color, read_depth, write_color  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
DOCS = ROOT / "docs"
# Planning the whole frame should take less than this [ms] (issue 33).
GOAL_MS = 100.0
# The revision timed beside the current code by default: the last before
# the speed-ups toward GOAL_MS.
BASELINE = "4244a30"
# The stages timed: (module, the function's names, name in the table);
# the first of the names the module has is wrapped (a stage's function may
# be named otherwise at another revision). The segmentation's are the
# functions segment_objects calls on the way without a background
# (fgm_drake.segmentation imports them by name, so they are wrapped
# there); the rest of segment_objects is its own.
STAGES = (
    ("fgm_drake.segmentation", ("plane_foreground",),
     "foreground: plane fit, flying pixels, colour, holes"),
    ("fgm_drake.segmentation", ("split_by_height",), "split_by_height"),
    ("fgm_drake.segmentation", ("object_split_edges",), "depth-jump split lines"),
    ("fgm_drake.segmentation", ("_split_components", "split_touching_objects"),
     "split_touching_objects"),
    ("fgm_drake.segmentation", ("_hole_join_table", "join_across_holes"),
     "join across holes"),
    ("fgm_drake.segmentation", ("_edge_structure", "drop_edge_structure"),
     "structure at the edge dropped"),
    ("fgm_drake.plan_scene", ("segment_objects",), "segmentation, all"),
    ("fgm_drake.plan_scene", ("_plan_object",), "plans, all objects"),
)
# docs/real_frames.md: the figures this script writes lie between these.
DOC = DOCS / "real_frames.md"
DOC_BEGIN = "<!-- real_frames.py: time figures -->"
DOC_END = "<!-- /real_frames.py -->"


@dataclass
class Frame:
    """One real frame: its images, camera and counted objects."""

    name: str
    folder: Path
    color: str
    depth: str
    camera: str
    workspace: str | None
    # The overlay's file name, and whether it may go into docs/ (the
    # frame's licence lets it be distributed) or only into a private folder.
    overlay: str | None
    distributable: bool


def _frames(graspnet: Path | None) -> list[Frame | str]:
    """The frames to run, or for one not available the reason."""
    frames: list[Frame | str] = []
    if graspnet is not None and (graspnet / "meta.mat").is_file():
        frames.append(Frame("GraspNet example, no workspace mask", graspnet, "color.png",
                            "depth.png", "meta.mat", None, None, False))
        frames.append(Frame("GraspNet example, its workspace mask", graspnet, "color.png",
                            "depth.png", "meta.mat", "workspace_mask.png",
                            "fgm_drake_real_frames_graspnet.png", False))
    else:
        frames.append("GraspNet example: not run (give --graspnet DIR or "
                      "FGM_DRAKE_GRASPNET_EXAMPLE; tests/data/graspnet_example/README.md)")
    frames.append(Frame("gqcnn Primesense clutter, frame 0", DATA / "gqcnn_clutter",
                        "color.png", "depth.png", "camera.json", None,
                        "real_frames.png", True))
    return frames


def _counted(frame: Frame) -> dict[str, tuple[int, int]]:
    """The counted objects: name -> pixel (u, v). GraspNet's come from
    tests/data/graspnet_example (the frame's own folder holds none)."""
    for folder in (frame.folder, DATA / "graspnet_example"):
        path = folder / "objects.json"
        if path.is_file() and (folder == frame.folder or frame.camera == "meta.mat"):
            data = json.loads(path.read_text())
            return {name: tuple(uv) for name, uv in data["objects"].items()}
    raise SystemExit(f"no objects.json for {frame.name}")


def _alone(labels: np.ndarray, counted: dict[str, tuple[int, int]]) -> tuple[int, int, list]:
    """How many counted objects have a label of their own, how many labels
    hold no counted object, and the names of those not alone with why."""
    at = {name: int(labels[v, u]) for name, (u, v) in counted.items()}
    holders = list(at.values())
    alone = [name for name, label in at.items() if label > 0 and holders.count(label) == 1]
    problems = []
    for name, label in at.items():
        if label == 0:
            problems.append(f"{name}: no label")
        elif holders.count(label) > 1:
            others = [n for n, k in at.items() if k == label and n != name]
            problems.append(f"{name}: shares label {label} with {', '.join(others)}")
    spare = sorted(set(range(1, int(labels.max()) + 1)) - set(holders))
    if spare:
        problems.append(f"labels on no counted object: {spare}")
    return len(alone), len(spare), problems


def _first_reason(reason: str | None) -> str:
    """A planner's reason for no grasp, to its first candidate's verdict."""
    reason = reason or ""
    head, _, rest = reason.partition(": ")
    return f"{head}: {rest.split(';')[0]} ..." if rest else reason


def _load(frame: Frame) -> tuple:
    """The frame's colour (H, W, 3) uint8, depth (H, W) [m], intrinsics and
    workspace mask (H, W) bool or None."""
    intrinsics, depth_scale = read_camera_file(frame.folder / frame.camera)
    color = read_color(frame.folder / frame.color)
    depth = read_depth(frame.folder / frame.depth, depth_scale or 0.001)
    workspace = None
    if frame.workspace:
        workspace = cv2.imread(str(frame.folder / frame.workspace), cv2.IMREAD_UNCHANGED) > 0
    return color, depth, intrinsics, workspace


def _time_frame(frame: Frame, repeats: int) -> tuple[dict, object]:
    """Medians of ``repeats`` runs of plan_scene on the frame after one
    warm-up (wall and CPU ms of the whole frame, wall ms of its
    segmentation), then the CPU ms a frame of each of STAGES over as many
    runs with the stages wrapped; and the last run's ScenePlan."""
    color, depth, intrinsics, workspace = _load(frame)
    scene = plan_scene(color, depth, intrinsics, workspace=workspace)  # warm-up
    totals, cpu, segments = [], [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        scene = plan_scene(color, depth, intrinsics, workspace=workspace)
        totals.append(1000 * (time.perf_counter() - start))
        cpu.append(1000 * (time.process_time() - start_cpu))
        segments.append(scene.timing_ms["segment"])
    spent = collections.defaultdict(list)
    originals = []
    for module_name, names, stage in STAGES:
        module = sys.modules[module_name]
        name = next((name for name in names if hasattr(module, name)), None)
        if name is None:
            continue  # a revision without this stage
        original = getattr(module, name)
        originals.append((module, name, original))

        @functools.wraps(original)
        def timed(*args, _original=original, _stage=stage, **kwargs):
            start = time.process_time()
            try:
                return _original(*args, **kwargs)
            finally:
                spent[_stage].append(time.process_time() - start)

        setattr(module, name, timed)
    try:
        for _ in range(repeats):
            plan_scene(color, depth, intrinsics, workspace=workspace)
    finally:
        for module, name, original in originals:
            setattr(module, name, original)
    stages = {stage: 1000 * sum(times) / repeats for stage, times in spent.items()}
    return {"total_ms": statistics.median(totals), "cpu_ms": statistics.median(cpu),
            "segment_ms": statistics.median(segments), "stages": stages}, scene


def _baseline_package(revision: str) -> Path:
    """A folder holding fgm_drake as it was at git ``revision`` (extracted
    once into the temporary folder and kept: its numba kernels are compiled
    there on first use)."""
    sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short=12", revision],
                         check=True, capture_output=True, text=True).stdout.strip()
    folder = Path(tempfile.gettempdir()) / f"fgm_drake-{sha}"
    if not (folder / "fgm_drake" / "__init__.py").is_file():
        folder.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", sha, "fgm_drake"],
                                 check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    return folder


def _time_baseline(package: Path | None, frame: Frame, repeats: int) -> dict:
    """_time_frame of ``frame`` in a child process importing fgm_drake from
    ``package`` (None: this environment's). Every frame is timed in a
    process of its own, the current code's as the baseline's: a frame's
    time must not depend on the frames planned before it in one process
    (the memory allocator's state they leave)."""
    env = dict(os.environ)
    if package is not None:
        env["PYTHONPATH"] = str(package)
    out = subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), "--time-frame",
         json.dumps(asdict(frame), default=str), "--repeats", str(repeats)],
        check=True, capture_output=True, text=True, env=env,
        cwd=str(package or ROOT)).stdout
    timing = json.loads(out.strip().splitlines()[-1])
    if package is not None and (Path(timing["package"]).resolve()
                                != (package / "fgm_drake").resolve()):
        raise SystemExit(f"the baseline run imported {timing['package']}, not {package}")
    return timing


def _run(frame: Frame, repeats: int, private: Path) -> dict:
    """The frame's row: its timing from a child process (:func:`_time_baseline`),
    its labels and grasps from one plan here."""
    timing = _time_baseline(None, frame, repeats)
    color, depth, intrinsics, workspace = _load(frame)
    scene = plan_scene(color, depth, intrinsics, workspace=workspace)
    counted = _counted(frame)
    alone, spare, problems = _alone(scene.labels, counted)
    overlay = None
    if frame.overlay:
        overlay = (DOCS if frame.distributable else private) / frame.overlay
        write_color(overlay, draw_scene(scene, color))
    names = {int(scene.labels[v, u]): name for name, (u, v) in counted.items()}
    no_grasp = [f"{names.get(obj.label, 'label')} ({obj.label}): {_first_reason(obj.reason)}"
                for obj in scene.objects if not obj.found]
    return {
        "frame": frame.name,
        "size": f"{scene.labels.shape[1]} x {scene.labels.shape[0]}",
        "counted": len(counted),
        "labels": len(scene.objects),
        "alone": alone,
        "spare": spare,
        "grasps": scene.grasps,
        **timing,
        "problems": problems,
        "no_grasp": no_grasp,
        "overlay": overlay,
        "distributable": frame.distributable,
    }


def _simulated(trials_per_object: int, repeats: int) -> list[dict]:
    """plan_scene on simulated Table 2 views, with and without the
    background pair: one row per way."""
    from dataclasses import replace

    from fgm_drake.scenarios import default_scenario_file
    from fgm_drake.segmentation import object_ious
    from fgm_drake.systems.perception import intrinsics_from_camera_info
    from fgm_drake.systems.scenario import load_scenario
    from fgm_drake.systems.station import MakeGraspStation
    from fgm_drake.systems.trial_records import TrialSpec
    from fgm_drake.systems.trials import setup_trial

    scenario = load_scenario(default_scenario_file(), "table2")
    ways = {"with the background pair": replace(scenario.planner, segmentation="rgbd"),
            "without a background": replace(scenario.planner, segmentation="plane")}
    found = {way: {"views": 0, "alone": 0, "spare": 0, "grasps": 0, "ms": [], "cpu_ms": [],
                   "misses": []} for way in ways}
    for index, name in enumerate(scenario.object_labels()):
        station = MakeGraspStation(scenario, scenario.objects[index])
        intrinsics = intrinsics_from_camera_info(station.camera_info)
        for trial in range(trials_per_object):
            setup = setup_trial(station, TrialSpec(name, index, trial), labels=True)
            view, background = setup.view, setup.background
            truth = station.object_mask(view).astype(np.int32)
            for way, config in ways.items():
                pair = ({"background_color": background.color,
                         "background_depth": background.depth}
                        if config.segmentation == "rgbd" else {})
                times, cpu = [], []
                for _ in range(repeats):
                    start, start_cpu = time.perf_counter(), time.process_time()
                    scene = plan_scene(view.color, view.depth, intrinsics,
                                       gripper=scenario.gripper, config=config, **pair)
                    times.append(1000 * (time.perf_counter() - start))
                    cpu.append(1000 * (time.process_time() - start_cpu))
                row = found[way]
                row["views"] += 1
                iou = float(object_ious(scene.labels, truth)[0])
                row["alone"] += iou >= 0.8
                if iou < 0.8:
                    row["misses"].append(f"{name}/{trial} (IoU {iou:.2f})")
                best = np.bincount(scene.labels[truth > 0], minlength=2)[1:]
                owner = int(np.argmax(best)) + 1 if best.any() else 0
                row["spare"] += len(scene.objects) - (owner > 0)
                row["grasps"] += bool(owner and scene.objects[owner - 1].found)
                row["ms"].append(statistics.median(times))
                row["cpu_ms"].append(statistics.median(cpu))
        print(f"simulated {name}: {trials_per_object} views", flush=True)
    return [{"way": way, **row, "ms": statistics.median(row["ms"]),
             "cpu_ms": statistics.median(row["cpu_ms"])} for way, row in found.items()]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    default = os.environ.get("FGM_DRAKE_GRASPNET_EXAMPLE")
    parser.add_argument("--graspnet", type=Path, default=Path(default) if default else None,
                        help="folder of GraspNet's example frame (color.png, depth.png, "
                        "meta.mat, workspace_mask.png)")
    parser.add_argument("--repeats", type=int, default=9,
                        help="timed runs per frame, after one warm-up (default 9)")
    parser.add_argument("--sim-trials", type=int, default=2,
                        help="simulated Table 2 views per object, planned with and without "
                        "the background pair (default 2; 0 skips them; needs Drake)")
    parser.add_argument("--private-overlays", type=Path, default=Path(tempfile.gettempdir()),
                        help="folder for the overlays of frames whose licence forbids "
                        "distributing them (GraspNet's; default: the temporary folder)")
    parser.add_argument("--baseline", default=BASELINE,
                        help=f"git revision whose fgm_drake is timed on the same frames, in "
                        f"turn with the current code (default {BASELINE}; 'none' skips it)")
    parser.add_argument("--time-frame", help=argparse.SUPPRESS)  # the child's frame, JSON
    args = parser.parse_args()
    if args.time_frame:
        # The child process of --baseline: one frame's timing as JSON.
        import fgm_drake

        fields = json.loads(args.time_frame)
        frame = Frame(**{**fields, "folder": Path(fields["folder"])})
        timing, _ = _time_frame(frame, args.repeats)
        print(json.dumps({**timing, "package": str(Path(fgm_drake.__file__).parent)}))
        return
    baseline = None if args.baseline.lower() == "none" else args.baseline
    package = _baseline_package(baseline) if baseline else None
    load_before = load_average()
    rows, skipped, before = [], [], []
    for frame in _frames(args.graspnet):
        if isinstance(frame, str):
            skipped.append(frame)
            continue
        if package is not None:
            before.append(_time_baseline(package, frame, args.repeats))
            print(f"{frame.name} at {baseline}: {before[-1]['cpu_ms']:.0f} ms CPU", flush=True)
        rows.append(_run(frame, args.repeats, args.private_overlays))
        print(f"{frame.name}: {rows[-1]['alone']}/{rows[-1]['counted']} objects alone, "
              f"{rows[-1]['grasps']} grasps, {rows[-1]['total_ms']:.0f} ms"
              + (f"; overlay {rows[-1]['overlay']}" if rows[-1]["overlay"] else ""), flush=True)
    simulated = _simulated(args.sim_trials, max(1, args.repeats // 3)) if args.sim_trials else []
    load_after = load_average()
    table = markdown_table(
        ["frame", "size px", "objects counted", "labels found", "objects alone",
         "labels on no object", "grasps found", "whole frame ms (median)", "of it segmenting ms",
         "whole frame CPU ms (median)"],
        [[r["frame"], r["size"], r["counted"], r["labels"], r["alone"], r["spare"], r["grasps"],
          f"{r['total_ms']:.0f}", f"{r['segment_ms']:.0f}", f"{r['cpu_ms']:.0f}"] for r in rows])
    print(table)
    lines = [header("Real frames: every object in view, no background image"), ""]
    lines.append(
        f"{args.repeats} timed runs of `plan_scene` per frame after one warm-up, each "
        f"frame in a process of its own, single-threaded, default PlannerConfig "
        f"(segmentation without a background: the support plane fitted to the depth "
        f"image); goal: under {GOAL_MS:.0f} ms a frame. "
        f"Load average (1, 5, 15 min) before: {load_before}; after: {load_after} (other "
        f"work shared the 2 cores: wall times are upper bounds; the CPU time, "
        f"time.process_time, is the timing process's own). 'objects alone': the label at "
        f"the counted object's pixel holds no other counted object's pixel.")
    lines += ["", table, ""]
    for frame in skipped:
        lines.append(f"- {frame}")
    if before:
        lines += ["", f"## Before and after: revision {baseline} and this one", "",
                  f"The same frames timed in turn, frame by frame, with fgm_drake as it was at "
                  f"{baseline} (a child process) and as it is: CPU ms, the median of "
                  f"{args.repeats} runs after one warm-up; the stages' CPU ms a frame from "
                  f"{args.repeats} further runs with each stage's function wrapped (the "
                  f"segmentation's named stages are those of the way without a background; "
                  f"'segmentation, all' holds them).", ""]
        lines.append(markdown_table(
            ["frame", f"whole frame CPU ms at {baseline}", "whole frame CPU ms now",
             f"of it segmenting ms (wall) at {baseline}", "of it segmenting ms (wall) now"],
            [[r["frame"], f"{b['cpu_ms']:.0f}", f"{r['cpu_ms']:.0f}", f"{b['segment_ms']:.0f}",
              f"{r['segment_ms']:.0f}"] for b, r in zip(before, rows, strict=True)]))
        stages = [stage for _, _, stage in STAGES]
        lines += ["", markdown_table(
            ["stage (CPU ms a frame)"] + [f"{r['frame']}: {when}" for r in rows
                                          for when in (baseline, "now")],
            [[stage] + [f"{t['stages'][stage]:.1f}" if stage in t["stages"] else "-"
                        for b, r in zip(before, rows, strict=True) for t in (b, r)]
             for stage in stages])]
        print(lines[-1])
    if simulated:
        sim_table = markdown_table(
            ["segmentation", "views", "object one label of its own (IoU >= 0.8)",
             "labels on nothing", "grasps on the object", "median ms a view",
             "median CPU ms a view"],
            [[r["way"], r["views"], r["alone"], r["spare"], r["grasps"], f"{r['ms']:.0f}",
              f"{r['cpu_ms']:.0f}"] for r in simulated])
        print(sim_table)
        lines += ["", "## Simulated Table 2 views, both ways", "",
                  f"Scenario table2 (scenarios/paper.yaml), the first {args.sim_trials} trials "
                  "of each object: the object settled at the trial's pose, the Kinect-like "
                  "camera's noisy view and background view; plan_scene with the scenario's "
                  "planner, against the background pair (segmentation rgbd) and without it "
                  f"(plane); times the median of {max(1, args.repeats // 3)} runs a view.",
                  "", sim_table, ""]
        for r in simulated:
            lines.append(f"- {r['way']}: object not one label of its own in "
                         + (", ".join(r["misses"]) if r["misses"] else "no view") + ".")
    for r in rows:
        lines.append(f"\n## {r['frame']}\n")
        if r["overlay"] and r["distributable"]:
            name = r["overlay"].name
            lines.append(f"Overlay: [docs/{name}](../../docs/{name}).\n")
        elif r["overlay"]:
            lines.append("Overlay: written outside the repository (its licence forbids "
                         "distributing the frame or derivatives of it).\n")
        lines.append("Segmentation: " + ("; ".join(r["problems"]) if r["problems"]
                                         else "every counted object alone, no other label")
                     + ".\n")
        lines.append("No grasp: " + ("; ".join(r["no_grasp"]) if r["no_grasp"] else "none")
                     + ".")
    path = save("real_frames.md", "\n".join(lines) + "\n")
    print(f"wrote {path}")
    _write_doc_figures(rows, simulated)


def _write_doc_figures(rows: list[dict], simulated: list[dict]) -> None:
    """docs/real_frames.md's time figures, from this run, between its
    DOC_BEGIN and DOC_END markers."""
    text = DOC.read_text()
    if DOC_BEGIN not in text or DOC_END not in text:
        print(f"{DOC}: no {DOC_BEGIN} ... {DOC_END} markers; its figures not written")
        return

    def cpu(name: str) -> str:
        found = [r["cpu_ms"] for r in rows if r["frame"].startswith(name)]
        return "-".join(f"{ms:.0f}" for ms in sorted(found)) if found else "(not run)"

    figures = (
        f"- Time (CPU, the median of the last run, {_today()}): a whole GraspNet "
        f"frame, 1280 x 720, {cpu('GraspNet example, its workspace mask')} ms with its "
        f"workspace mask and {cpu('GraspNet example, no workspace mask')} ms without (the "
        f"goal is {GOAL_MS:.0f} ms), the 640 x 480 Primesense frame {cpu('gqcnn')} ms")
    if simulated:
        ways = {r["way"]: r["cpu_ms"] for r in simulated}
        figures += (f", a simulated Table 2 view {ways['without a background']:.0f} ms "
                    f"without a background and {ways['with the background pair']:.0f} ms "
                    "with the pair")
    figures += (". Each stage's share, and the same frames timed at an earlier revision, "
                "are in the results file.")
    head, rest = text.split(DOC_BEGIN, 1)
    _, tail = rest.split(DOC_END, 1)
    DOC.write_text(f"{head}{DOC_BEGIN}\n{_wrap(figures)}\n{DOC_END}{tail}")
    print(f"wrote the time figures of {DOC}")


def _today() -> str:
    """Today's date, UTC, as 2026-12-22."""
    import datetime

    return f"{datetime.datetime.now(datetime.UTC):%Y-%m-%d}"


def _wrap(bullet: str, width: int = 78) -> str:
    """A markdown bullet wrapped to ``width`` columns, continued under its text."""
    import textwrap

    return "\n".join(textwrap.wrap(bullet, width=width, subsequent_indent="  "))


if __name__ == "__main__":
    main()
