"""Segmentation and planning on the simulated camera, for every paper object.

Each object is rendered by the scenario's Kinect-like camera (Drake's VTK
renderer, depth noise on) at the scenario's random trial poses; the RGB-D
segmentation is scored against the label image (intersection over union)
and the planner's K, S(R) and time are recorded. Usage::

    python benchmarks/sim_perception.py [--poses 5] [--scenario scenarios/paper.yaml]
        [--name table2] [--objects tape glue ...]
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import header, markdown_table, save, single_threaded  # noqa: E402

single_threaded()

from tqdm import tqdm  # noqa: E402

from fgm_drake import PlannerConfig, intersection_over_union  # noqa: E402
from fgm_drake.systems.scenario import load_scenario, with_changes  # noqa: E402
from fgm_drake.systems.station import MakeGraspStation, object_catalogue  # noqa: E402
from fgm_drake.systems.trials import TrialSpec, setup_trial  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "paper.yaml")
    parser.add_argument("--name", default="table2")
    parser.add_argument("--poses", type=int, default=5, help="random poses per object")
    parser.add_argument("--objects", nargs="*", help="default: every catalogue object")
    args = parser.parse_args()

    scenario = load_scenario(args.scenario, args.name)
    objects = args.objects or sorted(object_catalogue())
    rows, all_iou = [], []
    progress = tqdm(total=len(objects) * args.poses, desc="views", unit="view")
    for index, name in enumerate(objects):
        station = MakeGraspStation(scenario, name)
        color_only = MakeGraspStation(
            with_changes(scenario, planner=scenario.planner.replace(segmentation="color")), name)
        ious, color_ious, ks, qualities, times, found = [], [], [], [], [], 0
        for trial in range(args.poses):
            planned = setup_trial(station, TrialSpec(name, index, trial), simulate=False,
                                  labels=True)
            truth = station.object_mask(planned.view)
            mask = station.port("segmenter.mask").Eval(planned.context)
            ious.append(intersection_over_union(mask, truth))
            other = setup_trial(color_only, TrialSpec(name, index, trial), simulate=False)
            color_ious.append(intersection_over_union(
                color_only.port("segmenter.mask").Eval(other.context), truth))
            plan = planned.plan
            if plan.found:
                found += 1
                ks.append(plan.k)
                qualities.append(plan.grasp.candidate.quality)
            times.append(plan.timing_ms.get("total", float("nan")))
            progress.update()
        all_iou.extend(ious)
        rows.append([
            name, min(ious), statistics.median(ious), statistics.median(color_ious),
            f"{found}/{args.poses}",
            "/".join(str(k) for k in sorted(set(ks))) or "-",
            statistics.median(qualities) if qualities else "-",
            statistics.median(times),
        ])
    progress.close()
    columns = ["object", "IoU min (RGB-D)", "IoU median (RGB-D)", "IoU median (colour only)",
               "grasp found", "K", "S(R) median", "planning ms median"]
    text = header(f"Simulated camera: segmentation and planning ({args.name})") + (
        f"- {args.poses} random trial poses per object, Kinect depth noise on; IoU against "
        f"the label image; default PlannerConfig thresholds ({PlannerConfig().rgbd_threshold} "
        f"RGB-D, {PlannerConfig().color_threshold} colour only).\n\n"
    ) + markdown_table(columns, rows) + (
        f"\nIoU over all views: min {min(all_iou):.3f}, median {statistics.median(all_iou):.3f}\n"
    )
    print(text)
    print(f"saved {save('sim_perception.md', text)}")


if __name__ == "__main__":
    main()
