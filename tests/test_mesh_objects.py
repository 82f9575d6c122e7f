"""Objects given as a mesh alone, and non-convex collision meshes decomposed
into convex pieces (issue 32, items 1 and 3), with the real trimesh, CoACD,
Drake parser, SceneGraph queries and contact solver.

The meshes are made here with trimesh: a mug is an open cup revolved from
its profile (outer radius 40 mm, wall 5 mm, 100 mm tall, 5 mm floor), in
millimetres as CAD exports it.
"""

import logging
import textwrap
from pathlib import Path

import numpy as np
import pytest
import trimesh
from pydrake.geometry import ProximityProperties, Role, SceneGraphConfig, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from fgm_drake.models.dimensions import TABLE_TOP_Z_M
from fgm_drake.systems.object_models import (
    CONVEX_VOLUME_RATIO,
    convex_decomposition,
    geometry_bounds,
    prepare_model,
    prepare_object,
)
from fgm_drake.systems.scenario import ObjectModel, load_scenario, with_changes
from fgm_drake.systems.station import MakeGraspStation
from fgm_drake.systems.validation import ScenarioError, validate_scenario

ROOT = Path(__file__).resolve().parents[1]
# The mug [mm]: outer and inner radius, height, floor thickness.
R_MM, r_MM, H_MM, FLOOR_MM = 40.0, 35.0, 100.0, 5.0
MUG_MASS_KG = 0.25


def _mug(sections: int = 24) -> trimesh.Trimesh:
    """The mug in millimetres, its base on z = 0, its axis z (closed: the
    revolved profile runs up the outside, over the rim, down the inside)."""
    profile = np.array([[0, 0], [R_MM, 0], [R_MM, H_MM], [r_MM, H_MM], [r_MM, FLOOR_MM],
                        [0, FLOOR_MM]])
    return trimesh.creation.revolve(profile, sections=sections)


@pytest.fixture(scope="module")
def shared_cache(tmp_path_factory):
    """One cache for the module: the mug is decomposed once (CoACD takes
    seconds), as a user's cache would hold it."""
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(autouse=True)
def model_cache(shared_cache, monkeypatch):
    monkeypatch.setenv("FGM_DRAKE_CACHE", str(shared_cache))
    return shared_cache


@pytest.fixture(scope="module")
def mug_stl(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cad") / "mug.stl"
    _mug().export(path)
    return path


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(ROOT / "scenarios" / "paper.yaml", "table2")


def _scenario_file(folder: Path, entry: str) -> Path:
    path = folder / "mine.yaml"
    path.write_text(textwrap.dedent(f"""\
        mine:
          objects: [{entry}]
          trials_per_object: 1
        """))
    return path


def _probe_pairs(model_file: str, p_probe_m, radius_m: float):
    """``(penetrations, distance, pieces)``, as SceneGraph's QueryObject
    computes them: the point pairs between a sphere of ``radius_m`` [m] at
    ``p_probe_m`` (world, (3,)) and the model (at the world origin), the
    smallest signed distance between the sphere and the model's collision
    geometries [m], and how many of those there are."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.001),
                                           SceneGraphConfig(), builder)
    parser = Parser(plant)
    (instance,) = parser.AddModels(file_name=model_file)
    (body_index,) = plant.GetBodyIndices(instance)
    body = plant.get_body(body_index)
    # The mug stays free (at the origin in the default context): geometry of
    # a body welded to the world would be filtered against the probe's.
    probe = plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(p_probe_m),
                                            Sphere(radius_m), "probe",
                                            ProximityProperties())
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    query = scene_graph.get_query_output_port().Eval(
        scene_graph.GetMyContextFromRoot(context))
    mug_ids = set(plant.GetCollisionGeometriesForBody(body))
    penetrations = [pair for pair in query.ComputePointPairPenetration()
                    if {pair.id_A, pair.id_B} & {probe} and {pair.id_A, pair.id_B} & mug_ids]
    distances = [pair.distance for pair in query.ComputeSignedDistancePairwiseClosestPoints(1.0)
                 if {pair.id_A, pair.id_B} & {probe} and {pair.id_A, pair.id_B} & mug_ids]
    return penetrations, min(distances), len(mug_ids)


# --- True collision shapes (item 1) -------------------------------------------------


@pytest.mark.slow
def test_a_decomposed_mug_lets_a_probe_sphere_into_its_cavity(mug_stl):
    """A 10 mm sphere in the middle of the cavity touches nothing of the
    decomposed mug; the mug collided as its hull (collision: hull) holds it.
    A sphere through the wall collides with both (the probe can fail)."""
    decomposed = prepare_model(str(mug_stl), 0.001, mass_kg=MUG_MASS_KG)
    hull = prepare_model(str(mug_stl), 0.001, mass_kg=MUG_MASS_KG, collision="hull")
    inside = [0.0, 0.0, 0.055]  # 30 mm from the inner wall, 45 mm above the floor
    penetrations, distance, pieces = _probe_pairs(decomposed.file_name, inside, 0.005)
    assert pieces > 4 and penetrations == []
    # The pieces follow the inner wall to within a few millimetres.
    assert 0.020 < distance < 0.0305
    penetrations, distance, pieces = _probe_pairs(hull.file_name, inside, 0.005)
    assert pieces == 1 and len(penetrations) == 1 and distance < -0.03
    wall = [0.0375, 0.0, 0.05]  # the wall's middle
    for prepared in (decomposed, hull):
        assert _probe_pairs(prepared.file_name, wall, 0.004)[0]


def _hat() -> trimesh.Trimesh:
    """A top hat [m]: a 60 mm disc 10 mm thick under a 20 mm post, 40 mm
    tall in all (volume 0.55 of its hull's; CoACD makes 2 pieces in about
    a second)."""
    profile = np.array([[0, 0], [0.03, 0], [0.03, 0.01], [0.01, 0.01], [0.01, 0.04],
                        [0, 0.04]])
    return trimesh.creation.revolve(profile, sections=16)


@pytest.mark.slow
def test_decomposition_is_cached_by_content_and_deterministic(tmp_path, monkeypatch):
    monkeypatch.setenv("FGM_DRAKE_CACHE", str(tmp_path / "fresh"))
    hat = _hat()
    first, seconds = convex_decomposition(hat)
    assert seconds > 0  # decomposed here
    again, seconds = convex_decomposition(_hat())
    assert seconds is None  # the same content: from the cache
    assert len(first) == len(again) >= 2
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a.vertices, b.vertices)
        np.testing.assert_array_equal(a.faces, b.faces)
    # A fresh cache: CoACD again, seeded, the same pieces.
    monkeypatch.setenv("FGM_DRAKE_CACHE", str(tmp_path / "other"))
    rerun, seconds = convex_decomposition(hat)
    assert seconds > 0
    for a, b in zip(first, rerun, strict=True):
        np.testing.assert_array_equal(a.vertices, b.vertices)
    # Each piece is closed and convex, and together they fill the hat.
    for piece in first:
        assert piece.is_watertight
        assert piece.volume == pytest.approx(piece.convex_hull.volume, rel=1e-6)
    assert sum(piece.volume for piece in first) == pytest.approx(hat.volume, rel=0.1)
    # Other content is decomposed anew.
    taller = _hat()
    taller.apply_scale([1.0, 1.0, 1.5])
    assert convex_decomposition(taller)[1] > 0
    assert len(list((tmp_path / "other" / "convex").glob("*.npz"))) == 2


@pytest.mark.slow
def test_each_piece_keeps_the_contact_properties_the_model_declares(tmp_path, mug_stl,
                                                                    scenario):
    sdf = tmp_path / "mug.sdf"
    sdf.write_text(f"""<?xml version="1.0"?>
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="mug">
    <link name="mug">
      <inertial><pose>0 0 0.04 0 0 0</pose><mass>0.3</mass>
        <inertia><ixx>4e-4</ixx><iyy>4e-4</iyy><izz>4e-4</izz>
          <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>
      <visual name="v"><geometry><mesh><uri>{mug_stl}</uri><scale>0.001 0.001 0.001</scale>
        </mesh></geometry></visual>
      <collision name="c"><geometry><mesh><uri>{mug_stl}</uri>
        <scale>0.001 0.001 0.001</scale></mesh></geometry>
        <drake:proximity_properties>
          <drake:compliant_hydroelastic/>
          <drake:hydroelastic_modulus>3e6</drake:hydroelastic_modulus>
          <drake:mu_dynamic>0.6</drake:mu_dynamic>
          <drake:mu_static>0.7</drake:mu_static>
        </drake:proximity_properties>
      </collision>
    </link>
  </model>
</sdf>
""")
    station = MakeGraspStation(scenario, str(sdf))
    inspector = station.scene_graph.model_inspector()
    geometries = station.plant.GetCollisionGeometriesForBody(station.object.body)
    assert len(geometries) > 4
    for geometry_id in geometries:
        properties = inspector.GetProximityProperties(geometry_id)
        assert properties.GetProperty("hydroelastic", "hydroelastic_modulus") == 3e6
        friction = properties.GetProperty("material", "coulomb_friction")
        assert (friction.static_friction(), friction.dynamic_friction()) == (0.7, 0.6)
    assert any("decomposed" in change for change in station.object.model.changes)


@pytest.mark.slow
def test_the_decomposed_mug_rests_upright_on_the_table(mug_stl, scenario):
    """On its floor, compliant hydroelastic pieces against the table: it
    settles where it was put (no piece is inside another's pressure)."""
    station = MakeGraspStation(scenario, ObjectModel(mesh=str(mug_stl), mass=MUG_MASS_KG,
                                                     units="mm"))
    context = station.create_context()
    X_WO = station.resting_pose(0.68, 0.2, 0.0)
    assert X_WO.translation()[2] == pytest.approx(TABLE_TOP_Z_M, abs=1e-3)  # base on z = 0
    station.set_object_pose(context, X_WO)
    simulator = Simulator(station, context)
    simulator.AdvanceTo(1.0)
    X_settled = station.object_pose(context)
    np.testing.assert_allclose(X_settled.translation(), X_WO.translation(), atol=2e-3)
    assert X_settled.rotation().matrix()[2, 2] > 0.999
    contacts = station.port("plant.contact_results").Eval(context)
    assert contacts.num_hydroelastic_contacts() >= 1


def test_convex_and_open_meshes_are_not_decomposed(tmp_path, scenario):
    box = trimesh.creation.box((0.04, 0.03, 0.02))
    box.export(tmp_path / "brick.stl")
    prepared = prepare_model(str(tmp_path / "brick.stl"), mass_kg=0.1)
    assert not any("decomposed" in change for change in prepared.changes)
    # Not closed: there is no volume to compare with the hull's; the hull is kept.
    open_cup = _mug(12)
    open_cup.update_faces(open_cup.face_normals[:, 2] < 0.99)  # the floor's inside goes
    assert not open_cup.is_watertight
    open_cup.export(tmp_path / "open.obj")
    station = MakeGraspStation(scenario, ObjectModel(mesh=str(tmp_path / "open.obj"),
                                                     units="mm", mass_kg=0.2))
    assert len(station.plant.GetCollisionGeometriesForBody(station.object.body)) == 1
    assert 0 < CONVEX_VOLUME_RATIO < 1


# --- A mesh is enough (item 3) ------------------------------------------------------


def _expected_mug_inertia(mass_kg: float) -> tuple[float, np.ndarray]:
    """``(z_com [m], [Ixx, Iyy, Izz] about the centre of mass [kg m^2])`` of
    the mug as solids of revolution, outer cylinder less the cavity (the
    24-sided mug's area is 1 - sin(15°)/(15° in rad) = 1.1 % less)."""
    R, r, H, t = R_MM / 1000, r_MM / 1000, H_MM / 1000, FLOOR_MM / 1000
    outer = (np.pi * R**2 * H, H / 2, R, H)
    cavity = (np.pi * r**2 * (H - t), t + (H - t) / 2, r, H - t)
    volume = outer[0] - cavity[0]
    z_com = (outer[0] * outer[1] - cavity[0] * cavity[1]) / volume
    density = mass_kg / volume
    moments = np.zeros(3)
    for sign, (v, z, radius, height) in ((1, outer), (-1, cavity)):
        m = sign * density * v
        lateral = m * (3 * radius**2 + height**2) / 12 + m * (z - z_com) ** 2
        moments += [lateral, lateral, m * radius**2 / 2]
    return z_com, moments


@pytest.mark.slow
def test_a_mesh_only_scenario_entry_builds_with_its_mass_and_inertia(tmp_path, mug_stl):
    path = _scenario_file(tmp_path, f"{{mesh: {mug_stl}, mass: {MUG_MASS_KG}, units: mm}}")
    mine = load_scenario(path, "mine")
    assert mine.object_labels() == ["mug"]
    (station,) = validate_scenario(mine)  # what `fgm-drake trials` builds first
    body = station.object.body
    inertia = station.object.inertia
    assert inertia.get_mass() == pytest.approx(MUG_MASS_KG)
    z_com, moments = _expected_mug_inertia(MUG_MASS_KG)
    np.testing.assert_allclose(inertia.get_com(), [0, 0, z_com], atol=1e-3)
    about_com = inertia.Shift(inertia.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
    np.testing.assert_allclose(np.diag(about_com), moments, rtol=0.03)
    assert abs(about_com[0, 1]) < 1e-3 * moments[2]
    # What the plant simulates is that inertia (the file's was kept: it is right).
    context = station.create_context()
    simulated = body.CalcSpatialInertiaInBodyFrame(station.plant.GetMyContextFromRoot(context))
    np.testing.assert_allclose(simulated.CopyToFullMatrix6(), inertia.CopyToFullMatrix6(),
                               atol=1e-12)
    # Millimetres applied: 100 mm tall, 80 mm across, as geometry.
    inspector = station.scene_graph.model_inspector()
    lower, upper = geometry_bounds(station.plant, inspector, body, RotationMatrix())
    np.testing.assert_allclose(upper - lower, [0.08, 0.08, 0.1], atol=1e-3)
    # The visual is the mesh too, seen by the camera.
    station.set_object_pose(context, station.resting_pose(0.68, 0.2, 0.0))
    assert station.object_mask(station.capture(context)).sum() > 200
    assert inspector.GetAllGeometryIds(Role.kPerception)


@pytest.mark.parametrize("suffix", ["obj", "stl", "ply", "glb", "dae"])
def test_a_mesh_entry_in_any_format_builds_with_scale_and_density(tmp_path, scenario, suffix):
    """A 4 x 3 x 2 cm brick written in centimetres, scale 0.01, no mass: its
    volume at the density given."""
    trimesh.creation.box((4.0, 3.0, 2.0)).export(tmp_path / f"brick.{suffix}")
    model = ObjectModel(mesh=str(tmp_path / f"brick.{suffix}"), scale=0.01, density_kg_m3=500)
    station = MakeGraspStation(scenario, model)
    inertia = station.object.inertia
    assert inertia.get_mass() == pytest.approx(500 * 0.04 * 0.03 * 0.02, rel=1e-6)
    expected = inertia.get_mass() / 12 * np.array([0.03**2 + 0.02**2, 0.04**2 + 0.02**2,
                                                   0.04**2 + 0.03**2])
    np.testing.assert_allclose(np.diag(inertia.CalcRotationalInertia().CopyToFullMatrix3()),
                               expected, rtol=1e-6)
    X_WO = station.resting_pose(0.68, 0.2, 0.0)
    assert X_WO.translation()[2] == pytest.approx(TABLE_TOP_Z_M + 0.01, abs=1e-3)
    # units: cm is the same as that scale.
    by_units = MakeGraspStation(scenario, ObjectModel(mesh=model.mesh, units="cm",
                                                      density_kg_m3=500))
    assert by_units.object.inertia.get_mass() == pytest.approx(inertia.get_mass())


def test_a_mesh_without_mass_or_density_gets_the_default_with_a_warning(tmp_path, scenario,
                                                                         caplog):
    trimesh.creation.box((0.04, 0.03, 0.02)).export(tmp_path / "plain.ply")
    with caplog.at_level(logging.WARNING):
        station = MakeGraspStation(scenario, str(tmp_path / "plain.ply"))
    assert station.object.inertia.get_mass() == pytest.approx(1000 * 0.04 * 0.03 * 0.02)
    assert any("no mass given" in r.getMessage() and "density_kg_m3" in r.getMessage()
               for r in caplog.records)


def test_the_hull_switch_is_a_scenario_field_and_a_per_object_field(tmp_path, scenario):
    hull = with_changes(scenario, object_collision="hull")
    assert hull.object_collision == "hull"
    with pytest.raises(ValueError, match="object_collision must be one of decomposed, hull"):
        with_changes(scenario, object_collision="convex")
    path = _scenario_file(tmp_path, "{mesh: a.stl, collision: hull, mass_kg: 0.1}")
    assert load_scenario(path, "mine").object_models()[0].collision == "hull"


@pytest.mark.parametrize("entry, message", [
    ("{mesh: missing.stl, mass: 0.25}",
     r"objects\[0\] 'missing.stl'.*mesh file missing.stl does not exist; check the path"),
    ("{mesh: MUG, mass: 0.25, units: inch}",
     r"mug has units 'inch'; give one of m, cm, mm \(or a scale\)"),
    ("{mesh: MUG, mass: -0.25}", r"mug has mass -0.25; give a value > 0 \(kg\)"),
    ("{mesh: MUG, mass_kg: 0}", r"mug has mass_kg 0.0; give a value > 0 \(kg\)"),
    ("{mesh: MUG, density_kg_m3: -1}", r"mug has density_kg_m3 -1.0; give a value > 0"),
    ("{mesh: MUG, mass: 0.2, mass_kg: 0.2}", "gives both mass_kg and mass; keep one"),
    ("{mesh: MUG, file: other.sdf}", "gives both file 'other.sdf' and mesh"),
    ("{mesh: MUG, collision: convex}", "mug has collision 'convex'; give one of decomposed"),
    ("{mesh: GARBAGE, mass: 0.25}",
     r"objects\[0\] .*garbage.stl.*object garbage: (cannot read|mesh .* has no faces).*export"),
    ("{mesh: MUG.xyz, mass: 0.25}", r"unknown object .*mug.stl.xyz.*or of a mesh \(.obj"),
    ("{file: tests/data/third_party/blob/blob.urdf, mass_kg: 0.2}",
     "a mass or density is for a mesh given alone; .*blob.urdf is a model file"),
])
def test_bad_mesh_entries_are_clear_errors_naming_the_entry(tmp_path, mug_stl, entry,
                                                            message, monkeypatch):
    monkeypatch.chdir(ROOT)
    garbage = tmp_path / "garbage.stl"
    garbage.write_bytes(b"solid nothing\n this is not an stl at all \x00\x01\x02")
    text = entry.replace("MUG", str(mug_stl)).replace("GARBAGE", str(garbage))
    path = _scenario_file(tmp_path, text)
    with pytest.raises(ValueError, match=message):
        mine = load_scenario(path, "mine")
        validate_scenario(mine, source=f"{path}, scenario 'mine'")


def test_errors_reach_the_caller_as_scenario_errors_before_any_station(tmp_path, mug_stl):
    path = _scenario_file(tmp_path, f"{{mesh: {tmp_path / 'nope.obj'}, mass: 0.1}}")
    with pytest.raises(ScenarioError, match="nope.obj does not exist"):
        validate_scenario(load_scenario(path, "mine"))


def test_prepare_object_checks_the_entry(mug_stl):
    with pytest.raises(ValueError, match="has units 'ft'"):
        prepare_object(ObjectModel(mesh=str(mug_stl), units="ft"))


def test_a_convex_piece_whose_hull_cannot_be_mended_gets_its_hull_on_coarser_vertices(
        mug_stl, tmp_path, monkeypatch):
    # Some of CoACD's pieces of a CAD mug keep hull faces below Drake's
    # hydroelastic limit after mending (seen on a 9.5 cm mug in mm); here
    # every piece's mending fails, as it did for that one.
    from pydrake.geometry import Mesh as DrakeMesh

    import fgm_drake.systems.object_models as object_models

    def unmendable(mesh, path, scale, size_m, digits, source):
        raise ValueError(f"collision mesh {source}: the convex hull of a piece of it keeps "
                         "faces smaller than Drake's hydroelastic contact takes")

    monkeypatch.setattr(object_models, "_mend_hull", unmendable)
    scale = (0.001, 0.001, 0.001)
    pieces, notes = object_models._write_collision_objs(mug_stl, tmp_path / "mug.obj", scale,
                                                       decompose=True)
    assert len(pieces) > 1
    assert any(f"replaced {len(pieces)} convex pieces by their hull" in note for note in notes)
    corners = []
    for path in pieces:
        vertices, slivers = object_models._hull_slivers(DrakeMesh(str(path), 0.001))
        assert not slivers
        corners.append(vertices)
    # Together the pieces still span the mug, to within the vertices' move.
    corners = np.vstack(corners)
    np.testing.assert_allclose(corners.min(axis=0), [-R_MM / 1000, -R_MM / 1000, 0], atol=0.002)
    np.testing.assert_allclose(corners.max(axis=0), [R_MM / 1000, R_MM / 1000, H_MM / 1000],
                               atol=0.002)
    # A piece of the model's own (not of a decomposition) is not replaced:
    # its hull would not be its shape.
    with pytest.raises(ValueError, match="keeps faces smaller"):
        object_models._write_collision_objs(mug_stl, tmp_path / "whole.obj", scale)
