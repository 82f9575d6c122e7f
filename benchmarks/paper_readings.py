"""The paper's literal readings, kept as options, against the defaults chosen instead.

Three planner options follow the paper's text word for word where our
defaults do not; no scenario or command uses them, but
``tests/test_reference_plans.py`` pins their plans. On the same views
(the bundled example, the reference synthetic shapes and the stored
simulated Kinect views of ``tests/reference_cases.py``), each option is
planned beside its default, alternately, mask in, grasp out,
single-threaded:

- ``init="split"`` (K warm-started from the K - 1 fit by splitting its
  widest component) against ``"kmeans++"`` (every K seeded afresh), with the
  views' gripper and with a 5 cm one, which needs K >= 2 more often;
- ``contact_model="segment"`` (the contacts walked from the sampled points
  p1, p2 themselves) against ``"line"`` (the jaws close along the line from
  outside the rectangle);
- ``finger_check="pixels"`` (the finger strips tested on the mask, in the
  image) against the view's own check (``"points"``, or ``"hidden"`` for
  the simulated views, as the scenarios plan).

Per option: plans found, plans with the default's K and the default's
grasp (rectangle within 1e-6 px), the chosen grasp's S(R), EM iterations
for K >= 2 and plan time (medians). Usage::

    python benchmarks/paper_readings.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import header, markdown_table, save, single_threaded  # noqa: E402

single_threaded()

import numpy as np  # noqa: E402

from fgm_drake import GripperSpec, plan_grasp  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import reference_cases  # noqa: E402

NARROW_GRIPPER_M = 0.05
# (option, its PlannerConfig change, the gripper's opening or None for the view's).
OPTIONS = (
    ("init", {"init": "split"}, None),
    ("init", {"init": "split"}, NARROW_GRIPPER_M),
    ("contact_model", {"contact_model": "segment"}, None),
    ("finger_check", {"finger_check": "pixels"}, None),
)


def _same_grasp(a, b) -> bool:
    if a.found != b.found:
        return False
    if not a.found:
        return True
    ra, rb = a.grasp.candidate.rectangle, b.grasp.candidate.rectangle
    return bool(np.allclose([*ra.center_px, ra.angle_rad, ra.width_px],
                            [*rb.center_px, rb.angle_rad, rb.width_px], rtol=0.0, atol=1e-6))


def _median_or_dash(values: list[float]) -> object:
    return statistics.median(values) if values else "-"


def compare(views, option: str, change: dict, opening_m: float | None, repeats: int) -> list:
    """One row: the option against the views' default on every view."""
    plans, times = {"default": [], "option": []}, {"default": [], "option": []}
    for view in views:
        gripper = view.gripper if opening_m is None else GripperSpec(
            **{**view.gripper.__dict__, "max_opening_m": opening_m})
        configs = {"default": view.config, "option": view.config.replace(**change)}
        samples, last = {"default": [], "option": []}, {}
        for _ in range(repeats):
            for which, config in configs.items():
                start = time.perf_counter()
                last[which] = plan_grasp(view.mask, view.depth, view.intrinsics, gripper,
                                         config)
                samples[which].append((time.perf_counter() - start) * 1e3)
        for which in configs:
            plans[which].append(last[which])  # plans are deterministic for a seed
            times[which].append(statistics.median(samples[which]))
    default, ours = plans["default"], plans["option"]
    n = len(views)

    def quality(chosen):
        return _median_or_dash([p.grasp.candidate.quality for p in chosen if p.found])

    def iterations(chosen):
        return _median_or_dash([sum(i for k, i in p.iterations.items() if k >= 2)
                                for p in chosen if p.k >= 2])

    setting = ", ".join(f"{key}={value}" for key, value in change.items())
    gripper_text = "views'" if opening_m is None else f"{opening_m * 100:.0f} cm"
    return [
        setting, gripper_text,
        f"{sum(p.found for p in default)}/{n}", f"{sum(p.found for p in ours)}/{n}",
        f"{sum(a.k == b.k for a, b in zip(default, ours, strict=True))}/{n}",
        f"{sum(_same_grasp(a, b) for a, b in zip(default, ours, strict=True))}/{n}",
        quality(default), quality(ours), iterations(default), iterations(ours),
        statistics.median(times["default"]), statistics.median(times["option"]),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="timed plans per view and setting")
    args = parser.parse_args()
    views = reference_cases.all_views()
    rows = [compare(views, option, change, opening_m, args.repeats)
            for option, change, opening_m in OPTIONS]
    columns = ["option", "gripper", "found (default)", "found (option)", "same K",
               "same grasp", "S(R) median (default)", "S(R) median (option)",
               "EM iters K>=2 median (default)", "EM iters K>=2 median (option)",
               "plan ms median (default)", "plan ms median (option)"]
    text = header("The paper's literal readings against the defaults") + (
        f"- views: {len(views)} (the bundled example, the reference synthetic shapes, the "
        "stored simulated Kinect views; tests/reference_cases.py), each with its own "
        "planner settings as the default; the option changes one field.\n"
        f"- {args.repeats} timed plans per view and setting, alternating; medians per view, "
        "then the median over views [ms]; single-threaded; load average "
        f"{os.getloadavg()[0]:.1f} at the end (other jobs share the cores, so compare "
        "times within a row).\n\n"
        + markdown_table(columns, rows)
    )
    print(text)
    print(f"saved {save('paper_readings.md', text)}")


if __name__ == "__main__":
    main()
