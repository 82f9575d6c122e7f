"""Plan a grasp from RGB-D image files with the numpy core (no Drake).

Shows the core API step by step: read a colour image and a depth PNG of
the object, and the same pair of the empty scene (the background); segment
the object; plan a grasp; print it and write an overlay picture of it.

Run it on the bundled example (a roll of tape)::

    python examples/plan_from_images.py --output /tmp/plan

or on your own files (depth PNGs in millimetres by default)::

    python examples/plan_from_images.py --color c.png --depth d.png \\
        --background-color bc.png --background-depth bd.png \\
        --intrinsics 525,525,319.5,239.5 --output /tmp/plan
"""

import argparse
import json
from pathlib import Path

import numpy as np

from fgm_drake import CameraIntrinsics, plan_grasp, segment
from fgm_drake.cli import example_dir
from fgm_drake.io import read_color, read_depth, write_color
from fgm_drake.overlay import draw_plan

# The bundled example: colour, depth and the background pair, and its camera.
example = example_dir()  # fgm_drake/data/examples/tape
camera = json.loads((example / "camera.json").read_text())

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--color", type=Path, default=example / "color.png")
parser.add_argument("--depth", type=Path, default=example / "depth.png")
parser.add_argument("--background-color", type=Path, default=example / "background_color.png")
parser.add_argument("--background-depth", type=Path, default=example / "background_depth.png")
parser.add_argument("--intrinsics", type=CameraIntrinsics.from_string,
                    default=CameraIntrinsics(camera["fx"], camera["fy"],
                                             camera["cx"], camera["cy"]),
                    help="fx,fy,cx,cy in pixels")
parser.add_argument("--depth-scale", type=float, default=camera["depth_scale"],
                    help="metres per depth unit (0.001: millimetres)")
parser.add_argument("--output", type=Path, default=Path("plan_output"),
                    help="folder for overlay.png")
args = parser.parse_args()

# 1. Read the images: colour as (H, W, 3) uint8 RGB, depth as (H, W) float32 m.
color = read_color(args.color)
depth = read_depth(args.depth, args.depth_scale)
background_color = read_color(args.background_color)
background_depth = read_depth(args.background_depth, args.depth_scale)

# 2. Segment: a bool mask of the pixels that differ from the background.
mask = segment(color, depth, background_color, background_depth)
print(f"object mask: {np.count_nonzero(mask)} pixels")

# 3. Plan: fit fuzzy Gaussian mixtures to the object's points (K = 1, 2, ...)
#    and pick the best feasible grasp rectangle.
plan = plan_grasp(mask, depth, args.intrinsics)

# 4. The result: a GraspPlan; plan.grasp is None when nothing is feasible.
if plan.grasp is None:
    print(f"no feasible grasp: {plan.reason}")
else:
    grasp = plan.grasp
    rectangle = grasp.candidate.rectangle
    print(f"grasp found with K={plan.k} components in {plan.timing_ms['total']:.0f} ms")
    print(f"  centre {rectangle.center_px[0]:.1f}, {rectangle.center_px[1]:.1f} px, "
          f"closing angle {np.degrees(rectangle.angle_rad):.1f} deg, "
          f"quality S(R) {grasp.candidate.quality:.3f}")
    print(f"  open the gripper to {grasp.opening_m * 1000:.1f} mm")
    # X_CG: the gripper tool frame in the camera frame (4x4, metres).
    print("  X_CG =\n" + np.array2string(grasp.X_CG, precision=3, suppress_small=True))

# 5. The overlay: the mask, every rectangle tried and the chosen one.
args.output.mkdir(parents=True, exist_ok=True)
overlay = args.output / "overlay.png"
write_color(overlay, draw_plan(plan, mask, color))
print(f"wrote {overlay}")
