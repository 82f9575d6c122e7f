"""The development object sets of benchmarks/object_sets.py: the same bytes
every run, models Drake parses with one free body, concave meshes that are
really not convex, boxes that are, sizes and masses as stated."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

_SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "object_sets.py"


def _load_object_sets():
    spec = importlib.util.spec_from_file_location("object_sets", _SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("object_sets", module)
    spec.loader.exec_module(module)
    return module


object_sets = _load_object_sets()


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> dict[str, list[Path]]:
    out = tmp_path_factory.mktemp("object_sets")
    return {name: object_sets.generate(name, out) for name in object_sets.SETS}


def _mesh_of(sdf: Path) -> trimesh.Trimesh:
    """The model's mesh in metres, read back from the file the SDF names."""
    (mesh_file,) = [p for p in sdf.parent.iterdir() if p.suffix in (".obj", ".stl")]
    mesh = trimesh.load(str(mesh_file), force="mesh")
    if mesh_file.suffix == ".stl":
        assert "<scale>0.001 0.001 0.001</scale>" in sdf.read_text()
        mesh.apply_scale(0.001)
    else:
        assert "<scale>1 1 1</scale>" in sdf.read_text()
    return mesh


def test_sets_have_the_kinds_asked_for():
    names = {name: [k.name for k in kinds] for name, kinds in object_sets.SETS.items()}
    assert {"cube_30", "cube_45", "cube_60", "cube_80", "brick", "tall_60x60x200",
            "tall_60x75x200", "tall_165x55x180", "cylinder_65x120",
            "cylinder_65x250"} <= set(names["boxes"])
    assert len(names["concave"]) >= 8
    concave = object_sets.CONCAVE
    assert any(k.mesh == "stl_mm" for k in concave) and any(k.mesh == "obj" for k in concave)
    assert any(k.inertia for k in concave) and any(not k.inertia for k in concave)


def test_generator_writes_the_same_bytes_twice(tmp_path):
    for name in object_sets.SETS:
        first = object_sets.generate(name, tmp_path / "a")
        second = object_sets.generate(name, tmp_path / "b")
        assert [p.relative_to(tmp_path / "a") for p in first] == \
               [p.relative_to(tmp_path / "b") for p in second]
        files = sorted(p.relative_to(tmp_path / "a" / name)
                       for p in (tmp_path / "a" / name).rglob("*") if p.is_file())
        assert len(files) == 2 * len(object_sets.SETS[name])  # an SDF and a mesh each
        for relative in files:
            assert (tmp_path / "a" / name / relative).read_bytes() == \
                   (tmp_path / "b" / name / relative).read_bytes(), relative


def test_unknown_set_is_an_error_naming_the_sets(tmp_path):
    with pytest.raises(ValueError, match="boxes, concave"):
        object_sets.generate("spheres", tmp_path)


def test_sizes_masses_and_graspable_width(generated):
    for name, kinds in object_sets.SETS.items():
        for kind, sdf in zip(kinds, generated[name], strict=True):
            mesh = _mesh_of(sdf)
            assert mesh.is_watertight and mesh.volume > 0, kind.name
            np.testing.assert_allclose(mesh.extents, kind.size_m, atol=5e-4, err_msg=kind.name)
            lo, hi = mesh.bounds
            assert abs(lo[2]) < 1e-6, kind.name  # the base on z = 0
            np.testing.assert_allclose((lo + hi)[:2] / 2, 0.0, atol=1e-6, err_msg=kind.name)
            # Across its narrow side (or a part of it: a handle, a rim, a
            # pipe) within the 10 cm gripper's reach from above.
            assert min(kind.size_m[:2]) <= 0.08, kind.name
            assert 0.05 <= kind.mass_kg <= 0.4, kind.name


def test_concave_meshes_are_not_convex_and_boxes_are(generated):
    for kind, sdf in zip(object_sets.BOXES, generated["boxes"], strict=True):
        mesh = _mesh_of(sdf)
        assert kind.convex
        assert mesh.volume / mesh.convex_hull.volume > 0.999, kind.name
    for kind, sdf in zip(object_sets.CONCAVE, generated["concave"], strict=True):
        mesh = _mesh_of(sdf)
        assert not kind.convex
        # Clearly below the hull: the cavity, hole or step is there.
        assert mesh.volume / mesh.convex_hull.volume < 0.7, kind.name
        if kind.mesh == "obj":  # one surface, not convex pieces (no "o" groups)
            assert "\no " not in sdf.with_suffix(".obj").read_text(), kind.name


def test_each_model_parses_in_drake_with_one_free_body(generated):
    """The SDF as written: one model, one free body, the declared mass; the
    inertia as declared, or SDFormat's default where it is left out. (STL
    meshes are the project's to convert: object_models prepares them.)"""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    for name, kinds in object_sets.SETS.items():
        for kind, sdf in zip(kinds, generated[name], strict=True):
            plant = MultibodyPlant(0.0)
            (model,) = Parser(plant).AddModels(str(sdf))
            plant.Finalize()
            bodies = plant.GetBodyIndices(model)
            assert len(bodies) == 1 and plant.GetFloatingBaseBodies() == set(bodies), kind.name
            body = plant.get_body(bodies[0])
            assert body.default_mass() == pytest.approx(kind.mass_kg), kind.name
            inertia = body.default_spatial_inertia()
            if kind.inertia:
                mesh = _mesh_of(sdf)
                np.testing.assert_allclose(inertia.get_com(), mesh.center_mass, atol=1e-6)
                assert inertia.IsPhysicallyValid(), kind.name
            else:
                # SDFormat's default: 1 kg m^2 about each axis, which the
                # project replaces by the geometry's.
                rotational = inertia.CalcRotationalInertia().CopyToFullMatrix3()
                np.testing.assert_allclose(np.diag(rotational), 1.0)


def test_obj_models_parse_with_their_geometry(generated):
    """Drake registers the OBJ models' meshes (metres) for contact and
    rendering as they are; the mesh's hull spans the stated size."""
    from pydrake.geometry import Role
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    for name, kinds in object_sets.SETS.items():
        for kind, sdf in zip(kinds, generated[name], strict=True):
            if kind.mesh != "obj":
                continue
            builder = DiagramBuilder()
            plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
            (model,) = Parser(plant).AddModels(str(sdf))
            plant.Finalize()
            inspector = scene_graph.model_inspector()
            (body,) = plant.GetBodyIndices(model)
            frame = plant.GetBodyFrameIdOrThrow(body)
            assert len(inspector.GetGeometries(frame, Role.kProximity)) == 1, kind.name
            assert len(inspector.GetGeometries(frame, Role.kPerception)) == 1, kind.name
            (geometry,) = inspector.GetGeometries(frame, Role.kProximity)
            hull = inspector.GetShape(geometry).GetConvexHull()
            vertices = np.array([hull.vertex(i) for i in range(hull.num_vertices())])
            np.testing.assert_allclose(np.ptp(vertices, axis=0), kind.size_m, atol=5e-4,
                                       err_msg=kind.name)


def test_stl_in_millimetres_reaches_drake_in_metres(generated, tmp_path, monkeypatch):
    """The project converts a model's STL (here the brick's, millimetres,
    scaled 0.001 by its SDF) and Drake collides it at its size in metres."""
    from pydrake.geometry import Role
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from fgm_drake.systems.object_models import prepare_model

    monkeypatch.setenv("FGM_DRAKE_CACHE", str(tmp_path / "cache"))
    ((kind, sdf),) = [(k, p) for k, p in zip(object_sets.BOXES, generated["boxes"], strict=True)
                      if k.name == "brick"]
    assert kind.mesh == "stl_mm"
    prepared = prepare_model(str(sdf))
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    (model,) = Parser(plant).AddModels(prepared.file_name)
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    (body,) = plant.GetBodyIndices(model)
    geometries = inspector.GetGeometries(plant.GetBodyFrameIdOrThrow(body), Role.kProximity)
    vertices = np.concatenate([
        [hull.vertex(i) for i in range(hull.num_vertices())]
        for hull in (inspector.GetShape(g).GetConvexHull() for g in geometries)])
    np.testing.assert_allclose(np.ptp(vertices, axis=0), kind.size_m, atol=5e-4)
