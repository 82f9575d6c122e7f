#!/usr/bin/env python3
"""Generates every SDFormat model of the fgm_drake_models package.

    python models/generate_models.py          # (re)write the files
    python models/generate_models.py --check  # exit 1 if a file differs

Writes:
    models/baxter_like/baxter_like.sdf   Baxter-like robot (left arm + gripper)
    models/table/table.sdf               the table
    models/bin/bin.sdf                   the bin cleared objects go into
    models/floor/floor.sdf               the floor under the table
    models/objects/<name>.sdf            the 13 objects of the paper
    models/objects/objects.yaml          object list (mass, size, colour, ...)
    models/README.md                     summary of the models

The recipes live in ``models/generation/`` by what they make:
``pieces`` (shapes, inertia, SDFormat, point contact), ``robot``,
``fixtures`` (table, bin, floor), ``objects`` (the 13 recipes) and
``readme``. Only numpy and the standard library are used, so the output is reproducible
byte for byte. Every model here is written from published figures (see
/work/shared/notes/robot-and-camera-facts.md) and everyday object sizes; no
third-party model file was copied.

Conventions
-----------
* Shapes: box (sx, sy, sz); cylinder (r, L) and capsule (r, L) along the
  local z axis; ellipsoid (a, b, c); sphere (r). Poses are (xyz, rpy) with
  rpy the SDFormat/Drake fixed-axis roll-pitch-yaw: R = Rz(y) Ry(p) Rx(r).
* A body's inertia is the sum over its pieces of solid-primitive inertias
  (uniform density within each piece; overlaps are counted twice, which is
  a fair approximation for these coarse models), scaled to the stated mass.
"""

import os
import sys

# The facts shared with the simulation (dimensions.py) and the recipes
# (generation/) lie beside this script, which runs outside the package too:
# `python models/generate_models.py`. No bytecode is left in models/.
_WRITE_BYTECODE, sys.dont_write_bytecode = sys.dont_write_bytecode, True
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from generation.fixtures import bin_sdf, floor_sdf, table_sdf  # noqa: E402
from generation.objects import build_objects  # noqa: E402
from generation.readme import readme_md  # noqa: E402
from generation.robot import robot_sdf  # noqa: E402

sys.dont_write_bytecode = _WRITE_BYTECODE

HERE = os.path.dirname(os.path.abspath(__file__))


def build_all():
    files = {
        "baxter_like/baxter_like.sdf": robot_sdf(),
        "table/table.sdf": table_sdf(),
        "bin/bin.sdf": bin_sdf(),
        "floor/floor.sdf": floor_sdf(),
    }
    objects, rows = build_objects()
    files.update(objects)
    files["README.md"] = readme_md(rows)
    return files


def main(argv):
    check = "--check" in argv
    files = build_all()
    bad = []
    for rel, text in sorted(files.items()):
        path = os.path.join(HERE, rel)
        if check:
            try:
                with open(path, encoding="utf-8") as f:
                    same = f.read() == text
            except FileNotFoundError:
                same = False
            if not same:
                bad.append(rel)
        else:
            os.makedirs(os.path.dirname(path), exist_ok=True)
            with open(path, "w", encoding="utf-8") as f:
                f.write(text)
    if check:
        if bad:
            print("out of date: " + ", ".join(bad))
            return 1
        print(f"{len(files)} files up to date")
        return 0
    print(f"wrote {len(files)} files")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
