"""Paper Fig. 4: segmentation with and without depth, with shadows and low contrast.

Every paper object is rendered by the simulated Kinect at random trial
poses with shadow-casting light (VTK shadow maps) and depth noise; the
colour-only rule (Eq. 2) and the RGB-D rule (Eq. 3) are scored by
intersection over union against the label image. Then the depth weight is
swept from 0 to 1 (colour weight 1 - w) and the IoU plotted against it, to
check the paper's 0.4. Usage::

    python benchmarks/fig4.py [--poses 3]
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import RESULTS, header, markdown_table, save, single_threaded  # noqa: E402

single_threaded()

import numpy as np  # noqa: E402
from pydrake.geometry import LightParameter, RenderEngineVtkParams  # noqa: E402
from tqdm import tqdm  # noqa: E402

from fgm_drake import intersection_over_union, segment  # noqa: E402
from fgm_drake.systems.scenario import load_scenario, with_changes  # noqa: E402
from fgm_drake.systems.station import MakeGraspStation, object_catalogue  # noqa: E402
from fgm_drake.systems.trials import TrialSpec, setup_trial  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEPTH_WEIGHTS = np.round(np.linspace(0.0, 1.0, 11), 2)


def shadowed(scenario):
    """The scenario with a key light from above and behind that casts
    shadows onto the table, and a dim fill light at the camera."""
    camera = with_changes(scenario).camera
    camera.renderer_class = RenderEngineVtkParams(
        cast_shadows=True, shadow_map_size=2048,
        lights=[LightParameter(type="directional", frame="world",
                               direction=[0.5, -0.6, -1.0], intensity=0.8),
                LightParameter(type="directional", frame="camera",
                               direction=[0.0, 0.0, 1.0], intensity=0.25)])
    return with_changes(scenario, camera=camera)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=3)
    args = parser.parse_args()
    scenario = shadowed(load_scenario(ROOT / "scenarios" / "paper.yaml", "table2"))
    config = scenario.planner
    objects = sorted(object_catalogue())
    views = []
    for index, name in enumerate(tqdm(objects, desc="objects")):
        station = MakeGraspStation(scenario, name)
        for trial in range(args.poses):
            planned = setup_trial(station, TrialSpec(name, index, trial), simulate=False,
                                  labels=True)
            views.append((name, planned.view, planned.background,
                          station.object_mask(planned.view)))
    _save_example(views)

    def iou(view, background, truth, cfg):
        mask = segment(view.color, view.depth, background.color, background.depth, cfg)
        return intersection_over_union(mask, truth)

    rows = []
    color_only = config.replace(segmentation="color")
    for name in objects:
        chosen = [v for v in views if v[0] == name]
        rgbd = [iou(*v[1:], config) for v in chosen]
        color = [iou(*v[1:], color_only) for v in chosen]
        rows.append([name, statistics.median(color), min(color), statistics.median(rgbd),
                     min(rgbd)])
    all_rgbd = [r[3] for r in rows]
    all_color = [r[1] for r in rows]
    rows.append(["median over objects", statistics.median(all_color), min(r[2] for r in rows),
                 statistics.median(all_rgbd), min(r[4] for r in rows)])

    sweep = []
    for weight in DEPTH_WEIGHTS:
        cfg = config.replace(depth_weight=float(weight), color_weight=float(1.0 - weight))
        scores = [iou(*v[1:], cfg) for v in views]
        sweep.append([float(weight), float(1.0 - weight), float(np.mean(scores)),
                      float(np.median(scores)), float(np.min(scores))])
    text = header("Fig. 4 in simulation: segmentation with and without depth") + (
        f"- {args.poses} random trial poses per object, shadow-casting key light, Kinect depth "
        f"noise; thresholds {config.color_threshold} (colour only) and {config.rgbd_threshold} "
        f"(RGB-D), depth scale {config.depth_scale_m * 100:.0f} cm. IoU against the label "
        "image.\n\n"
    ) + markdown_table(["object", "colour only IoU (median)", "colour only (min)",
                        "RGB-D IoU (median)", "RGB-D (min)"], rows) + (
        "\n## Depth weight sweep (colour weight = 1 - depth weight)\n\n"
    ) + markdown_table(["depth weight", "colour weight", "mean IoU", "median IoU", "min IoU"],
                       sweep)
    print(text)
    print(f"saved {save('fig4.md', text)}")
    _plot(sweep)


def _save_example(views) -> None:
    """A picture like the paper's Fig. 4: image, colour-only and RGB-D masks."""
    import cv2

    from fgm_drake.config import PlannerConfig
    from fgm_drake.io import write_color

    panels = []
    for wanted in ("stapler", "tape"):
        name, view, background, truth = next(v for v in views if v[0] == wanted)
        rows, cols = np.flatnonzero(truth.any(1)), np.flatnonzero(truth.any(0))
        window = (slice(max(rows[0] - 40, 0), rows[-1] + 40),
                  slice(max(cols[0] - 40, 0), cols[-1] + 40))
        masks = [segment(view.color, view.depth, background.color, background.depth,
                         PlannerConfig(segmentation=kind)) for kind in ("color", "rgbd")]
        tiles = [view.color[window]] + [
            np.repeat(m[window][..., None].astype(np.uint8) * 255, 3, axis=2) for m in masks]
        panels.append(np.hstack([cv2.resize(t, (240, 200), interpolation=cv2.INTER_NEAREST)
                                 for t in tiles]))
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_color(RESULTS / "fig4_segmentation.png", np.vstack(panels))


def _plot(sweep) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    weights = [r[0] for r in sweep]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(weights, [r[2] for r in sweep], "o-", label="mean IoU")
    ax.plot(weights, [r[4] for r in sweep], "s--", label="min IoU")
    ax.axvline(0.4, color="k", linestyle=":", label="paper: 0.4")
    ax.set_xlabel("depth weight (colour weight = 1 - depth weight)")
    ax.set_ylabel("IoU against the label image")
    ax.set_ylim(0, 1.02)
    ax.legend()
    ax.set_title("RGB-D segmentation: depth weight sweep")
    fig.tight_layout()
    fig.savefig(RESULTS / "fig4_depth_weight.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
