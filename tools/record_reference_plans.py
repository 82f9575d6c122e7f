"""Records the reference plans of ``tests/test_reference_plans.py``.

``--render`` first renders the simulated Kinect views with the Drake station
(scenario ``table1`` of ``scenarios/paper.yaml``, the trials below) and stores
each one's mask and depth, cropped around the mask, in
``tests/data/sim_views.npz``. Then every case of ``tests/reference_cases.py``
is planned and its plan written to ``tests/data/reference_plans.json``.
Run it on the commit whose plans are the reference, never to make a changed
planner pass. Usage::

    python tools/record_reference_plans.py [--render]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import reference_cases  # noqa: E402

from fgm_drake import plan_grasp  # noqa: E402

# Simulated views: (object, trial) of scenario table1.
SIM_TRIALS = (("screwdriver", 0), ("glue", 0), ("mouse", 0), ("hammer", 0), ("pliers", 0),
              ("scissors", 0), ("tape", 0), ("tape", 1), ("tape", 2))


def render_sim_views() -> None:
    from fgm_drake.systems.perception import intrinsics_from_camera_info
    from fgm_drake.systems.scenario import load_scenario
    from fgm_drake.systems.station import MakeGraspStation
    from fgm_drake.systems.trial_records import TrialSpec
    from fgm_drake.systems.trials import setup_trial

    scenario = load_scenario(ROOT / "scenarios" / "paper.yaml", "table1")
    margin = reference_cases.SIM_CROP_MARGIN_PX
    arrays: dict[str, np.ndarray] = {}
    names = []
    for name, trial in SIM_TRIALS:
        index = scenario.objects.index(name)
        station = MakeGraspStation(scenario, name)
        k = intrinsics_from_camera_info(station.camera_info)
        planned = setup_trial(station, TrialSpec(name, index, trial), simulate=False)
        mask = station.port("segmenter.mask").Eval(planned.context)
        depth = np.asarray(planned.view.depth, dtype=np.float32)
        rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
        v0, u0 = max(rows[0] - margin, 0), max(cols[0] - margin, 0)
        v1, u1 = rows[-1] + margin + 1, cols[-1] + margin + 1
        i = len(names)
        names.append(f"sim/{name}/{trial}")
        arrays[f"{i}/mask"] = mask[v0:v1, u0:u1]
        arrays[f"{i}/depth"] = depth[v0:v1, u0:u1]
        arrays[f"{i}/origin"] = np.array([u0, v0])
        arrays[f"{i}/camera"] = np.array([k.fx, k.fy, k.cx, k.cy, k.width, k.height], float)
    np.savez_compressed(
        reference_cases.SIM_VIEWS, names=np.array(names),
        planner_config=json.dumps(dataclasses.asdict(scenario.planner)),
        gripper=json.dumps(dataclasses.asdict(scenario.gripper)), **arrays)
    print(f"saved {reference_cases.SIM_VIEWS} ({reference_cases.SIM_VIEWS.stat().st_size} bytes)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--render", action="store_true",
                        help="render and store the simulated views first (needs Drake)")
    args = parser.parse_args()
    if args.render:
        render_sim_views()
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True, check=True).stdout.strip()
    plans = {}
    for case, view, config, gripper in reference_cases.cases(reference_cases.all_views()):
        plans[case] = reference_cases.plan_record(
            plan_grasp(view.mask, view.depth, view.intrinsics, gripper, config))
        print(f"{case}: found={plans[case]['found']} K={plans[case]['k']}")
    reference_cases.REFERENCE_PLANS.write_text(
        json.dumps({"commit": commit, "plans": plans}, indent=1) + "\n")
    print(f"saved {len(plans)} plans to {reference_cases.REFERENCE_PLANS}")


if __name__ == "__main__":
    main()
