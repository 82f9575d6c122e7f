"""Development object sets of our own: boxes and concave shapes, as SDF files.

Two sets, generated from the fixed parameters below (nothing is drawn at
random, so no seed: the same bytes every run), each object an SDF file
around one mesh, the way a user brings a model:

- ``boxes``: cubes 3, 4.5, 6 and 8 cm, a brick lying flat, tall boxes
  standing (6 x 6 x 20, 6 x 7.5 x 20 and 16.5 x 5.5 x 18 cm) and cylinders
  standing (6.5 cm across, 12 and 25 cm tall); all convex.
- ``concave``: a mug with a handle, a tapered cup, a bowl, a box without a
  lid, a U-channel, a ring (torus), a 90 degree pipe elbow and a spatula (a
  3 mm blade with a thick handle); none convex, none split into convex
  pieces (the raw shapes a user would bring: each collision mesh is one
  surface, which Drake collides as its convex hull unless the project
  decomposes it).

Units: metres throughout, but for the meshes written as binary STL in
millimetres (the SDF scales them by 0.001), as CAD tools export them; the
rest are OBJ in metres (without normals: the project adds them). Every SDF
declares a mass [kg]; half of them declare no ``<inertia>`` (SDFormat then
means 1 kg m^2 about each axis, which the project replaces by the collision
geometry's at the declared mass), the others the mesh's own, uniformly
dense. Each model's frame has its origin at the middle of the base, +z up
(the side the object rests on in the scenario's ``resting_face: model``).

Usage::

    python benchmarks/object_sets.py [--out ~/.cache/fgm_drake/object_sets] [--sets boxes concave]

prints each set's kinds with their size, mass, mesh file and how far from
convex each is (volume over convex hull volume).
"""

from __future__ import annotations

import argparse
import struct
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

# Revolved and swept shapes: segments around a full turn (a multiple of 4,
# so the extents along x and y are the full diameter).
SECTIONS = 48


def default_out() -> Path:
    return Path.home() / ".cache" / "fgm_drake" / "object_sets"


@dataclass(frozen=True)
class Kind:
    """One object of a set. ``size_m`` is its outer extent along the model's
    x, y, z [m] (z up, as it stands on the table); ``mass_kg`` [kg]."""

    name: str
    what: str
    build: Callable[[], trimesh.Trimesh]  # the surface, in metres, base at z = 0
    size_m: tuple[float, float, float]
    mass_kg: float
    mesh: str                # "obj" (metres) or "stl_mm" (binary STL, millimetres)
    inertia: bool            # whether the SDF declares the inertia
    color: tuple[float, float, float]
    convex: bool = True


# --- Shapes --------------------------------------------------------------------


def _on_table(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The mesh moved so its base is at z = 0 and centred in x and y."""
    lo, hi = mesh.bounds
    mesh.apply_translation([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    return mesh


def box(x: float, y: float, z: float) -> trimesh.Trimesh:
    """A box of extents x, y, z [m]."""
    return _on_table(trimesh.creation.box(extents=(x, y, z)))


def cylinder(diameter: float, height: float) -> trimesh.Trimesh:
    """A cylinder standing on its end [m]."""
    return _on_table(trimesh.creation.cylinder(radius=diameter / 2, height=height,
                                               sections=SECTIONS))


def revolved(profile_rz: list[tuple[float, float]]) -> trimesh.Trimesh:
    """The solid swept by a closed (r, z) profile [m] turned about z; the
    profile runs counterclockwise from the axis at the bottom."""
    return _on_table(trimesh.creation.revolve(np.array(profile_rz, dtype=float),
                                              sections=SECTIONS))


def cup(top_d: float, bottom_d: float, height: float, wall: float,
        floor: float) -> trimesh.Trimesh:
    """A tapered cup: outer diameters at the top and bottom, height, wall
    and floor thickness [m]; open at the top."""
    rt, rb = top_d / 2, bottom_d / 2
    # The inner wall runs parallel to the outer one, ``wall`` in from it.
    slope = (rt - rb) / height
    inner_bottom = rb + slope * floor - wall
    return revolved([(0.0, 0.0), (rb, 0.0), (rt, height), (rt - wall, height),
                     (inner_bottom, floor), (0.0, floor)])


def sweep(path: np.ndarray, normals: np.ndarray, loops: list[np.ndarray]) -> trimesh.Trimesh:
    """A tube along ``path`` (n, 3) [m]: the cross-section ``loops[0]`` (m, 2:
    coordinates along the path's in-plane normal and along the plane's
    normal, counterclockwise) at every point, capped at both ends; with a
    second loop (the bore, same point count) a hollow tube whose ends are
    rings. ``normals`` (n, 3) are unit normals in the path's plane."""
    tangents = np.gradient(path, axis=0)
    binormals = np.cross(tangents, normals)
    binormals /= np.linalg.norm(binormals, axis=1, keepdims=True)
    n, m = len(path), len(loops[0])
    rings = [path[:, None, :] + loop[None, :, :1] * normals[:, None, :]
             + loop[None, :, 1:] * binormals[:, None, :] for loop in loops]
    vertices = np.concatenate([r.reshape(-1, 3) for r in rings])
    faces = []

    def index(ring: int, i: int, j: int) -> int:
        return ring * n * m + i * m + j % m

    for ring, outward in zip(range(len(loops)), (True, False)[:len(loops)], strict=True):
        for i in range(n - 1):
            for j in range(m):
                a, b = index(ring, i, j), index(ring, i, j + 1)
                c, d = index(ring, i + 1, j + 1), index(ring, i + 1, j)
                faces += [(a, b, c), (a, c, d)] if outward else [(a, c, b), (a, d, c)]
    if len(loops) == 1:
        ends = (len(vertices), len(vertices) + 1)  # the centres of both caps
        vertices = np.concatenate([vertices, path[[0, n - 1]]])
        for j in range(m):
            faces.append((ends[0], index(0, 0, j + 1), index(0, 0, j)))
            faces.append((ends[1], index(0, n - 1, j), index(0, n - 1, j + 1)))
    else:
        for j in range(m):
            o0, o1 = index(0, 0, j), index(0, 0, j + 1)
            i0, i1 = index(1, 0, j), index(1, 0, j + 1)
            faces += [(o0, i1, o1), (o0, i0, i1)]
            o0, o1 = index(0, n - 1, j), index(0, n - 1, j + 1)
            i0, i1 = index(1, n - 1, j), index(1, n - 1, j + 1)
            faces += [(o0, o1, i1), (o0, i1, i0)]
    mesh = trimesh.Trimesh(vertices, np.array(faces), process=False)
    if mesh.volume < 0:  # the path turned the other way: wind the faces outwards
        mesh.invert()
    return mesh


def _ellipse(a: float, b: float, count: int = 16) -> np.ndarray:
    angles = np.linspace(0.0, 2 * np.pi, count, endpoint=False)
    return np.stack([a * np.cos(angles), b * np.sin(angles)], axis=1)


def mug(outer_d: float, height: float, wall: float, floor: float) -> trimesh.Trimesh:
    """A straight mug [m] with a D-shaped handle on its +x side (8 mm thick
    across the arc, 12 mm wide, 5 cm tall), whose ends sink into the wall
    but not through it."""
    body = cup(outer_d, outer_d, height, wall, floor)
    r = outer_d / 2
    # The handle's centre line: an arc of 190 deg about a point 1 mm inside
    # the outer wall, so its ends sink about 3 mm into the wall (the whole
    # end inside it, 6 mm either side of the middle) and stop 1.5 mm short
    # of the bore.
    arc_r, centre_x, centre_z = 0.025, r - 0.001, height * 0.55
    angles = np.radians(np.linspace(-95.0, 95.0, 25))
    path = np.stack([centre_x + arc_r * np.cos(angles), np.zeros_like(angles),
                     centre_z + arc_r * np.sin(angles)], axis=1)
    normals = np.stack([np.cos(angles), np.zeros_like(angles), np.sin(angles)], axis=1)
    handle = sweep(path, normals, [_ellipse(0.004, 0.006)])
    return _on_table(trimesh.util.concatenate([body, handle]))


def open_box(x: float, y: float, z: float, wall: float) -> trimesh.Trimesh:
    """A box without a lid [m]: outer extents, walls and floor ``wall``
    thick; one closed surface (outside, rim, inside)."""
    hx, hy = x / 2, y / 2
    ix, iy = hx - wall, hy - wall
    outer = [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
    inner = [(-ix, -iy), (ix, -iy), (ix, iy), (-ix, iy)]
    vertices = ([(px, py, 0.0) for px, py in outer] + [(px, py, z) for px, py in outer]
                + [(px, py, wall) for px, py in inner] + [(px, py, z) for px, py in inner])
    faces = [(0, 2, 1), (0, 3, 2),        # outer floor, facing down
             (8, 9, 10), (8, 10, 11)]     # inner floor, facing up
    for k in range(4):
        a, b = k, (k + 1) % 4
        faces += [(a, b, 4 + b), (a, 4 + b, 4 + a)]                 # outer wall
        faces += [(8 + a, 12 + b, 8 + b), (8 + a, 12 + a, 12 + b)]  # inner wall
        faces += [(4 + a, 4 + b, 12 + b), (4 + a, 12 + b, 12 + a)]  # rim
    return _on_table(trimesh.Trimesh(np.array(vertices), np.array(faces), process=False))


def u_channel(width: float, height: float, length: float, wall: float) -> trimesh.Trimesh:
    """A U-channel [m], open side up, its length along x."""
    w, t = width, wall
    # The U's outline in (y, z), counterclockwise, and its triangles.
    outline = np.array([(0, 0), (w, 0), (w, height), (w - t, height), (w - t, t), (t, t),
                        (t, height), (0, height)], dtype=float)
    triangles = np.array([(0, 1, 4), (0, 4, 5), (1, 2, 3), (1, 3, 4), (5, 6, 7), (5, 7, 0)])
    prism = trimesh.creation.extrude_triangulation(outline, triangles, length)
    # Extruded along z: turn it so the length lies along x and the U opens up.
    prism.apply_transform(np.array([[0, 0, 1, 0], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0, 1.0]]))
    return _on_table(prism)


def ring(outer_d: float, tube_d: float) -> trimesh.Trimesh:
    """A torus lying flat [m]: outer diameter and tube diameter."""
    return _on_table(trimesh.creation.torus(major_radius=(outer_d - tube_d) / 2,
                                            minor_radius=tube_d / 2,
                                            major_sections=SECTIONS, minor_sections=16))


def pipe_elbow(outer_d: float, bore_d: float, bend_r: float, leg: float) -> trimesh.Trimesh:
    """A 90 degree pipe elbow lying flat [m]: pipe outer and bore diameter,
    bend radius of the centre line, straight leg at each end."""
    angles = np.radians(np.linspace(0.0, 90.0, 13))
    arc = np.stack([bend_r * np.cos(angles), bend_r * np.sin(angles), 0 * angles], axis=1)
    before = np.array([[bend_r, -leg, 0.0], [bend_r, -leg / 2, 0.0]])
    after = np.array([[-leg / 2, bend_r, 0.0], [-leg, bend_r, 0.0]])
    path = np.concatenate([before, arc, after])
    normals = np.concatenate([[[1.0, 0, 0]] * 2,
                              np.stack([np.cos(angles), np.sin(angles), 0 * angles], axis=1),
                              [[0, 1.0, 0]] * 2])
    loops = [_ellipse(outer_d / 2, outer_d / 2, 24), _ellipse(bore_d / 2, bore_d / 2, 24)]
    return _on_table(sweep(path, normals, loops))


def spatula(blade_w: float, blade_l: float, blade_t: float, neck_w: float, neck_l: float,
            handle_w: float, handle_t: float, handle_l: float) -> trimesh.Trimesh:
    """A spatula lying flat [m], its length along x: a thin blade and neck
    (one plate, ``blade_t`` thick) and a thicker handle, overlapping the
    neck by 5 mm."""
    bw, nw = blade_w / 2, neck_w / 2
    x1, x2 = blade_l, blade_l + neck_l
    outline = np.array([(0, -bw), (x1, -bw), (x1, -nw), (x2, -nw), (x2, nw), (x1, nw),
                        (x1, bw), (0, bw)], dtype=float)
    # The blade's triangles use the neck's corners on its edge (2, 5), so
    # the plate's surface is closed (no vertex in the middle of an edge).
    triangles = np.array([(0, 1, 2), (0, 2, 5), (0, 5, 6), (0, 6, 7), (2, 3, 4), (2, 4, 5)])
    plate = trimesh.creation.extrude_triangulation(outline, triangles, blade_t)
    handle = trimesh.creation.box(extents=(handle_l, handle_w, handle_t))
    handle.apply_translation([x2 - 0.005 + handle_l / 2, 0.0, handle_t / 2])
    return _on_table(trimesh.util.concatenate([plate, handle]))


# --- The sets ----------------------------------------------------------------------

_PALETTE = [(0.80, 0.15, 0.12), (0.10, 0.35, 0.75), (0.95, 0.65, 0.05), (0.15, 0.55, 0.25),
            (0.55, 0.20, 0.60), (0.05, 0.60, 0.65), (0.85, 0.35, 0.55), (0.30, 0.30, 0.32),
            (0.90, 0.45, 0.10), (0.25, 0.20, 0.55)]

BOXES = [
    Kind("cube_30", "cube 3 cm", lambda: box(0.03, 0.03, 0.03), (0.03, 0.03, 0.03),
         0.05, "obj", True, _PALETTE[0]),
    Kind("cube_45", "cube 4.5 cm", lambda: box(0.045, 0.045, 0.045), (0.045, 0.045, 0.045),
         0.08, "obj", False, _PALETTE[1]),
    Kind("cube_60", "cube 6 cm", lambda: box(0.06, 0.06, 0.06), (0.06, 0.06, 0.06),
         0.15, "obj", True, _PALETTE[2]),
    Kind("cube_80", "cube 8 cm", lambda: box(0.08, 0.08, 0.08), (0.08, 0.08, 0.08),
         0.25, "obj", False, _PALETTE[3]),
    Kind("brick", "brick 12 x 6 x 4 cm lying flat", lambda: box(0.12, 0.06, 0.04),
         (0.12, 0.06, 0.04), 0.20, "stl_mm", True, _PALETTE[4]),
    Kind("tall_60x60x200", "box 6 x 6 x 20 cm standing", lambda: box(0.06, 0.06, 0.20),
         (0.06, 0.06, 0.20), 0.30, "obj", False, _PALETTE[5]),
    Kind("tall_60x75x200", "box 6 x 7.5 x 20 cm standing", lambda: box(0.06, 0.075, 0.20),
         (0.06, 0.075, 0.20), 0.35, "stl_mm", True, _PALETTE[6]),
    Kind("tall_165x55x180", "box 16.5 x 5.5 x 18 cm standing (a cereal box)",
         lambda: box(0.165, 0.055, 0.18), (0.165, 0.055, 0.18), 0.40, "obj", False,
         _PALETTE[7]),
    Kind("cylinder_65x120", "cylinder 6.5 cm across, 12 cm tall, standing",
         lambda: cylinder(0.065, 0.12), (0.065, 0.065, 0.12), 0.25, "stl_mm", False,
         _PALETTE[8]),
    Kind("cylinder_65x250", "cylinder 6.5 cm across, 25 cm tall, standing (a bottle)",
         lambda: cylinder(0.065, 0.25), (0.065, 0.065, 0.25), 0.40, "obj", True,
         _PALETTE[9]),
]

CONCAVE = [
    Kind("mug", "mug 7.6 cm across, 9.5 cm tall, 5 mm wall, handle (10.4 cm with it)",
         lambda: mug(0.076, 0.095, 0.005, 0.008), (0.104, 0.076, 0.095), 0.30, "obj", False,
         _PALETTE[0], convex=False),
    Kind("cup", "tapered cup 7 cm across the top, 5 cm at the bottom, 9 cm tall, 2 mm wall",
         lambda: cup(0.07, 0.05, 0.09, 0.002, 0.003), (0.07, 0.07, 0.09), 0.05, "stl_mm",
         True, _PALETTE[1], convex=False),
    Kind("bowl", "bowl 8 cm across the top, 4.5 cm at the foot, 4 cm tall, 3 mm wall",
         lambda: cup(0.08, 0.045, 0.04, 0.003, 0.004), (0.08, 0.08, 0.04), 0.15, "stl_mm",
         False, _PALETTE[2], convex=False),
    Kind("open_box", "box without a lid 7 x 10 x 5 cm, 3 mm walls",
         lambda: open_box(0.07, 0.10, 0.05, 0.003), (0.07, 0.10, 0.05), 0.08, "obj", True,
         _PALETTE[3], convex=False),
    Kind("u_channel", "U-channel 4 cm wide, 3 cm tall, 15 cm long, 3 mm wall, open side up",
         lambda: u_channel(0.04, 0.03, 0.15, 0.003), (0.15, 0.04, 0.03), 0.12, "stl_mm",
         True, _PALETTE[4], convex=False),
    Kind("ring", "ring (torus) 7.6 cm across, 1.6 cm tube, lying flat",
         lambda: ring(0.076, 0.016), (0.076, 0.076, 0.016), 0.05, "obj", False,
         _PALETTE[5], convex=False),
    Kind("pipe_elbow", "90 deg pipe elbow, 3.3 cm pipe (2.6 cm bore), 4 cm bend radius, "
         "2 cm legs, lying flat",
         lambda: pipe_elbow(0.033, 0.026, 0.04, 0.02), (0.0765, 0.0765, 0.033), 0.08,
         "stl_mm", False, _PALETTE[6], convex=False),
    Kind("spatula", "spatula 22.5 cm: blade 6 x 8 cm and neck 3 mm thick, handle 2.2 x 1.6 "
         "x 12 cm", lambda: spatula(0.06, 0.08, 0.003, 0.015, 0.03, 0.022, 0.016, 0.12),
         (0.225, 0.06, 0.016), 0.08, "obj", True, _PALETTE[8], convex=False),
]

SETS = {"boxes": BOXES, "concave": CONCAVE}


# --- Files --------------------------------------------------------------------------


def _number(value: float) -> str:
    return f"{float(value) + 0.0:.9g}"  # + 0.0: no "-0"


def write_obj(mesh: trimesh.Trimesh, path: Path) -> None:
    """Vertices [m] and triangles, nothing else (one object, no normals)."""
    lines = [f"# {path.stem}: metres\n"]
    lines += [f"v {_number(x)} {_number(y)} {_number(z)}\n" for x, y, z in mesh.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in mesh.faces]
    path.write_text("".join(lines))


def write_stl_mm(mesh: trimesh.Trimesh, path: Path) -> None:
    """Binary STL in millimetres, one solid."""
    triangles = (mesh.vertices * 1000.0)[mesh.faces].astype(np.float32)
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    header = f"fgm_drake object_sets {path.stem}, millimetres".encode().ljust(80, b" ")
    rows = np.zeros(len(triangles), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)),
                                           ("a", "<u2")])
    rows["n"], rows["v"] = normals, triangles
    path.write_bytes(header + struct.pack("<I", len(triangles)) + rows.tobytes())


def _inertial(kind: Kind, mesh: trimesh.Trimesh) -> str:
    if not kind.inertia:
        return f"      <inertial><mass>{_number(kind.mass_kg)}</mass></inertial>\n"
    com = mesh.center_mass
    # trimesh's moment of inertia is about the centre of mass at unit density.
    inertia = mesh.moment_inertia * (kind.mass_kg / mesh.volume)
    names = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    values = (inertia[0, 0], inertia[0, 1], inertia[0, 2], inertia[1, 1], inertia[1, 2],
              inertia[2, 2])
    moments = "".join(f"<{n}>{_number(v)}</{n}>" for n, v in zip(names, values, strict=True))
    return ("      <inertial>\n"
            f"        <pose>{' '.join(_number(c) for c in com)} 0 0 0</pose>\n"
            f"        <mass>{_number(kind.mass_kg)}</mass>\n"
            f"        <inertia>{moments}</inertia>\n"
            "      </inertial>\n")


def write_model(kind: Kind, folder: Path) -> Path:
    """Writes ``folder/<name>.sdf`` and its mesh; returns the SDF's path."""
    mesh = kind.build()
    if not (mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0):
        raise RuntimeError(f"{kind.name}: the generated surface is not closed and outward")
    folder.mkdir(parents=True, exist_ok=True)
    if kind.mesh == "obj":
        mesh_file, scale = f"{kind.name}.obj", "1 1 1"
        write_obj(mesh, folder / mesh_file)
    elif kind.mesh == "stl_mm":
        mesh_file, scale = f"{kind.name}.stl", "0.001 0.001 0.001"
        write_stl_mm(mesh, folder / mesh_file)
    else:
        raise ValueError(f"{kind.name}: unknown mesh format {kind.mesh!r}")
    geometry = f"<geometry><mesh><uri>{mesh_file}</uri><scale>{scale}</scale></mesh></geometry>"
    color = " ".join(_number(c) for c in kind.color)
    sdf = ('<?xml version="1.0"?>\n'
           f"<!-- {kind.what}; benchmarks/object_sets.py -->\n"
           '<sdf version="1.9">\n'
           f'  <model name="{kind.name}">\n'
           f'    <link name="{kind.name}">\n'
           + _inertial(kind, mesh) +
           f'      <visual name="visual">{geometry}\n'
           f"        <material><diffuse>{color} 1</diffuse></material>\n"
           "      </visual>\n"
           f'      <collision name="collision">{geometry}</collision>\n'
           "    </link>\n"
           "  </model>\n"
           "</sdf>\n")
    path = folder / f"{kind.name}.sdf"
    path.write_text(sdf)
    return path


def generate(set_name: str, out: Path | None = None) -> list[Path]:
    """Writes the set ``set_name`` under ``out/<set_name>/<kind>/`` (default
    ~/.cache/fgm_drake/object_sets) and returns the SDF paths, in the set's
    order. Files are rewritten every time, the same bytes each time."""
    if set_name not in SETS:
        raise ValueError(f"unknown object set {set_name!r}; choose from {', '.join(SETS)}")
    root = (out or default_out()) / set_name
    return [write_model(kind, root / kind.name) for kind in SETS[set_name]]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=default_out())
    parser.add_argument("--sets", nargs="+", choices=list(SETS), default=list(SETS))
    args = parser.parse_args()
    for set_name in args.sets:
        generate(set_name, args.out)
        print(f"\n{set_name}: {args.out / set_name}\n")
        print("| object | what | size x y z [cm] | mass [kg] | mesh | inertia | "
              "volume / hull |")
        print("|---|---|---|---|---|---|---|")
        for kind in SETS[set_name]:
            mesh = kind.build()
            size = " x ".join(f"{100 * v:.3g}" for v in mesh.extents)
            print(f"| {kind.name} | {kind.what} | {size} | {kind.mass_kg} | {kind.mesh} | "
                  f"{'declared' if kind.inertia else 'left out'} | "
                  f"{mesh.volume / mesh.convex_hull.volume:.2f} |")


if __name__ == "__main__":
    main()
