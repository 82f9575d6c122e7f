"""Plans on a fixed set of views equal those recorded before the planner was
vectorised (``tools/record_reference_plans.py``, commit named in the file).

Tolerances, the kernels' contract (``fgm_drake.kernels``), which hold on any
x86-64 CPU and either kernel path (the references were recorded on an Intel
Xeon; numpy's BLAS, vector exp/log and sums, and numba's host code, round
in each CPU's own order, some 1e-12 apart): the same K, verdicts, finger
counts and iteration counts; rectangles within 1e-6 px (and rad); the
mixtures' fits (weights, means, covariances) within 1e-9 of each array's
largest entry, S(R) within 1e-9 relative; widths, heights, openings and the
support plane within 1e-9 m; the pose ``X_CG`` within 1e-6 m. A deviation
that is meant must be listed in ``DEVIATIONS`` with its reason, never
hidden by loosening a tolerance.
"""

import json

import numpy as np
import pytest
from reference_cases import REFERENCE_PLANS, all_views, cases, plan_record

from fgm_drake import kernels, plan_grasp

RECTANGLE_ATOL = 1e-6  # [px], [rad]
FIT_RTOL = 1e-9  # fits, relative to each array's largest entry; S(R), relative
METRES_ATOL = 1e-9  # widths, heights, openings [m]; the plane (unit normal, offset [m])
POSE_ATOL = 1e-6  # X_CG (unit axes, position [m])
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


def _close_relative(a, b, rtol=FIT_RTOL):
    """Within ``rtol`` of ``b``'s largest entry (its scale: a covariance's
    off-diagonal near 0 is rounded on its matrix's scale)."""
    if a is None or b is None:
        return a is b
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= rtol * np.abs(b).max(initial=0.0)))


def _compare_candidate(new: dict, old: dict) -> list[str]:
    problems = []
    for key in ("k", "component", "finger_overlap_px", "feasible", "rejected"):
        if new[key] != old[key]:
            problems.append(f"{key}: {new[key]!r} != {old[key]!r}")
    for key in ("center_px", "angle_rad", "width_px", "height_px"):
        if not _close(new[key], old[key], RECTANGLE_ATOL):
            problems.append(f"{key}: {new[key]} != {old[key]}")
    if not _close_relative(new["quality"], old["quality"]):
        problems.append(f"quality: {new['quality']} != {old['quality']}")
    for key in ("width_m", "top_height_m", "fingertip_height_m"):
        if not _close(new[key], old[key], METRES_ATOL):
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
    if [m["k"] for m in new["mixtures"]] != [m["k"] for m in old["mixtures"]]:
        problems.append("mixtures of other K")
    for a, b in zip(new["mixtures"], old["mixtures"], strict=False):
        for key in ("weights", "means_px", "covariances_px2"):
            if not _close_relative(a[key], b[key]):
                problems.append(f"mixture K={a['k']} {key} differs")
    if (new["grasp"] is None) != (old["grasp"] is None):
        return problems + ["grasp found in one plan only"]
    if new["grasp"] is not None:
        a, b = new["grasp"], old["grasp"]
        for key in ("center_px", "angle_rad", "width_px", "height_px"):
            if not _close(a[key], b[key], RECTANGLE_ATOL):
                problems.append(f"grasp {key}: {a[key]} != {b[key]}")
        if not _close(a["X_CG"], b["X_CG"], POSE_ATOL):
            problems.append(f"grasp X_CG: {a['X_CG']} != {b['X_CG']}")
        if not _close_relative(a["quality"], b["quality"]):
            problems.append(f"grasp quality: {a['quality']} != {b['quality']}")
        for key in ("opening_m", "width_m"):
            if not _close(a[key], b[key], METRES_ATOL):
                problems.append(f"grasp {key}: {a[key]} != {b[key]}")
    plane_new, plane_old = new["support_plane"], old["support_plane"]
    if not (_close(plane_new["normal_C"], plane_old["normal_C"], METRES_ATOL)
            and _close(plane_new["offset_m"], plane_old["offset_m"], METRES_ATOL)):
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
    # An off-diagonal covariance moved by 1e-8 of its matrix's scale.
    covariances = changed["mixtures"][-1]["covariances_px2"]
    covariances[0][0][1] += 1e-8 * np.abs(np.asarray(covariances)).max()
    problems = _differences(changed, _REFERENCE[case])
    assert any("grasp quality" in p for p in problems)
    assert any("center_px" in p for p in problems)
    assert any("covariances_px2 differs" in p for p in problems)
    assert not _differences(_REFERENCE[case], _REFERENCE[case])
