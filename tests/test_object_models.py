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
    simulator = Simulator(station.diagram, context)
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
