"""Plans on a fixed set of views equal those recorded before the planner was
vectorised (``tools/record_reference_plans.py``, commit named in the file).

Tolerances: the same K, verdicts and iteration counts; rectangles, fits and
poses within 1e-6 (px, rad, m); S(R), widths, heights and openings within
1e-9. A deviation that is meant must be listed in ``DEVIATIONS`` with its
reason, never hidden by loosening a tolerance.
"""

import json

import numpy as np
import pytest
from reference_cases import REFERENCE_PLANS, all_views, cases, plan_record

from fgm_drake import kernels, plan_grasp

RECTANGLE_ATOL = 1e-6
QUALITY_ATOL = 1e-9
# case name -> why its plan may differ from the reference (none so far).
DEVIATIONS: dict[str, str] = {}

_REFERENCE = json.loads(REFERENCE_PLANS.read_text())["plans"]
_CASES = {name: (view, config, gripper) for name, view, config, gripper in cases(all_views())}


def test_every_case_has_a_reference():
    assert sorted(_CASES) == sorted(_REFERENCE)


def _close(a, b, atol):
    if a is None or b is None:
        return a is b
    return np.allclose(np.asarray(a, float), np.asarray(b, float), rtol=0.0, atol=atol)


def _compare_candidate(new: dict, old: dict) -> list[str]:
    problems = []
    for key in ("k", "component", "finger_overlap_px", "feasible", "rejected"):
        if new[key] != old[key]:
            problems.append(f"{key}: {new[key]!r} != {old[key]!r}")
    for key in ("center_px", "angle_rad", "width_px", "height_px"):
        if not _close(new[key], old[key], RECTANGLE_ATOL):
            problems.append(f"{key}: {new[key]} != {old[key]}")
    for key in ("quality", "width_m", "top_height_m", "fingertip_height_m"):
        if not _close(new[key], old[key], QUALITY_ATOL):
            problems.append(f"{key}: {new[key]} != {old[key]}")
    return problems


def _differences(new: dict, old: dict) -> list[str]:
    problems = []
    for key in ("found", "k", "reason", "iterations", "converged", "n_points"):
        if new[key] != old[key]:
            problems.append(f"{key}: {new[key]!r} != {old[key]!r}")
    if len(new["candidates"]) != len(old["candidates"]):
        return problems + [f"{len(new['candidates'])} candidates != {len(old['candidates'])}"]
    for i, (a, b) in enumerate(zip(new["candidates"], old["candidates"], strict=True)):
        problems += [f"candidate {i}: {p}" for p in _compare_candidate(a, b)]
    for a, b in zip(new["mixtures"], old["mixtures"], strict=True):
        for key in ("weights", "means_px", "covariances_px2"):
            if not _close(a[key], b[key], RECTANGLE_ATOL):
                problems.append(f"mixture K={a['k']} {key} differs")
    if (new["grasp"] is None) != (old["grasp"] is None):
        return problems + ["grasp found in one plan only"]
    if new["grasp"] is not None:
        a, b = new["grasp"], old["grasp"]
        for key in ("center_px", "angle_rad", "width_px", "height_px", "X_CG"):
            if not _close(a[key], b[key], RECTANGLE_ATOL):
                problems.append(f"grasp {key}: {a[key]} != {b[key]}")
        for key in ("quality", "opening_m", "width_m"):
            if not _close(a[key], b[key], QUALITY_ATOL):
                problems.append(f"grasp {key}: {a[key]} != {b[key]}")
    plane_new, plane_old = new["support_plane"], old["support_plane"]
    if not (_close(plane_new["normal_C"], plane_old["normal_C"], QUALITY_ATOL)
            and _close(plane_new["offset_m"], plane_old["offset_m"], QUALITY_ATOL)):
        problems.append("support plane differs")
    return problems


@pytest.mark.parametrize("path", kernels.CHOICES)
@pytest.mark.parametrize("case", sorted(_REFERENCE))
def test_plan_equals_the_reference(case, path):
    """On both kernel paths (fgm_drake.kernels): numba's and numpy's."""
    if case in DEVIATIONS:
        pytest.skip(DEVIATIONS[case])
    view, config, gripper = _CASES[case]
    with kernels.kernels(path):
        new = plan_record(plan_grasp(view.mask, view.depth, view.intrinsics, gripper, config))
    problems = _differences(new, _REFERENCE[case])
    assert not problems, f"{case}:\n  " + "\n  ".join(problems)


def test_the_comparison_notices_a_changed_plan():
    case = "sim/tape/0:default"
    changed = json.loads(json.dumps(_REFERENCE[case]))
    changed["grasp"]["quality"] += 1e-8
    changed["candidates"][-1]["center_px"][0] += 1e-5
    problems = _differences(changed, _REFERENCE[case])
    assert any("grasp quality" in p for p in problems)
    assert any("center_px" in p for p in problems)
