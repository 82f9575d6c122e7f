"""Tests of the SDFormat models under models/ (robot, table, objects).

Every model is parsed with pydrake's Parser (models/package.xml registered)
into a discrete MultibodyPlant (time step 1 ms) and checked against facts
that are written down here independently of the SDF files: the arm's joint
table (Rethink's published figures), the gripper conventions, the table
height, and the objects' documented sizes (models/objects/objects.yaml).
"""

import math
import runpy
from pathlib import Path

import numpy as np
import pytest
import yaml
from pydrake.geometry import (
    Box,
    Capsule,
    ClippingRange,
    ColorRenderCamera,
    Cylinder,
    DepthRange,
    DepthRenderCamera,
    Ellipsoid,
    HydroelasticContactRepresentation,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
    RenderLabel,
    SceneGraph,
    Sphere,
)
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import (
    JointActuatorIndex,
    PdControllerGains,
    PrismaticJoint,
    RevoluteJoint,
)
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource
from pydrake.systems.sensors import CameraInfo, RgbdSensor

from fgm_drake.models.dimensions import (
    BIN_FLOOR_M,
    BIN_OUTER_SIZE_M,
    BIN_WALL_M,
    BIN_WELD_XYZ,
    TABLE_TOP_Z_M,
    TABLE_WELD_XYZ,
)
from fgm_drake.systems.scenario import BIN_URL, ROBOT_URL, TABLE_URL

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"
PACKAGE_XML = MODELS / "package.xml"
OBJECTS = yaml.safe_load(
    (MODELS / "objects" / "objects.yaml").read_text())["objects"]
OBJECT_NAMES = [o["name"] for o in OBJECTS]
OBJ = {o["name"]: o for o in OBJECTS}
TIME_STEP = 0.001

# --------------------------------------------------------------------------
# Facts (independent of the SDF): the left arm's joint table.
# (name, xyz, rpy, lower, upper, velocity, effort)
# --------------------------------------------------------------------------
PI = math.pi
TORSO_Z = 0.93
ARM_MOUNT = ((0.024645, 0.219645, 0.118588), (0, 0, 0.7854))
ARM = [
    ("left_s0", (0.055695, 0, 0.011038), (0, 0, 0), -1.70168, 1.70168, 1.5,
     50),
    ("left_s1", (0.069, 0, 0.27035), (-PI / 2, 0, 0), -2.147, 1.047, 1.5,
     100),
    ("left_e0", (0.102, 0, 0), (PI / 2, 0, PI / 2), -3.05418, 3.05418, 1.5,
     50),
    ("left_e1", (0.069, 0, 0.26242), (-PI / 2, -PI / 2, 0), -0.05, 2.618,
     1.5, 50),
    ("left_w0", (0.10359, 0, 0), (PI / 2, 0, PI / 2), -3.059, 3.059, 4.0,
     15),
    ("left_w1", (0.01, 0, 0.2707), (-PI / 2, -PI / 2, 0), -1.5708, 2.094,
     4.0, 15),
    ("left_w2", (0.115975, 0, 0), (PI / 2, 0, PI / 2), -3.059, 3.059, 4.0,
     15),
]
HAND = (0, 0, 0.11355)
ARM_JOINTS = [a[0] for a in ARM]
FINGER_JOINTS = ["left_gripper_l_finger_joint", "left_gripper_r_finger_joint"]
LINK_MASSES = {
    "left_upper_shoulder": 5.70, "left_lower_shoulder": 3.23,
    "left_upper_elbow": 4.31, "left_lower_elbow": 2.07,
    "left_upper_forearm": 2.25, "left_lower_forearm": 1.61,
    "left_wrist": 0.35, "left_hand": 0.19,
}
NEUTRAL_Q = [0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0]
TABLE_TOP_Z = TABLE_TOP_Z_M
# The intended weld of the table (documented in table.sdf).
X_W_TABLE = RigidTransform(list(TABLE_WELD_XYZ))


def make_parser(plant):
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(PACKAGE_XML))
    return parser


def np_transform(xyz, rpy):
    """4x4 homogeneous transform, SDFormat/URDF rpy (R = Rz Ry Rx)."""
    r, p, y = rpy
    Rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)],
                   [0, math.sin(r), math.cos(r)]])
    Ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0],
                   [-math.sin(p), 0, math.cos(p)]])
    Rz = np.array([[math.cos(y), -math.sin(y), 0],
                   [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    T = np.eye(4)
    T[:3, :3] = Rz @ Ry @ Rx
    T[:3, 3] = xyz
    return T


def hand_chain(q):
    """World pose of the hand flange from the joint table, base at origin."""
    T = np_transform((0, 0, TORSO_Z), (0, 0, 0))
    T = T @ np_transform(*ARM_MOUNT)
    for (_, xyz, rpy, *_), qi in zip(ARM, q, strict=True):
        T = T @ np_transform(xyz, rpy) @ np_transform((0, 0, 0), (0, 0, qi))
    return T @ np_transform(HAND, (0, 0, 0))


def shape_half_extents(shape, R):
    """Half extents along the axes of the frame in which R is expressed."""
    if isinstance(shape, Box):
        return np.abs(R) @ (np.array(shape.size()) / 2)
    if isinstance(shape, (Cylinder, Capsule)):
        a = R[:, 2]
        e = np.abs(a) * shape.length() / 2
        if isinstance(shape, Cylinder):
            return e + shape.radius() * np.sqrt(np.clip(1 - a * a, 0, 1))
        return e + shape.radius()
    if isinstance(shape, Sphere):
        return np.full(3, shape.radius())
    if isinstance(shape, Ellipsoid):
        abc = np.array([shape.a(), shape.b(), shape.c()])
        return np.sqrt(((R * abc[None, :]) ** 2).sum(axis=1))
    raise TypeError(shape)


def collision_bounds(plant, scene_graph, body):
    inspector = scene_graph.model_inspector()
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for gid in plant.GetCollisionGeometriesForBody(body):
        X_BG = inspector.GetPoseInFrame(gid)
        e = shape_half_extents(inspector.GetShape(gid),
                               X_BG.rotation().matrix())
        lo = np.minimum(lo, X_BG.translation() - e)
        hi = np.maximum(hi, X_BG.translation() + e)
    return lo, hi


# --------------------------------------------------------------------------
# Package and generator.
# --------------------------------------------------------------------------

def test_package_xml_registers_models_folder():
    plant_builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(plant_builder, TIME_STEP)
    parser = make_parser(plant)
    package_map = parser.package_map()
    assert package_map.Contains("fgm_drake_models")
    assert Path(package_map.GetPath("fgm_drake_models")).resolve() == \
        MODELS.resolve()


def test_generated_files_are_up_to_date():
    # run_path compiles the script without writing bytecode into models/.
    generator = runpy.run_path(str(MODELS / "generate_models.py"),
                               run_name="generate_models_check")
    files = generator["build_all"]()
    assert "baxter_like/baxter_like.sdf" in files
    for rel, text in files.items():
        assert (MODELS / rel).read_text(encoding="utf-8") == text, rel


# --------------------------------------------------------------------------
# Robot.
# --------------------------------------------------------------------------

class RobotSetup:
    def __init__(self):
        builder = DiagramBuilder()
        self.plant, self.scene_graph = AddMultibodyPlantSceneGraph(
            builder, TIME_STEP)
        (self.model,) = make_parser(self.plant).AddModelsFromUrl(ROBOT_URL)
        self.plant.WeldFrames(self.plant.world_frame(),
                              self.plant.GetFrameByName("base", self.model))
        self.plant.Finalize()
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = self.plant.GetMyMutableContextFromRoot(
            self.context)

    def frame(self, name):
        return self.plant.GetFrameByName(name, self.model)

    def set_q(self, arm_q, fingers=(0.0, 0.0)):
        for name, qi in zip(ARM_JOINTS, arm_q, strict=True):
            self.plant.GetJointByName(name, self.model).set_angle(
                self.plant_context, qi)
        for name, qi in zip(FINGER_JOINTS, fingers, strict=True):
            self.plant.GetJointByName(name, self.model).set_translation(
                self.plant_context, qi)

    def query(self):
        return self.scene_graph.get_query_output_port().Eval(
            self.scene_graph.GetMyContextFromRoot(self.context))


@pytest.fixture(scope="module")
def robot():
    return RobotSetup()


def test_robot_is_one_model_with_nine_dofs(robot):
    plant = robot.plant
    assert plant.num_positions() == 9
    assert plant.num_velocities() == 9
    assert plant.GetModelInstanceName(robot.model) == "baxter_like"
    for name in ("base", "pedestal", "torso", "head", "right_arm",
                 "left_arm_mount", "left_hand", "left_gripper_base",
                 "left_gripper_l_finger", "left_gripper_r_finger"):
        assert plant.HasBodyNamed(name, robot.model), name


def test_arm_joints_match_facts_table(robot):
    plant = robot.plant
    revolute = [plant.get_joint(j) for j in plant.GetJointIndices(robot.model)
                if isinstance(plant.get_joint(j), RevoluteJoint)]
    assert sorted(j.name() for j in revolute) == sorted(ARM_JOINTS)
    for name, xyz, rpy, lo, hi, vel, effort in ARM:
        joint = plant.GetJointByName(name, robot.model)
        assert isinstance(joint, RevoluteJoint)
        np.testing.assert_allclose(joint.position_lower_limits(), [lo],
                                   atol=1e-6)
        np.testing.assert_allclose(joint.position_upper_limits(), [hi],
                                   atol=1e-6)
        np.testing.assert_allclose(joint.velocity_upper_limits(), [vel],
                                   atol=1e-6)
        np.testing.assert_allclose(joint.velocity_lower_limits(), [-vel],
                                   atol=1e-6)
        # Axis +z of the joint frame; the joint frames are the link frames.
        np.testing.assert_allclose(joint.revolute_axis(), [0, 0, 1],
                                   atol=1e-12)
        assert joint.frame_on_child().GetFixedPoseInBodyFrame()\
            .IsNearlyIdentity(1e-12)
        # Joint origin relative to the parent link as in the table.
        X_PF = joint.frame_on_parent().GetFixedPoseInBodyFrame()
        T = np_transform(xyz, rpy)
        np.testing.assert_allclose(X_PF.GetAsMatrix4(), T, atol=1e-9)
        assert joint.default_damping() == pytest.approx(0.7)
        actuators = [plant.get_joint_actuator(a)
                     for a in plant.GetJointActuatorIndices(robot.model)
                     if plant.get_joint_actuator(a).joint().index() ==
                     joint.index()]
        assert len(actuators) == 1
        assert actuators[0].effort_limit() == pytest.approx(effort)


def test_finger_joints(robot):
    plant = robot.plant
    prismatic = [plant.get_joint(j) for j in
                 plant.GetJointIndices(robot.model)
                 if isinstance(plant.get_joint(j), PrismaticJoint)]
    assert sorted(j.name() for j in prismatic) == sorted(FINGER_JOINTS)
    base = robot.frame("left_gripper_base").body()
    for name, axis in zip(FINGER_JOINTS, ([0, 1, 0], [0, -1, 0]), strict=True):
        joint = plant.GetJointByName(name, robot.model)
        np.testing.assert_allclose(joint.position_lower_limits(), [0],
                                   atol=1e-9)
        np.testing.assert_allclose(joint.position_upper_limits(), [0.05],
                                   atol=1e-9)
        assert joint.parent_body().index() == base.index()
        assert joint.frame_on_parent().GetFixedPoseInBodyFrame()\
            .IsNearlyIdentity(1e-12)
        np.testing.assert_allclose(joint.translation_axis(), axis,
                                   atol=1e-12)
        assert joint.velocity_upper_limits()[0] > 0
        assert joint.child_body().default_mass() == pytest.approx(0.02)


def test_nine_actuators(robot):
    plant = robot.plant
    assert plant.num_actuators() == 9
    names = sorted(plant.get_joint_actuator(a).joint().name()
                   for a in plant.GetJointActuatorIndices())
    assert names == sorted(ARM_JOINTS + FINGER_JOINTS)
    for a in plant.GetJointActuatorIndices():
        act = plant.get_joint_actuator(a)
        if act.joint().name() in FINGER_JOINTS:
            assert 20 <= act.effort_limit() <= 40


def test_link_masses(robot):
    for name, mass in LINK_MASSES.items():
        body = robot.plant.GetBodyByName(name, robot.model)
        assert body.default_mass() == pytest.approx(mass)
        M = body.default_spatial_inertia()
        assert M.IsPhysicallyValid()
    arm = sum(LINK_MASSES.values())
    assert arm == pytest.approx(19.71, abs=0.01)


def test_torso_height_and_base_on_floor(robot):
    robot.set_q(np.zeros(7))
    X_WT = robot.plant.CalcRelativeTransform(
        robot.plant_context, robot.plant.world_frame(), robot.frame("torso"))
    np.testing.assert_allclose(X_WT.translation(), [0, 0, TORSO_Z],
                               atol=1e-12)
    lo, hi = collision_bounds(robot.plant, robot.scene_graph,
                              robot.plant.GetBodyByName("base", robot.model))
    assert lo[2] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("seed", [None, 1, 2])
def test_hand_flange_forward_kinematics(robot, seed):
    if seed is None:
        q = np.zeros(7)
    else:
        rng = np.random.default_rng(seed)
        q = np.array([rng.uniform(a[3], a[4]) for a in ARM])
    robot.set_q(q)
    X_WH = robot.plant.CalcRelativeTransform(
        robot.plant_context, robot.plant.world_frame(),
        robot.frame("left_hand"))
    np.testing.assert_allclose(X_WH.GetAsMatrix4(), hand_chain(q),
                               atol=1e-6)
    if seed is None:
        # Arm straight out at 45 degrees: about 0.97 m shoulder to flange.
        X_WS1 = robot.plant.CalcRelativeTransform(
            robot.plant_context, robot.plant.world_frame(),
            robot.plant.GetBodyByName("left_lower_shoulder",
                                      robot.model).body_frame())
        reach = np.linalg.norm(X_WH.translation() - X_WS1.translation())
        assert 0.9 < reach < 1.0


def test_tool_frame_convention(robot):
    robot.set_q(NEUTRAL_Q)
    X_HG = robot.plant.CalcRelativeTransform(
        robot.plant_context, robot.frame("left_hand"),
        robot.frame("left_gripper_tool"))
    p = X_HG.translation()
    np.testing.assert_allclose(p[:2], [0, 0], atol=1e-12)
    assert 0.12 <= p[2] <= 0.16
    np.testing.assert_allclose(X_HG.rotation().matrix(), np.eye(3),
                               atol=1e-12)
    X_HB = robot.plant.CalcRelativeTransform(
        robot.plant_context, robot.frame("left_hand"),
        robot.frame("left_gripper_base"))
    np.testing.assert_allclose(X_HB.translation(), [0, 0, 0.025],
                               atol=1e-12)
    assert robot.frame("left_gripper_tool").body().name() == \
        "left_gripper_base"


def pad_geometry(robot, finger):
    body = robot.plant.GetBodyByName(f"left_gripper_{finger}_finger",
                                     robot.model)
    (gid,) = robot.plant.GetCollisionGeometriesForBody(body)
    return gid


@pytest.mark.parametrize("q_l, q_r", [(0.0, 0.0), (0.03, 0.02),
                                      (0.05, 0.05), (0.012, 0.0)])
def test_opening_is_sum_of_finger_positions(robot, q_l, q_r):
    robot.set_q(NEUTRAL_Q, (q_l, q_r))
    query = robot.query()
    inspector = query.inspector()
    X_WG = robot.plant.CalcRelativeTransform(
        robot.plant_context, robot.plant.world_frame(),
        robot.frame("left_gripper_tool"))
    faces = {}
    for finger in ("l", "r"):
        gid = pad_geometry(robot, finger)
        box = inspector.GetShape(gid)
        assert isinstance(box, Box)
        np.testing.assert_allclose(box.size(), [0.0135, 0.010, 0.09],
                                   atol=1e-9)
        X_GP = X_WG.inverse() @ query.GetPoseInWorld(gid)
        np.testing.assert_allclose(X_GP.rotation().matrix(), np.eye(3),
                                   atol=1e-9)
        c = X_GP.translation()
        half = box.size()[1] / 2
        faces[finger] = c[1] - half if finger == "l" else c[1] + half
        # Pads end at the tool frame (fingertips), centred on x = 0.
        assert c[0] == pytest.approx(0.0, abs=1e-9)
        assert c[2] + box.size()[2] / 2 == pytest.approx(0.0, abs=1e-9)
    assert faces["l"] == pytest.approx(q_l, abs=1e-9)
    assert faces["r"] == pytest.approx(-q_r, abs=1e-9)
    assert faces["l"] - faces["r"] == pytest.approx(q_l + q_r, abs=1e-9)


def test_pads_have_friction_and_are_compliant(robot):
    inspector = robot.scene_graph.model_inspector()
    for finger in ("l", "r"):
        props = inspector.GetProximityProperties(pad_geometry(robot, finger))
        friction = props.GetProperty("material", "coulomb_friction")
        assert friction.static_friction() == pytest.approx(1.0)
        assert friction.dynamic_friction() == pytest.approx(1.0)
        assert props.GetProperty("hydroelastic", "hydroelastic_modulus") > 0
        assert props.GetProperty("material",
                                 "hunt_crossley_dissipation") > 0


@pytest.mark.parametrize("arm_q", [np.zeros(7), NEUTRAL_Q],
                         ids=["zero", "neutral"])
def test_no_self_collision(robot, arm_q):
    robot.set_q(arm_q, (0.04, 0.04))
    assert robot.query().ComputePointPairPenetration() == []


def test_collision_filters(robot):
    inspector = robot.scene_graph.model_inspector()

    def gids(name):
        return robot.plant.GetCollisionGeometriesForBody(
            robot.plant.GetBodyByName(name, robot.model))

    def filtered(a, b):
        return all(inspector.CollisionFiltered(x, y)
                   for x in gids(a) for y in gids(b))

    assert filtered("left_gripper_l_finger", "left_gripper_r_finger")
    assert filtered("left_gripper_l_finger", "left_gripper_base")
    assert filtered("left_gripper_r_finger", "left_hand")
    assert filtered("left_upper_shoulder", "torso")
    assert filtered("left_lower_shoulder", "torso")
    chain = ["left_upper_shoulder", "left_lower_shoulder", "left_upper_elbow",
             "left_lower_elbow", "left_upper_forearm", "left_lower_forearm",
             "left_wrist", "left_hand"]
    for a, b in zip(chain, chain[1:], strict=False):
        assert filtered(a, b), (a, b)
    # Non-adjacent links may still collide (real self-collisions).
    assert not filtered("left_gripper_l_finger", "left_upper_elbow")
    assert not filtered("left_wrist", "torso")
    assert not filtered("left_upper_forearm", "left_upper_shoulder")


def test_right_arm_and_head_are_visual_only(robot):
    for name in ("right_arm", "head"):
        body = robot.plant.GetBodyByName(name, robot.model)
        assert robot.plant.GetCollisionGeometriesForBody(body) == []
        assert len(robot.plant.GetVisualGeometriesForBody(body)) >= 3
    # Welded to the torso.
    assert robot.plant.GetBodyByName("right_arm", robot.model)\
        .is_floating_base_body() is False


def test_no_collision_free_body_without_geometry_on_left_arm(robot):
    for name in LINK_MASSES:
        body = robot.plant.GetBodyByName(name, robot.model)
        assert robot.plant.GetCollisionGeometriesForBody(body), name
        assert robot.plant.GetVisualGeometriesForBody(body), name


# --------------------------------------------------------------------------
# Table.
# --------------------------------------------------------------------------

def test_table():
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, TIME_STEP)
    (model,) = make_parser(plant).AddModelsFromUrl(TABLE_URL)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table"),
                     X_W_TABLE)
    plant.Finalize()
    context = plant.CreateDefaultContext()
    X_WT = plant.GetFrameByName("table_top_center").CalcPoseInWorld(context)
    np.testing.assert_allclose(X_WT.translation(), [0.75, 0.2, TABLE_TOP_Z],
                               atol=1e-12)
    body = plant.GetBodyByName("table")
    lo, hi = collision_bounds(plant, scene_graph, body)
    np.testing.assert_allclose(lo, [-0.30, -0.60, 0.0], atol=1e-9)
    np.testing.assert_allclose(hi, [0.30, 0.60, TABLE_TOP_Z], atol=1e-9)
    # Front edge 0.45 m in front of the robot base when welded as intended.
    assert 0.75 + lo[0] == pytest.approx(0.45)
    inspector = scene_graph.model_inspector()
    for gid in plant.GetCollisionGeometriesForBody(body):
        f = inspector.GetProximityProperties(gid).GetProperty(
            "material", "coulomb_friction")
        assert f.static_friction() == pytest.approx(0.8)
        assert f.dynamic_friction() == pytest.approx(0.8)


# --------------------------------------------------------------------------
# Objects, one at a time.
# --------------------------------------------------------------------------

_object_cache = {}


def object_setup(name):
    if name not in _object_cache:
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, TIME_STEP)
        (model,) = make_parser(plant).AddModelsFromUrl(OBJ[name]["file"])
        plant.Finalize()
        diagram = builder.Build()
        _object_cache[name] = (plant, scene_graph, model, diagram)
    return _object_cache[name]


def test_objects_yaml_lists_every_object_file():
    files = sorted(p.stem for p in (MODELS / "objects").glob("*.sdf"))
    assert files == sorted(OBJECT_NAMES)
    assert len(OBJECT_NAMES) == 13
    low = sorted(o["name"] for o in OBJECTS if o["low_contrast"])
    assert low == ["stapler", "tape"]
    colours = [o["colour"] for o in OBJECTS]
    assert len(set(colours)) == len(colours)


@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_object_model(name):
    plant, scene_graph, model, _ = object_setup(name)
    info = OBJ[name]
    bodies = plant.GetBodyIndices(model)
    assert len(bodies) == 1
    body = plant.get_body(bodies[0])
    assert body.name() == name
    assert body.is_floating_base_body()
    mass = body.default_mass()
    assert 0.005 <= mass <= 1.0
    assert mass == pytest.approx(info["mass"])
    M = body.default_spatial_inertia()
    assert M.IsPhysicallyValid()
    I_com = M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
    assert np.all(np.linalg.eigvalsh(I_com) > 0)
    # Bounding box of the collision geometry in the model (body) frame.
    lo, hi = collision_bounds(plant, scene_graph, body)
    size = hi - lo
    assert lo[2] == pytest.approx(0.0, abs=1e-3)   # rests on z = 0
    np.testing.assert_allclose(size, info["size"], atol=1e-3)
    assert np.all(size >= np.array(info["size_min"]) - 1e-9), size
    assert np.all(size <= np.array(info["size_max"]) + 1e-9), size
    np.testing.assert_allclose((lo[:2] + hi[:2]) / 2, [0, 0], atol=1e-3)
    # The part a parallel gripper takes (listed in objects.yaml) is narrower
    # than 0.09 m across (the tape is taken by its ring wall).
    inspector = scene_graph.model_inspector()
    grasp = [g for g in plant.GetCollisionGeometriesForBody(body)
             if inspector.GetName(g).split("::")[-1].rsplit("_collision", 1)[0]
             in info["grasp_pieces"]]
    assert len(grasp) == len(info["grasp_pieces"])
    glo, ghi = np.full(3, np.inf), np.full(3, -np.inf)
    for g in grasp:
        X_BG = inspector.GetPoseInFrame(g)
        e = shape_half_extents(inspector.GetShape(g),
                               X_BG.rotation().matrix())
        glo = np.minimum(glo, X_BG.translation() - e)
        ghi = np.maximum(ghi, X_BG.translation() + e)
    width = min(ghi[0] - glo[0], ghi[1] - glo[1])
    assert width == pytest.approx(info["grasp_width"], abs=1e-4)
    assert width < 0.09
    # Every piece: one visual and one collision of the same primitive/pose.
    vis = plant.GetVisualGeometriesForBody(body)
    col = plant.GetCollisionGeometriesForBody(body)
    assert len(vis) == len(col) >= 1
    vis_by_piece = {inspector.GetName(g).rsplit("_visual", 1)[0]: g
                    for g in vis}
    for g in col:
        piece = inspector.GetName(g).rsplit("_collision", 1)[0]
        v = vis_by_piece[piece]
        assert type(inspector.GetShape(v)) is type(inspector.GetShape(g))
        assert inspector.GetPoseInFrame(v).IsNearlyEqualTo(
            inspector.GetPoseInFrame(g), 1e-12)
        f = inspector.GetProximityProperties(g).GetProperty(
            "material", "coulomb_friction")
        assert 0.8 <= f.static_friction() <= 1.0
        assert 0.8 <= f.dynamic_friction() <= 1.0
        props = inspector.GetProximityProperties(g)
        assert props.GetProperty("material", "point_contact_stiffness") > 0
        assert props.HasProperty("hydroelastic", "compliance_type")  # rigid
        rgba = inspector.GetIllustrationProperties(v).GetProperty(
            "phong", "diffuse")
        assert rgba.a() == pytest.approx(1.0)


@pytest.mark.parametrize(
    "name", [n for n in OBJECT_NAMES if OBJ[n].get("free_points")])
def test_object_holes_and_gaps(name):
    plant, scene_graph, model, diagram = object_setup(name)
    context = diagram.CreateDefaultContext()
    query = scene_graph.get_query_output_port().Eval(
        scene_graph.GetMyContextFromRoot(context))
    body = plant.GetBodyByName(name, model)
    ids = set(plant.GetCollisionGeometriesForBody(body))
    for point in OBJ[name]["free_points"]:
        results = query.ComputeSignedDistanceToPoint(np.array(point["xyz"]))
        assert {r.id_G for r in results} == ids
        d = min(r.distance for r in results)
        assert d > 0.001, (name, point["label"], d)
    if name == "tape":
        # The hole is about 0.075 m across.
        results = query.ComputeSignedDistanceToPoint(np.array([0, 0, 0.015]))
        assert min(r.distance for r in results) == pytest.approx(0.0375,
                                                                 abs=0.002)


# --------------------------------------------------------------------------
# All objects on the table: drop, settle, render.
# --------------------------------------------------------------------------

# Seven columns across the table (y), two rows (x), long axes along x.
def layout():
    slots = [(x, y) for y in np.linspace(-0.48, 0.48, 7)
             for x in (-0.15, 0.15)]
    return {name: slots[i] for i, name in enumerate(OBJECT_NAMES)}


class SceneSetup:
    def __init__(self):
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, TIME_STEP)
        parser = make_parser(plant)
        (self.table,) = parser.AddModelsFromUrl(TABLE_URL)
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table"),
                         X_W_TABLE)
        self.models = {}
        for name in OBJECT_NAMES:
            (self.models[name],) = parser.AddModelsFromUrl(OBJ[name]["file"])
        plant.Finalize()
        scene_graph.AddRenderer("vtk",
                                MakeRenderEngineVtk(RenderEngineVtkParams()))
        # Camera 0.9 m above the table top centre, looking straight down;
        # image x along world +y, image y along world +x.
        R_WC = RotationMatrix(np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]],
                                       dtype=float).T)
        p_WC = X_W_TABLE.translation() + [0, 0, TABLE_TOP_Z + 0.9]
        core = RenderCameraCore(
            "vtk", CameraInfo(640, 480, 525.0, 525.0, 319.5, 239.5),
            ClippingRange(0.05, 5.0), RigidTransform())
        self.camera = builder.AddSystem(RgbdSensor(
            SceneGraph.world_frame_id(), RigidTransform(R_WC, p_WC),
            ColorRenderCamera(core), DepthRenderCamera(core,
                                                       DepthRange(0.1, 4.0))))
        builder.Connect(scene_graph.get_query_output_port(),
                        self.camera.query_object_input_port())
        self.plant, self.scene_graph = plant, scene_graph
        self.diagram = builder.Build()
        self.simulator = Simulator(self.diagram)
        context = self.simulator.get_mutable_context()
        plant_context = plant.GetMyMutableContextFromRoot(context)
        self.start = {}
        for name, (x, y) in layout().items():
            body = plant.GetBodyByName(name, self.models[name])
            X = X_W_TABLE @ RigidTransform([x, y, TABLE_TOP_Z + 0.01])
            plant.SetFreeBodyPose(plant_context, body, X)
            self.start[name] = X
        self.simulator.AdvanceTo(0.5)
        self.final = {}
        self.speed = {}
        for name in OBJECT_NAMES:
            body = plant.GetBodyByName(name, self.models[name])
            self.final[name] = plant.EvalBodyPoseInWorld(plant_context, body)
            V = plant.EvalBodySpatialVelocityInWorld(plant_context, body)
            self.speed[name] = np.linalg.norm(V.translational())
        cam_context = self.camera.GetMyContextFromRoot(context)
        self.rgb = np.array(
            self.camera.color_image_output_port().Eval(cam_context).data,
            copy=True)[:, :, :3].astype(float)
        self.label = np.array(
            self.camera.label_image_output_port().Eval(cam_context).data,
            copy=True)[:, :, 0]

    def label_of(self, name):
        body = self.plant.GetBodyByName(name, self.models[name])
        return int(body.index())

    def table_label(self):
        return int(self.plant.GetBodyByName("table", self.table).index())


@pytest.fixture(scope="module")
def scene():
    return SceneSetup()


@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_object_rests_on_table(scene, name):
    X = scene.final[name]
    top = TABLE_TOP_Z
    z = X.translation()[2]
    assert abs(z - top) < 0.01, (name, z)
    # Neither fell through nor wandered off.
    drift = np.linalg.norm(X.translation()[:2] - scene.start[name]
                           .translation()[:2])
    assert drift < 0.02, (name, drift)
    assert scene.speed[name] < 0.05, (name, scene.speed[name])
    # Still lying roughly as modelled (z axis up, within 15 degrees).
    tilt = math.degrees(math.acos(np.clip(X.rotation().matrix()[2, 2], -1,
                                          1)))
    assert tilt < 15, (name, tilt)


@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_object_is_rendered(scene, name):
    mask = scene.label == scene.label_of(name)
    n = int(mask.sum())
    assert n >= 300, (name, n)
    table_mask = scene.label == scene.table_label()
    assert table_mask.sum() > 100000
    table = scene.rgb[table_mask].mean(axis=0)
    # Median over the object's pixels of the colour distance (0-255 RGB) to
    # the mean table colour: robust to the dark, steep side faces that the
    # camera's headlight leaves unlit.
    contrast = float(np.median(np.linalg.norm(scene.rgb[mask] - table,
                                              axis=1)))
    if OBJ[name]["low_contrast"]:
        assert 3 < contrast < 30, (name, contrast)
    else:
        assert contrast > 60, (name, contrast)


def test_render_labels_are_only_known_bodies(scene):
    known = {scene.label_of(n) for n in OBJECT_NAMES} | {scene.table_label()}
    values = set(np.unique(scene.label).tolist())
    background = {int(RenderLabel.kDontCare), int(RenderLabel.kEmpty)}
    assert values - known - background == set()
    assert known <= values


# --------------------------------------------------------------------------
# Gripper pads against an object (hydroelastic contact).
# --------------------------------------------------------------------------

def test_pads_make_hydroelastic_contact_with_objects():
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, TIME_STEP)
    parser = make_parser(plant)
    (robot,) = parser.AddModelsFromUrl(ROBOT_URL)
    (glue,) = parser.AddModelsFromUrl(OBJ["glue"]["file"])
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", robot))
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, robot, NEUTRAL_Q + [0.012, 0.012])
    X_WG = plant.GetFrameByName("left_gripper_tool").CalcPoseInWorld(
        plant_context)
    # Glue stick (0.025 m across) between the pads (0.024 m apart), its axis
    # 3 cm inside the fingertips.
    radius = OBJ["glue"]["size"][2] / 2
    plant.SetFreeBodyPose(plant_context, plant.GetBodyByName("glue"),
                          X_WG @ RigidTransform([0, 0, -0.03 - radius]))
    query = scene_graph.get_query_output_port().Eval(
        scene_graph.GetMyContextFromRoot(context))
    surfaces = query.ComputeContactSurfaces(
        HydroelasticContactRepresentation.kPolygon)
    inspector = query.inspector()
    pads = {pad for f in ("l", "r") for pad in
            plant.GetCollisionGeometriesForBody(
                plant.GetBodyByName(f"left_gripper_{f}_finger"))}
    touching = {s.id_M() if s.id_M() in pads else s.id_N()
                for s in surfaces if {s.id_M(), s.id_N()} & pads}
    assert touching == pads
    for s in surfaces:
        assert s.total_area() > 0
    assert inspector.num_geometries() > 0


# --------------------------------------------------------------------------
# A short grasp: the PD-closed fingers hold objects against gravity.
# --------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["glue", "pen", "mouse", "screwdriver"])
def test_gripper_holds_object_against_gravity(name):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, TIME_STEP)
    parser = make_parser(plant)
    (robot,) = parser.AddModelsFromUrl(ROBOT_URL)
    (obj,) = parser.AddModelsFromUrl(OBJ[name]["file"])
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", robot))
    plant.set_gravity_enabled(robot, False)
    info = OBJ[name]
    width = info["grasp_width"]
    q_open = width / 2 + 0.008
    q_d = []
    for a in range(plant.num_actuators()):   # all on the robot
        act = plant.get_joint_actuator(JointActuatorIndex(a))
        if act.joint().name() in FINGER_JOINTS:
            act.set_controller_gains(PdControllerGains(p=2000.0, d=20.0))
            q_d.append(0.0)   # close: saturates near the 40 N effort limit
        else:
            act.set_controller_gains(PdControllerGains(p=1000.0, d=50.0))
            q_d.append(NEUTRAL_Q[ARM_JOINTS.index(act.joint().name())])
    plant.Finalize()
    source = builder.AddSystem(ConstantVectorSource(
        np.concatenate([q_d, np.zeros(len(q_d))])))
    builder.Connect(source.get_output_port(),
                    plant.get_desired_state_input_port(robot))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, robot, NEUTRAL_Q + [q_open, q_open])
    tool = plant.GetFrameByName("left_gripper_tool")
    X_WG = tool.CalcPoseInWorld(plant_context)
    # Object upside down in G (its top towards the palm), the middle of its
    # grasp pieces on the gripper's centre line, its bottom 1 cm inside the
    # fingertips. Gravity pulls it out of the fingers (G z is about down).
    body = plant.GetBodyByName(name, obj)
    inspector = scene_graph.model_inspector()
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for g in plant.GetCollisionGeometriesForBody(body):
        if inspector.GetName(g).split("::")[-1].rsplit("_collision", 1)[0] \
                in info["grasp_pieces"]:
            X_BG = inspector.GetPoseInFrame(g)
            e = shape_half_extents(inspector.GetShape(g),
                                   X_BG.rotation().matrix())
            lo = np.minimum(lo, X_BG.translation() - e)
            hi = np.maximum(hi, X_BG.translation() + e)
    c = (lo + hi) / 2
    R_GO = RotationMatrix.MakeXRotation(np.pi)
    p_GO = np.array([0, 0, -0.01]) - R_GO.multiply(np.array([c[0], c[1],
                                                            0.0]))
    X_GO = RigidTransform(R_GO, p_GO)
    plant.SetFreeBodyPose(plant_context, body, X_WG @ X_GO)
    assert X_WG.rotation().matrix()[2, 2] < -0.99   # G z points down
    simulator.AdvanceTo(0.8)
    X_WG = tool.CalcPoseInWorld(plant_context)
    X_GO_end = X_WG.inverse() @ plant.EvalBodyPoseInWorld(plant_context, body)
    slip = np.linalg.norm(X_GO_end.translation() - X_GO.translation())
    assert slip < 0.005, (name, slip)
    q = plant.GetPositions(plant_context, robot)
    opening = q[7] + q[8]
    # Squeezed: the compliant pads give by a millimetre or so.
    assert width - 0.003 < opening <= width + 1e-4, (name, opening)


# --------------------------------------------------------------------------
# Reach: top-down tool poses 2.5 cm above the table are solvable.
# --------------------------------------------------------------------------

def _top_down_ik(plant, tool, target):
    """Joint positions putting ``tool`` at ``target`` [m] (1 mm) pointing
    straight down (0.02 rad), near the neutral pose; None when unsolved."""
    from pydrake.multibody.inverse_kinematics import InverseKinematics
    from pydrake.solvers import Solve

    ik = InverseKinematics(plant)
    ik.AddPositionConstraint(tool, np.zeros(3), plant.world_frame(),
                             target - 0.001, target + 0.001)
    ik.AddAngleBetweenVectorsConstraint(plant.world_frame(), [0, 0, -1],
                                        tool, [0, 0, 1], 0.0, 0.02)
    q0 = np.array(NEUTRAL_Q + [0.02, 0.02])
    ik.prog().AddQuadraticErrorCost(np.eye(9), q0, ik.q())
    ik.prog().SetInitialGuess(ik.q(), q0)
    result = Solve(ik.prog())
    return result.GetSolution(ik.q()) if result.is_success() else None


# The left arm's object region (x 0.55-0.8 m, y 0-0.4 m) and the corners of
# the wider region of the facts sheet that the arm reaches (its corner
# x 0.8, y -0.1 is out of reach at this table height: shoulder to wrist
# pitch joint is at most 0.74 m).
@pytest.mark.parametrize("xy", [(0.55, 0.0), (0.55, 0.4), (0.8, 0.0),
                                (0.8, 0.4), (0.675, 0.2), (0.4, -0.1),
                                (0.4, 0.5), (0.8, 0.5)])
def test_top_down_grasp_poses_are_reachable(robot, xy):

    plant = robot.plant
    tool = robot.frame("left_gripper_tool")
    target = np.array([xy[0], xy[1], TABLE_TOP_Z + 0.025])
    q = _top_down_ik(plant, tool, target)
    assert q is not None, xy
    lower = plant.GetPositionLowerLimits()
    upper = plant.GetPositionUpperLimits()
    assert np.all(q >= lower - 1e-6) and np.all(q <= upper + 1e-6)
    robot.plant.SetPositions(robot.plant_context, q)
    X_WG = tool.CalcPoseInWorld(robot.plant_context)
    np.testing.assert_allclose(X_WG.translation(), target, atol=2e-3)


# --------------------------------------------------------------------------
# Bin.
# --------------------------------------------------------------------------

# The facts of the bin (models/dimensions.py): a box open at the top,
# 0.30 x 0.25 x 0.10 m outside, 1 cm walls, a 2 cm floor.
BIN_OUTER = np.array(BIN_OUTER_SIZE_M)
BIN_WALL = BIN_WALL_M
BIN_FLOOR = BIN_FLOOR_M
# The intended weld (documented in bin.sdf): on the table beside the
# object region.
X_W_BIN = RigidTransform(list(BIN_WELD_XYZ))
# The left arm's object region (x 0.55-0.8 m, y 0-0.4 m, facts sheet).
OBJECT_REGION = ((0.55, 0.8), (0.0, 0.4))


def bin_plant(object_names=()):
    """Table and bin welded as intended, and the named objects free."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, TIME_STEP)
    parser = make_parser(plant)
    parser.AddModelsFromUrl(TABLE_URL)
    (bin_model,) = parser.AddModelsFromUrl(BIN_URL)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table"), X_W_TABLE)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("bin", bin_model),
                     X_W_BIN)
    objects = {name: parser.AddModelsFromUrl(OBJ[name]["file"])[0]
               for name in object_names}
    plant.Finalize()
    return builder.Build(), plant, scene_graph, bin_model, objects


def test_bin_is_a_welded_open_box_beside_the_object_region():
    diagram, plant, scene_graph, bin_model, _ = bin_plant()
    # Welded: the bin adds no degree of freedom and no floating body.
    assert plant.num_positions() == 0
    body = plant.GetBodyByName("bin", bin_model)
    assert body.index() not in plant.GetFloatingBaseBodies()
    context = plant.CreateDefaultContext()
    lo, hi = collision_bounds(plant, scene_graph, body)
    np.testing.assert_allclose(lo, [-0.15, -0.125, 0.0], atol=1e-9)
    np.testing.assert_allclose(hi, [0.15, 0.125, 0.10], atol=1e-9)
    X_WF = plant.GetFrameByName("bin_floor_center", bin_model).CalcPoseInWorld(context)
    X_WO = plant.GetFrameByName("bin_opening_center", bin_model).CalcPoseInWorld(context)
    np.testing.assert_allclose(X_WF.translation(),
                               X_W_BIN.translation() + [0, 0, BIN_FLOOR], atol=1e-12)
    np.testing.assert_allclose(X_WO.translation(),
                               X_W_BIN.translation() + [0, 0, BIN_OUTER[2]], atol=1e-12)
    # Open at the top: nothing of the bin lies over its inside.
    query = scene_graph.get_query_output_port().Eval(
        scene_graph.GetMyContextFromRoot(diagram.CreateDefaultContext()))
    inside_top = X_WO.translation() - [0, 0, 0.01]
    distances = query.ComputeSignedDistanceToPoint(inside_top)
    assert min(d.distance for d in distances) > 0.05
    # Every collision geometry is compliant hydroelastic: our objects are
    # rigid, and against a rigid bin a dropped pen had only stiff point contact.
    inspector = scene_graph.model_inspector()
    geometries = plant.GetCollisionGeometriesForBody(body)
    assert len(geometries) == 5  # floor and four walls
    for gid in geometries:
        props = inspector.GetProximityProperties(gid)
        assert props.HasProperty("hydroelastic", "compliance_type")
        assert props.GetProperty("hydroelastic", "hydroelastic_modulus") == pytest.approx(1e7)
    # On the table top, clear of the object region.
    (x_lo, x_hi), (y_lo, y_hi) = OBJECT_REGION
    bin_lo = X_W_BIN.translation()[:2] - BIN_OUTER[:2] / 2
    bin_hi = X_W_BIN.translation()[:2] + BIN_OUTER[:2] / 2
    assert bin_lo[1] > y_hi + 0.05 or bin_hi[1] < y_lo - 0.05
    assert np.all(bin_lo >= [0.45, -0.40]) and np.all(bin_hi <= [1.05, 0.80])
    assert x_lo - 0.1 < X_W_BIN.translation()[0] < x_hi + 0.1


@pytest.mark.parametrize("name", ["mouse", "glue", "pen"])
def test_object_dropped_into_the_bin_stays_in_it(name):
    diagram, plant, _, bin_model, objects = bin_plant([name])
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    # Released 12 cm above the rim, tilted and off-centre, as a gripper
    # opening over the bin would let it go.
    X_WO = plant.GetFrameByName("bin_opening_center", bin_model).CalcPoseInWorld(
        plant_context)
    body = plant.GetBodyByName(name, objects[name])
    X_release = X_WO @ RigidTransform(RollPitchYaw(0.3, 0.2, 0.8), [0.03, -0.02, 0.12])
    plant.SetFreeBodyPose(plant_context, body, X_release)
    simulator.AdvanceTo(1.0)
    p = plant.EvalBodyPoseInWorld(plant_context, body).translation()
    inner_half = (BIN_OUTER[:2] - 2 * BIN_WALL) / 2
    offset = p - X_W_BIN.translation()
    assert np.all(np.abs(offset[:2]) < inner_half), (name, offset)
    assert BIN_FLOOR - 1e-3 < offset[2] < BIN_OUTER[2], (name, offset)
    speed = np.linalg.norm(
        plant.EvalBodySpatialVelocityInWorld(plant_context, body).translational())
    assert speed < 0.05, (name, speed)


def test_bin_opening_is_reachable_from_above(robot):

    plant = robot.plant
    tool = robot.frame("left_gripper_tool")
    # The fingertips 10 cm above the rim's centre, pointing down: where the
    # gripper would let an object go.
    target = X_W_BIN.translation() + [0, 0, BIN_OUTER[2] + 0.10]
    q = _top_down_ik(plant, tool, target)
    assert q is not None
    assert np.all(q >= plant.GetPositionLowerLimits() - 1e-6)
    assert np.all(q <= plant.GetPositionUpperLimits() + 1e-6)
    plant.SetPositions(robot.plant_context, q)
    np.testing.assert_allclose(tool.CalcPoseInWorld(robot.plant_context).translation(),
                               target, atol=2e-3)
