"""Several objects in one view: segment_objects against the label image.

Scenes of 2-4 of the project's objects on the table, rendered by the
scenario's Kinect-like camera (Drake's VTK renderer, depth noise on, the
bin welded where models/bin/bin.sdf says), in three layouts:

- ``apart``: on a grid, 5 cm or more between their bounding boxes;
- ``side_by_side``: long axes along x, in a row along y, bounding boxes
  1 mm apart (the contact line runs away from the camera);
- ``one_behind_another``: long axes along y, in a row along x, away from
  the camera (the nearer object hides the edge of the farther one, or the
  farther one's side faces the camera).

Objects are dropped 1 mm above the table and settle for 0.3 s before the
view; the background view has every object moved behind the camera. Each
object's IoU is that of the predicted label overlapping it most (against
the label image); a pair of objects that touch in the image (their true
regions within one pixel) is split correctly when the two get different
labels, each with IoU >= 0.8. ``split_depth_step_m = 0`` (connected
components only) is the baseline. Usage::

    python benchmarks/segment_objects.py [--scenes 8] [--seed 12] [--name table2]

Writes ``results/segment_objects.md``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import header, markdown_table, save, single_threaded  # noqa: E402

single_threaded()

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from pydrake.geometry import Box, Capsule, Cylinder, Ellipsoid, Sphere  # noqa: E402
from pydrake.lcm import DrakeLcm  # noqa: E402
from pydrake.math import RigidTransform, RollPitchYaw  # noqa: E402
from pydrake.multibody.parsing import Parser  # noqa: E402
from pydrake.multibody.plant import AddMultibodyPlant  # noqa: E402
from pydrake.systems.analysis import Simulator  # noqa: E402
from pydrake.systems.framework import DiagramBuilder  # noqa: E402
from pydrake.systems.lcm import LcmBuses  # noqa: E402
from pydrake.systems.sensors import ApplyCameraConfig  # noqa: E402

from fgm_drake import segment_objects  # noqa: E402
from fgm_drake.models.dimensions import BIN_WELD_XYZ, TABLE_TOP_Z_M, TABLE_WELD_XYZ  # noqa: E402
from fgm_drake.segmentation import object_ious  # noqa: E402
from fgm_drake.systems.perception import KinectDepthNoise, color_array, depth_array  # noqa: E402
from fgm_drake.systems.scenario import BIN_URL, load_scenario  # noqa: E402
from fgm_drake.systems.station import ConfigureParser, object_catalogue  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
X_W_TABLE = RigidTransform(list(TABLE_WELD_XYZ))
X_W_BIN = RigidTransform(list(BIN_WELD_XYZ))
# The middle of the scenario's object region [m].
CENTRE_XY = np.array([0.68, 0.20])
LAYOUTS = ("apart", "side_by_side", "one_behind_another")
# The Table 2 objects (the umbrella and hammer are longer than the region).
OBJECTS = ("clip", "flashlight", "glue", "mouse", "pen", "pliers", "scissors",
           "screwdriver", "stapler", "tape", "wrench")
GOOD_IOU = 0.8


def _half_extents(shape, R: np.ndarray) -> np.ndarray:
    """Half extents of a primitive along the axes R is expressed in [m]."""
    if isinstance(shape, Box):
        return np.abs(R) @ (np.array(shape.size()) / 2)
    if isinstance(shape, (Cylinder, Capsule)):
        axis = R[:, 2]
        extent = np.abs(axis) * shape.length() / 2
        radial = np.sqrt(np.clip(1 - axis * axis, 0, 1))
        return extent + (shape.radius() * radial if isinstance(shape, Cylinder)
                         else shape.radius())
    if isinstance(shape, Sphere):
        return np.full(3, shape.radius())
    if isinstance(shape, Ellipsoid):
        abc = np.array([shape.a(), shape.b(), shape.c()])
        return np.sqrt(((R * abc[None, :]) ** 2).sum(axis=1))
    raise TypeError(f"no extent for {type(shape).__name__}")


@dataclass
class Scene:
    layout: str
    names: tuple[str, ...]
    color: np.ndarray
    depth: np.ndarray
    background_color: np.ndarray
    background_depth: np.ndarray
    truth: np.ndarray  # (H, W) int: i + 1 on names[i], 0 elsewhere


class SceneRenderer:
    """Table, bin, a set of objects and the scenario's camera."""

    def __init__(self, scenario, names: tuple[str, ...]) -> None:
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlant(scenario.plant_config,
                                               scenario.scene_graph_config, builder)
        parser = Parser(plant)
        ConfigureParser(parser)
        (table,) = parser.AddModels(url="package://fgm_drake_models/table/table.sdf")
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table", table), X_W_TABLE)
        (bin_model,) = parser.AddModels(url=BIN_URL)
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("bin", bin_model), X_W_BIN)
        catalogue = object_catalogue()
        self.bodies = []
        for name in names:
            (instance,) = parser.AddModels(url=catalogue[name])
            self.bodies.append(plant.GetBodyByName(name, instance))
        plant.Finalize()
        lcm_buses = LcmBuses()
        lcm_buses.Add("default", DrakeLcm("memq://null"))
        ApplyCameraConfig(config=scenario.camera, builder=builder, lcm_buses=lcm_buses,
                          plant=plant, scene_graph=scene_graph)
        sensor = builder.GetSubsystemByName(f"rgbd_sensor_{scenario.camera.name}")
        noise = scenario.depth_noise
        self.noise = builder.AddSystem(KinectDepthNoise(
            sigma_base_m=noise.sigma_base_m, sigma_quadratic_per_m=noise.sigma_quadratic_per_m,
            sigma_offset_m=noise.sigma_offset_m, quantization_per_m=noise.quantization_per_m))
        builder.Connect(sensor.GetOutputPort("depth_image_32f"), self.noise.get_input_port())
        builder.ExportOutput(sensor.GetOutputPort("color_image"), "color_image")
        builder.ExportOutput(self.noise.get_output_port(), "depth_image")
        builder.ExportOutput(sensor.GetOutputPort("label_image"), "label_image")
        self.plant, self.names = plant, names
        self.diagram = builder.Build()
        inspector = scene_graph.model_inspector()
        self.render_labels, self.lower, self.upper = [], [], []
        for body in self.bodies:
            ids = {int(inspector.GetPerceptionProperties(g).GetProperty("label", "id"))
                   for g in plant.GetVisualGeometriesForBody(body)}
            (label,) = ids
            self.render_labels.append(label)
            lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
            for g in plant.GetCollisionGeometriesForBody(body):
                X_BG = inspector.GetPoseInFrame(g)
                e = _half_extents(inspector.GetShape(g), X_BG.rotation().matrix())
                lo, hi = np.minimum(lo, X_BG.translation() - e), np.maximum(
                    hi, X_BG.translation() + e)
            self.lower.append(lo)
            self.upper.append(hi)

    def _capture(self, context):
        color = color_array(self.diagram.GetOutputPort("color_image").Eval(context))
        depth = depth_array(self.diagram.GetOutputPort("depth_image").Eval(context))
        label = np.array(self.diagram.GetOutputPort("label_image").Eval(context).data[..., 0])
        return color, depth, label

    def poses(self, layout: str, rng: np.random.Generator) -> list[RigidTransform]:
        """World poses of the objects for a layout (yaw 0 or 90 degrees so
        bounding boxes can be set 1 mm apart)."""
        yaw = np.pi / 2 if layout == "one_behind_another" else 0.0
        R = RollPitchYaw(0, 0, yaw).ToRotationMatrix().matrix()
        # Footprint bounds in world axes, relative to each origin.
        lows, highs = [], []
        for lo, hi in zip(self.lower, self.upper, strict=True):
            corners = np.array([[x, y, 0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])])
            world = corners @ R.T
            lows.append(world.min(axis=0)[:2])
            highs.append(world.max(axis=0)[:2])
        gap = 0.05 if layout == "apart" else 0.001
        if layout == "apart":
            # Two columns along y, rows along x.
            cells = [(i // 2, i % 2) for i in range(len(self.bodies))]
            width = max(h[1] - lo[1] for lo, h in zip(lows, highs, strict=True)) + gap
            depth = max(h[0] - lo[0] for lo, h in zip(lows, highs, strict=True)) + gap
            centres = [CENTRE_XY + [(r - 0.5) * depth, (c - 0.5) * width] for r, c in cells]
            xy = [c - (lo + h) / 2 for c, lo, h in zip(centres, lows, highs, strict=True)]
        else:
            axis = 1 if layout == "side_by_side" else 0
            sizes = [h[axis] - lo[axis] for lo, h in zip(lows, highs, strict=True)]
            start = CENTRE_XY[axis] - (sum(sizes) + gap * (len(sizes) - 1)) / 2
            xy = []
            for lo, h in zip(lows, highs, strict=True):
                p = CENTRE_XY - (lo + h) / 2  # centred on the other axis
                p[axis] = start - lo[axis]
                start += h[axis] - lo[axis] + gap
                xy.append(p)
        shift = rng.uniform(-0.02, 0.02, size=2)  # a little variety between scenes
        return [RigidTransform(RollPitchYaw(0, 0, yaw),
                               [p[0] + shift[0], p[1] + shift[1], TABLE_TOP_Z_M + 0.001])
                for p in xy]

    def render(self, layout: str, seed: int) -> Scene:
        rng = np.random.default_rng(seed)
        simulator = Simulator(self.diagram)
        context = simulator.get_mutable_context()
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        for body, X in zip(self.bodies, self.poses(layout, rng), strict=True):
            self.plant.SetFreeBodyPose(plant_context, body, X)
        simulator.AdvanceTo(0.3)
        noise_context = self.noise.GetMyMutableContextFromRoot(context)
        self.noise.set_seed(noise_context, 2 * seed)
        color, depth, label = self._capture(context)
        settled = [self.plant.EvalBodyPoseInWorld(plant_context, b) for b in self.bodies]
        for i, body in enumerate(self.bodies):
            # Behind the camera, apart: the station's parking spot under the
            # table hides one object, not a stack of them.
            self.plant.SetFreeBodyPose(plant_context, body, RigidTransform([-5.0, i, 0.0]))
        self.noise.set_seed(noise_context, 2 * seed + 1)
        background_color, background_depth, _ = self._capture(context)
        for body, X in zip(self.bodies, settled, strict=True):
            self.plant.SetFreeBodyPose(plant_context, body, X)
        truth = np.zeros(label.shape, np.int32)
        for i, render_label in enumerate(self.render_labels):
            truth[label == render_label] = i + 1
        return Scene(layout, self.names, color, depth, background_color, background_depth,
                     truth)


def touching_pairs(truth: np.ndarray, min_area_px: int) -> list[tuple[int, int]]:
    """Pairs (a, b) of true objects (labels, a < b) whose regions come within
    one pixel of each other in the image; objects under min_area_px ignored."""
    areas = np.bincount(truth.ravel(), minlength=truth.max() + 1)
    kernel = np.ones((3, 3), np.uint8)
    pairs = []
    for a in range(1, truth.max() + 1):
        if areas[a] < min_area_px:
            continue
        grown = cv2.dilate((truth == a).astype(np.uint8), kernel).astype(bool)
        for b in np.unique(truth[grown]):
            if b > a and areas[b] >= min_area_px:
                pairs.append((a, int(b)))
    return pairs


def score(scene: Scene, config) -> dict:
    start = time.perf_counter()
    labels = segment_objects(scene.color, scene.depth, scene.background_color,
                             scene.background_depth, config)
    elapsed_ms = 1000 * (time.perf_counter() - start)
    areas = np.bincount(scene.truth.ravel(), minlength=len(scene.names) + 1)
    visible = [i for i in range(1, len(scene.names) + 1) if areas[i] >= config.min_object_area_px]
    ious = object_ious(labels, scene.truth)
    best = {}
    for i in visible:
        counts = np.bincount(labels[scene.truth == i], minlength=labels.max() + 1)
        counts[0] = 0
        best[i] = int(np.argmax(counts))
    pairs = touching_pairs(scene.truth, config.min_object_area_px)
    split = sum(1 for a, b in pairs if best[a] != best[b]
                and ious[a - 1] >= GOOD_IOU and ious[b - 1] >= GOOD_IOU)
    merged = sum(1 for a, b in pairs if best[a] == best[b])
    return {
        "ious": [float(ious[i - 1]) for i in visible],
        "pairs": len(pairs),
        "split": split,
        "merged": merged,
        "count_right": int(labels.max()) == len(visible),
        "ms": elapsed_ms,
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog="Writes benchmarks/results/segment_objects.md (or --results).")
    parser.add_argument("--results", default="segment_objects.md",
                        help="file name of the saved table under benchmarks/results/")
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "paper.yaml")
    parser.add_argument("--name", default="table2")
    parser.add_argument("--scenes", type=int, default=8,
                        help="scenes per layout and object count (2, 3, 4)")
    parser.add_argument("--seed", type=int, default=12, help="seed of the object draws")
    args = parser.parse_args()
    scenario = load_scenario(args.scenario, args.name)
    scenes = []
    rng = np.random.default_rng(args.seed)
    for count in (2, 3, 4):
        for index in range(args.scenes):
            names = tuple(rng.choice(OBJECTS, size=count, replace=False))
            renderer = SceneRenderer(scenario, names)
            for layout in LAYOUTS:
                scenes.append(renderer.render(layout, seed=args.seed * 1000 + 100 * count + index))
            print(f"rendered {len(scenes)} scenes", file=sys.stderr)

    base = scenario.planner
    # (method, PlannerConfig changes); the default last.
    variants = [("connected components only", {"split_depth_step_m": 0.0,
                                               "split_crease_curvature_m_per_px2": 0.0})]
    variants += [("depth jumps", {"split_edges": "jumps", "split_depth_step_m": step,
                                  "split_crease_curvature_m_per_px2": 0.0})
                 for step in (0.008, 0.010, 0.014)]
    variants += [("jumps + hysteresis", {"split_edges": "hysteresis", "split_depth_step_m": step,
                                         "split_crease_curvature_m_per_px2": 0.0})
                 for step in (0.010, 0.012, 0.014, 0.016, 0.02)]
    variants += [("jumps + hysteresis + creases",
                  {"split_edges": "hysteresis", "split_depth_step_m": 0.014,
                   "split_crease_curvature_m_per_px2": curvature})
                 for curvature in (0.001, 0.002, 0.003)]
    variants += [("default", {})]
    rows = []
    results_of = {}
    for method, changes in variants:
        config = base.replace(**changes)
        key = (method, config.split_depth_step_m, config.split_crease_curvature_m_per_px2)
        results_of[key] = [score(s, config) for s in scenes]
    default = (variants[-1][0], base.split_depth_step_m, base.split_crease_curvature_m_per_px2)
    for (method, step, curvature), results in results_of.items():
        by_layout = method in ("default", "connected components only")
        layouts = (*LAYOUTS, "all") if by_layout else ("all",)
        for layout in layouts:
            chosen = [r for r, s in zip(results, scenes, strict=True)
                      if layout in ("all", s.layout)]
            ious = [v for r in chosen for v in r["ious"]]
            pairs = sum(r["pairs"] for r in chosen)
            split = sum(r["split"] for r in chosen)
            rows.append([
                method, f"{step * 1000:g}", f"{curvature * 1000:g}", layout, len(chosen),
                len(ious),
                statistics.median(ious), min(ious),
                f"{100 * np.mean([v >= 0.9 for v in ious]):.0f} %",
                f"{split}/{pairs}" + (f" ({100 * split / pairs:.0f} %)" if pairs else ""),
                sum(r["merged"] for r in chosen),
                f"{sum(r['count_right'] for r in chosen)}/{len(chosen)}",
            ])
    columns = ["method", "step mm", "crease mm/px^2", "layout", "scenes", "objects",
               "IoU median", "IoU min", "IoU >= 0.9", "touching pairs split correctly",
               "pairs merged", "label count right"]
    per_object = {}
    for scene, result in zip(scenes, results_of[default], strict=True):
        areas = np.bincount(scene.truth.ravel(), minlength=len(scene.names) + 1)
        visible = [i for i in range(1, len(scene.names) + 1)
                   if areas[i] >= base.min_object_area_px]
        for i, iou in zip(visible, result["ious"], strict=True):
            per_object.setdefault(scene.names[i - 1], []).append(iou)
    object_rows = [[name, len(v), statistics.median(v), min(v)]
                   for name, v in sorted(per_object.items())]
    text = header("Several objects per view: segment_objects against the label image") + (
        f"- scenario {args.name}: its Kinect-like camera and depth noise, the bin welded; "
        f"{len(scenes)} scenes ({args.scenes} draws of 2, 3 and 4 objects from the Table 2 "
        f"objects, each in the {len(LAYOUTS)} layouts: {', '.join(LAYOUTS)}).\n"
        f"- a touching pair is split correctly when the two objects get different labels, "
        f"each with IoU >= {GOOD_IOU}; split step 0 = connected components only; crease "
        f"0 = no crease split. default: split_edges {base.split_edges!r}, step "
        f"{base.split_depth_step_m * 1000:g} mm, crease "
        f"{base.split_crease_curvature_m_per_px2 * 1000:g} mm/px^2.\n"
        f"- label count right: as many labels as visible objects.\n"
        f"- object draws seeded {args.seed}. The default split step was chosen on the "
        f"draw seeded 7; the draw seeded 12 (the default) was not used to choose it.\n\n"
    ) + markdown_table(columns, rows) + (
        f"\nsegment_objects takes {statistics.median(r['ms'] for r in results_of[default]):.0f} "
        f"ms per {scenes[0].color.shape[1]} x {scenes[0].color.shape[0]} view (median, "
        f"default method, one thread).\n"
        f"\nPer object, default method, all layouts:\n\n"
    ) + markdown_table(["object", "views", "IoU median", "IoU min"], object_rows)
    print(text)
    print(f"saved {save(args.results, text)}")


if __name__ == "__main__":
    main()
