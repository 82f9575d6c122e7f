"""Planner speed before and after, fuzzy EM against EM, and scikit-learn, in one run.

1. **Before / after.** On every view (the simulated Kinect views of the Table 1
   objects stored in ``tests/data/sim_views.npz``, scenario ``table1``; the
   bundled example; an 11 cm tape ring seen from 0.8 m straight down; the
   synthetic shapes at random poses) the planner of the reference commit
   (the one ``tests/data/reference_plans.json`` was recorded on, imported by
   ``benchmarks/_legacy.py``) and today's plan alternately, mask in, grasp
   out, single-threaded; medians, their ratio, and whether both gave the
   same K, rectangle and S(R). Each round then plans every view once more
   with today's planner alone: the goal's figure. Beside the reference
   planner, whose plans take 5-10x as long and sweep the caches, today's
   plan runs 10-40 % slower than it does alone; both are printed.
2. **Fuzzy EM against EM** at fixed K = 2, 3, 4 on the planner's points of
   every view, from the same seeded k-means++ start: iterations and time at
   the planner's stopping rule, and the iterations each needs to come within
   ``--quality-tol`` nats/point of EM's converged log-likelihood (equal fit
   quality), where it gets there.
3. **scikit-learn.** ``GaussianMixture`` (full covariances) fitted to the
   same points from the same start with the same tol and reg_covar, beside
   our EM (today's and the reference commit's).
4. **Fuzziness sweep** (the measurement behind ``PlannerConfig.fuzziness``):
   iterations and fit quality of fuzzy EM at several m against EM, at the
   planner's tol and a tight one.
5. **numpy path against numba path** (``fgm_drake.kernels``): today's
   planner on every view with its numpy code and with its compiled loops,
   alternately, the paper's planner and the scenarios' (``finger_check:
   hidden``, ``selection: hold``, ``round_turns: 12``); medians per view
   class and stage, and whether both gave the same plans. The kernels are
   compiled (or loaded from numba's cache) before the timing starts.

6. **This round of the numba path** (``--round-only`` runs it alone): the
   planner of ``NUMBA_BASE`` (main before this round: ``NUMBA_BASE_IS``)
   and today's, both on the numba path, alternately, the paper's planner
   and the scenarios'.

Sections 1-4 time today's planner on the active path (numba unless
``FGM_DRAKE_KERNELS=numpy``).

Usage::

    python benchmarks/planner.py [--repeats 15] [--poses 3] [--quality-tol 0.005]
                                 [--plans-only] [--kernels-only] [--round-only]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import header, markdown_table, save, single_threaded  # noqa: E402

single_threaded()

import numpy as np  # noqa: E402
from _legacy import reference_commit, reference_module  # noqa: E402
from sklearn.mixture import GaussianMixture  # noqa: E402

from fgm_drake import (  # noqa: E402
    FuzzyGaussianMixture,
    GripperSpec,
    ObjectScene,
    PlannerConfig,
    kernels,
    segment,
)
from fgm_drake import planner as new_planner  # noqa: E402
from fgm_drake.synthetic import Footprint, ellipse, hole, render  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import reference_cases  # noqa: E402

# Shapes like the paper's Table 1 objects.
SHAPES = {"stick": "screwdriver", "glue": "glue", "mouse": "mouse", "hammer": "hammer",
          "pliers": "pliers", "scissors": "scissors", "ring": "tape"}
# An 11 cm tape roll (outer diameter 11 cm, 2.7 cm wall, 3 cm tall).
RING_11CM = Footprint("ring_11cm", (ellipse(0, 0, 0.055, 0.055),
                                    hole(ellipse(0, 0, 0.028, 0.028))), 0.03, (230, 200, 60))
FUZZINESS = 1.2
# Main before the speed work of issue 10's second round: the "before" of
# the scenarios' planner (selection hold), which the reference commit lacks.
HOLD_BASE = "68b035b4246e73dab461ed8fa0be3c096701df49"


def _views(poses: int, seed: int) -> list[reference_cases.View]:
    views = [*reference_cases.sim_views(), reference_cases.example_view()]
    ring = render(RING_11CM, distance_m=0.8, depth_noise=True, seed=seed)
    views.append(reference_cases.View(
        "synthetic/ring 11 cm, 0.8 m, top-down",
        segment(ring.color, ring.depth, ring.background_color, ring.background_depth),
        ring.depth, ring.intrinsics, PlannerConfig(), GripperSpec()))
    rng = np.random.default_rng(seed)
    for shape, paper_name in SHAPES.items():
        for pose in range(poses):
            scene = render(
                shape, x_m=rng.uniform(-0.05, 0.05), y_m=rng.uniform(-0.05, 0.05),
                yaw_rad=rng.uniform(-np.pi, np.pi), tilt_rad=np.radians(rng.uniform(0, 20)),
                depth_noise=True, seed=seed * 1000 + pose)
            mask = segment(scene.color, scene.depth, scene.background_color,
                           scene.background_depth)
            views.append(reference_cases.View(f"synthetic/{shape} ({paper_name}) #{pose}", mask,
                                              scene.depth, scene.intrinsics, PlannerConfig(),
                                              GripperSpec()))
    return views


def _same_plan(old, new) -> bool:
    if old.found != new.found or old.k != new.k:
        return False
    if not old.found:
        return True
    a, b = old.grasp.candidate, new.grasp.candidate
    rect_a, rect_b = a.rectangle, b.rectangle
    close = np.allclose([*rect_a.center_px, rect_a.angle_rad, rect_a.width_px],
                        [*rect_b.center_px, rect_b.angle_rad, rect_b.width_px],
                        rtol=0.0, atol=1e-6)
    return bool(close and abs(a.quality - b.quality) <= 1e-9)


def _timed(fn) -> tuple[float, object]:
    start = time.perf_counter()
    result = fn()
    return (time.perf_counter() - start) * 1e3, result


def before_after(views, old_planner, repeats: int, methods=("fuzzy", "em")) -> tuple[str, dict]:
    """Timed plans of the reference planner and today's, alternating, in
    ``repeats`` rounds over all views: each view's samples are spread over
    the whole run, so a burst of load from other jobs on the machine hits
    a few samples of many views, not all samples of one."""
    cases = [(view, method) for view in views for method in methods]
    args = {}
    plans = {}
    for view, method in cases:
        config = view.config.replace(mixture=method)
        args[view.name, method] = (view.mask, view.depth, view.intrinsics, view.gripper, config)
        plans[view.name, method] = (old_planner.plan_grasp(*args[view.name, method]),
                                    new_planner.plan_grasp(*args[view.name, method]))
    times, stages = _alternate(old_planner, new_planner, args, repeats, alone=True)
    rows = []
    medians = {"old": [], "new": [], "alone": [], "tags": [], "stages": {}}
    for view in views:
        row = [view.name]
        for method in methods:
            old_plan, new_plan = plans[view.name, method]
            old_median = statistics.median(times[view.name, method][0])
            new_median = statistics.median(times[view.name, method][1])
            alone_median = statistics.median(times[view.name, method][2])
            iters = sum(n for k, n in new_plan.iterations.items() if k >= 2)
            row += [new_plan.k if new_plan.found else 0, iters, old_median, new_median,
                    old_median / new_median, alone_median,
                    "yes" if _same_plan(old_plan, new_plan) else "NO"]
            if method == "fuzzy":
                medians["old"].append(old_median)
                medians["new"].append(new_median)
                medians["alone"].append(alone_median)
                medians["tags"].append(view.name)
                medians["stages"][view.name] = stages[view.name, method]
        rows.append(row)
    columns = ["view"]
    for method in methods:
        columns += [f"K ({method})", f"iters K>=2 ({method})", f"before ms ({method})",
                    f"after ms ({method})", f"speed-up ({method})",
                    f"after alone ms ({method})", f"same plan ({method})"]
    return markdown_table(columns, rows), medians


def _alternate(old, new, args: dict, repeats: int, alone: bool = False
               ) -> tuple[dict, dict]:
    """Times ``old.plan_grasp`` and ``new.plan_grasp`` on every case of
    ``args`` (key -> arguments) alternately, ``repeats`` rounds over all
    cases: per key, the (old, new) lists of times [ms] and of the plans'
    ``timing_ms`` stages. With ``alone``, each round then times ``new``
    once more on every case, with no ``old`` plan between (a third list
    of times per key): the same rounds, so the host's load and speed hit
    both alike."""
    times = {key: ([], [], []) for key in args}
    stages = {key: ([], []) for key in args}
    for _ in range(repeats):
        for key, case_args in args.items():
            for side, planner in enumerate((old, new)):
                ms, plan = _timed(lambda a=case_args, p=planner: p.plan_grasp(*a))
                times[key][side].append(ms)
                stages[key][side].append(plan.timing_ms)
        if alone:
            for key, case_args in args.items():
                ms, _ = _timed(lambda a=case_args: new.plan_grasp(*a))
                times[key][2].append(ms)
    return times, stages


def hold_before_after(views, base_planner, repeats: int) -> tuple[str, dict]:
    """The scenarios' planner (``finger_check="hidden"``, ``selection="hold"``,
    the schema's default) on every view: main before the speed work of
    issue 10 (``HOLD_BASE``; the reference commit has no ``selection``) and
    today's, alternating as in :func:`before_after`."""
    args = {}
    plans = {}
    for view in views:
        config = view.config.replace(finger_check="hidden", selection="hold")
        args[view.name] = (view.mask, view.depth, view.intrinsics, view.gripper, config)
        plans[view.name] = (base_planner.plan_grasp(*args[view.name]),
                            new_planner.plan_grasp(*args[view.name]))
    times, stages = _alternate(base_planner, new_planner, args, repeats)
    rows, medians = [], {"old": [], "new": [], "tags": [], "stages": {}}
    for view in views:
        old_plan, new_plan = plans[view.name]
        old_median = statistics.median(times[view.name][0])
        new_median = statistics.median(times[view.name][1])
        rows.append([view.name, new_plan.k if new_plan.found else 0,
                     ",".join(str(k) for k in new_plan.iterations), old_median, new_median,
                     old_median / new_median, "yes" if _same_plan(old_plan, new_plan) else "NO"])
        medians["old"].append(old_median)
        medians["new"].append(new_median)
        medians["tags"].append(view.name)
        medians["stages"][view.name] = stages[view.name]
    columns = ["view", "K chosen", "K fitted", "before ms", "after ms", "speed-up", "same plan"]
    return markdown_table(columns, rows), medians


def _view_classes(tags: list[str]) -> dict[str, list[int]]:
    """Indices of the views of each class the planner goal names."""
    return {
        "simulated Table 1 views, K = 1 objects": [
            i for i, t in enumerate(tags) if t.startswith("sim/") and "tape" not in t],
        "simulated Table 1 views, tape (K = 2)": [
            i for i, t in enumerate(tags) if t.startswith("sim/tape")],
        "11 cm ring": [i for i, t in enumerate(tags) if "11 cm" in t],
        "bundled example (tape)": [i for i, t in enumerate(tags) if t == "example/tape"],
        "synthetic shapes": [i for i, t in enumerate(tags) if t.startswith("synthetic/")
                             and "11 cm" not in t],
    }


def class_summary(medians: dict, labels: tuple[str, str] = ("before", "after")) -> str:
    """Per view class: the median of the views' medians and the slowest
    view's median, before and after (``labels``) [ms]."""
    rows = []
    for name, index in _view_classes(medians["tags"]).items():
        if not index:
            continue
        old = [medians["old"][i] for i in index]
        new = [medians["new"][i] for i in index]
        rows.append([name, len(index), statistics.median(old), statistics.median(new),
                     max(old), max(new)])
    before, after = labels
    columns = ["views", "n", f"median {before} ms", f"median {after} ms"]
    if labels != ("before", "after"):
        columns.append(f"{before} / {after}")
        for row in rows:
            row.insert(4, row[2] / row[3])
    return markdown_table(columns + [f"slowest view {before} ms", f"slowest view {after} ms"],
                          rows)


def goal_summary(medians: dict) -> str:
    """Per view class: the median of the views' medians before, after
    (alternating with before) and after alone, and the slowest view's
    median alone [ms]: the goal's table."""
    rows = []
    for name, index in _view_classes(medians["tags"]).items():
        if not index:
            continue
        old, new, alone = ([medians[side][i] for i in index] for side in ("old", "new", "alone"))
        rows.append([name, len(index), statistics.median(old), statistics.median(new),
                     statistics.median(alone), max(alone),
                     "yes" if max(alone) <= GOAL_MS else "no"])
    return markdown_table(["views", "n", "median before ms", "median after ms",
                           "median after alone ms", "slowest view after alone ms",
                           f"<= {GOAL_MS:g} ms"], rows)


# What issue 10 measured with the reference commit (the "before" here) on
# its own machine [ms]: the K = 1 objects' medians 4.4-5.2, the tape 9.4
# (benchmarks/table1.py, simulated Kinect views), the 11 cm ring 8.2.
ISSUE_BEFORE_MS = {"simulated Table 1 views, K = 1 objects": (4.4, 5.2),
                   "simulated Table 1 views, tape (K = 2)": (9.4, 9.4),
                   "11 cm ring": (8.2, 8.2)}


def _span(low: float, high: float, spec: str) -> str:
    """``low-high`` in format ``spec``, or one number where they are equal."""
    return format(low, spec) if low == high else f"{format(low, spec)}-{format(high, spec)}"


def issue_machine_table(medians: dict) -> str:
    """The goal's classes scaled to the machine issue 10 measured on: the
    reference commit's plans, timed here beside today's, against what the
    issue measured of the same code there give this host's slowness
    (before here / before there, a range where the issue quotes one); today's
    slowest view alone divided by it is what it would take there [ms]. An
    estimate, not a measurement: it assumes both planners slow down alike,
    and the reference plans here alternate with today's where the issue
    timed them alone (beside other plans a plan runs slower, so the factor
    may be high and the estimate low by as much)."""
    rows = []
    classes = _view_classes(medians["tags"])
    for name, (low_ms, high_ms) in ISSUE_BEFORE_MS.items():
        index = classes.get(name)
        if not index:
            continue
        before = statistics.median(medians["old"][i] for i in index)
        slowest = max(medians["alone"][i] for i in index)
        slow_low, slow_high = before / high_ms, before / low_ms
        there_low, there_high = slowest / slow_high, slowest / slow_low
        rows.append([name, _span(low_ms, high_ms, "g"), before,
                     _span(slow_low, slow_high, ".2f"), slowest,
                     _span(there_low, there_high, ".2f"),
                     "yes" if there_high <= GOAL_MS else "no"])
    return markdown_table(["views", "before on the issue's machine ms",
                           "median before here ms", "this host slower by",
                           "slowest view after alone here ms",
                           "slowest view after alone there ms (estimate)",
                           f"<= {GOAL_MS:g} ms there"], rows)


def stage_table(medians: dict, labels: tuple[str, str] = ("before", "after")) -> str:
    """Where a plan's time goes, per view class: the medians over the timed
    plans of each stage (``GraspPlan.timing_ms``: prepare = the scene,
    fit = the mixtures, score = rectangles and their judging, rest = the
    pose, the opening and the plan), before and after [ms]."""
    rows = []
    for name, index in _view_classes(medians["tags"]).items():
        if not index:
            continue
        for label, side in ((labels[0], 0), (labels[1], 1)):
            plans = [t for i in index for t in medians["stages"][medians["tags"][i]][side]]
            row = [name, label]
            for stage in ("prepare", "fit", "score"):
                row.append(statistics.median(t[stage] for t in plans))
            row.append(statistics.median(
                t["total"] - t["prepare"] - t["fit"] - t["score"] for t in plans))
            row.append(statistics.median(t["total"] for t in plans))
            rows.append(row)
    return markdown_table(["views", "", "prepare ms", "fit ms", "score ms", "rest ms",
                           "total ms"], rows)


# Issue 10's goal for a plan on every Table 1 object and the 11 cm ring [ms].
GOAL_MS = 2.0
# The scenarios' planner (the schema's defaults) beside the paper's.
SCENARIO_PLANNER = {"finger_check": "hidden", "selection": "hold", "round_turns": 12}
# Main before issue 10's fifth round: the numba path with the judging's
# verdicts in numpy scalars and every opening width counted at once.
NUMBA_BASE = "66810a4a103354fabcccd82e05673dcac650d0bb"
NUMBA_BASE_IS = ("the numba path with the verdicts in numpy scalars, every opening width "
                 "counted at once, numpy's two selections for an even median and the "
                 "k-means++ start and EM as two calls")


def numpy_vs_numba(views, repeats: int) -> tuple[str, dict[str, dict]]:
    """Today's planner on its numpy path and on its numba path
    (``fgm_drake.kernels``), alternating plan by plan in ``repeats``
    rounds over all views, the paper's planner (fuzzy EM) and the
    scenarios'. Returns the per-view table and, per planner, the medians
    in the form :func:`class_summary` and :func:`stage_table` take (old =
    numpy, new = numba)."""
    planners = {"paper": {}, "scenarios": SCENARIO_PLANNER}
    args, plans = {}, {}
    for view in views:
        for planner, changes in planners.items():
            key = view.name, planner
            args[key] = (view.mask, view.depth, view.intrinsics, view.gripper,
                         view.config.replace(**changes))
            # The first plans also compile the kernels (or load them from the cache).
            plans[key] = tuple(_plan_on(path, args[key]) for path in ("numpy", "numba"))
    times = {key: ([], []) for key in args}
    stages = {key: ([], []) for key in args}
    for _ in range(repeats):
        for key, case_args in args.items():
            for side, path in enumerate(("numpy", "numba")):
                kernels.use_kernels(path)
                ms, plan = _timed(lambda a=case_args: new_planner.plan_grasp(*a))
                times[key][side].append(ms)
                stages[key][side].append(plan.timing_ms)
    kernels.use_kernels("numba")
    rows = []
    medians = {planner: {"old": [], "new": [], "tags": [], "stages": {}} for planner in planners}
    for view in views:
        row = [view.name]
        for planner in planners:
            key = view.name, planner
            numpy_plan, numba_plan = plans[key]
            numpy_ms = statistics.median(times[key][0])
            numba_ms = statistics.median(times[key][1])
            row += [numba_plan.k if numba_plan.found else 0, numpy_ms, numba_ms,
                    numpy_ms / numba_ms,
                    "yes" if _same_plan(numpy_plan, numba_plan) else "NO"]
            entry = medians[planner]
            entry["old"].append(numpy_ms)
            entry["new"].append(numba_ms)
            entry["tags"].append(view.name)
            entry["stages"][view.name] = stages[key]
        rows.append(row)
    columns = ["view"]
    for planner in planners:
        columns += [f"K ({planner})", f"numpy ms ({planner})", f"numba ms ({planner})",
                    f"speed-up ({planner})", f"same plan ({planner})"]
    return markdown_table(columns, rows), medians


def numba_round_section(views, repeats: int) -> str:
    """Section 6: ``NUMBA_BASE``'s planner and today's, both on the numba
    path, alternating plan by plan in ``repeats`` rounds over all views
    (the paper's planner and the scenarios'); per view class the medians,
    their ratio and where the time goes, and whether the plans agree."""
    base = reference_module("planner", NUMBA_BASE)
    load_before = os.getloadavg()
    sections = []
    for planner, title in (("paper", "the paper's planner (fuzzy EM)"),
                           ("scenarios", "the scenarios' planner (finger_check hidden, "
                                         "selection hold, round_turns 12)")):
        changes = SCENARIO_PLANNER if planner == "scenarios" else {}
        args, plans = {}, {}
        for view in views:
            args[view.name] = (view.mask, view.depth, view.intrinsics, view.gripper,
                               view.config.replace(**changes))
            # The first plans also load (or compile) both commits' kernels.
            plans[view.name] = (base.plan_grasp(*args[view.name]),
                                new_planner.plan_grasp(*args[view.name]))
        times, stages = _alternate(base, new_planner, args, repeats)
        medians = {"old": [], "new": [], "tags": [], "stages": {}}
        for view in views:
            medians["old"].append(statistics.median(times[view.name][0]))
            medians["new"].append(statistics.median(times[view.name][1]))
            medians["tags"].append(view.name)
            medians["stages"][view.name] = stages[view.name]
        same = sum(_same_plan(*plans[view.name]) for view in views)
        labels = (NUMBA_BASE[:7], "today")
        sections.append(f"Per view class, {title}; the same plan on {same} of {len(views)} "
                        "views:\n\n" + class_summary(medians, labels) + "\n"
                        + stage_table(medians, labels) + "\n")
    load_after = os.getloadavg()
    return ("## This round of the numba path: " + NUMBA_BASE[:7] + " against today\n\n"
            f"Main at {NUMBA_BASE} ({NUMBA_BASE_IS}) and this tree, both on the numba "
            f"path, alternately, in {repeats} rounds over all views; medians [ms]; "
            "single-threaded; 'same plan' as above. Load average (1, 5, 15 min) when the "
            f"timing started: {', '.join(f'{x:.2f}' for x in load_before)}; when it "
            f"ended: {', '.join(f'{x:.2f}' for x in load_after)}.\n\n" + "".join(sections))


def _plan_on(path: str, case_args: tuple):
    with kernels.kernels(path):
        return new_planner.plan_grasp(*case_args)


def kernels_section(views, repeats: int) -> str:
    """Section 5's text: :func:`numpy_vs_numba` with the load around it."""
    load_before = os.getloadavg()
    table, medians = numpy_vs_numba(views, repeats)
    load_after = os.getloadavg()
    labels = ("numpy", "numba")
    text = (
        "## numpy path against numba path (fgm_drake.kernels)\n\n"
        f"Today's planner with its numpy code and with its compiled loops, alternately, in "
        f"{repeats} rounds over all views; medians [ms]; single-threaded; 'same plan' as "
        "above. Load average (1, 5, 15 min) when the timing started: "
        f"{', '.join(f'{x:.2f}' for x in load_before)}; when it ended: "
        f"{', '.join(f'{x:.2f}' for x in load_after)}.\n\n" + table + "\n"
    )
    for planner, title in (("paper", "the paper's planner (fuzzy EM)"),
                           ("scenarios", "the scenarios' planner (finger_check hidden, "
                                         "selection hold, round_turns 12)")):
        text += (f"Per view class, {title}:\n\n" + class_summary(medians[planner], labels)
                 + "\n" + stage_table(medians[planner], labels) + "\n")
    return text


def _fit_time(fn, repeats: int) -> tuple[float, object]:
    result = fn()
    times = []
    for _ in range(repeats):
        ms, _ = _timed(fn)
        times.append(ms)
    return statistics.median(times), result


def fuzzy_vs_em(point_sets, repeats: int, quality_tol: float, tol: float) -> str:
    """Fixed K = 2-4, same start: iterations and time at ``tol``, and, at
    equal fit quality, the iterations and time each method needs to come
    within ``quality_tol`` of EM's converged fit, paired over the point sets
    where both get there."""
    rows = []
    for k in (2, 3, 4):
        stats = {name: {"iters": [], "ms": [], "gap": [], "to_quality": []}
                 for name in ("em", "fuzzy")}
        for points in point_sets:
            def model(method, max_iter=5000, fit_tol=tol, kk=k):
                return FuzzyGaussianMixture(kk, method=method, fuzziness=FUZZINESS,
                                            tol=fit_tol, max_iter=max_iter,
                                            random_state=np.random.default_rng([0, kk]))

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                best = model("em", fit_tol=1e-9).fit(points).score(points)
                for method in ("em", "fuzzy"):
                    ms, fitted = _fit_time(lambda m=method, p=points: model(m).fit(p), repeats)
                    entry = stats[method]
                    entry["iters"].append(fitted.n_iter_)
                    entry["ms"].append(ms)
                    entry["gap"].append(fitted.score(points) - best)
                    # Iterations until the fit is within quality_tol of EM's best.
                    reached = None
                    for n in range(1, 201):
                        if model(method, max_iter=n, fit_tol=0.0).fit(points).score(points) \
                                >= best - quality_tol:
                            ms_n, _ = _fit_time(
                                lambda m=method, nn=n, p=points: model(m, nn, 0.0).fit(p),
                                repeats)
                            reached = (n, ms_n)
                            break
                    entry["to_quality"].append(reached)
        both = [i for i, (a, b) in enumerate(zip(stats["em"]["to_quality"],
                                                  stats["fuzzy"]["to_quality"], strict=True))
                if a is not None and b is not None]
        for method, entry in stats.items():
            median_iters = statistics.median(entry["iters"])
            paired = [entry["to_quality"][i] for i in both]
            rows.append([
                k, method, median_iters, statistics.median(entry["ms"]),
                statistics.median(entry["ms"]) / max(median_iters, 1),
                statistics.median(entry["gap"]),
                f"{sum(r is not None for r in entry['to_quality'])}/{len(point_sets)}",
                len(both),
                statistics.median(n for n, _ in paired) if paired else "-",
                statistics.median(ms for _, ms in paired) if paired else "-",
            ])
    columns = ["K", "method", f"iters (tol {tol:g})", "fit ms", "ms / iter",
               "log-lik gap to EM's best (nats/pt)", f"sets within {quality_tol:g} of EM's best",
               "sets where both are", "iters to equal quality (those sets)",
               "ms to equal quality (those sets)"]
    return markdown_table(columns, rows)


def sklearn_comparison(point_sets, old_mixture, repeats: int, tol: float, reg_covar: float) -> str:
    """EM from the same k-means++ start: scikit-learn, ours today, ours before."""
    rows = []
    for k in (2, 3, 4):
        ms = {"sklearn": [], "ours": [], "before": []}
        iters = {"sklearn": [], "ours": []}
        gaps = []
        for points in point_sets:
            # The k-means++ start our fits use.
            centre = points.mean(axis=0)
            weights, means, covs = FuzzyGaussianMixture(
                k, reg_covar=reg_covar, random_state=np.random.default_rng([0, k])
            )._initial_parameters(points, centre)
            means = means + centre
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                sk = GaussianMixture(k, tol=tol, reg_covar=reg_covar, max_iter=5000,
                                     weights_init=weights, means_init=means,
                                     precisions_init=np.linalg.inv(covs))
                t, fitted_sk = _fit_time(lambda g=sk, p=points: g.fit(p), repeats)
                ms["sklearn"].append(t)
                iters["sklearn"].append(fitted_sk.n_iter_)
                ours = FuzzyGaussianMixture(k, method="em", tol=tol, reg_covar=reg_covar,
                                            max_iter=5000,
                                            weights_init=weights, means_init=means,
                                            covariances_init=covs)
                t, fitted = _fit_time(lambda g=ours, p=points: g.fit(p), repeats)
                ms["ours"].append(t)
                iters["ours"].append(fitted.n_iter_)
                gaps.append(fitted.score(points) - fitted_sk.score(points))
                before = old_mixture.FuzzyGaussianMixture(
                    k, method="em", tol=tol, reg_covar=reg_covar, max_iter=5000,
                    weights_init=weights, means_init=means, covariances_init=covs)
                t, _ = _fit_time(lambda g=before, p=points: g.fit(p), repeats)
                ms["before"].append(t)
        rows.append([k, statistics.median(iters["sklearn"]), statistics.median(iters["ours"]),
                     statistics.median(ms["sklearn"]), statistics.median(ms["before"]),
                     statistics.median(ms["ours"]),
                     statistics.median(ms["sklearn"]) / statistics.median(ms["ours"]),
                     float(np.max(np.abs(gaps)))])
    columns = ["K", "iters sklearn", "iters ours", "sklearn fit ms", "our EM before ms",
               "our EM after ms", "sklearn / ours", "max |log-lik difference| (nats/pt)"]
    return markdown_table(columns, rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15, help="timed plans per view")
    parser.add_argument("--poses", type=int, default=3, help="random poses per synthetic shape")
    parser.add_argument("--quality-tol", type=float, default=0.005,
                        help="equal fit quality: within this of EM's best [nats/point]")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--plans-only", action="store_true",
                        help="time the plans only (section 1, the hold table and section "
                             "5), not the fits of sections 2-4, which take long on a "
                             "loaded machine")
    parser.add_argument("--kernels-only", action="store_true",
                        help="run section 5 only (numpy path against numba path)")
    parser.add_argument("--round-only", action="store_true",
                        help="run section 6 only (this round of the numba path)")
    args = parser.parse_args()
    for wanted, title, name, section in (
            (args.round_only, "this round of the numba path", "planner_round.md",
             numba_round_section),
            (args.kernels_only, "numpy path against numba path", "planner_kernels.md",
             kernels_section)):
        if wanted:
            views = _views(args.poses, args.seed)
            text = header(f"Planner speed: {title}") + (
                f"- views: as in planner.md ({len(views)} views).\n\n"
                + section(views, args.repeats))
            print(text)
            print(f"saved {save(name, text)}")
            return

    commit = reference_commit()
    old_planner = reference_module("planner", commit)
    old_mixture = reference_module("mixture", commit)
    base_planner = reference_module("planner", HOLD_BASE)
    views = _views(args.poses, args.seed)
    load_before = os.getloadavg()
    table, medians = before_after(views, old_planner, args.repeats)
    hold_table, hold_medians = hold_before_after(views, base_planner, args.repeats)
    load_after = os.getloadavg()
    kernel_text = kernels_section(views, args.repeats) + numba_round_section(views, args.repeats)
    sim = [i for i, tag in enumerate(medians["tags"]) if tag.startswith("sim/")]
    ring = [i for i, tag in enumerate(medians["tags"]) if "11 cm" in tag]
    summary = [[name, *(statistics.median(medians[side][i] for i in index)
                        for side in ("old", "new", "alone")),
                max(medians["alone"][i] for i in index)]
               for name, index in (("all views", range(len(medians["tags"]))),
                                   ("simulated Table 1 views", sim), ("11 cm ring", ring))]
    config = PlannerConfig()
    point_sets = [
        ObjectScene.from_mask(v.mask, v.depth, v.intrinsics, v.gripper, v.config).points_px
        for v in views
    ]
    text = header("Planner speed: before and after, fuzzy EM against EM, scikit-learn") + (
        f"- before: commit {commit[:10]} (the reference plans' commit), imported beside "
        "today's code by benchmarks/_legacy.py; after: this tree. Both plan every view "
        f"alternately, in {args.repeats} rounds over all views; medians [ms]; "
        f"single-threaded; today's planner on its {kernels.active_kernels()} path "
        "(fgm_drake.kernels; section 5 times both). "
        "'same plan': same K, chosen rectangle within 1e-6 and S(R) within 1e-9.\n"
        "- views: simulated Kinect views of the Table 1 objects (scenario table1, stored in "
        "tests/data/sim_views.npz), the bundled example, an 11 cm ring top-down at 0.8 m, "
        f"and {args.poses} random poses of each synthetic shape (tilt 0-20 deg, Kinect "
        "noise).\n\n"
        f"- load average (1, 5, 15 min) when the timing started: "
        f"{', '.join(f'{x:.2f}' for x in load_before)}; when it ended: "
        f"{', '.join(f'{x:.2f}' for x in load_after)} (the machine is shared; "
        "the before and after plans alternate, so load hits both alike).\n\n"
        "## Before and after, per view\n\n" + table + "\n"
        "## Summary (fuzzy EM, the planner's default)\n\n"
        + markdown_table(["views", "median before ms", "median after ms",
                          "median after alone ms", "slowest view's median after alone ms"],
                         summary) + "\n"
        f"Per view class (the goal: <= {GOAL_MS:g} ms on every Table 1 object and the 11 "
        "cm ring). 'after' alternates with the before plans; 'after alone' is today's "
        "planner in the same rounds with no before plan between (each round plans every "
        "view once more), as a user's plans run:\n\n" + goal_summary(medians) + "\n"
        "The same on the machine issue 10 measured on, estimated from the reference "
        "commit's plans, timed here beside today's, and what the issue measured of them "
        "there, alone (beside today's they may run slower, which would make these "
        "estimates low; this host's absolute figures above are what the goal is judged on "
        "here):"
        "\n\n" + issue_machine_table(medians) + "\n"
        "Where the time goes (medians over the timed plans of each class):\n\n"
        + stage_table(medians) + "\n"
        "## The scenarios' planner: finger_check hidden, selection hold\n\n"
        f"Before: main at {HOLD_BASE} (before the speed work of issue 10); after: this "
        "tree; fuzzy EM; 'K fitted' lists the K hold fitted.\n\n" + hold_table + "\n"
        + class_summary(hold_medians) + "\n" + stage_table(hold_medians) + "\n"
    )
    if args.plans_only:
        text += "Sections 2-4 (the fits) were not run (--plans-only).\n\n" + kernel_text
        print(text)
        print(f"saved {save('planner.md', text)}")
        return
    text += (
        f"## Fuzzy EM (m = {FUZZINESS}) against EM, fixed K, same start, "
        f"{len(point_sets)} point sets\n\n"
        "Equal fit quality: the mean log-likelihood per point within the stated tolerance "
        "of EM's converged optimum (EM run to tol 1e-9). Fuzzy EM converges to its own "
        "fixed point, which may stay below that; the count says how often it gets "
        "there within 200 iterations.\n\n"
        + fuzzy_vs_em(point_sets, max(args.repeats // 3, 3), args.quality_tol, config.tol)
        + "\n## scikit-learn GaussianMixture against our EM, same points and start, "
        f"tol {config.tol:g}\n\n"
        + sklearn_comparison(point_sets, old_mixture, max(args.repeats // 3, 3), config.tol,
                             config.reg_covar)
        + "\n" + fuzziness_sweep(point_sets) + "\n" + kernel_text
    )
    print(text)
    print(f"saved {save('planner.md', text)}")


SWEEP_M = (1.1, 1.2, 1.5, 2.0, 3.0)


def fuzziness_sweep(point_sets: list[np.ndarray]) -> str:
    """Iterations to converge at fixed K = 2, 3, 4 from the same seeded
    k-means++ start, EM against fuzzy EM at several m, at the planner's tol
    and a tight one; the fit quality is the mean log-likelihood per point
    relative to EM's (negative: a worse fit)."""
    rows = []
    for tol in (1e-3, 1e-5):
        results: dict[str, dict[str, list[float]]] = {}
        for points in point_sets:
            for k in (2, 3, 4):
                def fit(method, m=2.0, p=points, kk=k, t=tol):
                    start = time.perf_counter()
                    model = FuzzyGaussianMixture(
                        kk, method=method, fuzziness=m, tol=t, max_iter=5000,
                        random_state=np.random.default_rng([0, kk])).fit(p)
                    return model, (time.perf_counter() - start) * 1e3

                reference, ms = fit("em")
                base = reference.score(points)
                entry = results.setdefault("EM", {"iters": [], "gap": [], "ms": []})
                entry["iters"].append(reference.n_iter_)
                entry["gap"].append(0.0)
                entry["ms"].append(ms)
                for m in SWEEP_M:
                    model, ms = fit("fuzzy", m)
                    entry = results.setdefault(f"fuzzy m={m}", {"iters": [], "gap": [], "ms": []})
                    entry["iters"].append(model.n_iter_)
                    entry["gap"].append(model.score(points) - base)
                    entry["ms"].append(ms)
        for name, entry in results.items():
            rows.append([f"{tol:g}", name, statistics.median(entry["iters"]),
                         float(np.mean(entry["iters"])), statistics.median(entry["ms"]),
                         statistics.median(entry["gap"])])
    columns = ["tol", "method", "median iters", "mean iters", "median fit ms",
               "median log-lik gap to EM (nats/point)"]
    return (
        f"## Fuzziness sweep: fixed K = 2, 3, 4 on the same {len(point_sets)} point sets, "
        "same k-means++ start\n\n" + markdown_table(columns, rows)
    )


if __name__ == "__main__":
    main()
