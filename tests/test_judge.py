"""The judge (fgm_drake/judge.py): a typed verdict per rectangle, on a
scene it only reads; and the widths tried beyond a rectangle
(fgm_drake/opening.py), written once."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from reference_cases import sim_views, synthetic_views

from fgm_drake import ObjectScene, plan_grasp
from fgm_drake.judge import Verdict, judge
from fgm_drake.opening import OPENING_STEPS, opening_extras, widening_extras


def _same(a, b) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float)
                      and math.isnan(a) and math.isnan(b))


@pytest.mark.parametrize("finger_check", ["points", "pixels"])
def test_verdicts_are_the_plans_candidates_and_leave_the_scene_as_it_was(finger_check):
    feasible = 0
    for view in [*list(synthetic_views())[:6], *list(sim_views())[:3]]:
        config = view.config.replace(finger_check=finger_check, round_turns=1)
        plan = plan_grasp(view.mask, view.depth, view.intrinsics, view.gripper, config)
        scene = ObjectScene.from_mask(view.mask, view.depth, view.intrinsics, view.gripper,
                                      config)
        arrays = {name: value.copy() for name, value in vars(scene).items()
                  if isinstance(value, np.ndarray)}
        for k in sorted({c.k for c in plan.candidates}):
            candidates = [c for c in plan.candidates if c.k == k]
            rects = [c.rectangle for c in candidates]
            rngs = [(config.seed, k, c.component) for c in candidates]
            verdicts = judge(scene, rects, config, rngs)
            assert all(isinstance(v, Verdict) for v in verdicts)
            # The same verdicts again: judging leaves nothing behind that the
            # next judging reads.
            for v, w in zip(verdicts, judge(scene, rects, config, rngs), strict=True):
                assert all(_same(a, b) for a, b in zip(dataclasses.astuple(v),
                                                       dataclasses.astuple(w), strict=True))
            for v, c in zip(verdicts, candidates, strict=True):
                for name in ("rectangle", "width_m", "quality", "finger_overlap_px",
                             "top_height_m", "fingertip_height_m", "rejected", "opening_m"):
                    assert _same(getattr(v, name), getattr(c, name)), name
                if v.feasible:
                    assert v.opening_m == scene.free_opening(c, config)
                    feasible += 1
                else:
                    assert math.isnan(v.opening_m)
        for name, value in arrays.items():
            assert np.array_equal(getattr(scene, name), value, equal_nan=True), name
    assert feasible > 3


def test_the_plans_opening_is_the_chosen_verdicts():
    for view in list(synthetic_views())[:4]:
        config = view.config.replace(finger_check="hidden", selection="hold", round_turns=12)
        plan = plan_grasp(view.mask, view.depth, view.intrinsics, view.gripper, config)
        assert plan.found
        assert plan.grasp.opening_m == plan.grasp.candidate.opening_m
        assert all(math.isfinite(c.opening_m) for c in plan.candidates if c.feasible)
        assert all(math.isnan(c.opening_m) for c in plan.candidates if not c.feasible)


@pytest.mark.parametrize("margin_m, max_opening_m", [(0.02, 0.085), (0.0, 0.05), (0.013, 0.07)])
def test_the_widths_tried_are_linspaces(margin_m, max_opening_m):
    widths = np.array([0.0, 0.01, 0.03, max_opening_m - margin_m, max_opening_m - 0.004,
                       max_opening_m])
    extras = opening_extras(widths, margin_m, max_opening_m)
    assert extras.shape == (len(widths), OPENING_STEPS)
    for width, row in zip(widths, extras, strict=True):
        limit = min(margin_m, max_opening_m - width)
        # Bit for bit: the rule the opening, both kernel paths and the
        # single candidate's measure share.
        assert row.tolist() == np.linspace(limit, 0.0, OPENING_STEPS).tolist()
        wider = widening_extras(width, margin_m, max_opening_m)
        assert wider == [e for e in np.linspace(0.0, margin_m, OPENING_STEPS)[1:]
                         if width + e <= max_opening_m]
