"""Third-party objects: grasp success on models made by others, as a user brings them.

The development set is pybullet 3.2.7's procedural "random" objects
(``pybullet_data/random_urdfs``, blobs of cubes, zlib licence). The wheel is
fetched with ``pip download --no-deps`` into a cache (pybullet is never
installed); the objects whose id does not end in 0 form the pool (the
others are held back for acceptance), ``--count`` of them are drawn with a
seed, copied with the mesh scale set to 0.010 (shipped: 0.015, most too big
for a 10 cm gripper) and nothing else changed. One trial per object on the
``table2`` setup, for each variant:

- ``file``: everything as the files say: contact properties from Drake's
  own defaults (none declared: point contact), the file's inertia, the
  model's origin put on the table top; only the meshes are prepared
  (normals, without which nothing renders; one collision geometry per
  convex piece);
- ``contact``: plus the scenario's default contact properties (compliant
  hydroelastic);
- ``inertia``: plus inertia recomputed where the file's cannot be right;
- ``all``: plus placement by geometry (the scenario defaults);
- ``all_but_contact``: every fix but the contact defaults (point contact);
- ``all_rigid``: every fix, with rigid instead of compliant hydroelastic
  contact defaults (as our own objects are rigid).

``--planners`` runs other planners on the same trials (the peers: ``antipodal``,
``contact_graspnet``, which needs ``make peers``).

Usage::

    python benchmarks/third_party.py [--count 90] [--workers 2] [--variants file all]
        [--planners fgm antipodal contact_graspnet single_gaussian exhaustive]
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import zipfile
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import header, markdown_table, save  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PYBULLET = "pybullet==3.2.7"
DEV_SCALE = 0.010
# What the URDFs ship with, and what the development set uses instead.
_SHIPPED_SCALE = re.compile(r'scale="0\.015 0\.015 0\.015"')


def default_cache() -> Path:
    return Path.home() / ".cache" / "fgm_drake" / "third_party"


def fetch_random_objects(cache: Path) -> Path:
    """``pybullet_data/random_urdfs`` of the pybullet wheel, unpacked under
    ``cache`` (downloaded once, with ``pip download --no-deps``)."""
    target = cache / "pybullet_data" / "random_urdfs"
    if (target / "999" / "999.urdf").is_file():
        return target
    wheels = cache / "wheels"
    wheels.mkdir(parents=True, exist_ok=True)
    if not list(wheels.glob("pybullet-3.2.7-*.whl")):
        # Only the data files are used, so any wheel will do: the newest
        # Python with a wheel of 3.2.7 is 3.11 (none for this interpreter).
        subprocess.run([sys.executable, "-m", "pip", "download", "--quiet", "--no-deps",
                        "--only-binary=:all:", "--python-version", "3.11",
                        "--platform", "manylinux_2_17_x86_64", "-d", str(wheels), PYBULLET],
                       check=True)
    (wheel,) = wheels.glob("pybullet-3.2.7-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        members = [m for m in archive.namelist()
                   if m.startswith("pybullet_data/random_urdfs/")]
        archive.extractall(cache, members)
    return target


def development_set(random_urdfs: Path, cache: Path, count: int, seed: int) -> list[Path]:
    """``count`` objects drawn (seeded) from the ids not ending in 0, copied
    with the mesh scale set to ``DEV_SCALE``; returns their URDF paths."""
    pool = sorted(d.name for d in random_urdfs.iterdir()
                  if d.is_dir() and not d.name.endswith("0"))
    chosen = sorted(np.random.default_rng(seed).choice(pool, size=count, replace=False))
    target_root = cache / f"development_scale{DEV_SCALE:.3f}"
    urdfs = []
    for name in chosen:
        target = target_root / name
        if not target.is_dir():
            shutil.copytree(random_urdfs / name, target)
            urdf = target / f"{name}.urdf"
            text, replaced = _SHIPPED_SCALE.subn(
                f'scale="{DEV_SCALE} {DEV_SCALE} {DEV_SCALE}"', urdf.read_text())
            if replaced != 2:
                raise RuntimeError(f"{urdf}: expected 2 mesh scales of 0.015, found {replaced}")
            urdf.write_text(text)
        urdfs.append(target / f"{name}.urdf")
    return urdfs


# The fixes each variant switches on (see the module docstring).
VARIANTS = {
    "file": (),
    "contact": ("contact",),
    "inertia": ("contact", "inertia"),
    "all": ("contact", "inertia", "placement"),
    "all_but_contact": ("inertia", "placement"),
    "all_rigid": ("rigid contact", "inertia", "placement"),
}


def variant_scenario(base, variant: str):
    """The scenario of one variant: the scenario defaults, with the fixes
    the variant leaves out switched back to what the files say."""
    from fgm_drake.systems.scenario import with_changes

    fixes = VARIANTS[variant]
    scenario = with_changes(base)
    if "placement" not in fixes:
        scenario.placement.support = "origin"
    if "inertia" not in fixes:
        scenario.object_inertia = "file"
    properties = scenario.scene_graph_config.default_proximity_properties
    if "rigid contact" in fixes:
        properties.compliance_type = "rigid"
    elif "contact" not in fixes:
        properties.compliance_type = "undefined"
    scenario.validate()
    return scenario


WRITES = ("Writes benchmarks/results/third_party.md (or --results); the batches' records "
          "stay under --output.")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog=WRITES)
    parser.add_argument("--count", type=int, default=90, help="objects in the set")
    parser.add_argument("--seed", type=int, default=0, help="seed of the draw")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS))
    parser.add_argument("--cache", type=Path, default=default_cache())
    parser.add_argument("--output", type=Path, default=ROOT / "trials_output" / "third_party")
    parser.add_argument("--results", default="third_party.md",
                        help="file name of the saved table under benchmarks/results/")
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "paper.yaml")
    parser.add_argument("--name", default="table2", help="the scenario whose setup is used")
    parser.add_argument("--planners", nargs="+", default=["fgm"],
                        help="the planners run on the same trials (default: fgm)")
    args = parser.parse_args()

    from fgm_drake.systems.batch import run_batch
    from fgm_drake.systems.scenario import load_scenario, with_changes
    from fgm_drake.systems.trial_records import OUTCOMES

    urdfs = development_set(fetch_random_objects(args.cache), args.cache, args.count,
                            args.seed)
    base = with_changes(load_scenario(args.scenario, args.name),
                        objects=[str(u) for u in urdfs], trials_per_object=1)
    rows = []
    for variant in args.variants:
        scenario = variant_scenario(base, variant)
        result = run_batch(scenario, args.output / variant, workers=args.workers,
                           planners=tuple(args.planners), overlays=True)
        for planner in args.planners:
            counts = Counter(r["outcome"] for r in result.records if r["planner"] == planner)
            total = sum(counts.values())
            rows.append([variant, planner, f"{100.0 * counts['success'] / total:.1f}", total,
                         *(counts.get(o, 0) for o in OUTCOMES)])
        print(markdown_table(["variant", "planner", "success %", "trials", *OUTCOMES],
                             rows[-len(args.planners):]))
    text = header("Third-party objects (pybullet random_urdfs, development set)") + (
        f"- {args.count} objects drawn with seed {args.seed} from the ids not ending in 0, "
        f"mesh scale {DEV_SCALE}, one trial each on the `{args.name}` setup "
        f"(planner finger_check: {base.planner.finger_check}, selection: "
        f"{base.planner.selection}, round_turns: {base.planner.round_turns}, width_rule: "
        f"{base.planner.width_rule}, palm_check: {str(base.planner.palm_check).lower()}, "
        f"top_layer_depth_m: {base.planner.top_layer_depth_m:g}, min_grip_height_m: "
        f"{base.planner.min_grip_height_m:g}), "
        f"{args.workers} workers; "
        f"records under {args.output}.\n\n"
    ) + markdown_table(["variant", "planner", "success %", "trials", *OUTCOMES], rows)
    print(text)
    print(f"saved {save(args.results, text)}")


if __name__ == "__main__":
    main()
