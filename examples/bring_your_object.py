"""Run grasp trials on an object of your own, from Python.

Shows how an object file of your own goes into a scenario: without an
argument it makes one, a hexagonal bar (12 cm long, 4 cm across) written
with trimesh as an OBJ mesh and a URDF holding one free body, as objects
from other simulators come; with a path it takes your SDF or URDF file.
It then loads the embedded ``default`` scenario, swaps its objects for
this one, runs a trial or two (placed at random on the table, seen by the
head camera, planned, grasped, lifted and held) and prints the outcomes.

Run it (about 10 s a trial after Drake has loaded)::

    python examples/bring_your_object.py --output /tmp/my_object
    python examples/bring_your_object.py path/to/model.urdf --trials 2 --output /tmp/mine
"""

import argparse
from pathlib import Path

import numpy as np
import trimesh

from fgm_drake.scenarios import default_scenario_file
from fgm_drake.systems import load_scenario, run_batch, with_changes

URDF = """<?xml version="1.0"?>
<robot name="hex_bar">
  <link name="hex_bar">
    <inertial>
      <origin xyz="{com}"/>
      <mass value="{mass}"/>
      <inertia ixx="{I[0][0]}" ixy="{I[0][1]}" ixz="{I[0][2]}"
               iyy="{I[1][1]}" iyz="{I[1][2]}" izz="{I[2][2]}"/>
    </inertial>
    <visual>
      <geometry><mesh filename="hex_bar.obj"/></geometry>
      <material name="blue"><color rgba="0.15 0.3 0.75 1"/></material>
    </visual>
    <collision>
      <geometry><mesh filename="hex_bar.obj"/></geometry>
    </collision>
  </link>
</robot>
"""


def make_object(folder: Path, mass_kg: float = 0.06) -> Path:
    """Writes hex_bar.obj and hex_bar.urdf into ``folder``; returns the URDF."""
    # A hexagonal prism along x, lying on one of its flat faces (model +z up).
    bar = trimesh.creation.cylinder(radius=0.02, height=0.12, sections=6)
    bar.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    bar.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 6, [1, 0, 0]))
    bar.density = mass_kg / bar.volume  # so that bar.mass is mass_kg
    folder.mkdir(parents=True, exist_ok=True)
    bar.export(folder / "hex_bar.obj", include_normals=True)
    urdf = folder / "hex_bar.urdf"
    # The centre of mass and the inertia about it [kg m^2], from the mesh.
    com = " ".join(f"{v:.6g}" for v in np.round(bar.center_mass, 9) + 0.0)
    inertia = [[f"{v:.6g}" for v in row] for row in np.round(bar.moment_inertia, 12) + 0.0]
    urdf.write_text(URDF.format(com=com, mass=mass_kg, I=inertia))
    return urdf


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", nargs="?", type=Path,
                        help="an SDF or URDF file of one free body (default: make a hex bar)")
    parser.add_argument("--trials", type=int, default=1, help="trials to run (default 1)")
    parser.add_argument("--output", type=Path, default=Path("my_object_trials"),
                        help="folder for the trials' records, summary and pictures")
    args = parser.parse_args()

    model = args.model or make_object(args.output / "model")
    print(f"object: {model}")

    # The embedded scenario file's `default` scenario (scenarios/paper.yaml),
    # with our object as its only one; everything else (camera, table,
    # placement, planner, robot) as the paper's setup.
    scenario = load_scenario(default_scenario_file(), "default")
    scenario = with_changes(scenario, objects=[str(model)], trials_per_object=args.trials)

    # run_batch checks the scenario and builds the object first (a bad file
    # raises ScenarioError before any trial), runs the trials, and writes
    # trials.jsonl, summary.md/.csv, plots and one overlay picture per trial.
    # Running it again on the same folder skips the trials already there.
    result = run_batch(scenario, args.output / "trials", progress=False)

    for record in result.records:
        print(f"{record['id']}: {record['outcome']}")
    print()
    print(result.summary_md.read_text())
    print(f"records: {result.results}")
    print(f"report page: {result.report}")


# run_batch with workers > 1 starts processes that import this script:
# keep the work under this guard.
if __name__ == "__main__":
    main()
