"""Object models as users bring them: resolved, prepared, checked.

A scenario names an object by catalogue name (``models/objects/objects.yaml``)
or by an SDF/URDF file (path or ``package://`` URL), optionally with a
``scale``. Models made for other simulators break Drake in a few known ways;
this module turns each into something the station can use, without ever
editing the user's files:

- meshes Drake's renderer refuses (an OBJ without ``vn`` normals) or does
  not read at all (STL, PLY, GLB, OFF, DAE: Drake 1.58 reads OBJ and glTF
  for rendering, OBJ, glTF and VTK for contact) are converted with trimesh
  into OBJ with normals, in a cache keyed by the content hash of the model
  and its meshes (``$FGM_DRAKE_CACHE``, default ``~/.cache/fgm_drake``);
- a collision mesh of several objects (``o`` groups: a convex
  decomposition, as VHACD writes them) becomes one collision geometry per
  piece, where
  Drake would take the hull of them all, and vertices closer than
  ``WELD_TOLERANCE`` of its size are welded;
- a closed collision piece that is not convex (its volume below
  ``CONVEX_VOLUME_RATIO`` of its hull's: Drake would collide the hull,
  filling a cup's cavity) is decomposed into convex pieces with CoACD
  (:func:`convex_decomposition`), once per mesh content, in the same cache;
  ``collision="hull"`` keeps the hull;
- a collision mesh as CAD programs and scanners write them (duplicate
  vertices, zero-area faces, vertices along an edge, a hull face Drake's
  hydroelastic contact refuses) is cleaned (:func:`_clean_surface`,
  :func:`_mend_hull`), and what was cleaned is reported;
- a ``scale`` other than 1 is applied to a copy of the model in that cache
  (meshes, primitive sizes, poses; inertia by scale squared, the declared
  mass kept);
- an inertia that cannot be right is replaced by that of the collision
  geometry at the declared mass (:func:`checked_inertia`);
- a mesh file alone (OBJ, STL, PLY, GLB, glTF, DAE, OFF) becomes a
  one-body SDF model in the cache (:func:`_model_from_mesh`): visual and
  collision from the mesh, inertia from its geometry at the given mass or
  density;
- :func:`geometry_bounds` lets the station put the lowest point of the
  collision geometry, not the model's origin, on the table.

A model that needs none of this is parsed from the user's file as it is.
"""

from __future__ import annotations

import copy
import hashlib
import logging
import os
import re
import shutil
import tempfile
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_load
from pydrake.geometry import (
    Box,
    Capsule,
    Convex,
    Cylinder,
    Ellipsoid,
    Mesh,
    SceneGraphInspector,
    Shape,
    Sphere,
)
from pydrake.math import RotationMatrix
from pydrake.multibody.parsing import PackageMap
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import CalcSpatialInertia, RigidBody, SpatialInertia

from fgm_drake.models import package_xml

logger = logging.getLogger(__name__)

MODEL_SUFFIXES = (".sdf", ".urdf", ".xml")
# What Drake 1.58 reads as a Mesh, per use (measured: anything else is
# ignored by RenderEngineVtk, a silent invisible object, or refused for contact).
RENDER_MESH_SUFFIXES = (".obj", ".gltf")
CONTACT_MESH_SUFFIXES = (".obj", ".gltf", ".vtk")
# What trimesh converts for us (DAE through pycollada).
CONVERTIBLE_MESH_SUFFIXES = (".stl", ".ply", ".glb", ".off", ".dae")
# Vertices of a collision mesh closer than this share of its size are one
# (sliver faces between them break Drake's hydroelastic contact: "Cannot
# instantiate plane from normal").
WELD_TOLERANCE = 1e-4
# Drake's hydroelastic contact collides a compliant mesh as its convex hull:
# qhull's, each face a polygon Drake fans out from its first vertex into
# triangles, each the base of a tetrahedron about the hull's centroid. It
# builds a plane from the cross product of each tetrahedron face's edges and
# refuses one shorter than 1e-10 m^2 (drake/geometry/proximity/plane.cc:
# "Cannot instantiate plane from normal"): a hull vertex a few nanometres off
# a hull edge (vertices along an edge, stored in single precision, as CAD
# exports leave them) or a hull face of vertices micrometres apart makes one.
# Fan triangles below this (twice Drake's limit: the same arithmetic, with
# room for rounding) are mended before Drake sees them.
HULL_SLIVER_M2 = 2e-10
# A face whose height over its longest edge is below this share of the
# mesh's size (or trimesh's merge tolerance) has zero area.
ZERO_AREA_TOLERANCE = 1e-7
# An inertia this many times off that of its geometry cannot be right.
INERTIA_TOLERANCE = 10.0
# A closed collision piece whose volume is below this share of its convex
# hull's is not convex: Drake collides a mesh as its hull (point contact and
# compliant hydroelastic), so a cup's cavity would be solid. Such a piece is
# decomposed; above it (a box with rounded-off corners, a scan's bumps) the
# hull is as good and costs one geometry.
CONVEX_VOLUME_RATIO = 0.9
# What ``collision`` may ask of a non-convex collision mesh: convex pieces
# of its true shape, or Drake's own hull of it.
COLLISION_MODES = ("decomposed", "hull")
# CoACD's settings: its defaults (concavity threshold 0.05, 2000 samples),
# seeded so the pieces depend on the mesh alone (measured: the same bytes
# on every run and thread count).
_COACD_OPTIONS = {"threshold": 0.05, "seed": 0}
# A mesh file given alone: what the station makes a one-body model of.
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb", ".gltf", ".dae", ".off")
# The density a mesh entry without a mass is given [kg/m^3] (water: most
# plastics are 900-1400).
DEFAULT_DENSITY_KG_M3 = 1000.0
# Bumped whenever preparation changes, so old cache entries are not reused.
_PREPARATION_VERSION = "8"
# What cleaning did to a prepared copy's meshes, kept beside it.
_CLEANING_FILE = "cleaning.txt"
_DRAKE_NS = "http://drake.mit.edu"
ET.register_namespace("drake", _DRAKE_NS)
_warned: set[str] = set()


def cache_root() -> Path:
    """Where prepared copies of models live (never inside the user's tree)."""
    return Path(os.environ.get("FGM_DRAKE_CACHE", Path.home() / ".cache" / "fgm_drake"))


@cache
def object_catalogue() -> dict[str, str]:
    """Object name -> package URL, from models/objects/objects.yaml."""
    data = yaml_load(filename=str(package_xml().parent / "objects" / "objects.yaml"))
    return {entry["name"]: entry["file"] for entry in data["objects"]}


def resolve_object(spec: str) -> tuple[str, str]:
    """``(name, url_or_path)`` of an object given by catalogue name or file.

    Raises ValueError naming the known objects when ``spec`` is neither a
    catalogue name nor an existing SDF/URDF file.
    """
    catalogue = object_catalogue()
    if spec in catalogue:
        return spec, catalogue[spec]
    if spec.startswith("package://"):
        return Path(spec).stem, spec
    path = Path(spec).expanduser()
    if path.suffix.lower() in MODEL_SUFFIXES:
        if not path.is_file():
            raise ValueError(f"object model file {path} does not exist")
        return path.stem, str(path.resolve())
    if path.suffix.lower() in MESH_SUFFIXES:
        if not path.is_file():
            raise ValueError(f"mesh file {path} does not exist; check the path "
                             "(relative paths are from the working directory)")
        return path.stem, str(path.resolve())
    raise ValueError(
        f"unknown object {spec!r}: give one of {', '.join(sorted(catalogue))}, "
        f"the path of an .sdf/.urdf file or of a mesh ({', '.join(MESH_SUFFIXES)})"
    )


@dataclass(frozen=True)
class PreparedModel:
    """What the station parses for one object.

    ``url`` is a ``package://`` URL or ``file_name`` a path (exactly one is
    set): the user's own file when it needed nothing, else the prepared copy.
    ``changes`` says what preparation did (empty: nothing).
    """

    name: str
    source: str
    url: str | None
    file_name: str | None
    changes: tuple[str, ...] = ()


def warn_once(key: str, message: str) -> None:
    """Logs ``message`` as a warning the first time ``key`` comes in this process."""
    if key not in _warned:
        _warned.add(key)
        logger.warning("%s", message)


def _mesh_elements(root: ET.Element, is_urdf: bool):
    """``(holder, mesh element, role, file reference)`` for every mesh; the
    holder is the ``<visual>`` or ``<collision>`` element."""
    for role in ("visual", "collision"):
        for holder in root.iter(role):
            for mesh in holder.iter("mesh"):
                if is_urdf:
                    yield holder, mesh, role, mesh.get("filename", "")
                else:
                    uri = mesh.find("uri")
                    yield holder, mesh, role, (uri.text or "").strip() if uri is not None else ""


def _set_mesh_reference(mesh: ET.Element, is_urdf: bool, path: Path) -> None:
    if is_urdf:
        mesh.set("filename", str(path))
    else:
        mesh.find("uri").text = str(path)


def _replace_with_pieces(parent: ET.Element, holder: ET.Element, is_urdf: bool,
                         pieces: list[Path]) -> None:
    """Puts one copy of the collision element ``holder`` per piece file
    where ``holder`` stood, each named ``<name>_piece<i>``."""
    index = list(parent).index(holder)
    parent.remove(holder)
    base_name = holder.get("name") or "collision"
    for i, piece in enumerate(pieces):
        element = copy.deepcopy(holder)
        element.set("name", f"{base_name}_piece{i}")
        _set_mesh_reference(next(element.iter("mesh")), is_urdf, piece)
        parent.insert(index + i, element)


def _mesh_scale(mesh: ET.Element, is_urdf: bool) -> tuple[float, float, float]:
    """The scale a ``<mesh>`` element gives its file, per axis (1 if none)."""
    text = mesh.get("scale") if is_urdf else (mesh.findtext("scale") or None)
    try:
        values = [float(v) for v in (text or "1").split()]
    except ValueError:
        values = []
    if len(values) == 1:
        values *= 3
    return tuple(values) if len(values) == 3 else (1.0, 1.0, 1.0)


def _resolve_reference(reference: str, model_dir: Path, package_map: PackageMap,
                       model_file: Path) -> Path:
    if not reference:
        raise ValueError(f"{model_file}: a <mesh> names no file")
    if reference.startswith(("package://", "model://")):
        try:
            return Path(package_map.ResolveUrl(reference))
        except RuntimeError as error:
            raise ValueError(f"{model_file}: cannot resolve mesh {reference}: {error}") from None
    if reference.startswith("file://"):
        reference = reference[len("file://"):]
    path = Path(reference)
    return path if path.is_absolute() else (model_dir / path)


def _obj_has_normals(path: Path) -> bool:
    with path.open("rb") as stream:
        return any(line.startswith(b"vn ") for line in stream)


def _needs_pieces(path: Path) -> bool:
    """Whether a collision mesh holds several objects (a convex
    decomposition: Drake would take their common hull) or distinct vertices
    within ``WELD_TOLERANCE`` of its size of each other."""
    from scipy.spatial import cKDTree

    pieces = _load_pieces(path)
    if len(pieces) > 1:
        return True
    vertices = np.unique(pieces[0].vertices, axis=0)
    vertices = vertices[np.isfinite(vertices).all(axis=1)]
    size = np.linalg.norm(np.ptp(vertices, axis=0)) if len(vertices) else 0.0
    return len(vertices) > 1 and bool(cKDTree(vertices).query_pairs(WELD_TOLERANCE * size))


@cache
def _needs_cleaning(path: Path, scale: tuple[float, float, float]) -> bool:
    """Whether a one-piece collision OBJ has what :func:`_clean_surface` or
    :func:`_mend_hull` remove: non-finite or unreferenced vertices, zero-area faces, faces
    wound against their neighbours or inside out, or a convex hull (at
    ``scale``) that Drake's hydroelastic contact refuses. Duplicate vertices
    alone break nothing and are left."""
    piece = _load_pieces(path)[0]
    if not np.isfinite(piece.vertices).all():
        return True
    referenced = np.zeros(len(piece.vertices), dtype=bool)
    referenced[piece.faces] = True
    if not referenced.all() or _zero_area(piece, _size(piece.vertices)).any():
        return True
    merged = piece.copy()
    merged.merge_vertices(merge_tex=True, merge_norm=True)
    if not merged.is_winding_consistent or (merged.is_watertight and merged.volume < 0):
        return True
    from pydrake.geometry import Mesh as DrakeMesh

    try:
        return bool(_hull_slivers(DrakeMesh(str(path), np.array(scale)))[1])
    except RuntimeError:  # no hull at all: let the cleaning say why
        return True


def _mesh_fix(path: Path, role: str, scale: tuple[float, float, float],
              collision: str = "decomposed") -> str | None:
    """What a mesh needs before Drake can use it in ``role`` (at ``scale``,
    per axis): None (nothing), "normals", "decompose" (a piece is not
    convex, :func:`_is_concave`, and ``collision`` is "decomposed"), "pieces"
    (one geometry per piece, close vertices welded), "clean"
    (:func:`_needs_cleaning`) or "convert". Raises ValueError for a file no
    one can read."""
    suffix = path.suffix.lower()
    if not path.is_file():
        raise ValueError(f"mesh file {path} does not exist")
    decompose = role == "collision" and collision == "decomposed"
    if suffix == ".obj":
        if role == "visual":
            return None if _obj_has_normals(path) else "normals"
        if decompose and any(_is_concave(piece) for piece in _load_pieces(path)):
            return "decompose"
        if _needs_pieces(path):
            return "pieces"
        return "clean" if _needs_cleaning(path, scale) else None
    allowed = RENDER_MESH_SUFFIXES if role == "visual" else CONTACT_MESH_SUFFIXES
    if decompose and suffix == ".gltf" and any(_is_concave(p) for p in _load_pieces(path)):
        return "decompose"
    if suffix in allowed:
        return None
    if suffix in CONVERTIBLE_MESH_SUFFIXES:
        return "convert"
    raise ValueError(
        f"mesh {path} is a {suffix or 'suffix-less'} file, which Drake cannot use for "
        f"{role} geometry: convert it to one of {', '.join(allowed)} (or "
        f"{', '.join(CONVERTIBLE_MESH_SUFFIXES)}, which fgm_drake converts itself)")


@cache
def _load_pieces(path: Path) -> list:
    """The objects (``o`` groups of an OBJ) of a mesh file, as trimeshes."""
    import trimesh

    try:
        scene = trimesh.load(str(path), process=False, split_objects=True,
                             group_material=False, force="scene")
    except Exception as error:  # noqa: BLE001 - trimesh raises many kinds
        raise ValueError(f"cannot read mesh {path}: {type(error).__name__}: {error}") from None
    pieces = [g for g in scene.dump() if len(g.faces) > 0]
    if not pieces:
        raise ValueError(f"mesh {path} has no faces")
    return pieces


def _is_concave(piece) -> bool:
    """Whether a collision piece (a trimesh) is closed and not convex: its
    volume, once coincident vertices are welded, below
    ``CONVEX_VOLUME_RATIO`` of its convex hull's. An open surface has no
    volume to compare: its hull is kept."""
    merged = piece.copy()
    merged.merge_vertices(merge_tex=True, merge_norm=True)
    if not (merged.is_watertight and merged.is_winding_consistent):
        return False
    try:
        hull_volume = merged.convex_hull.volume
    except Exception:  # noqa: BLE001 - qhull refuses flat or degenerate input
        return False
    return bool(hull_volume > 0 and abs(merged.volume) < CONVEX_VOLUME_RATIO * hull_volume)


def convex_decomposition(mesh) -> tuple[list, float | None]:
    """``(pieces, seconds)``: the convex pieces (trimeshes, in the mesh's own
    units and frame) CoACD makes of a closed ``mesh``, and how long it took
    (None when they came from the cache, ``$FGM_DRAKE_CACHE/convex``, keyed
    by the vertices, faces, CoACD's version and settings). Deterministic:
    the same mesh gives the same pieces."""
    import coacd
    import trimesh

    vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    version = _coacd_version()
    digest = hashlib.sha256(f"{version}\n{sorted(_COACD_OPTIONS.items())!r}\n".encode())
    digest.update(vertices.tobytes())
    digest.update(faces.tobytes())
    stored = cache_root() / "convex" / f"{digest.hexdigest()[:20]}.npz"
    if stored.is_file():
        with np.load(stored) as data:
            count = len(data.files) // 2
            return [trimesh.Trimesh(data[f"v{i}"], data[f"f{i}"], process=False)
                    for i in range(count)], None
    # CoACD logs every step to stdout at "info" (set on import): only its
    # errors, which also raise, are worth a line.
    coacd.set_log_level("error")
    start = time.perf_counter()
    try:
        parts = coacd.run_coacd(coacd.Mesh(vertices, faces), **_COACD_OPTIONS)
    except Exception as error:  # noqa: BLE001 - its C++ errors come as RuntimeError or worse
        raise ValueError(f"CoACD cannot decompose the mesh: {error}") from None
    seconds = time.perf_counter() - start
    arrays = {}
    for i, (part_vertices, part_faces) in enumerate(parts):
        arrays[f"v{i}"] = np.asarray(part_vertices, dtype=np.float64)
        arrays[f"f{i}"] = np.asarray(part_faces, dtype=np.int64)
    if not arrays:
        raise ValueError("CoACD made no convex pieces of the mesh")
    _ensure(stored.parent)
    with tempfile.NamedTemporaryFile(dir=stored.parent, suffix=".npz", delete=False) as out:
        np.savez(out, **arrays)
    os.replace(out.name, stored)  # whole or not at all, should another process read it
    return [trimesh.Trimesh(arrays[f"v{i}"], arrays[f"f{i}"], process=False)
            for i in range(len(parts))], seconds


@cache
def _coacd_version() -> str:
    from importlib.metadata import version

    return version("coacd")


@cache
def _load_mesh(path: Path):
    import trimesh

    try:
        mesh = trimesh.load(str(path), process=False, force="mesh")
    except Exception as error:  # noqa: BLE001 - trimesh raises many kinds
        raise ValueError(f"cannot read mesh {path}: {type(error).__name__}: {error}") from None
    if len(mesh.faces) == 0:
        raise ValueError(f"mesh {path} has no faces")
    return mesh


def _export_obj(mesh, target: Path, digits: int = 8) -> None:
    import trimesh

    text, files = trimesh.exchange.obj.export_obj(
        mesh, include_normals=True, include_texture=True, return_texture=True,
        mtl_name=f"{target.stem}.mtl", digits=digits)
    target.write_text(text)
    for name, data in files.items():
        (target.parent / name).write_bytes(data)


def _write_visual_obj(source: Path, target: Path) -> list[Path]:
    """``source`` (any mesh trimesh reads) as an OBJ with vertex normals,
    split at edges sharper than 30 degrees (blocks keep flat faces) unless
    textured, its material and texture beside it."""
    import trimesh

    mesh = _load_mesh(source)
    if not isinstance(mesh.visual, trimesh.visual.TextureVisuals):
        mesh = trimesh.graph.smooth_shade(mesh, angle=np.radians(30.0))
    _export_obj(mesh, target)
    return [target]


# What :func:`_write_collision_objs` reports, per count.
_CLEANING_NOTES = {
    "non-finite faces": "dropped {:d} faces on non-finite vertices",
    "unreferenced": "removed {:d} unreferenced vertices",
    "duplicates": "merged {:d} duplicate vertices",
    "flipped": "removed {:d} zero-area faces by turning the edge they lie along",
    "zero-area": "dropped {:d} zero-area faces",
    "turned": "turned {:d} faces wound against their neighbours",
    "inverted": "turned {:d} faces of a mesh inside out",
    "pieces without volume": "dropped {:d} pieces without volume",
    "snapped": "moved {:d} vertices onto the hull edge they lie along",
    "collapsed": "merged {:d} hull vertices micrometres apart",
    "coarse hulls": "replaced {:d} convex pieces by their hull on coarser vertices",
}


def _write_collision_objs(source: Path, target: Path, scale: tuple[float, float, float],
                          decompose: bool = False) -> tuple[list[Path], list[str]]:
    """``source`` as one OBJ per piece (``target`` stem + index), each with
    close vertices welded (``WELD_TOLERANCE``) and cleaned
    (:func:`_clean_surface`, and :func:`_mend_hull` at ``scale``), so that contact sees the
    pieces, not their common hull; with ``decompose``, a piece that is not
    convex (:func:`_is_concave`) is replaced by its convex pieces
    (:func:`convex_decomposition`). Returns the files and what was done
    (empty: nothing beyond the welding)."""
    loaded = []
    decomposed = []
    # The decomposition's pieces: convex, so a hull of them is their shape.
    convex_parts: set[int] = set()
    for piece in _load_pieces(source):
        if decompose and _is_concave(piece):
            merged = piece.copy()
            merged.merge_vertices(merge_tex=True, merge_norm=True)
            try:
                parts, seconds = convex_decomposition(merged)
            except ValueError as error:
                raise ValueError(f"collision mesh {source}: {error}; give the object "
                                 "collision: hull to collide its convex hull") from None
            if seconds is not None:
                logger.info("decomposed a piece of %s into %d convex pieces in %.1f s (CoACD)",
                            source, len(parts), seconds)
            decomposed.append((len(parts), seconds))
            loaded += parts
            convex_parts.update(id(part) for part in parts)
        else:
            loaded.append(piece)
    size = _size(np.vstack([piece.vertices for piece in loaded]))
    if not size > 0:
        finite = any(np.isfinite(piece.vertices).all(axis=1).any() for piece in loaded)
        raise ValueError(f"collision mesh {source} has "
                         f"{'no extent' if finite else 'no finite vertices'}")
    digits = int(np.ceil(-np.log10(WELD_TOLERANCE * size)))
    size_m = size * float(np.max(np.abs(scale)))
    pieces = []
    counts: dict[str, float] = {}
    lost_watertight = 0
    for piece in loaded:
        convex = id(piece) in convex_parts
        piece, piece_counts, was_watertight = _clean_surface(piece, digits, size)
        if len(piece.faces) < 4:  # a stray face or two: no volume to collide with
            piece_counts["pieces without volume"] = 1
            _add_counts(counts, piece_counts)
            continue
        path = target.with_name(f"{target.stem}_{len(pieces):02d}.obj")
        try:
            mended = _mend_hull(piece.copy() if convex else piece, path, np.array(scale),
                                size_m, digits, source)
        except ValueError:
            if not convex:
                raise
            # A convex piece whose hull keeps slivers: its hull on coarser
            # vertices, which is still its shape to within the move.
            piece, mended = _coarse_hull(piece, path, np.array(scale), size_m, source)
        _add_counts(piece_counts, mended)
        lost_watertight += was_watertight and not piece.is_watertight
        _add_counts(counts, piece_counts)
        pieces.append(path)
    if not pieces:
        raise ValueError(f"collision mesh {source} has no piece with a volume")
    notes = [_CLEANING_NOTES[key].format(value) for key, value in counts.items()
             if value and key != "moved_m"]
    if counts.get("moved_m"):
        notes.append(f"no vertex moved more than {counts['moved_m']:.2g} m")
    if lost_watertight:
        notes.append(f"{lost_watertight} watertight piece(s) no longer watertight")
    if notes == [_CLEANING_NOTES["duplicates"].format(counts["duplicates"])]:
        notes = []  # only the welding: what reading an STL or welding pieces means
    for count, seconds in decomposed:
        took = "from the cache" if seconds is None else f"in {seconds:.1f} s"
        notes.append(f"decomposed a non-convex piece into {count} convex pieces (CoACD, "
                     f"{took}; collision: hull keeps the hull)")
    return pieces, notes


def _add_counts(total: dict[str, float], more: dict[str, float]) -> None:
    for key, value in more.items():
        total[key] = max(total.get(key, 0), value) if key == "moved_m" else (
            total.get(key, 0) + value)


def _size(vertices: np.ndarray) -> float:
    """The diagonal of the finite vertices' bounding box (0 for none)."""
    finite = vertices[np.isfinite(vertices).all(axis=1)]
    return float(np.linalg.norm(np.ptp(finite, axis=0))) if len(finite) else 0.0


def _zero_area(mesh, size: float) -> np.ndarray:
    """Which faces have (next to) zero area: a height over their longest
    edge below ``ZERO_AREA_TOLERANCE`` of ``size`` or trimesh's merge
    tolerance, whichever is larger (coincident vertices included)."""
    import trimesh

    triangles = mesh.vertices[mesh.faces]
    longest = np.linalg.norm(np.roll(triangles, -1, axis=1) - triangles, axis=2).max(axis=1)
    doubled_area = np.linalg.norm(np.cross(triangles[:, 1] - triangles[:, 0],
                                           triangles[:, 2] - triangles[:, 0]), axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        height = np.where(longest > 0, doubled_area / longest, 0.0)
    return ~(height >= max(ZERO_AREA_TOLERANCE * size, trimesh.tol.merge))


def _clean_surface(mesh, digits: int, size: float):
    """``(mesh, counts, was_watertight)``: a copy of ``mesh`` with faces on
    non-finite vertices dropped, vertices within ``10**-digits`` welded,
    zero-area faces removed (a face with a vertex on its longest edge, as a
    T-junction closed by a sliver leaves it, by turning that edge with the
    face across it: the same surface, watertight where it was; any other
    dropped), unreferenced vertices removed and faces wound consistently and
    outwards. ``was_watertight``: the welded input was. Scale and origin
    are kept; a clean mesh comes back with the same vertices and faces."""
    import trimesh

    counts: dict[str, float] = {}
    mesh = mesh.copy()
    finite = np.isfinite(mesh.vertices).all(axis=1)
    if not finite.all():
        keep = finite[mesh.faces].all(axis=1)
        counts["non-finite faces"] = int((~keep).sum())
        mesh.update_faces(keep)
    referenced = np.zeros(len(mesh.vertices), dtype=bool)
    referenced[mesh.faces] = True
    counts["unreferenced"] = int((~referenced).sum())
    if not referenced.all():
        mesh.remove_unreferenced_vertices()
    before = len(mesh.vertices)
    # Positions only: a vertex repeated per face for its normal or texture
    # coordinate is still one for contact.
    mesh.merge_vertices(digits_vertex=digits, merge_tex=True, merge_norm=True)
    counts["duplicates"] = before - len(mesh.vertices)
    was_watertight = mesh.is_watertight
    zero_area = _zero_area(mesh, size)
    if zero_area.any():
        faces, counts["flipped"] = _flip_zero_area_faces(
            mesh.vertices, mesh.faces, zero_area, max(ZERO_AREA_TOLERANCE * size,
                                                      trimesh.tol.merge))
        mesh = trimesh.Trimesh(mesh.vertices, faces, process=False)
    before = len(mesh.faces)
    mesh.update_faces(mesh.nondegenerate_faces() & ~_zero_area(mesh, size))
    counts["zero-area"] = before - len(mesh.faces)
    if len(mesh.vertices) > 0 and len(mesh.faces) > 0:
        mesh.remove_unreferenced_vertices()
    if len(mesh.faces) and not mesh.is_winding_consistent:
        faces = mesh.faces.copy()
        trimesh.repair.fix_winding(mesh)
        counts["turned"] = int((mesh.faces != faces).any(axis=1).sum())
    if len(mesh.faces) and mesh.is_watertight and mesh.volume < 0:
        mesh.invert()
        counts["inverted"] = len(mesh.faces)
    return mesh, counts, was_watertight


def _flip_zero_area_faces(vertices: np.ndarray, faces: np.ndarray, zero_area: np.ndarray,
                          tolerance: float) -> tuple[np.ndarray, int]:
    """``(faces, flipped)``: each zero-area face ``(a, b, m)`` with ``m`` on
    its longest edge ``a-b`` and a face ``(b, a, c)`` across it, both
    replaced by ``(a, c, m)`` and ``(c, b, m)`` where neither has zero area
    and the edge ``c-m`` is new. The rest are left (to be dropped)."""
    faces = [list(face) for face in faces.tolist()]
    across = {(f[i], f[(i + 1) % 3]): k for k, f in enumerate(faces) for i in range(3)}

    def height(a, b, m):
        ab = vertices[b] - vertices[a]
        length = np.linalg.norm(ab)
        return np.linalg.norm(np.cross(ab, vertices[m] - vertices[a])) / length if length else 0

    flipped = 0
    pending = [int(k) for k in np.flatnonzero(zero_area)]
    while pending:
        left = []
        for k in pending:
            face = faces[k]
            if len(set(face)) < 3:  # coincident vertices: nothing to turn
                continue
            lengths = [np.linalg.norm(vertices[face[(i + 1) % 3]] - vertices[face[i]])
                       for i in range(3)]
            i = int(np.argmax(lengths))
            a, b, m = face[i], face[(i + 1) % 3], face[(i + 2) % 3]
            j = across.get((b, a))
            if j is None or j == k:
                continue
            c = next(v for v in faces[j] if v not in (a, b))
            if ((c, m) in across or (m, c) in across
                    or min(height(a, c, m), height(c, b, m)) < tolerance):
                left.append(k)
                continue
            for f in (faces[k], faces[j]):
                for e in range(3):
                    across.pop((f[e], f[(e + 1) % 3]), None)
            faces[k], faces[j] = [a, c, m], [c, b, m]
            for g in (k, j):
                for e in range(3):
                    across[faces[g][e], faces[g][(e + 1) % 3]] = g
            flipped += 1
        if len(left) == len(pending):
            break
        pending = left
    return np.array(faces, dtype=np.int64).reshape(-1, 3), flipped


def _hull_slivers(mesh: Mesh) -> tuple[np.ndarray, list[list[int]]]:
    """``(vertices [m], faces)``: Drake's convex hull of ``mesh`` (what
    compliant hydroelastic and point contact collide) and its faces whose
    fan triangles have an edge cross product below ``HULL_SLIVER_M2``, each
    as its hull vertex indices. Raises RuntimeError where Drake makes no
    hull."""
    hull = mesh.GetConvexHull()
    vertices = np.array([hull.vertex(i) for i in range(hull.num_vertices())])
    slivers = []
    for f in range(hull.num_faces()):
        polygon = hull.element(f)
        indices = [polygon.vertex(k) for k in range(polygon.num_vertices())]
        corners = vertices[indices]
        crosses = np.cross(corners[1:-1] - corners[0], corners[2:] - corners[0])
        if np.linalg.norm(crosses, axis=1).min() < HULL_SLIVER_M2:
            slivers.append(indices)
    return vertices, slivers


def _mend_hull(mesh, path: Path, scale: np.ndarray, size_m: float, digits: int,
               source: Path) -> dict[str, float]:
    """Writes ``mesh`` to ``path`` and, while Drake's convex hull of it (at
    ``scale``) has faces its hydroelastic contact refuses
    (:func:`_hull_slivers`), mends them: hull vertices within
    ``WELD_TOLERANCE`` of ``size_m`` of a hull edge's line are moved onto it
    (:func:`_onto_hull_edges`; qhull then no longer makes them hull
    vertices), or, where no vertex lies along an edge, each such face's
    closest two vertices become one. Once a vertex has moved the file is
    written with full precision. Returns what was done; raises ValueError if
    the hull cannot be mended."""
    from pydrake.geometry import Mesh as DrakeMesh
    from scipy.spatial import cKDTree

    counts: dict[str, float] = {}
    snapped: set[int] = set()
    precise = False
    for _ in range(8):
        _export_obj(mesh, path, digits=17 if precise else 8)
        try:
            hull_vertices, slivers = _hull_slivers(DrakeMesh(str(path), scale))
        except RuntimeError as error:
            raise ValueError(f"collision mesh {source}: Drake cannot make the convex hull of a "
                             f"piece of it: {error}") from None
        if not slivers:
            return counts
        vertices = mesh.vertices.copy()
        nearest = cKDTree(vertices * scale).query(hull_vertices)[1]
        targets = _onto_hull_edges(hull_vertices, slivers, WELD_TOLERANCE * size_m)
        if targets:
            snapped |= {int(nearest[k]) for k in targets}
            counts["snapped"] = len(snapped)
        else:  # no vertex along an edge: the faces are tiny; each one's closest two become one
            for indices in slivers:
                corners = hull_vertices[indices]
                gaps = np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1)
                i = int(np.argmin(gaps))
                targets[indices[(i + 1) % len(indices)]] = corners[i]
            counts["collapsed"] = counts.get("collapsed", 0) + len(slivers)
        moved = 0.0
        for k, point in targets.items():
            moved = max(moved, float(np.linalg.norm(point - hull_vertices[k])))
            vertices[nearest[k]] = point / scale
        counts["moved_m"] = max(counts.get("moved_m", 0.0), moved)
        mesh.vertices = vertices
        if counts.get("collapsed"):
            mesh.merge_vertices(digits_vertex=digits, merge_tex=True, merge_norm=True)
            mesh.update_faces(mesh.nondegenerate_faces())
            # Two faces on the same three vertices (back to back, where the
            # merged two had a neighbour in common) enclose nothing: both go.
            _, which, repeats = np.unique(np.sort(mesh.faces, axis=1), axis=0,
                                          return_inverse=True, return_counts=True)
            mesh.update_faces(repeats[which.reshape(-1)] == 1)
            mesh.remove_unreferenced_vertices()
        precise = True
    raise ValueError(f"collision mesh {source}: the convex hull of a piece of it keeps faces "
                     f"smaller than Drake's hydroelastic contact takes ({HULL_SLIVER_M2:g} m^2); "
                     "simplify the mesh")


# _coarse_hull's vertex grids, as shares of the object's size.
COARSE_HULL_CELLS = (1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3)


def _coarse_hull(mesh, path: Path, scale: np.ndarray, size_m: float, source: Path):
    """``(hull, counts)``: the convex hull of ``mesh``'s vertices snapped to
    the first grid of ``COARSE_HULL_CELLS`` (times ``size_m`` [m], in the
    file's units through ``scale``) whose Drake hull has no face its
    hydroelastic contact refuses, written to ``path``; ``counts`` says how
    far a vertex moved [m]. For a convex piece (of a decomposition) only,
    where :func:`_mend_hull` cannot mend the hull. Raises ValueError if no
    grid does."""
    import trimesh
    from pydrake.geometry import Mesh as DrakeMesh

    unit = float(np.max(np.abs(scale)))
    for share in COARSE_HULL_CELLS:
        cell = share * size_m / unit
        snapped = np.round(mesh.vertices / cell) * cell
        try:
            hull = trimesh.Trimesh(vertices=np.unique(snapped, axis=0)).convex_hull
        except Exception:  # qhull: too few or flat points on this grid
            continue
        if len(hull.faces) < 4:
            continue
        _export_obj(hull, path, digits=17)
        try:
            _, slivers = _hull_slivers(DrakeMesh(str(path), scale))
        except RuntimeError:
            continue
        if not slivers:
            moved = float(np.max(np.linalg.norm(snapped - mesh.vertices, axis=1))) * unit
            return hull, {"coarse hulls": 1, "moved_m": moved}
    raise ValueError(f"collision mesh {source}: the convex hull of a piece of it keeps faces "
                     f"smaller than Drake's hydroelastic contact takes ({HULL_SLIVER_M2:g} m^2), "
                     "on vertices moved up to "
                     f"{COARSE_HULL_CELLS[-1] * size_m * 1000:.1f} mm; simplify the mesh")


def _onto_hull_edges(hull_vertices: np.ndarray, slivers: list[list[int]],
                     tolerance: float) -> dict[int, np.ndarray]:
    """Hull vertices along a hull edge, each mapped to its projection onto
    that edge's line: on each sliver face, the runs of corners within
    ``tolerance`` of the line through their neighbours, with the corners
    either side (all of a face's corners where all are); runs sharing two
    vertices lie on one line, which goes through the two farthest apart of
    them and of the hull's other vertices within ``tolerance`` of it."""
    runs = []
    for indices in slivers:
        corners = hull_vertices[indices]
        n = len(corners)
        heights = np.empty(n)
        for i in range(n):
            a, b = corners[i - 1], corners[(i + 1) % n]
            length = np.linalg.norm(b - a)
            heights[i] = (np.linalg.norm(np.cross(corners[i] - a, b - a)) / length if length
                          else np.linalg.norm(corners[i] - a))
        along = heights < tolerance
        if along.all():
            runs.append(set(indices))
            continue
        for k in np.flatnonzero(along):
            lo, hi = k - 1, k + 1
            while along[lo % n]:
                lo -= 1
            while along[hi % n]:
                hi += 1
            runs.append({indices[i % n] for i in range(lo, hi + 1)})
    lines: list[set[int]] = []
    for run in runs:
        for line in [line for line in lines if len(line & run) >= 2]:
            lines.remove(line)
            run |= line
        lines.append(run)
    targets = {}
    for line in lines:
        ends = _farthest_pair(hull_vertices, line)
        distance = _distance_to_line(hull_vertices, *hull_vertices[list(ends)])
        near = set(np.flatnonzero(distance < tolerance).tolist())
        if not line <= near:  # not one line after all
            continue
        ends = _farthest_pair(hull_vertices, near)
        a, b = hull_vertices[list(ends)]
        direction = (b - a) / np.linalg.norm(b - a)
        for k in near - set(ends):
            targets[k] = a + np.dot(hull_vertices[k] - a, direction) * direction
    return targets


def _farthest_pair(points: np.ndarray, indices: set[int]) -> tuple[int, int]:
    chosen = sorted(indices)
    gaps = np.linalg.norm(points[chosen][:, None] - points[chosen][None], axis=2)
    i, j = np.unravel_index(int(np.argmax(gaps)), gaps.shape)
    return chosen[i], chosen[j]


def _distance_to_line(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    direction = (b - a) / np.linalg.norm(b - a)
    return np.linalg.norm(np.cross(points - a, direction), axis=1)


def _scale_numbers(text: str, factor: float, count: int | None = None) -> str:
    values = text.split()
    head = values if count is None else values[:count]
    return " ".join([*(f"{float(v) * factor:.9g}" for v in head),
                     *([] if count is None else values[count:])])


def _apply_scale(root: ET.Element, is_urdf: bool, s: float) -> None:
    """Scales geometry, poses and inertia of a one-body model by ``s``; the
    mass stays as declared, so inertia scales by ``s**2``."""
    if is_urdf:
        for origin in root.iter("origin"):
            if origin.get("xyz"):
                origin.set("xyz", _scale_numbers(origin.get("xyz"), s))
        for mesh in root.iter("mesh"):
            mesh.set("scale", _scale_numbers(mesh.get("scale", "1 1 1"), s))
        for box in root.iter("box"):
            box.set("size", _scale_numbers(box.get("size"), s))
        for tag, names in (("sphere", ("radius",)), ("cylinder", ("radius", "length")),
                           (f"{{{_DRAKE_NS}}}capsule", ("radius", "length")),
                           ("capsule", ("radius", "length")),
                           (f"{{{_DRAKE_NS}}}ellipsoid", ("a", "b", "c"))):
            for element in root.iter(tag):
                for name in names:
                    if element.get(name) is not None:
                        element.set(name, _scale_numbers(element.get(name), s))
        for inertia in root.iter("inertia"):
            for key, value in inertia.attrib.items():
                inertia.set(key, _scale_numbers(value, s * s))
        return
    for pose in root.iter("pose"):
        if pose.text and pose.text.split():
            pose.text = _scale_numbers(pose.text, s, count=3)
    for mesh in root.iter("mesh"):
        scale = mesh.find("scale")
        if scale is None:
            scale = ET.SubElement(mesh, "scale")
            scale.text = "1 1 1"
        scale.text = _scale_numbers(scale.text, s)
    for tag in ("size", "radius", "length", "radii"):
        for element in root.iter(tag):
            element.text = _scale_numbers(element.text, s)
    for inertia in root.iter("inertia"):
        for element in inertia:
            element.text = _scale_numbers(element.text, s * s)


def _content_key(model_file: Path, meshes: list[Path], scale: float,
                 collision: str = "decomposed") -> str:
    digest = hashlib.sha256(f"{_PREPARATION_VERSION}\n{scale!r}\n{collision}\n".encode())
    for path in (model_file, *meshes):
        digest.update(str(path).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:20]


def prepare_object(model, default_collision: str = "decomposed") -> PreparedModel:
    """:func:`prepare_model` for a scenario's object entry (an
    ``fgm_drake.systems.scenario.ObjectModel``, checked here): its file or
    mesh, units and scale, name, mass or density, and its ``collision`` or
    else ``default_collision``."""
    model.validate()
    return prepare_model(model.file or model.mesh, model.total_scale, model.name or None,
                         collision=model.collision or default_collision,
                         mass_kg=model.total_mass_kg, density_kg_m3=model.density_kg_m3)


def prepare_model(spec: str, scale: float = 1.0, name: str | None = None, *,
                  collision: str = "decomposed", mass_kg: float | None = None,
                  density_kg_m3: float | None = None) -> PreparedModel:
    """Resolves an object and prepares what Drake needs of it (see the module
    docstring). Raises ValueError naming the file for anything unusable.

    ``scale``: uniform, applied to the model's geometry and poses.
    ``collision``: "decomposed" (non-convex collision pieces become convex
    pieces) or "hull" (Drake collides each piece's convex hull).
    ``mass_kg`` [kg] or ``density_kg_m3`` [kg/m^3]: for a mesh file given
    alone (default ``DEFAULT_DENSITY_KG_M3``); a model file declares its own.
    """
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"object {spec!r}: scale must be > 0, got {scale}")
    if collision not in COLLISION_MODES:
        raise ValueError(f"object {spec!r}: collision must be one of "
                         f"{', '.join(COLLISION_MODES)}, got {collision!r}")
    resolved_name, location = resolve_object(spec)
    name = name or resolved_name
    made_from = None
    if not location.startswith("package://") and Path(location).suffix.lower() in MESH_SUFFIXES:
        made_from = Path(location)
        location = str(_model_from_mesh(made_from, name, scale, mass_kg, density_kg_m3))
        scale = 1.0  # the made model has it already
    elif mass_kg is not None or density_kg_m3 is not None:
        raise ValueError(f"object {name}: a mass or density is for a mesh given alone; "
                         f"{location} is a model file, which declares its own mass")
    package_map = PackageMap()
    package_map.AddPackageXml(str(package_xml()))
    model_file = Path(package_map.ResolveUrl(location) if location.startswith("package://")
                      else location)
    url, file_name = (location, None) if location.startswith("package://") else (None, location)
    is_urdf = model_file.suffix.lower() == ".urdf"
    try:
        tree = ET.parse(model_file)
    except ET.ParseError as error:
        raise ValueError(f"cannot read object model {model_file}: not well-formed XML: "
                         f"{error}") from None
    except OSError as error:
        raise ValueError(f"cannot read object model {model_file}: {error}") from None
    root = tree.getroot()
    if not is_urdf and root.find(".//include") is not None and scale != 1.0:
        raise ValueError(f"{model_file}: scaling a model with <include> is not supported; "
                         "scale the included model instead")
    model_dir = model_file.parent
    fixes = []
    for holder, mesh, role, reference in _mesh_elements(root, is_urdf):
        path = _resolve_reference(reference, model_dir, package_map, model_file)
        mesh_scale = tuple(scale * v for v in _mesh_scale(mesh, is_urdf))
        fixes.append((holder, mesh, role, path, _mesh_fix(path, role, mesh_scale, collision),
                      mesh_scale))
    changes = sorted({f"{fix} {path.name}" for _, _, _, path, fix, _ in fixes if fix})
    if scale != 1.0:
        changes.append(f"scale {scale:g}")
    # What messages call the user's file: the mesh, for a model made of one.
    shown = made_from or model_file
    if not changes:
        if made_from is not None:
            logger.info("object %s: a model made of the mesh %s: %s", name, made_from,
                        model_file)
        return PreparedModel(name, spec, url, file_name)

    key = _content_key(model_file, sorted({fix[3] for fix in fixes}), scale, collision)
    target_dir = cache_root() / "models" / f"{model_file.stem}-{key}"
    target = target_dir / model_file.name
    if not target.is_file():
        staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=_ensure(target_dir.parent)))
        try:
            converted: dict[tuple[Path, str], list[Path]] = {}
            cleaning = []
            parents = {child: parent for parent in root.iter() for child in parent}
            for holder, mesh, role, path, fix, mesh_scale in fixes:
                if not fix:
                    _set_mesh_reference(mesh, is_urdf, path.resolve())
                    continue
                if (path, role) not in converted:
                    target_file = staging / f"{len(converted):02d}_{role}_{path.stem}.obj"
                    if role == "visual":
                        converted[path, role] = _write_visual_obj(path, target_file)
                    else:
                        converted[path, role], notes = _write_collision_objs(
                            path, target_file, mesh_scale, collision == "decomposed")
                        cleaned = [n for n in notes if not n.startswith("decomposed")]
                        if cleaned:
                            cleaning.append(f"cleaned {path.name} ({'; '.join(cleaned)})")
                        cleaning += [f"{path.name}: {n}" for n in notes if n not in cleaned]
                files = [target_dir / f.name for f in converted[path, role]]
                if role == "collision":
                    _replace_with_pieces(parents[holder], holder, is_urdf, files)
                else:
                    _set_mesh_reference(mesh, is_urdf, files[0])
            if scale != 1.0:
                _apply_scale(root, is_urdf, scale)
            tree.write(staging / model_file.name, xml_declaration=True, encoding="utf-8")
            (staging / _CLEANING_FILE).write_text("".join(f"{line}\n" for line in cleaning))
            try:
                staging.rename(target_dir)
            except OSError:  # another process prepared it first
                if not target.is_file():
                    raise
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    cleaning_file = target_dir / _CLEANING_FILE
    if cleaning_file.is_file():
        changes += cleaning_file.read_text().splitlines()
    warn_once(f"{shown} {collision}", f"object {name}: {shown} needed {', '.join(changes)}; "
              f"using the prepared copy {target} (your file is unchanged)")
    return PreparedModel(name, spec, None, str(target), tuple(changes))


def _model_from_mesh(mesh_file: Path, name: str, scale: float, mass_kg: float | None,
                     density_kg_m3: float | None) -> Path:
    """A one-body SDF model of a mesh file, in the cache (keyed by the mesh's
    content, ``scale``, mass and density): the mesh, scaled by ``scale``, as
    visual and collision geometry (no contact properties: the scenario's
    defaults apply), the body's origin the mesh's, and the inertia of the
    closed mesh (its convex hull's if it is open) at ``mass_kg`` [kg], or at
    ``density_kg_m3`` [kg/m^3] (default ``DEFAULT_DENSITY_KG_M3``) times its
    volume. Raises ValueError naming the object and the mesh for a mass or
    density that is not positive, or a mesh that cannot be read."""
    import trimesh

    for label, value in (("mass_kg", mass_kg), ("density_kg_m3", density_kg_m3)):
        if value is not None and not (np.isfinite(value) and value > 0):
            raise ValueError(f"object {name}: {label} is {value}; give a value > 0")
    try:
        pieces = _load_pieces(mesh_file)
    except ValueError as error:
        raise ValueError(f"object {name}: {error}; export the mesh again as "
                         f"{', '.join(MESH_SUFFIXES)}") from None
    mesh = trimesh.util.concatenate([piece.copy() for piece in pieces])
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    if not np.isfinite(mesh.vertices).all():
        raise ValueError(f"object {name}: mesh {mesh_file} has non-finite vertices; "
                         "export it again")
    mesh.apply_scale(scale)
    solid = mesh if mesh.is_watertight and mesh.is_winding_consistent else None
    if solid is not None and solid.volume < 0:
        solid = solid.copy()
        solid.invert()
    if solid is None or not solid.volume > 0:
        try:
            solid = mesh.convex_hull
        except Exception:  # noqa: BLE001 - qhull refuses flat or degenerate input
            solid = None
        if solid is None or not solid.volume > 0:
            raise ValueError(f"object {name}: mesh {mesh_file} encloses no volume (flat or "
                             "degenerate); give a closed mesh")
        warn_once(f"open {mesh_file}", f"object {name}: mesh {mesh_file} is not closed; its "
                  "inertia (and volume, for a density) is that of its convex hull")
    volume_m3 = float(solid.volume)
    if mass_kg is None:
        mass_kg = (density_kg_m3 or DEFAULT_DENSITY_KG_M3) * volume_m3
        if density_kg_m3 is None:
            warn_once(f"density {mesh_file}", (
                f"object {name}: no mass given for mesh {mesh_file}; {mass_kg:.3g} kg at "
                f"{DEFAULT_DENSITY_KG_M3:g} kg/m^3 (give mass_kg or density_kg_m3)"))
    com = np.asarray(solid.center_mass, dtype=float)
    # trimesh's inertia is about the centre of mass at density 1 (its mass
    # the volume): scaled to the object's mass.
    inertia = np.asarray(solid.moment_inertia, dtype=float) * (mass_kg / volume_m3)
    key = hashlib.sha256(f"{_PREPARATION_VERSION}\n{scale!r}\n{mass_kg!r}\n".encode())
    key.update(str(mesh_file).encode())
    key.update(mesh_file.read_bytes())
    stem = re.sub(r"[^A-Za-z0-9_]", "_", mesh_file.stem) or "mesh"
    target = cache_root() / "meshes" / f"{stem}-{key.hexdigest()[:20]}" / f"{stem}.sdf"
    if target.is_file():
        return target
    uri = str(mesh_file)
    scale_text = " ".join([f"{scale:.9g}"] * 3)
    geometry = (f"<geometry><mesh><uri>{_xml_text(uri)}</uri><scale>{scale_text}</scale>"
                "</mesh></geometry>")
    numbers = dict(zip(("ixx", "iyy", "izz"), np.diag(inertia), strict=True))
    numbers.update(ixy=inertia[0, 1], ixz=inertia[0, 2], iyz=inertia[1, 2])
    text = f"""<?xml version="1.0"?>
<!-- Made by fgm_drake from the mesh {_xml_text(uri)} (that file is unchanged). -->
<sdf version="1.9">
  <model name="{stem}">
    <link name="{stem}">
      <inertial>
        <pose>{" ".join(f"{v:.9g}" for v in com)} 0 0 0</pose>
        <mass>{mass_kg:.9g}</mass>
        <inertia>{"".join(f"<{k}>{v:.9g}</{k}>" for k, v in numbers.items())}</inertia>
      </inertial>
      <visual name="visual">{geometry}</visual>
      <collision name="collision">{geometry}</collision>
    </link>
  </model>
</sdf>
"""
    _ensure(target.parent)
    with tempfile.NamedTemporaryFile("w", dir=target.parent, suffix=".sdf", delete=False) as out:
        out.write(text)
    os.replace(out.name, target)
    return target


def _xml_text(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def _ensure(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    return path


# --- Inertia ------------------------------------------------------------------


def geometry_inertia(plant: MultibodyPlant, inspector: SceneGraphInspector,
                     body: RigidBody, mass_kg: float) -> SpatialInertia:
    """``M_BBo_B`` of the body's collision geometry, uniformly dense, with
    mass ``mass_kg`` [kg] (overlapping pieces count twice: an estimate)."""
    total = SpatialInertia.Zero()
    for geometry_id in plant.GetCollisionGeometriesForBody(body):
        shape = inspector.GetShape(geometry_id)
        X_BG = inspector.GetPoseInFrame(geometry_id)
        M_GGo_G = CalcSpatialInertia(shape, 1.0)
        M_BGo_B = M_GGo_G.ReExpress(X_BG.rotation())
        total += M_BGo_B.Shift(-X_BG.translation())
    if not total.get_mass() > 0:
        raise ValueError(f"body {body.name()} has no collision geometry with volume")
    return SpatialInertia(mass_kg, total.get_com(), total.get_unit_inertia())


def checked_inertia(plant: MultibodyPlant, inspector: SceneGraphInspector,
                    body: RigidBody) -> tuple[SpatialInertia, str | None]:
    """The body's inertia if it can be right, else its geometry's at the
    declared mass, with the reason it was replaced (None when kept).

    Cannot be right: not physically valid, or a rotational inertia about the
    centre of mass whose trace is more than ``INERTIA_TOLERANCE`` times off
    that of the collision geometry at the same mass.
    """
    declared = body.default_spatial_inertia()
    mass = declared.get_mass()
    if not (np.isfinite(mass) and mass > 0):
        raise ValueError(f"body {body.name()} declares mass {mass} kg; a free object needs a "
                         "positive mass")
    geometric = geometry_inertia(plant, inspector, body, mass)
    if not declared.IsPhysicallyValid():
        return geometric, "it is not physically valid"
    declared_trace = np.trace(declared.Shift(declared.get_com())
                              .CalcRotationalInertia().CopyToFullMatrix3())
    geometric_trace = np.trace(geometric.Shift(geometric.get_com())
                               .CalcRotationalInertia().CopyToFullMatrix3())
    ratio = declared_trace / geometric_trace
    if not (1.0 / INERTIA_TOLERANCE <= ratio <= INERTIA_TOLERANCE):
        return geometric, f"it is {ratio:.3g} times that of its collision geometry"
    return declared, None


# --- Placement ------------------------------------------------------------------


def _support(shape: Shape, R_WG: RotationMatrix, direction_W: np.ndarray) -> float:
    """How far the shape reaches from its own origin along the unit vector
    ``direction_W`` (world axes) when turned by ``R_WG`` [m]: the largest
    ``direction_W . p_GoP_W`` over its points P."""
    d = R_WG.inverse().multiply(direction_W)  # the direction in the shape's axes
    if isinstance(shape, Box):
        return float(np.abs(d) @ (np.array([shape.width(), shape.depth(), shape.height()]) / 2))
    if isinstance(shape, Sphere):
        return shape.radius()
    if isinstance(shape, Ellipsoid):
        return float(np.linalg.norm(d * [shape.a(), shape.b(), shape.c()]))
    if isinstance(shape, Cylinder):
        return float(abs(d[2]) * shape.length() / 2 + shape.radius() * np.hypot(d[0], d[1]))
    if isinstance(shape, Capsule):
        return float(abs(d[2]) * shape.length() / 2 + shape.radius())
    if isinstance(shape, Mesh | Convex):
        hull = shape.GetConvexHull()
        vertices = np.array([hull.vertex(i) for i in range(hull.num_vertices())])
        return float(np.max(vertices @ d))
    raise ValueError(f"cannot place an object with a {type(shape).__name__} collision shape")


def geometry_bounds(plant: MultibodyPlant, inspector: SceneGraphInspector, body: RigidBody,
                    R_WB: RotationMatrix) -> tuple[np.ndarray, np.ndarray]:
    """``(lower, upper)``: the world-aligned box around the body's collision
    geometry when the body is turned by ``R_WB``, relative to the body's
    origin [m] (each of shape (3,))."""
    axes = np.eye(3)
    lower, upper = np.full(3, np.inf), np.full(3, -np.inf)
    geometry_ids = plant.GetCollisionGeometriesForBody(body)
    if not geometry_ids:
        raise ValueError(f"body {body.name()} has no collision geometry to rest on the table")
    for geometry_id in geometry_ids:
        X_BG = inspector.GetPoseInFrame(geometry_id)
        R_WG = R_WB.multiply(X_BG.rotation())
        p_BoGo_W = R_WB.multiply(X_BG.translation())
        shape = inspector.GetShape(geometry_id)
        for i in range(3):
            upper[i] = max(upper[i], p_BoGo_W[i] + _support(shape, R_WG, axes[i]))
            lower[i] = min(lower[i], p_BoGo_W[i] - _support(shape, R_WG, -axes[i]))
    return lower, upper
