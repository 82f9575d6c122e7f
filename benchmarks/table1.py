"""Paper Table 1 in simulation: planning time, iterations and the adaptive K.

Each Table 1 object (screwdriver, glue, mouse, hammer, pliers, scissors, tape)
is rendered by the simulated Kinect at several random trial poses; on each
view the planner runs 10 times with normal EM and 10 times with fuzzy EM
(mask in, grasp out, single-threaded), beside the single-Gaussian planner
(K = 1) and the exhaustive sliding-window search (once per view), in one run.
A sweep of the fuzziness m on the same views follows. Usage::

    python benchmarks/table1.py [--poses 5] [--repeats 10]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import RESULTS, header, markdown_table, save, single_threaded  # noqa: E402

single_threaded()

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from fgm_drake import GripperSpec, plan_grasp  # noqa: E402
from fgm_drake.systems.perception import intrinsics_from_camera_info  # noqa: E402
from fgm_drake.systems.scenario import load_scenario  # noqa: E402
from fgm_drake.systems.station import MakeGraspStation  # noqa: E402
from fgm_drake.systems.trial_records import TrialSpec  # noqa: E402
from fgm_drake.systems.trials import setup_trial  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
# Table 1 of the paper: running time [s] with normal EM and fuzzy EM, and K.
PAPER = {"screwdriver": (0.0027, None, 1), "glue": (0.0028, None, 1),
         "mouse": (0.0033, None, 1), "hammer": (0.0132, 0.0114, 2),
         "pliers": (0.0208, 0.0171, 2), "scissors": (0.0341, 0.0307, 3),
         "tape": (0.0560, 0.0496, 3)}
SWEEP_M = (1.1, 1.2, 1.5, 2.0, 3.0)
# The real Baxter gripper's stroke is 41.7 mm per slot setting; with a
# 5 cm opening the adaptive K meets the paper's objects as the paper did.
NARROW_GRIPPER = GripperSpec(max_opening_m=0.05)


def _k_text(ks: list[int]) -> str:
    """K over the views: "2" when all agree, else e.g. "1x3/2x2"."""
    counts = Counter(ks)
    if len(counts) == 1:
        return str(ks[0])
    return "/".join(f"{k}x{n}" for k, n in sorted(counts.items()))


def _time(fn, repeats):
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        times.append((time.perf_counter() - start) * 1e3)
    return statistics.median(times), result


def _iters(plan):
    return sum(n for k, n in plan.iterations.items() if k >= 2)


WRITES = ("Writes benchmarks/results/table1.md and table1_planning_time.png.")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog=WRITES)
    parser.add_argument("--poses", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    scenario = load_scenario(ROOT / "scenarios" / "paper.yaml", "table1")
    fuzzy = scenario.planner
    configs = {
        "fuzzy": fuzzy,
        "em": fuzzy.replace(mixture="em"),
        "single": fuzzy.replace(k_min=1, k_max=1),
        "exhaustive": fuzzy.replace(search="exhaustive"),
    }
    rows, views = [], []
    bar = tqdm(total=len(scenario.objects) * args.poses, desc="views", unit="view")
    for index, name in enumerate(scenario.objects):
        station = MakeGraspStation(scenario, name)
        k = intrinsics_from_camera_info(station.camera_info)
        stats: dict[str, list] = {key: [] for key in (
            "k", "k_em", "ms_fuzzy", "ms_em", "it_fuzzy", "it_em", "q_fuzzy", "q_em",
            "single_found", "q_single", "ms_exhaustive", "q_exhaustive", "k_narrow")}
        for trial in range(args.poses):
            planned = setup_trial(station, TrialSpec(name, index, trial), simulate=False)
            mask = station.port("segmenter.mask").Eval(planned.context)
            depth = planned.view.depth
            views.append((mask, depth, k))

            def run(config, m=mask, d=depth, camera=k):
                return plan_grasp(m, d, camera, scenario.gripper, config)

            ms_f, plan_f = _time(lambda: run(configs["fuzzy"]), args.repeats)
            ms_e, plan_e = _time(lambda: run(configs["em"]), args.repeats)
            plan_s = run(configs["single"])
            narrow = plan_grasp(mask, depth, k, NARROW_GRIPPER, configs["fuzzy"])
            stats["k_narrow"].append(narrow.k if narrow.found else 0)
            ms_x, plan_x = _time(lambda: run(configs["exhaustive"]), 1)
            stats["k"].append(plan_f.k if plan_f.found else 0)
            stats["k_em"].append(plan_e.k if plan_e.found else 0)
            stats["ms_fuzzy"].append(ms_f)
            stats["ms_em"].append(ms_e)
            stats["it_fuzzy"].append(_iters(plan_f))
            stats["it_em"].append(_iters(plan_e))
            for key, plan in (("q_fuzzy", plan_f), ("q_em", plan_e), ("q_single", plan_s),
                              ("q_exhaustive", plan_x)):
                if plan.found:
                    stats[key].append(plan.grasp.candidate.quality)
            stats["single_found"].append(plan_s.found)
            stats["ms_exhaustive"].append(ms_x)
            bar.update()
        paper_em, paper_fuzzy, paper_k = PAPER[name]

        def med(key, values=stats):
            return statistics.median(values[key]) if values[key] else "-"

        rows.append([
            name, _k_text(stats["k"]), paper_k, _k_text(stats["k_narrow"]),
            med("ms_fuzzy"), med("ms_em"),
            statistics.median(stats["ms_em"]) / statistics.median(stats["ms_fuzzy"]),
            med("it_fuzzy"), med("it_em"),
            (paper_fuzzy or paper_em) * 1e3, paper_em * 1e3,
            med("q_fuzzy"), med("q_em"),
            f"{sum(stats['single_found'])}/{args.poses}", med("q_single"),
            med("ms_exhaustive"), med("q_exhaustive"),
        ])
    bar.close()
    columns = ["object", "K (ours)", "K (paper)", "K (5 cm gripper)", "fuzzy ms", "EM ms",
               "EM/fuzzy",
               "iters fuzzy (K>=2)", "iters EM (K>=2)", "paper fuzzy ms", "paper EM ms",
               "S(R) fuzzy", "S(R) EM", "K=1 found", "S(R) K=1", "exhaustive ms",
               "S(R) exhaustive"]
    sweep = _sweep(views, scenario)
    text = header("Table 1 in simulation: planning time and the adaptive K") + (
        f"- {args.poses} random trial poses per object rendered by the simulated Kinect "
        f"(scenario table1); fuzzy and EM: median of {args.repeats} plans per view, then "
        "median over views; single-threaded; K=0 means no grasp found. Paper times are "
        "MATLAB on an i5-6400 (Table 1 gives one time for K = 1 objects).\n\n"
    ) + markdown_table(columns, rows) + "\n" + sweep
    print(text)
    print(f"saved {save('table1.md', text)}")
    _plot(rows)


def _sweep(views, scenario) -> str:
    rows = []
    for m in SWEEP_M:
        config = scenario.planner.replace(fuzziness=m)
        ms, its, ks, found = [], [], [], 0
        for mask, depth, k in views:
            start = time.perf_counter()
            plan = plan_grasp(mask, depth, k, scenario.gripper, config)
            ms.append((time.perf_counter() - start) * 1e3)
            its.append(_iters(plan))
            ks.append(plan.k)
            found += plan.found
        rows.append([m, statistics.median(ms), float(np.mean(its)), float(np.mean(ks)),
                     f"{found}/{len(views)}"])
    return ("## Fuzziness sweep on the same views\n\n"
            + markdown_table(["m", "median plan ms", "mean iters (K>=2)", "mean K", "found"],
                             rows))


def _plot(rows) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [r[0] for r in rows]
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.bar(x - 0.3, [r[4] for r in rows], 0.2, label="fuzzy EM (ours)")
    ax.bar(x - 0.1, [r[5] for r in rows], 0.2, label="EM (ours)")
    ax.bar(x + 0.1, [r[9] for r in rows], 0.2, label="fuzzy EM (paper, MATLAB)")
    ax.bar(x + 0.3, [r[10] for r in rows], 0.2, label="EM (paper, MATLAB)")
    ax.set_xticks(x, names, rotation=20)
    ax.set_ylabel("planning time [ms]")
    ax.set_yscale("log")
    ax.legend()
    ax.set_title("Planning time per object (median)")
    fig.tight_layout()
    RESULTS.mkdir(parents=True, exist_ok=True)
    fig.savefig(RESULTS / "table1_planning_time.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
