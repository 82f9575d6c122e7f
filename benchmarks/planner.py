"""Planner speed: mask in, grasp out, on synthetic shapes like the paper's objects.

For each shape at several random poses it prints the K chosen, the median
planning time with fuzzy EM and with normal EM (same seeded initialisation),
the EM iterations of each summed over K >= 2, and the median time of
scikit-learn's GaussianMixture fitted to the same points with the same K,
all measured in one run, single-threaded. Usage::

    python benchmarks/planner.py [--poses 5] [--repeats 15]
"""

from __future__ import annotations

import argparse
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

from fgm_drake import FuzzyGaussianMixture, GripperSpec, PlannerConfig, plan_grasp, segment  # noqa: E402,E501
from fgm_drake.planner import _Scene  # noqa: E402
from fgm_drake.synthetic import render  # noqa: E402

# Shapes like the paper's Table 1 objects.
SHAPES = {
    "stick": "screwdriver",
    "glue": "glue",
    "mouse": "mouse",
    "hammer": "hammer",
    "pliers": "pliers",
    "scissors": "scissors",
    "ring": "tape",
}


def _median_ms(fn, repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=5, help="random poses per shape")
    parser.add_argument("--repeats", type=int, default=15, help="timed runs per pose")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    rng = np.random.default_rng(args.seed)
    fuzzy = PlannerConfig(mixture="fuzzy")
    em = PlannerConfig(mixture="em")
    rows = []
    all_fuzzy_ms = []
    sweep_points = []
    for shape, paper_name in SHAPES.items():
        ks, ks_em, t_fuzzy, t_em, it_fuzzy, it_em, t_sklearn = [], [], [], [], [], [], []
        for pose in range(args.poses):
            scene = render(
                shape, x_m=rng.uniform(-0.05, 0.05), y_m=rng.uniform(-0.05, 0.05),
                yaw_rad=rng.uniform(-np.pi, np.pi), tilt_rad=np.radians(rng.uniform(0, 20)),
                depth_noise=True, seed=args.seed * 1000 + pose,
            )
            mask = segment(scene.color, scene.depth, scene.background_color,
                           scene.background_depth)
            plan_f = plan_grasp(mask, scene.depth, scene.intrinsics, config=fuzzy)
            plan_e = plan_grasp(mask, scene.depth, scene.intrinsics, config=em)
            ks.append(plan_f.k)
            ks_em.append(plan_e.k)
            it_fuzzy.append(sum(n for k, n in plan_f.iterations.items() if k >= 2))
            it_em.append(sum(n for k, n in plan_e.iterations.items() if k >= 2))
            t_fuzzy.append(_median_ms(
                lambda m=mask, s=scene: plan_grasp(m, s.depth, s.intrinsics, config=fuzzy),
                args.repeats))
            t_em.append(_median_ms(
                lambda m=mask, s=scene: plan_grasp(m, s.depth, s.intrinsics, config=em),
                args.repeats))
            points = _Scene(mask, scene.depth, scene.intrinsics, GripperSpec(),
                            fuzzy, np.random.default_rng(fuzzy.seed)).points_px
            sweep_points.append(points)
            gm = GaussianMixture(plan_f.k, tol=fuzzy.tol, reg_covar=fuzzy.reg_covar,
                                 max_iter=fuzzy.max_iter, random_state=0)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                t_sklearn.append(_median_ms(lambda g=gm, p=points: g.fit(p), args.repeats))
        all_fuzzy_ms.extend(t_fuzzy)
        rows.append([
            f"{shape} ({paper_name})",
            "/".join(str(k) for k in sorted(set(ks))),
            statistics.median(t_fuzzy),
            statistics.median(t_em),
            statistics.median(t_em) / statistics.median(t_fuzzy),
            statistics.median(it_fuzzy),
            statistics.median(it_em),
            statistics.median(t_sklearn),
            "/".join(str(k) for k in sorted(set(ks_em))),
        ])
    columns = ["shape (paper object)", "K (fuzzy)", "plan ms fuzzy", "plan ms EM",
               "EM/fuzzy time", "iters fuzzy (K>=2)", "iters EM (K>=2)",
               "sklearn GMM fit ms", "K (EM)"]
    text = header("Planner speed on synthetic shapes") + (
        f"- {args.poses} random poses per shape (yaw, position, camera tilt 0-20 deg, Kinect "
        f"noise), median of {args.repeats} timed plans per pose, then median over poses; "
        "single-threaded.\n\n"
    ) + markdown_table(columns, rows) + (
        f"\nMedian planning time over all shapes and poses (fuzzy EM): "
        f"{statistics.median(all_fuzzy_ms):.2f} ms\n"
    )
    text += "\n" + fuzziness_sweep(sweep_points)
    print(text)
    print(f"saved {save('planner.md', text)}")


FUZZINESS = (1.1, 1.2, 1.5, 2.0, 3.0)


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
                for m in FUZZINESS:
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
