"""Object models made by others: each known defect reproduced by a small
fixture (tests/data/third_party) and shown handled, with the real Drake
parser, renderer and contact solver."""

import hashlib
import logging
import shutil
from pathlib import Path

import numpy as np
import pytest
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.geometry import Role
from pydrake.math import RotationMatrix
from pydrake.systems.analysis import Simulator

from fgm_drake.models.dimensions import TABLE_TOP_Z_M
from fgm_drake.systems.object_models import (
    geometry_bounds,
    object_catalogue,
    prepare_model,
)
from fgm_drake.systems.scenario import ObjectModel, Scenario, load_scenario, with_changes
from fgm_drake.systems.station import MakeGraspStation, sample_object_pose

ROOT = Path(__file__).resolve().parents[1]
BLOB = ROOT / "tests" / "data" / "third_party" / "blob"
# The fixture: two 2 cm cubes side by side, 4 x 2 x 2 cm, origin at the centre.
BLOB_HALF_HEIGHT_M = 0.01


@pytest.fixture(autouse=True)
def model_cache(tmp_path, monkeypatch):
    """Each test prepares into a cache of its own."""
    monkeypatch.setenv("FGM_DRAKE_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


@pytest.fixture
def blob(tmp_path) -> Path:
    """A private copy of the fixture (its own path, so warnings are fresh)."""
    target = tmp_path / "user_models" / "blob"
    shutil.copytree(BLOB, target)
    return target / "blob.urdf"


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return load_scenario(ROOT / "scenarios" / "paper.yaml", "table2")


def _digest(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


def _settle(station, context, seconds=1.5):
    simulator = Simulator(station, context)
    simulator.Initialize()
    simulator.AdvanceTo(seconds)
    return simulator


def test_obj_without_normals_renders_and_user_files_stay(blob, scenario, model_cache, caplog):
    before = _digest(blob.parent)
    with caplog.at_level(logging.WARNING):
        station = MakeGraspStation(scenario, str(blob))
        MakeGraspStation(scenario, str(blob))  # a second build warns no more
    warnings = [r.getMessage() for r in caplog.records if "needed normals" in r.getMessage()]
    assert len(warnings) == 1 and str(blob) in warnings[0]
    assert _digest(blob.parent) == before
    assert Path(station.object.model.file_name).is_relative_to(model_cache)
    context = station.create_context()
    station.set_object_pose(context, sample_object_pose(station, np.random.default_rng(0)))
    view = station.capture(context)
    object_pixels = station.object_mask(view)
    assert object_pixels.sum() > 100
    # Rendered in the file's blue, not missing or grey.
    blue = view.color[object_pixels].mean(axis=0)
    assert blue[2] > blue[0] + 40


def test_our_own_models_are_parsed_as_they_are():
    for name in object_catalogue():
        prepared = prepare_model(name)
        assert prepared.changes == () and prepared.url == object_catalogue()[name]


def test_pieces_become_separate_collision_geometries(blob, scenario):
    station = MakeGraspStation(scenario, str(blob))
    geometries = station.plant.GetCollisionGeometriesForBody(station.object.body)
    assert len(geometries) == 2  # one per cube, not the hull of both
    assert "pieces blob.obj" in station.object.model.changes


def test_models_without_contact_properties_get_the_scenario_defaults(blob, scenario):
    station = MakeGraspStation(scenario, str(blob))
    context = station.create_context()
    # The defaults are filled in the context's geometry, not the model's.
    inspector = station.scene_graph.get_query_output_port().Eval(
        station.scene_graph.GetMyContextFromRoot(context)).inspector()
    defaults = scenario.scene_graph_config.default_proximity_properties
    for geometry_id in station.plant.GetCollisionGeometriesForBody(station.object.body):
        properties = inspector.GetProximityProperties(geometry_id)
        # (Friction is not among them: Drake's parsers give mu = 1 to a
        # collision that declares none.)
        assert (properties.GetProperty("hydroelastic", "hydroelastic_modulus")
                == defaults.hydroelastic_modulus)
    # ... and rest on the table with a hydroelastic patch, not one point.
    station.set_object_pose(context, station.resting_pose(0.7, 0.2, 0.3))
    _settle(station, context, 0.5)
    contacts = station.port("plant.contact_results").Eval(context)
    assert contacts.num_hydroelastic_contacts() >= 1
    assert contacts.num_point_pair_contacts() == 0


def test_what_a_model_declares_is_kept(scenario):
    station = MakeGraspStation(scenario, "wrench")  # declares mu 0.8 on its pieces
    inspector = station.scene_graph.model_inspector()
    frictions = {inspector.GetProximityProperties(g).GetProperty("material", "coulomb_friction")
                 .static_friction()
                 for g in inspector.GetAllGeometryIds(Role.kProximity)
                 if inspector.GetName(g).startswith("wrench")}
    assert frictions == {0.8}


def test_absurd_inertia_is_replaced_with_a_warning(blob, scenario, caplog):
    with caplog.at_level(logging.WARNING):
        station = MakeGraspStation(scenario, str(blob))
    assert any("blob_link" in r.getMessage() and "cannot be right" in r.getMessage()
               for r in caplog.records)
    inertia = station.object.inertia
    assert inertia.get_mass() == pytest.approx(0.1)
    # A uniform 4 x 2 x 2 cm box of 0.1 kg (two cubes): I_xx = m (b^2 + c^2) / 12.
    expected = 0.1 / 12 * np.array([0.02**2 + 0.02**2, 0.04**2 + 0.02**2, 0.04**2 + 0.02**2])
    moments = np.diag(inertia.CalcRotationalInertia().CopyToFullMatrix3())
    np.testing.assert_allclose(moments, expected, rtol=1e-6)
    context = station.create_context()
    simulated = station.object.body.CalcSpatialInertiaInBodyFrame(
        station.plant.GetMyContextFromRoot(context))
    np.testing.assert_allclose(simulated.CopyToFullMatrix6(), inertia.CopyToFullMatrix6())
    kept = MakeGraspStation(with_changes(scenario, object_inertia="file"), str(blob))
    np.testing.assert_allclose(
        np.diag(kept.object.inertia.CalcRotationalInertia().CopyToFullMatrix3()), 1.0)


def test_invalid_inertia_is_replaced(blob, scenario):
    text = blob.read_text().replace('izz="1"', 'izz="0"')  # as pybullet's ship
    blob.write_text(text)
    station = MakeGraspStation(scenario, str(blob))
    assert station.object.inertia.IsPhysicallyValid()
    assert station.object.inertia.CalcRotationalInertia().CopyToFullMatrix3()[2, 2] > 0


def test_centre_origin_rests_on_the_table_by_its_geometry(blob, scenario):
    station = MakeGraspStation(scenario, str(blob))
    X_WO = sample_object_pose(station, np.random.default_rng(3))
    assert X_WO.translation()[2] == pytest.approx(TABLE_TOP_Z_M + BLOB_HALF_HEIGHT_M, abs=1e-3)
    context = station.create_context()
    station.set_object_pose(context, X_WO)
    _settle(station, context)
    assert station.object_pose(context).translation()[2] == pytest.approx(
        TABLE_TOP_Z_M + BLOB_HALF_HEIGHT_M, abs=1e-3)
    origin_on_table = with_changes(scenario)
    origin_on_table.placement.support = "origin"
    by_origin = MakeGraspStation(origin_on_table, str(blob))
    assert by_origin.resting_pose(0.7, 0.2, 0.0).translation()[2] == pytest.approx(
        TABLE_TOP_Z_M, abs=1e-3)


def test_lowest_point_of_turned_geometry(blob, scenario):
    station = MakeGraspStation(scenario, str(blob))
    inspector = station.scene_graph.model_inspector()
    # On its end (x up) the 4 cm length stands: 2 cm below the centre.
    R_end = RotationMatrix.MakeYRotation(np.pi / 2)
    lower, _ = geometry_bounds(station.plant, inspector, station.object.body, R_end)
    assert -lower[2] == pytest.approx(0.02)


def test_random_resting_faces(blob, scenario):
    random_faces = with_changes(scenario)
    random_faces.placement.resting_face = "random"
    station = MakeGraspStation(random_faces, str(blob))
    heights = set()
    for seed in range(12):
        X_WO = sample_object_pose(station, np.random.default_rng(seed))
        heights.add(round(X_WO.translation()[2] - TABLE_TOP_Z_M - 5e-4, 4))
    assert heights == {0.01, 0.02}  # lying (1 cm half height) or on end (2 cm)


def test_scale_is_applied_without_editing_the_file(blob, scenario):
    before = _digest(blob.parent)
    station = MakeGraspStation(scenario, ObjectModel(file=str(blob), scale=0.5, name="half"))
    assert _digest(blob.parent) == before
    assert station.object.name == "half"
    X_WO = station.resting_pose(0.7, 0.2, 0.0)
    assert X_WO.translation()[2] == pytest.approx(TABLE_TOP_Z_M + BLOB_HALF_HEIGHT_M / 2,
                                                  abs=1e-3)
    assert station.object.inertia.get_mass() == pytest.approx(0.1)  # the declared mass


def test_scaled_sdf_primitives(tmp_path, scenario):
    sdf = tmp_path / "stick.sdf"
    sdf.write_text("""<?xml version="1.0"?>
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="stick">
    <link name="stick">
      <inertial><mass>0.05</mass>
        <inertia><ixx>1e-5</ixx><iyy>1e-5</iyy><izz>1e-6</izz>
          <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>
      <visual name="v"><pose>0 0 0.01 0 0 0</pose>
        <geometry><box><size>0.1 0.02 0.02</size></box></geometry></visual>
      <collision name="c"><pose>0 0 0.01 0 0 0</pose>
        <geometry><box><size>0.1 0.02 0.02</size></box></geometry></collision>
    </link>
  </model>
</sdf>
""")
    station = MakeGraspStation(scenario, ObjectModel(file=str(sdf), scale=2.0))
    inspector = station.scene_graph.model_inspector()
    (geometry,) = station.plant.GetCollisionGeometriesForBody(station.object.body)
    box = inspector.GetShape(geometry)
    assert (box.width(), box.depth(), box.height()) == pytest.approx((0.2, 0.04, 0.04))
    assert inspector.GetPoseInFrame(geometry).translation()[2] == pytest.approx(0.02)


@pytest.mark.parametrize("suffix", ["stl", "ply", "dae", "glb", "off"])
def test_meshes_drake_cannot_read_are_converted(tmp_path, scenario, suffix):
    import trimesh

    trimesh.creation.box((0.03, 0.02, 0.02)).export(tmp_path / f"brick.{suffix}")
    urdf = tmp_path / "brick.urdf"
    urdf.write_text(BLOB.joinpath("blob.urdf").read_text()
                    .replace('filename="blob.obj" scale="0.01 0.01 0.01"',
                             f'filename="brick.{suffix}"'))
    station = MakeGraspStation(scenario, str(urdf))
    assert {f"convert brick.{suffix}"} <= set(station.object.model.changes)
    context = station.create_context()
    station.set_object_pose(context, station.resting_pose(0.68, 0.2, 0.0))
    assert station.object_mask(station.capture(context)).sum() > 50


@pytest.mark.parametrize("mesh, message", [
    ("missing.obj", "missing.obj does not exist"),
    ("brick.xyz", r"brick.xyz is a .xyz file, which Drake cannot use.*\.obj, \.gltf"),
])
def test_unusable_meshes_are_errors_naming_the_file(tmp_path, scenario, mesh, message):
    (tmp_path / "brick.xyz").write_text("0 0 0\n")
    urdf = tmp_path / "bad.urdf"
    urdf.write_text(BLOB.joinpath("blob.urdf").read_text().replace("blob.obj", mesh))
    with pytest.raises(ValueError, match=message):
        MakeGraspStation(scenario, str(urdf))


def test_unreadable_model_is_an_error(tmp_path, scenario):
    urdf = tmp_path / "broken.urdf"
    urdf.write_text("<robot name='x'><link name='a'>")
    with pytest.raises(ValueError, match="cannot read object model .*broken.urdf"):
        MakeGraspStation(scenario, str(urdf))


def test_scenario_objects_mix_names_and_entries():
    text = """
objects: [glue, {file: tests/data/third_party/blob/blob.urdf, scale: 0.5},
          {file: tests/data/third_party/blob/blob.urdf, name: blob_full}]
"""
    scenario = yaml_load_typed(schema=Scenario, data=text, defaults=Scenario())
    scenario.validate()
    assert scenario.object_labels() == ["glue", "blob", "blob_full"]
    assert scenario.object_models()[1].scale == 0.5
    again = yaml_load_typed(schema=Scenario, data=yaml_dump_typed(scenario), defaults=Scenario())
    assert again.object_models() == scenario.object_models()


def test_scenario_rejects_duplicate_names_and_bad_scales():
    with pytest.raises(ValueError, match="names 'blob' twice"):
        Scenario(objects=["a/blob.urdf", ObjectModel(file="b/blob.urdf")]).validate()
    with pytest.raises(ValueError, match="scale -1"):
        Scenario(objects=[ObjectModel(file="b/blob.urdf", scale=-1)]).validate()


def test_an_origin_off_the_footprint_puts_the_footprint_at_the_sampled_place(blob, scenario):
    text = blob.read_text().replace('<origin rpy="0 0 0" xyz="0 0 0"/>\n      <geometry>',
                                    '<origin rpy="0 0 0" xyz="0.3 0 0"/>\n      <geometry>')
    blob.write_text(text)  # geometry 30 cm beside the origin, as pybullet's teddy has it
    station = MakeGraspStation(scenario, str(blob))
    X_WO = station.resting_pose(0.7, 0.2, 0.0)
    np.testing.assert_allclose(X_WO.translation()[:2], [0.4, 0.2], atol=1e-6)
    # An origin over the footprint stays where it was sampled.
    np.testing.assert_allclose(
        MakeGraspStation(scenario, "hammer").resting_pose(0.7, 0.2, 1.0).translation()[:2],
        [0.7, 0.2])


# --- Meshes as CAD programs and scanners write them -----------------------------

# A 40 x 30 x 20 mm part, its origin at the centre, written in millimetres
# and single precision (as STL stores them) and scaled by 1e-3 in the SDF.
PART_MM = np.array([40.0, 30.0, 20.0])


def _cad_part_mesh() -> tuple[np.ndarray, np.ndarray]:
    """``(vertices [mm] float32, faces)`` of a box as CAD exports leave one:
    each bottom edge carries two more vertices, which the bottom's
    triangles use and the side's do not (a T-junction), closed by zero-area
    faces along the edge; every vertex is repeated per face (duplicates).
    The part is turned 0.3 rad about z in its file, so that single
    precision puts the edge vertices a few nanometres off their edge: hull
    vertices a hair outside the hull's edges."""
    half = PART_MM / 2
    corners = [(-1, -1), (1, -1), (1, 1), (-1, 1)]  # counter-clockwise from above
    bottom, edge_points = [], []
    for (ax, ay), (bx, by) in zip(corners, corners[1:] + corners[:1], strict=True):
        a = np.array([ax * half[0], ay * half[1], -half[2]])
        b = np.array([bx * half[0], by * half[1], -half[2]])
        bottom.append(a)
        edge_points.append([a + t * (b - a) for t in (1 / 3, 2 / 3)])
    top = [np.array([x * half[0], y * half[1], half[2]]) for x, y in corners]
    centre = np.array([0.0, 0.0, -half[2]])
    vertices = [*bottom, *top, centre]
    ring, chains = [], []  # the bottom's boundary; per edge (A, M1, M2, B)
    for i in range(4):
        m = [len(vertices), len(vertices) + 1]
        vertices += edge_points[i]
        ring += [i, *m]
        chains.append((i, *m, (i + 1) % 4))
    faces = []
    for k in range(len(ring)):  # bottom: a fan about its centre, facing down
        faces.append((8, ring[(k + 1) % len(ring)], ring[k]))
    faces += [(4, 5, 6), (4, 6, 7)]  # top
    for i, (a, m1, m2, b) in enumerate(chains):
        at, bt = 4 + i, 4 + (i + 1) % 4
        faces += [(a, b, bt), (a, bt, at)]  # the side, over the whole edge A-B
        faces += [(a, m1, m2), (a, m2, b)]  # zero-area faces closing the T-junction
    R = RotationMatrix.MakeZRotation(0.3).matrix()
    vertices = (np.array(vertices) @ R.T).astype(np.float32)
    faces = np.array(faces)
    return vertices[faces.reshape(-1)], np.arange(faces.size).reshape(-1, 3)


def _write_cad_part(folder: Path, suffix: str) -> Path:
    """The part as ``part.<suffix>`` (OBJ or binary STL) in an SDF with no
    contact properties and no inertia, as CAD-style models come."""
    import trimesh

    folder.mkdir(parents=True, exist_ok=True)
    vertices, faces = _cad_part_mesh()
    if suffix == "obj":  # with normals, so that Drake's renderer takes it as it is
        normals = trimesh.Trimesh(vertices, faces, process=False).face_normals
        (folder / "part.obj").write_text(
            "".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in vertices.tolist())
            + "".join(f"vn {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in normals)
            + "".join(f"f {a + 1}//{i + 1} {b + 1}//{i + 1} {c + 1}//{i + 1}\n"
                      for i, (a, b, c) in enumerate(faces)))
    else:
        trimesh.Trimesh(vertices, faces, process=False).export(folder / f"part.{suffix}")
    mesh = f"<mesh><uri>part.{suffix}</uri><scale>0.001 0.001 0.001</scale></mesh>"
    sdf = folder / "part.sdf"
    sdf.write_text(f"""<?xml version="1.0"?>
<sdf version="1.9">
  <model name="part">
    <link name="part">
      <inertial><mass>0.05</mass></inertial>
      <visual name="visual"><geometry>{mesh}</geometry></visual>
      <collision name="collision"><geometry>{mesh}</geometry></collision>
    </link>
  </model>
</sdf>
""")
    return sdf


def _rest_on_the_table(station, seconds=0.2):
    """Puts the object on the table and simulates; returns the context."""
    context = station.create_context()
    station.set_object_pose(context, station.resting_pose(0.7, 0.2, 0.4))
    _settle(station, context, seconds)
    return context


def test_unprepared_cad_mesh_breaks_hydroelastic_contact(tmp_path, scenario, monkeypatch):
    """The fixture is real: parsed as the user wrote it, Drake's
    hydroelastic contact with the table refuses its convex hull."""
    import fgm_drake.systems.station as station_module
    from fgm_drake.systems.object_models import PreparedModel

    sdf = _write_cad_part(tmp_path / "part", "obj")
    monkeypatch.setattr(station_module, "prepare_object",
                        lambda model, collision: PreparedModel("part", model.file, None,
                                                               model.file))
    station = MakeGraspStation(scenario, str(sdf))
    with pytest.raises(RuntimeError, match="Cannot instantiate plane from normal"):
        _rest_on_the_table(station)


@pytest.mark.parametrize("suffix", ["obj", "stl"])
def test_cad_mesh_is_cleaned_and_rests_on_the_table(tmp_path, scenario, suffix):
    sdf = _write_cad_part(tmp_path / "part", suffix)
    station = MakeGraspStation(scenario, str(sdf))
    context = _rest_on_the_table(station)
    contacts = station.port("plant.contact_results").Eval(context)
    assert contacts.num_hydroelastic_contacts() >= 1
    assert contacts.num_point_pair_contacts() == 0
    # It rests on its bottom, 10 mm under its centre.
    assert station.object_pose(context).translation()[2] == pytest.approx(
        TABLE_TOP_Z_M + PART_MM[2] / 2000, abs=1e-3)


def _collision_meshes(prepared) -> list:
    """The collision meshes of a prepared copy, as trimeshes, in file order."""
    import trimesh

    folder = Path(prepared.file_name).parent
    paths = sorted(folder.glob("*_collision_*.obj"), key=lambda p: int(p.stem.rsplit("_", 1)[1]))
    return [trimesh.load(path, process=False, force="mesh") for path in paths]


def test_cleaning_keeps_the_part_watertight_in_place_and_says_what_it_did(tmp_path):
    import trimesh
    from pydrake.geometry import Mesh

    from fgm_drake.systems.object_models import _hull_slivers, _zero_area

    vertices, faces = _cad_part_mesh()
    part = trimesh.Trimesh(vertices, faces, process=False)
    part.merge_vertices()
    assert part.is_watertight and len(part.vertices) == 17 and len(part.faces) == 30
    assert _zero_area(part, 50.0).sum() == 8
    sdf = _write_cad_part(tmp_path / "part", "obj")
    # The file as written: Drake's hull of it has faces its contact refuses.
    assert _hull_slivers(Mesh(str(sdf.with_suffix(".obj")), 0.001))[1]
    prepared = prepare_model(str(sdf))
    (report,) = [c for c in prepared.changes if c.startswith("cleaned")]
    assert report.startswith("cleaned part.obj (merged 73 duplicate vertices; removed 8 "
                             "zero-area faces by turning the edge they lie along; moved ")
    (cleaned,) = _collision_meshes(prepared)
    # One vertex per corner, no zero-area face, still closed; the same place and size.
    assert (len(cleaned.vertices), len(cleaned.faces)) == (17, 30)
    assert cleaned.is_watertight and cleaned.is_winding_consistent
    assert not _zero_area(cleaned, 50.0).any()
    np.testing.assert_allclose(cleaned.bounds, part.bounds, atol=1e-6)  # [mm]
    assert cleaned.volume == pytest.approx(part.volume, rel=1e-7)
    assert not _hull_slivers(Mesh(str(Path(prepared.file_name).parent
                                      / "00_collision_part_00.obj"), 0.001))[1]


def _third_party_development_set() -> list[Path]:
    """The development objects benchmarks/third_party.py copied (ids not
    ending in 0; never the held-back ones), where it has run."""
    folder = Path.home() / ".cache" / "fgm_drake" / "third_party" / "development_scale0.010"
    return sorted(p for p in folder.glob("*/*.urdf") if not p.stem.endswith("0"))


def _source_pieces(urdf: Path) -> list:
    from fgm_drake.systems.object_models import _load_pieces

    return _load_pieces(urdf.with_suffix(".obj"))


def test_clean_meshes_are_left_as_they_are(blob, tmp_path):
    """Cleaning changes nothing in a mesh with nothing to clean: the same
    vertices and faces, and nothing reported."""
    import trimesh

    prepared = prepare_model(str(blob))
    assert not [c for c in prepared.changes if c.startswith("clean")]
    assert ([(len(m.vertices), len(m.faces)) for m in _collision_meshes(prepared)]
            == [(len(m.vertices), len(m.faces)) for m in _source_pieces(blob)])
    shapes = {
        "box": trimesh.creation.box((0.04, 0.03, 0.02)),
        "cylinder": trimesh.creation.cylinder(0.02, 0.25, sections=32),
        "ring": trimesh.creation.annulus(0.015, 0.03, 0.02, sections=32),
        "plate": trimesh.creation.box((0.12, 0.08, 0.003)),
    }
    for name, shape in shapes.items():
        shape.export(tmp_path / f"{name}.stl")  # STL: every vertex once per face
        urdf = tmp_path / f"{name}.urdf"
        urdf.write_text(BLOB.joinpath("blob.urdf").read_text()
                        .replace('filename="blob.obj" scale="0.01 0.01 0.01"',
                                 f'filename="{name}.stl"'))
        # The hull: the ring is not convex, and cleaning alone is checked here.
        prepared = prepare_model(str(urdf), collision="hull")
        assert not [c for c in prepared.changes if c.startswith("clean")], name
        (mesh,) = _collision_meshes(prepared)
        assert (len(mesh.vertices), len(mesh.faces)) == (len(shape.vertices),
                                                         len(shape.faces)), name


@pytest.mark.slow
@pytest.mark.skipif(not _third_party_development_set(),
                    reason="no third-party development set (python benchmarks/third_party.py "
                           "fetches it)")
def test_third_party_development_objects_are_not_cleaned():
    """No stored outcome of the development set moves: its meshes need no
    cleaning, and their prepared pieces are those of the files."""
    for urdf in _third_party_development_set():
        prepared = prepare_model(str(urdf))
        assert not [c for c in prepared.changes if c.startswith("clean")], urdf
        meshes = _collision_meshes(prepared)
        if meshes:  # split into its pieces (else the file itself is used)
            pieces = [p for p in _source_pieces(urdf) if len(p.faces) >= 4]
            assert ([(len(m.vertices), len(m.faces)) for m in meshes]
                    == [(len(p.vertices), len(p.faces)) for p in pieces]), urdf


def _write_cut_corner_box(folder: Path) -> Path:
    """A 4 x 3 x 2 cm box whose bottom corner is cut by a triangle 7
    micrometres wide (as a scanner or a fillet leaves one): a convex hull
    face too small for Drake's hydroelastic contact, whose vertices are too
    far apart to be welded."""
    import trimesh

    folder.mkdir(parents=True, exist_ok=True)
    box = trimesh.creation.box((0.04, 0.03, 0.02))
    corner = box.vertices[0]  # (-x, -y, -z)
    cut = corner + 5e-6 * np.eye(3)
    trimesh.Trimesh(np.vstack([box.vertices[1:], cut])).convex_hull.export(folder / "cut.obj")
    urdf = folder / "cut.urdf"
    urdf.write_text(BLOB.joinpath("blob.urdf").read_text()
                    .replace('<mesh filename="blob.obj" scale="0.01 0.01 0.01"/>',
                             '<box size="0.04 0.03 0.02"/>', 1)  # the visual
                    .replace('filename="blob.obj" scale="0.01 0.01 0.01"', 'filename="cut.obj"'))
    return urdf


def test_a_hull_face_micrometres_wide_is_merged_away(tmp_path, scenario, monkeypatch):
    import trimesh

    import fgm_drake.systems.station as station_module
    from fgm_drake.systems.object_models import PreparedModel

    urdf = _write_cut_corner_box(tmp_path / "cut")
    prepared = prepare_model(str(urdf))
    (report,) = [c for c in prepared.changes if c.startswith("cleaned")]
    assert "merged 1 hull vertices micrometres apart" in report
    (cleaned,) = _collision_meshes(prepared)
    assert cleaned.is_watertight
    # One corner vertex moved by 5 micrometres: the volume within 0.1 %.
    assert cleaned.volume == pytest.approx(0.04 * 0.03 * 0.02, rel=1e-3)
    np.testing.assert_allclose(cleaned.bounds, [[-0.02, -0.015, -0.01], [0.02, 0.015, 0.01]],
                               atol=1e-5)
    station = MakeGraspStation(scenario, str(urdf))
    assert station.port("plant.contact_results").Eval(
        _rest_on_the_table(station)).num_hydroelastic_contacts() >= 1
    # As the user wrote it, the box raises on the table.
    assert trimesh.load(urdf.with_name("cut.obj"), force="mesh").is_watertight
    monkeypatch.setattr(station_module, "prepare_object",
                        lambda model, collision: PreparedModel("cut", model.file, None,
                                                               model.file))
    with pytest.raises(RuntimeError, match="Cannot instantiate plane from normal"):
        _rest_on_the_table(MakeGraspStation(scenario, str(urdf)))
