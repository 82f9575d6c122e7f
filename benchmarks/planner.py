"""Planner speed per view class, numpy against numba, fuzzy EM against EM, scikit-learn.

1. **Speed per view class.** On every view (the simulated Kinect views of the
   Table 1 objects stored in ``tests/data/sim_views.npz``, scenario
   ``table1``; the bundled example; an 11 cm tape ring seen from 0.8 m
   straight down; the synthetic shapes at random poses) the paper's planner
   (fuzzy EM) and the scenarios' (``finger_check: hidden``, ``selection:
   hold``, ``round_turns: 12``) plan alternately, mask in, grasp out,
   single-threaded, ``--repeats`` rounds over all views: medians per view,
   per view class (median and slowest view) and per stage.
2. **numpy path against numba path** (``fgm_drake.kernels``): the same
   planners on every view with the numpy code and with the compiled loops,
   alternately; medians per view class and stage, and whether both gave the
   same plans. The kernels are compiled (or loaded from numba's cache)
   before the timing starts.
3. **Fuzzy EM against EM** at fixed K = 2, 3, 4 on the planner's points of
   every view, from the same seeded k-means++ start: iterations and time at
   the planner's stopping rule, and the iterations each needs to come within
   ``--quality-tol`` nats/point of EM's converged log-likelihood.
4. **scikit-learn.** ``GaussianMixture`` (full covariances) fitted to the
   same points from the same start with the same tol and reg_covar, beside
   our EM.
5. **Fuzziness sweep** (the measurement behind ``PlannerConfig.fuzziness``):
   iterations and fit quality of fuzzy EM at several m against EM.

Section 1 and the fits time the active kernel path (numba unless
``FGM_DRAKE_KERNELS=numpy``). ``--plans-only`` skips sections 3-5.
Usage::

    python benchmarks/planner.py [--repeats 15] [--poses 3] [--quality-tol 0.005]
                                 [--plans-only]

Writes ``results/planner.md``.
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


# The scenarios' planner (the schema's defaults) beside the paper's.
SCENARIO_PLANNER = {"finger_check": "hidden", "selection": "hold", "round_turns": 12}
PLANNERS = (("paper", "the paper's planner (fuzzy EM)", {}),
            ("scenarios", "the scenarios' planner (finger_check hidden, selection hold, "
                          "round_turns 12)", SCENARIO_PLANNER))


def speed_section(views, repeats: int) -> str:
    """Section 1: the paper's planner and the scenarios' on every view,
    alternately, in ``repeats`` rounds over all views (each view's samples
    spread over the whole run, so a burst of load from other jobs hits a
    few samples of many views): per view, per view class and per stage."""
    args = {}
    plans = {}
    for view in views:
        for planner, _, changes in PLANNERS:
            args[view.name, planner] = (view.mask, view.depth, view.intrinsics, view.gripper,
                                        view.config.replace(**changes))
            plans[view.name, planner] = new_planner.plan_grasp(*args[view.name, planner])
    times = {key: [] for key in args}
    stages = {key: [] for key in args}
    load_before = os.getloadavg()
    for _ in range(repeats):
        for key, case_args in args.items():
            ms, plan = _timed(lambda a=case_args: new_planner.plan_grasp(*a))
            times[key].append(ms)
            stages[key].append(plan.timing_ms)
    load_after = os.getloadavg()
    rows = []
    medians = {"old": [], "new": [], "tags": [], "stages": {}}
    for view in views:
        row = [view.name]
        for side, (planner, _, _) in zip(("old", "new"), PLANNERS, strict=True):
            plan = plans[view.name, planner]
            median = statistics.median(times[view.name, planner])
            iters = sum(n for k, n in plan.iterations.items() if k >= 2)
            row += [plan.k if plan.found else 0, iters, median]
            medians[side].append(median)
        medians["tags"].append(view.name)
        medians["stages"][view.name] = (stages[view.name, "paper"],
                                        stages[view.name, "scenarios"])
        rows.append(row)
    columns = ["view"]
    for planner, _, _ in PLANNERS:
        columns += [f"K ({planner})", f"EM iters K>=2 ({planner})", f"ms ({planner})"]
    labels = ("paper", "scenarios")
    return (
        "## Speed per view class\n\n"
        f"{PLANNERS[0][1]} and {PLANNERS[1][1]}, alternately, in {repeats} rounds over all "
        f"views; medians [ms]; single-threaded; the {kernels.active_kernels()} path. Load "
        "average (1, 5, 15 min) when the timing started: "
        f"{', '.join(f'{x:.2f}' for x in load_before)}; when it ended: "
        f"{', '.join(f'{x:.2f}' for x in load_after)}.\n\n"
        + class_summary(medians, labels) + "\n"
        "Where the time goes (medians over the timed plans of each class; prepare = the "
        "scene, fit = the mixtures, score = rectangles and their judging, rest = the pose, "
        "the opening and the plan):\n\n" + stage_table(medians, labels) + "\n"
        "Per view:\n\n" + markdown_table(columns, rows) + "\n"
    )


def numpy_vs_numba(views, repeats: int) -> tuple[str, dict[str, dict]]:
    """Today's planner on its numpy path and on its numba path
    (``fgm_drake.kernels``), alternating plan by plan in ``repeats``
    rounds over all views, the paper's planner (fuzzy EM) and the
    scenarios'. Returns the per-view table and, per planner, the medians
    in the form :func:`class_summary` and :func:`stage_table` take (old =
    numpy, new = numba)."""
    planners = {planner: changes for planner, _, changes in PLANNERS}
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
    for planner, title, _ in PLANNERS:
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


def sklearn_comparison(point_sets, repeats: int, tol: float, reg_covar: float) -> str:
    """EM from the same k-means++ start: scikit-learn and ours."""
    rows = []
    for k in (2, 3, 4):
        ms = {"sklearn": [], "ours": []}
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
        rows.append([k, statistics.median(iters["sklearn"]), statistics.median(iters["ours"]),
                     statistics.median(ms["sklearn"]), statistics.median(ms["ours"]),
                     statistics.median(ms["sklearn"]) / statistics.median(ms["ours"]),
                     float(np.max(np.abs(gaps)))])
    columns = ["K", "iters sklearn", "iters ours", "sklearn fit ms", "our EM ms",
               "sklearn / ours", "max |log-lik difference| (nats/pt)"]
    return markdown_table(columns, rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                     epilog="Writes benchmarks/results/planner.md.")
    parser.add_argument("--repeats", type=int, default=15, help="timed plans per view")
    parser.add_argument("--poses", type=int, default=3, help="random poses per synthetic shape")
    parser.add_argument("--quality-tol", type=float, default=0.005,
                        help="equal fit quality: within this of EM's best [nats/point]")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--plans-only", action="store_true",
                        help="time the plans only (sections 1 and 2), not the fits of "
                             "sections 3-5, which take long on a loaded machine")
    args = parser.parse_args()
    views = _views(args.poses, args.seed)
    config = PlannerConfig()
    text = header("Planner speed per view class, numpy against numba, fuzzy EM against EM") + (
        "- views: simulated Kinect views of the Table 1 objects (scenario table1, stored in "
        "tests/data/sim_views.npz), the bundled example, an 11 cm ring top-down at 0.8 m, "
        f"and {args.poses} random poses of each synthetic shape (tilt 0-20 deg, Kinect "
        f"noise): {len(views)} views. 'same plan': same K, chosen rectangle within 1e-6 px "
        "and S(R) within 1e-9.\n\n"
        + speed_section(views, args.repeats) + kernels_section(views, args.repeats)
    )
    if args.plans_only:
        text += "Sections 3-5 (the fits) were not run (--plans-only).\n"
    else:
        point_sets = [
            ObjectScene.from_mask(v.mask, v.depth, v.intrinsics, v.gripper, v.config).points_px
            for v in views
        ]
        repeats = max(args.repeats // 3, 3)
        text += (
            f"## Fuzzy EM (m = {FUZZINESS}) against EM, fixed K, same start, "
            f"{len(point_sets)} point sets\n\n"
            "Equal fit quality: the mean log-likelihood per point within the stated tolerance "
            "of EM's converged optimum (EM run to tol 1e-9). Fuzzy EM converges to its own "
            "fixed point, which may stay below that; the count says how often it gets "
            "there within 200 iterations.\n\n"
            + fuzzy_vs_em(point_sets, repeats, args.quality_tol, config.tol)
            + "\n## scikit-learn GaussianMixture against our EM, same points and start, "
            f"tol {config.tol:g}\n\n"
            + sklearn_comparison(point_sets, repeats, config.tol, config.reg_covar)
            + "\n" + fuzziness_sweep(point_sets) + "\n"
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
