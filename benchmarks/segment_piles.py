"""Heaps of objects: segment_objects against the label image, on piles.

The first look of each pile of scenario ``pile`` (scenarios/paper.yaml):
the pile dropped and settled as a trial drops it (the same seeded draws,
:func:`fgm_drake.systems.pile.drop_pile`), the background view taken, and
the Kinect-like camera's noisy view with its label image. Each way of
segmenting is scored per object seen (at least ``min_object_area_px`` of
it in view): the IoU of the label that overlaps it most, and, for each
pair of objects that touch in the image (their regions within one pixel),
whether the two got different labels each with IoU >= 0.8 (split right)
or one label (merged). Ways:

- ``background pair``: paper Eq. 3, split along depth jumps and creases
  (the ``clutter`` scenario's segmentation);
- ``no background``: what stands above the support plane fitted to the
  depth image, split at the peaks of the height with deep saddles between
  them, along depth jumps and flying pixels
  (:mod:`fgm_drake.support_segmentation`);
- ``background pair + colour boundaries``: the background pair's labels
  split further where a colour boundary between materials is also a depth
  step of a few millimetres (``PlannerConfig.split_color_edges``;
  :func:`fgm_drake.segmentation.split_color_boundaries`; the ``pile``
  scenario's).

The views are cached (``--cache``, an .npz per pile) so that another run
scores them without dropping the piles again. Usage::

    python benchmarks/segment_piles.py [--piles 20] [--cache DIR]

Writes ``results/segment_piles.md``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import header, markdown_table, save, single_threaded  # noqa: E402

single_threaded()

import numpy as np  # noqa: E402
from segment_objects import GOOD_IOU, Scene, score  # noqa: E402

from fgm_drake.systems.clutter import begin_scene, scene_objects  # noqa: E402
from fgm_drake.systems.scenario import load_scenario  # noqa: E402
from fgm_drake.systems.station import MakeGraspStation  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def first_look(scenario, pile: int) -> Scene:
    """Pile ``pile``'s first look as its trial sees it: the pile dropped
    with the trial's draws, the background view, then the view the first
    pick plans on (its depth-noise seed drawn as the trial draws it)."""
    indices, rng = scene_objects(scenario, pile)
    station = MakeGraspStation(scenario, [scenario.objects[i] for i in indices])
    simulator, _ = begin_scene(station, rng)
    context = simulator.get_context()
    background = station.capture_background(context, int(rng.integers(0, 2**31)), label=False)
    station.set_noise_seed(context, int(rng.integers(0, 2**31)))
    view = station.capture(context, label=True)
    names = tuple(item.name for item in station.objects)
    truth = np.zeros(view.label.shape, np.int32)
    for i, item in enumerate(station.objects):
        truth[view.label == item.render_label] = i + 1
    return Scene("pile", names, view.color, view.depth, background.color, background.depth,
                 truth)


def _load_or_drop(scenario, pile: int, cache: Path | None) -> Scene:
    path = None if cache is None else cache / f"pile_{pile:03d}.npz"
    if path is not None and path.is_file():
        data = np.load(path)
        return Scene("pile", tuple(str(n) for n in data["names"]), data["color"], data["depth"],
                     data["background_color"], data["background_depth"], data["truth"])
    scene = first_look(scenario, pile)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, names=np.array(scene.names), color=scene.color,
                            depth=scene.depth, background_color=scene.background_color,
                            background_depth=scene.background_depth, truth=scene.truth)
    return scene


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog="Writes benchmarks/results/segment_piles.md (or --results).")
    parser.add_argument("--results", default="segment_piles.md",
                        help="file name of the saved table under benchmarks/results/")
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "paper.yaml")
    parser.add_argument("--name", default="pile")
    parser.add_argument("--piles", type=int, default=20, help="the first N piles")
    parser.add_argument("--cache", type=Path, default=None,
                        help="folder of the piles' views (.npz), read when there, else written")
    args = parser.parse_args()
    if args.piles < 1:
        parser.error("--piles must be at least 1")
    scenario = load_scenario(args.scenario, args.name)
    scenes = []
    for pile in range(args.piles):
        start = time.perf_counter()
        scenes.append(_load_or_drop(scenario, pile, args.cache))
        print(f"pile {pile + 1}/{args.piles}: {time.perf_counter() - start:.0f} s",
              file=sys.stderr)
    base = scenario.planner
    ways = [("background pair", base.replace(segmentation="rgbd", split_color_edges=False)),
            ("no background", base.replace(segmentation="plane", split_color_edges=False)),
            ("background pair + colour boundaries",
             base.replace(segmentation="rgbd", split_color_edges=True))]
    rows, per_object = [], {}
    for way, config in ways:
        results = [score(scene, config) for scene in scenes]
        ious = [v for r in results for v in r["ious"]]
        pairs = sum(r["pairs"] for r in results)
        split = sum(r["split"] for r in results)
        rows.append([
            way, len(scenes), len(ious), statistics.median(ious),
            f"{100 * np.mean([v >= GOOD_IOU for v in ious]):.0f} %",
            f"{100 * np.mean([v >= 0.9 for v in ious]):.0f} %",
            f"{split}/{pairs}" + (f" ({100 * split / pairs:.0f} %)" if pairs else ""),
            sum(r["merged"] for r in results),
            f"{sum(r['count_right'] for r in results)}/{len(scenes)}",
            statistics.median(r["ms"] for r in results),
        ])
        for scene, result in zip(scenes, results, strict=True):
            areas = np.bincount(scene.truth.ravel(), minlength=len(scene.names) + 1)
            visible = [i for i in range(1, len(scene.names) + 1)
                       if areas[i] >= config.min_object_area_px]
            for i, iou in zip(visible, result["ious"], strict=True):
                per_object.setdefault(scene.names[i - 1], {}).setdefault(way, []).append(iou)
    columns = ["segmentation", "piles", "objects seen", "IoU median", "IoU >= 0.8",
               "IoU >= 0.9", "touching pairs split right", "pairs merged",
               "label count right", "ms a view (median)"]
    object_columns = ["object"] + [f"{way}: seen, IoU median, >= 0.8" for way, _ in ways]
    object_rows = []
    for name, by_way in sorted(per_object.items()):
        cells = [name]
        for way, _ in ways:
            values = by_way.get(way, [])
            cells.append(f"{len(values)}, {statistics.median(values):.2f}, "
                         f"{sum(v >= GOOD_IOU for v in values)}" if values else "-")
        object_rows.append(cells)
    text = header("Heaps: segment_objects against the label image, on piles") + (
        f"- scenario {args.name}: the first look of its first {len(scenes)} piles (10 objects "
        "each, dropped and settled as the trials drop them), the Kinect-like camera's noisy "
        "view and its background view.\n"
        "- an object is seen with at least min_object_area_px pixels in view; its IoU is that "
        "of the label overlapping it most; a touching pair (regions within one pixel) is "
        f"split right when its objects get different labels, each IoU >= {GOOD_IOU}.\n\n"
        + markdown_table(columns, rows) + "\n\nPer object:\n\n"
        + markdown_table(object_columns, object_rows) + "\n")
    save(args.results, text)
    print(text)


if __name__ == "__main__":
    main()
