"""Self-calibration: how far each correction leaves the believed camera pose.

For every trial draw of ``table2_calibration_error_corrected`` (11 objects x
10, the calibration error 5 mm + 1 deg per axis), places the object at the
trial's pose (not settled: no simulation), lets the camera look at the arm
(``correction: self_calibration``), takes the views and plans, then compares
with the true camera pose ``X_WC`` the pose the robot believes after each
correction: none (the paper), ``table_plane`` (the planner's table plane
made level at its known height) and ``self_calibration``. The residual
``X_WC^-1 * X_WC_believed`` is reported as the camera's position error
[mm], its turn [deg], the turn of its optical axis about the vertical
(its heading on the table) [deg], and the error of
the object's position seen through it [mm], the one a grasp feels
(medians and maxima over the trials). Usage::

    python benchmarks/self_calibration.py [--trials 10]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import header, markdown_table, save  # noqa: E402

from fgm_drake.models.dimensions import TABLE_TOP_Z_M  # noqa: E402
from fgm_drake.systems.perception import correct_with_support_plane  # noqa: E402
from fgm_drake.systems.scenario import load_scenario, with_changes  # noqa: E402
from fgm_drake.systems.self_calibration import estimate_calibration_error  # noqa: E402
from fgm_drake.systems.station import MakeGraspStation  # noqa: E402
from fgm_drake.systems.trials import TrialSpec, setup_trial  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
# self_calibration: the arm and the table top registered together (the
# scenario's); "arm only": without the table; "+ table_plane": the
# scenario's estimate, then the planner's table plane made level.
CORRECTIONS = ("none", "table_plane", "self_calibration, arm only", "self_calibration",
               "self_calibration + table_plane")
MEASURES = ("camera position mm", "camera turn deg", "optical-axis heading deg",
            "object position mm")


def residual_measures(X_WC, X_WC_believed, p_WO) -> list[float]:
    """The four measures of one believed pose against the true one."""
    X_C_believed = X_WC.inverse() @ X_WC_believed
    R_W = X_WC_believed.rotation() @ X_WC.rotation().inverse()
    # The heading change of the optical axis projected on the table: the
    # part of the error a level table cannot reveal.
    axis_W = X_WC.rotation().matrix()[:, 2]
    axis_believed_W = X_WC_believed.rotation().matrix()[:, 2]
    yaw = math.atan2(axis_W[0] * axis_believed_W[1] - axis_W[1] * axis_believed_W[0],
                     axis_W[0] * axis_believed_W[0] + axis_W[1] * axis_believed_W[1])
    p_CO = X_WC.inverse() @ p_WO
    return [1000 * np.linalg.norm(X_C_believed.translation()),
            math.degrees(R_W.ToAngleAxis().angle()), math.degrees(abs(yaw)),
            1000 * np.linalg.norm(X_WC_believed @ p_CO - p_WO)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=10, help="trials per object")
    args = parser.parse_args()
    scenario = load_scenario(ROOT / "scenarios" / "paper.yaml",
                             "table2_calibration_error_corrected")
    scenario = with_changes(scenario, trials_per_object=args.trials)
    measures = {correction: [] for correction in CORRECTIONS}
    wall_ms, matched, rms_mm = [], [], []
    for index, spec in enumerate(scenario.objects):
        station = MakeGraspStation(scenario, spec)
        for trial in range(args.trials):
            planned = setup_trial(station, TrialSpec(station.object.name, index, trial),
                                  simulate=False)
            context = planned.context
            to_pose_context = station.to_gripper_pose.GetMyContextFromRoot(context)
            X_WC = station.X_WC(context)
            X_WCb = X_WC @ station.to_gripper_pose.calibration_error(to_pose_context)
            p_WO = station.object_pose(context).translation()
            believed = {"none": X_WCb, "self_calibration": X_WCb @ station.to_gripper_pose
                        .estimated_calibration_error(to_pose_context).inverse()}
            plane = planned.plan.support_plane
            if plane.fitted:
                believed["table_plane"] = correct_with_support_plane(
                    X_WCb, plane.normal_C, plane.offset_m, TABLE_TOP_Z_M)
                believed["self_calibration + table_plane"] = correct_with_support_plane(
                    believed["self_calibration"], plane.normal_C, plane.offset_m,
                    TABLE_TOP_Z_M)
            arm_only = estimate_calibration_error(station, context, noise_seed=trial,
                                                  use_table_plane=False)
            believed["self_calibration, arm only"] = X_WCb @ arm_only.X_CCb.inverse()
            for correction, X_WC_believed in believed.items():
                measures[correction].append(residual_measures(X_WC, X_WC_believed, p_WO))
            # The scenario's estimate once more, timed, on the arm-only
            # registration's noise draw.
            start = time.perf_counter()
            calibration = estimate_calibration_error(station, context, noise_seed=trial)
            wall_ms.append(1000 * (time.perf_counter() - start))
            matched.append(calibration.matched)
            rms_mm.append(1000 * calibration.rms_m)
        print(f"{station.object.name}: done", flush=True)
    rows = []
    for correction in CORRECTIONS:
        values = np.array(measures[correction])
        rows.append([correction, len(values),
                     *(f"{np.median(values[:, k]):.2f} / {values[:, k].max():.2f}"
                       for k in range(len(MEASURES)))])
    text = header("Camera pose error left by each correction") + (
        f"- `table2_calibration_error_corrected` draws, {args.trials} trials per object "
        "(5 mm + 1 deg per axis); object placed, not settled; each cell median / max over "
        "the trials (the table_plane rows only where the planner fitted a table plane).\n\n"
    ) + markdown_table(["correction", "trials", *MEASURES], rows) + (
        f"\nSelf-calibration (medians): {np.median(wall_ms):.0f} ms per estimate (renders "
        f"and ICP, wall, on a shared machine), {np.median(matched):.0f} arm points matched, "
        f"rms point-to-plane distance {np.median(rms_mm):.2f} mm.\n")
    print(text)
    print(f"saved {save('self_calibration_residuals.md', text)}")


if __name__ == "__main__":
    main()
