"""Robustness to pose error: grasp success against injected calibration error.

Sweeps the camera-to-robot calibration error (translation 0, 2, 5, 10 mm and
rotation 0, 1, 2 degrees, standard deviations per axis) and runs the Table 2
objects' trials for: the paper's planner (S(R) over N = 100 sampled contact
pairs), the same planner scoring only the nominal contact pair (N = 1), the
single-Gaussian planner (K = 1), and the paper's planner with the table-plane
correction of the believed camera pose or with self-calibration from the
robot's own arm (both ours). The trials of every cell are the same draws
(poses, noise, errors) for every planner. Results are batches under
benchmarks/results/robustness/ (resumable: a folder's records are reused,
so delete it after changing the planner), a table and a plot. Usage::

    python benchmarks/robustness.py [--trials 2] [--workers 2] [--variants "N=100" ...] \
        [--results robustness.md]
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import RESULTS, header, markdown_table, save  # noqa: E402

from fgm_drake.systems.batch import run_batch  # noqa: E402
from fgm_drake.systems.scenario import CalibrationError, load_scenario, with_changes  # noqa: E402
from fgm_drake.systems.trial_records import TrialSpec  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TRANSLATIONS_MM = (0, 2, 5, 10)
ROTATIONS_DEG = (0, 1, 2)
# Each variant with the correction of the believed camera pose it uses.
CORRECTIONS = {"N=100": "none", "N=1": "none", "K=1": "none",
               "N=100 + table plane": "table_plane",
               "N=100 + self-calibration": "self_calibration"}
VARIANTS = tuple(CORRECTIONS)


def variant_scenario(base, variant, translation_mm, rotation_deg):
    error = CalibrationError(translation_sigma_m=translation_mm / 1000.0,
                             rotation_sigma_deg=float(rotation_deg),
                             correction=CORRECTIONS[variant])
    planner = base.planner
    if variant == "N=1":
        planner = planner.replace(n_pairs=1)
    elif variant == "K=1":
        planner = planner.replace(k_min=1, k_max=1)
    return with_changes(base, calibration_error=error, planner=planner)


WRITES = ("Writes benchmarks/results/robustness.md (or --results), its plot robustness.png "
          "and the batches under benchmarks/results/robustness/.")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog=WRITES)
    parser.add_argument("--trials", type=int, default=2, help="trials per object per cell")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--variants", nargs="+", choices=VARIANTS, default=list(VARIANTS))
    parser.add_argument("--results", default="robustness.md",
                        help="file name of the saved table under benchmarks/results/ (the "
                             "plot takes its stem)")
    args = parser.parse_args()
    variants = tuple(args.variants)
    base = load_scenario(ROOT / "scenarios" / "paper.yaml", "table2")
    base = with_changes(base, trials_per_object=args.trials)
    rows, results = [], {}
    cells = list(itertools.product(TRANSLATIONS_MM, ROTATIONS_DEG))
    for number, ((t_mm, r_deg), variant) in enumerate(itertools.product(cells, variants)):
        scenario = variant_scenario(base, variant, t_mm, r_deg)
        folder = RESULTS / "robustness" / f"t{t_mm}mm_r{r_deg}deg" / variant.replace(
            " ", "").replace("=", "").replace("+", "_").replace("-", "_")
        specs = [TrialSpec(name, index, trial)
                 for index, name in enumerate(scenario.objects) for trial in range(args.trials)]
        print(f"[{number + 1}/{len(cells) * len(variants)}] {t_mm} mm, {r_deg} deg, {variant}",
              flush=True)
        batch = run_batch(scenario, folder, workers=args.workers, specs=specs, progress=False,
                          overlays=False)
        wins = sum(r["outcome"] == "success" for r in batch.records)
        results[(t_mm, r_deg, variant)] = 100.0 * wins / len(batch.records)
    for t_mm, r_deg in cells:
        rows.append([t_mm, r_deg, *(results[(t_mm, r_deg, v)] for v in variants)])
    text = header("Grasp success against calibration error") + (
        f"- Table 2 objects, {args.trials} trials each per cell (the same draws for every "
        "planner); error standard deviations per axis; success % (the paper's rule).\n\n"
    ) + markdown_table(["translation mm", "rotation deg", *variants], rows)
    print(text)
    print(f"saved {save(args.results, text)}")
    _plot(results, variants, RESULTS / f"{Path(args.results).stem}.png")


def _plot(results, variants, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(ROTATIONS_DEG), figsize=(12, 4), sharey=True)
    for ax, r_deg in zip(axes, ROTATIONS_DEG, strict=True):
        for variant in variants:
            ax.plot(TRANSLATIONS_MM, [results[(t, r_deg, variant)] for t in TRANSLATIONS_MM],
                    "o-", label=variant)
        ax.set_title(f"rotation error {r_deg} deg")
        ax.set_xlabel("translation error [mm]")
        ax.set_ylim(0, 102)
    axes[0].set_ylabel("grasp success %")
    axes[-1].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
