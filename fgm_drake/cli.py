"""The ``fgm-drake`` command line.

``fgm-drake plan`` plans a grasp from RGB-D image files (with a background
pair on the largest object; without one on every object in view, one JSON
and one overlay for all, :func:`fgm_drake.plan_scene`); ``fgm-drake demo``
plans one on the bundled example and says where the results are. The
simulation's commands (``fgm-drake show``: plan on a simulated view and show
it in Meshcat; ``fgm-drake trials``: grasp trials) are declared by
:mod:`fgm_drake.systems.commands`.

``trials`` and ``show`` start themselves again with tcmalloc (or jemalloc)
preloaded when installed, which makes trials about 1.1-1.2x faster with the
same results; ``FGM_DRAKE_MALLOC`` chooses (:mod:`fgm_drake.allocator`).

Exit status: 0 done, 2 bad input (the message says what and where), 130
Ctrl-C; ``trials`` also exits 1 when a trial ended in error or physics_error.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import logging
import os
import sys
import warnings
from importlib import resources
from pathlib import Path

import cv2
import numpy as np

from fgm_drake import allocator
from fgm_drake.camera import CameraIntrinsics
from fgm_drake.config import GripperSpec, PlannerConfig
from fgm_drake.io import read_color, read_depth, write_color
from fgm_drake.overlay import draw_plan
from fgm_drake.plan_scene import ScenePlan, draw_scene, plan_scene, read_camera_file
from fgm_drake.planner import GraspPlan, plan_grasp
from fgm_drake.scenarios import default_scenario_file  # noqa: F401 - callers import it here
from fgm_drake.segmentation import segment, segment_objects

logger = logging.getLogger("fgm_drake")

EXAMPLE_NAME = "tape"
# The commands that simulate, which run faster with tcmalloc (fgm_drake.allocator).
_SIMULATION_COMMANDS = ("trials", "show")


def example_dir(name: str = EXAMPLE_NAME) -> Path:
    """The folder of a bundled RGB-D example (colour, depth, backgrounds, camera.json)."""
    return Path(str(resources.files("fgm_drake.data") / "examples" / name))


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return value


def _intrinsics(text: str) -> CameraIntrinsics:
    try:
        return CameraIntrinsics.from_string(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _camera(text: str) -> tuple[CameraIntrinsics, float | None]:
    """``--intrinsics``: four numbers fx,fy,cx,cy, or a camera file
    (:func:`fgm_drake.plan_scene.read_camera_file`: meta.mat, .json,
    .intr), with the depth scale the file gives (None when none)."""
    if "," in text and not Path(text).is_file():
        return _intrinsics(text), None
    try:
        return read_camera_file(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(
            f"{error} (or give four numbers fx,fy,cx,cy)") from None


def read_workspace(path: Path) -> np.ndarray:
    """A workspace mask image as (H, W) bool: its non-zero pixels."""
    if not path.is_file():
        raise ValueError(f"workspace mask {path} does not exist")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise ValueError(f"cannot read {path} as an image; give a PNG whose non-zero pixels "
                         "are the workspace")
    return (image if image.ndim == 2 else image.max(axis=2)) > 0


def refuse_unwritable(path: Path, what: str) -> None:
    """Raises ValueError, creating nothing, when no file can be written at
    ``path`` (named ``what`` in the message): it is a folder, it lies under
    a file, or the nearest folder above it that exists is not writable."""
    if path.is_dir():
        raise ValueError(f"{what} {path} is a folder: give a file's name")
    existing = next((parent for parent in path.parents if parent.exists()), None)
    if existing is None:
        return
    if not existing.is_dir():
        raise ValueError(f"{what} {path} is under a file, {existing}: give a path in a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ValueError(f"{what} {path}: the folder {existing} is not writable: give a path "
                         "in a folder you can write in")


def _write(path: Path, what: str, write) -> None:
    """Makes ``path``'s folder and calls ``write(path)``; an OSError (a full
    disk, a folder that changed since it was checked) becomes ValueError."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write(path)
    except OSError as error:
        raise ValueError(f"cannot write {what} {path}: {error.strerror or error}") from None


def run_plan(
    *,
    color: Path,
    depth: Path,
    background_color: Path | None,
    background_depth: Path | None,
    intrinsics: CameraIntrinsics,
    depth_scale: float = 0.001,
    config: PlannerConfig | None = None,
    gripper: GripperSpec | None = None,
    output: Path | None = None,
    overlay: Path | None = None,
    workspace: Path | None = None,
) -> tuple[GraspPlan, dict]:
    """Reads the images, segments the object (against the background pair,
    :func:`fgm_drake.segment`; or, both None, the largest label of
    :func:`fgm_drake.segment_objects` without a background), plans, and
    writes what was asked.

    Returns the plan and its JSON-ready dict (with the mask's pixel count).
    Both destinations are checked before anything is read or written, so a
    bad one raises ValueError with neither file written.
    """
    _check_destinations(output, overlay)
    config = config or PlannerConfig()
    color_image = read_color(color)
    depth_image = read_depth(depth, depth_scale)
    background_color_image = (None if background_color is None
                              else read_color(background_color))
    background_depth_image = (None if background_depth is None
                              else read_depth(background_depth, depth_scale))
    workspace_mask = None if workspace is None else read_workspace(workspace)
    if background_color_image is None and background_depth_image is None:
        # Without a background the largest connected component may be a
        # robot's base plate or two objects touching: the largest object.
        labels = segment_objects(color_image, depth_image, config=config,
                                 workspace=workspace_mask)
        areas = np.bincount(labels.ravel())
        mask = (labels == int(np.argmax(areas[1:])) + 1 if areas.size > 1
                else np.zeros(labels.shape, dtype=bool))
    else:
        mask = segment(color_image, depth_image, background_color_image,
                       background_depth_image, config, workspace=workspace_mask)
    plan = plan_grasp(mask, depth_image, intrinsics, gripper, config)
    result = plan.to_dict()
    result["mask_pixels"] = int(np.count_nonzero(mask))
    if output is not None:
        _write(output, "--output", lambda path: path.write_text(json.dumps(result, indent=2)
                                                                 + "\n"))
    if overlay is not None:
        _write(overlay, "--overlay",
               lambda path: write_color(path, draw_plan(plan, mask, color_image)))
    return plan, result


def run_plan_scene(
    *,
    color: Path,
    depth: Path,
    intrinsics: CameraIntrinsics,
    depth_scale: float = 0.001,
    background_color: Path | None = None,
    background_depth: Path | None = None,
    workspace: Path | None = None,
    config: PlannerConfig | None = None,
    gripper: GripperSpec | None = None,
    output: Path | None = None,
    overlay: Path | None = None,
) -> tuple[ScenePlan, dict]:
    """Reads the images, plans on every object in view
    (:func:`fgm_drake.plan_scene`: against the background pair, or without
    one when both are None), and writes what was asked: one JSON with a
    plan or the reason for none per object, one overlay with all.

    Returns the scene plan and its JSON-ready dict. Both destinations are
    checked before anything is read or written (ValueError, neither file
    written).
    """
    _check_destinations(output, overlay)
    if (background_color is None) != (background_depth is None):
        given = "--background-color" if background_depth is None else "--background-depth"
        raise ValueError(f"{given} was given alone: give both background images, or neither "
                         "to segment without a background")
    color_image = read_color(color)
    depth_image = read_depth(depth, depth_scale)
    backgrounds = {}
    if background_color is not None:
        backgrounds = {"background_color": read_color(background_color),
                       "background_depth": read_depth(background_depth, depth_scale)}
    workspace_mask = None if workspace is None else read_workspace(workspace)
    scene = plan_scene(color_image, depth_image, intrinsics, workspace=workspace_mask,
                       gripper=gripper, config=config, **backgrounds)
    result = scene.to_dict()
    if output is not None:
        _write(output, "--output", lambda path: path.write_text(json.dumps(result, indent=2)
                                                                 + "\n"))
    if overlay is not None:
        _write(overlay, "--overlay",
               lambda path: write_color(path, draw_scene(scene, color_image)))
    return scene, result


def _check_destinations(output: Path | None, overlay: Path | None) -> None:
    """ValueError, nothing created, when ``--output`` or ``--overlay``
    cannot be written (or the overlay's name is no image type)."""
    if output is not None:
        refuse_unwritable(output, "--output")
    if overlay is not None:
        refuse_unwritable(overlay, "--overlay")
        if not cv2.haveImageWriter(str(overlay)):
            raise ValueError(f"--overlay {overlay}: no image type is known by the name "
                             f"{overlay.suffix or overlay.name!r}: give a .png (or .jpg) file")


def _scene_summary(scene: ScenePlan) -> str:
    lines = [f"{len(scene.objects)} objects ({scene.segmentation} segmentation), "
             f"{scene.grasps} grasps, in {scene.timing_ms['total']:.1f} ms"]
    for obj in scene.objects:
        u, v = obj.centroid_px
        where = f"object {obj.label} at ({u:.0f}, {v:.0f}) px, {obj.area_px} px"
        lines.append(f"  {where}: " + (_summary(obj.plan) if obj.found else
                                       f"no grasp: {obj.reason}"))
    return "\n".join(lines)


def _summary(plan: GraspPlan) -> str:
    if plan.grasp is None:
        return f"no feasible grasp: {plan.reason}"
    g = plan.grasp
    p = g.X_CG[:3, 3]
    return (
        f"grasp at K={plan.k}: centre ({g.candidate.rectangle.center_px[0]:.1f}, "
        f"{g.candidate.rectangle.center_px[1]:.1f}) px, closing angle "
        f"{np.degrees(g.candidate.rectangle.angle_rad):.1f} deg, S(R)={g.candidate.quality:.3f}, "
        f"opening {g.opening_m * 1000:.1f} mm, p_CG=({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m, "
        f"planned in {plan.timing_ms['total']:.1f} ms"
    )


def _cmd_plan(args: argparse.Namespace) -> int:
    intrinsics, file_scale = args.intrinsics
    # The depth unit: --depth-scale, else the camera file's, else millimetres.
    depth_scale = args.depth_scale or file_scale or 0.001
    with_background = args.background_color is not None or args.background_depth is not None
    which = args.object or ("largest" if with_background else "all")
    if which == "largest":
        if with_background and (args.background_color is None or args.background_depth is None):
            given = ("--background-color" if args.background_depth is None
                     else "--background-depth")
            raise ValueError(f"{given} was given alone: give both background images, or "
                             "neither to segment without a background")
        plan, result = run_plan(
            color=args.color,
            depth=args.depth,
            background_color=args.background_color,
            background_depth=args.background_depth,
            intrinsics=intrinsics,
            depth_scale=depth_scale,
            workspace=args.workspace,
            output=args.output,
            overlay=args.overlay,
        )
        summary = _summary(plan)
    else:
        scene, result = run_plan_scene(
            color=args.color,
            depth=args.depth,
            intrinsics=intrinsics,
            depth_scale=depth_scale,
            background_color=args.background_color,
            background_depth=args.background_depth,
            workspace=args.workspace,
            output=args.output,
            overlay=args.overlay,
        )
        summary = _scene_summary(scene)
    if args.output is None:
        json.dump(result, sys.stdout, indent=2)
        sys.stdout.write("\n")
    print(summary, file=sys.stderr if args.output is None else sys.stdout)
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    folder = example_dir()
    camera = json.loads((folder / "camera.json").read_text())
    output: Path = args.output
    if output.exists() and not output.is_dir() or any(p.is_file() for p in output.parents):
        raise ValueError(f"--output {output} is a file, or under one: give a folder")
    plan, _ = run_plan(
        color=folder / "color.png",
        depth=folder / "depth.png",
        background_color=folder / "background_color.png",
        background_depth=folder / "background_depth.png",
        intrinsics=CameraIntrinsics(camera["fx"], camera["fy"], camera["cx"], camera["cy"]),
        depth_scale=camera["depth_scale"],
        output=output / "plan.json",
        overlay=output / "plan.png",
    )
    print(f"bundled example: {folder}")
    print(_summary(plan))
    for candidate in plan.candidates:
        verdict = "chosen" if plan.grasp and candidate is plan.grasp.candidate else (
            candidate.rejected or "feasible"
        )
        print(f"  K={candidate.k} component {candidate.component}: {verdict}")
    print(f"wrote {output / 'plan.json'} and {output / 'plan.png'}")
    return 0


def _add_simulation_commands(commands: argparse._SubParsersAction) -> None:
    """``show`` and ``trials``, declared by the simulation layer. Imported when
    the parser is built, not with this module; it loads no pydrake (each
    command does when it runs), so ``plan`` and ``demo`` stay Drake-free."""
    from fgm_drake.systems.commands import register_commands

    register_commands(commands)


def _version() -> str:
    try:
        return importlib.metadata.version("fgm-drake")
    except importlib.metadata.PackageNotFoundError:  # run from a source tree, not installed
        return "(not installed)"


_VERBOSE_HELP = "log what the planner does"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fgm-drake",
        description="Grasp planning with adaptive fuzzy Gaussian mixture models.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    parser.add_argument("-v", "--verbose", action="store_true", help=_VERBOSE_HELP)
    commands = parser.add_subparsers(dest="command", required=True)

    plan = commands.add_parser(
        "plan",
        help="plan grasps from RGB-D image files",
        description="Segment the objects (against a background pair, or without one: above "
        "the support plane fitted to the depth image) and plan a grasp. With a background "
        "pair, on the largest object (as before); without one, on every object in view: one "
        "JSON with a plan, or the reason for none, per object, and one overlay with all. "
        "--object chooses either way.",
    )
    plan.add_argument("--color", type=Path, required=True, help="colour image (PNG/JPEG)")
    plan.add_argument("--depth", type=Path, required=True,
                      help="depth image: 16-bit PNG in depth-scale units, or .npy metres")
    plan.add_argument("--background-color", type=Path,
                      help="colour image of the scene without the objects (omit both "
                      "backgrounds to segment without one)")
    plan.add_argument("--background-depth", type=Path,
                      help="depth image of the scene without the objects")
    plan.add_argument("--intrinsics", type=_camera, required=True,
                      help="camera intrinsics fx,fy,cx,cy in pixels (e.g. 525,525,319.5,239.5), "
                      "or a camera file: meta.mat (intrinsic_matrix, factor_depth), .json or "
                      ".intr (fx, fy, cx, cy)")
    plan.add_argument("--depth-scale", type=_positive_float, default=None,
                      help="metres per depth unit of PNG depth files (default: the camera "
                      "file's factor_depth or depth_scale, else 0.001: millimetres)")
    plan.add_argument("--workspace", type=Path,
                      help="workspace mask image: objects only on its non-zero pixels")
    plan.add_argument("--object", choices=("largest", "all"), default=None,
                      help="plan on the largest object or on all (default: largest with a "
                      "background pair, all without)")
    plan.add_argument("--output", type=Path, help="write the plan as JSON here (else stdout)")
    plan.add_argument("--overlay", type=Path, help="write a picture of the plan here (PNG)")
    plan.set_defaults(handler=_cmd_plan)

    demo = commands.add_parser(
        "demo",
        help="plan a grasp on the bundled RGB-D example",
        description="Plan a grasp on the bundled RGB-D example (a tape roll seen by a "
        "Kinect-like camera 0.85 m away, with its background pair and intrinsics), print the "
        "plan and each candidate's verdict, and write plan.json and plan.png (a picture of "
        "the plan) into the output folder. Needs no camera, files or Drake.",
    )
    demo.add_argument("--output", type=Path, default=Path("demo_output"),
                      help="folder for plan.json and plan.png (default demo_output)")
    demo.set_defaults(handler=_cmd_demo)

    _add_simulation_commands(commands)
    # -v after the command too (fgm-drake trials -v). SUPPRESS: a command
    # given no -v leaves the value given before it.
    for command in commands.choices.values():
        command.add_argument("-v", "--verbose", action="store_true",
                             default=argparse.SUPPRESS, help=_VERBOSE_HELP)
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"fgm-drake: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    # Warnings about the input read as the errors do, without source lines.
    warnings.showwarning = _show_warning
    try:
        if args.command in _SIMULATION_COMMANDS:
            if argv is None:
                # The command line itself (not a caller's argv): start over with
                # a faster malloc when one is installed (fgm_drake.allocator).
                allocator.restart_with_allocator()
            logger.info("memory allocator: %s", allocator.active_allocator())
        status = args.handler(args)
        if status == 0 and args.verbose and args.command == "trials":
            # After the command's own output, on success only: never before
            # an error, and not on every run (only with -v).
            hint = allocator.missing_hint()
            if hint:
                print(f"fgm-drake: {hint}", file=sys.stderr)
        return status
    except ValueError as error:
        # Bad input: the message says what and where; no traceback.
        print(f"fgm-drake: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (``fgm-drake plan ... | head``): not an error
        # of ours. Python would report the pipe again on flushing at exit.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
