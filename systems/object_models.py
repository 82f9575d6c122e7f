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
- a ``scale`` other than 1 is applied to a copy of the model in that cache
  (meshes, primitive sizes, poses; inertia by scale squared, the declared
  mass kept);
- an inertia that cannot be right is replaced by that of the collision
  geometry at the declared mass (:func:`checked_inertia`);
- :func:`geometry_bounds` lets the station put the lowest point of the
  collision geometry, not the model's origin, on the table.

A model that needs none of this is parsed from the user's file as it is.
"""

from __future__ import annotations

import copy
import hashlib
import logging
import os
import shutil
import tempfile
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
# An inertia this many times off that of its geometry cannot be right.
INERTIA_TOLERANCE = 10.0
# Bumped whenever preparation changes, so old cache entries are not reused.
_PREPARATION_VERSION = "6"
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
    raise ValueError(
        f"unknown object {spec!r}: give one of {', '.join(sorted(catalogue))} "
        "or the path of an .sdf/.urdf file"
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
    size = np.linalg.norm(np.ptp(vertices, axis=0))
    return len(vertices) > 1 and bool(cKDTree(vertices).query_pairs(WELD_TOLERANCE * size))


def _mesh_fix(path: Path, role: str) -> str | None:
    """What a mesh needs before Drake can use it in ``role``: None (nothing),
    "normals", "pieces" (one geometry per piece, close vertices welded) or
    "convert". Raises ValueError for a file no one can read."""
    suffix = path.suffix.lower()
    if not path.is_file():
        raise ValueError(f"mesh file {path} does not exist")
    if suffix == ".obj":
        if role == "visual":
            return None if _obj_has_normals(path) else "normals"
        return "pieces" if _needs_pieces(path) else None
    allowed = RENDER_MESH_SUFFIXES if role == "visual" else CONTACT_MESH_SUFFIXES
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


def _export_obj(mesh, target: Path) -> None:
    import trimesh

    text, files = trimesh.exchange.obj.export_obj(
        mesh, include_normals=True, include_texture=True, return_texture=True,
        mtl_name=f"{target.stem}.mtl")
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


def _write_collision_objs(source: Path, target: Path) -> list[Path]:
    """``source`` as one OBJ per piece (``target`` stem + index), each with
    close vertices welded (``WELD_TOLERANCE``) and degenerate faces dropped,
    so that contact sees the pieces, not their common hull."""
    loaded = _load_pieces(source)
    size = np.linalg.norm(np.ptp(np.vstack([piece.vertices for piece in loaded]), axis=0))
    digits = int(np.ceil(-np.log10(WELD_TOLERANCE * size)))
    pieces = []
    for piece in loaded:
        piece = piece.copy()
        piece.merge_vertices(digits_vertex=digits)
        piece.update_faces(piece.nondegenerate_faces())
        if len(piece.faces) < 4:  # a stray face or two: no volume to collide with
            continue
        path = target.with_name(f"{target.stem}_{len(pieces):02d}.obj")
        _export_obj(piece, path)
        pieces.append(path)
    if not pieces:
        raise ValueError(f"collision mesh {source} has no piece with a volume")
    return pieces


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


def _content_key(model_file: Path, meshes: list[Path], scale: float) -> str:
    digest = hashlib.sha256(f"{_PREPARATION_VERSION}\n{scale!r}\n".encode())
    for path in (model_file, *meshes):
        digest.update(str(path).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:20]


def prepare_model(spec: str, scale: float = 1.0, name: str | None = None) -> PreparedModel:
    """Resolves an object and prepares what Drake needs of it (see the module
    docstring). Raises ValueError naming the file for anything unusable."""
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"object {spec!r}: scale must be > 0, got {scale}")
    resolved_name, location = resolve_object(spec)
    name = name or resolved_name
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
        fixes.append((holder, mesh, role, path, _mesh_fix(path, role)))
    changes = sorted({f"{fix} {path.name}" for *_, path, fix in fixes if fix})
    if scale != 1.0:
        changes.append(f"scale {scale:g}")
    if not changes:
        return PreparedModel(name, spec, url, file_name)

    key = _content_key(model_file, sorted({path for *_, path, _ in fixes}), scale)
    target_dir = cache_root() / "models" / f"{model_file.stem}-{key}"
    target = target_dir / model_file.name
    if not target.is_file():
        staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=_ensure(target_dir.parent)))
        try:
            converted: dict[tuple[Path, str], list[Path]] = {}
            parents = {child: parent for parent in root.iter() for child in parent}
            for holder, mesh, role, path, fix in fixes:
                if not fix:
                    _set_mesh_reference(mesh, is_urdf, path.resolve())
                    continue
                if (path, role) not in converted:
                    target_file = staging / f"{len(converted):02d}_{role}_{path.stem}.obj"
                    write = _write_visual_obj if role == "visual" else _write_collision_objs
                    converted[path, role] = write(path, target_file)
                files = [target_dir / f.name for f in converted[path, role]]
                if role == "collision":
                    _replace_with_pieces(parents[holder], holder, is_urdf, files)
                else:
                    _set_mesh_reference(mesh, is_urdf, files[0])
            if scale != 1.0:
                _apply_scale(root, is_urdf, scale)
            tree.write(staging / model_file.name, xml_declaration=True, encoding="utf-8")
            try:
                staging.rename(target_dir)
            except OSError:  # another process prepared it first
                if not target.is_file():
                    raise
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    warn_once(str(model_file), f"object {name}: {model_file} needed {', '.join(changes)}; "
               f"using the prepared copy {target} (your file is unchanged)")
    return PreparedModel(name, spec, None, str(target), tuple(changes))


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
