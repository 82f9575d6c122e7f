"""The grasp station: a scenario turned into a named Diagram.

``MakeGraspStation(scenario, object_spec)`` builds the plant with the
Baxter-like robot, the table and one object, the scene graph, a VTK
``RgbdSensor`` from the scenario's ``CameraConfig`` (headless), Kinect-like
depth noise, and the three planner systems connected::

    rgbd_sensor --color--> RgbdSegmenter --mask--> FuzzyGmmGraspPlanner
         |       --depth--> KinectDepthNoise --^          |  grasp_plan
         |                                                v
         +--body_pose_in_world (X_WC)--------> GraspToGripperPose --> X_WG, opening

Exported diagram ports: inputs ``background_color_image`` and
``background_depth_image`` (fixed by :meth:`GraspStation.capture_background`);
outputs ``color_image``, ``depth_image``, ``label_image``, ``mask``,
``grasp_plan``, ``X_WC``, ``X_WG``, ``opening``, ``found`` and the plant's
``<instance>.state`` ports.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Meshcat, SceneGraph
from pydrake.lcm import DrakeLcm
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant
from pydrake.multibody.tree import (
    ModelInstanceIndex,
    PdControllerGains,
    RigidBody,
    SpatialInertia,
)
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import Context, Diagram, DiagramBuilder
from pydrake.systems.lcm import LcmBuses
from pydrake.systems.primitives import ConstantValueSource, TrajectorySource
from pydrake.systems.sensors import ApplyCameraConfig, CameraInfo, RgbdSensor
from pydrake.trajectories import PiecewisePolynomial
from pydrake.visualization import ApplyVisualizationConfig

from fgm_drake.models import PACKAGE_NAME, package_xml
from fgm_drake.planner import GraspPlan
from fgm_drake.systems.control import GravityCompensation, JointTrajectoryPlayer, hold_trajectory
from fgm_drake.systems.object_models import (  # noqa: F401 - object_catalogue re-exported
    PreparedModel,
    checked_inertia,
    geometry_bounds,
    object_catalogue,
    prepare_model,
    resolve_object,
    warn_once,
)
from fgm_drake.systems.perception import (
    FuzzyGmmGraspPlanner,
    GraspToGripperPose,
    KinectDepthNoise,
    RgbdSegmenter,
    color_array,
    depth_array,
)
from fgm_drake.systems.scenario import ObjectModel, Scenario

logger = logging.getLogger(__name__)

ROBOT_URL = f"package://{PACKAGE_NAME}/baxter_like/baxter_like.sdf"
TABLE_URL = f"package://{PACKAGE_NAME}/table/table.sdf"
# The table's weld (models/table/table.sdf): its top spans x 0.45-1.05 m and
# y -0.40-0.80 m, 0.76 m above the floor; the robot's base is the world origin.
X_W_TABLE = RigidTransform([0.75, 0.20, 0.0])
TABLE_TOP_Z_M = 0.76
TABLE_TOP_X_M = (0.45, 1.05)
TABLE_TOP_Y_M = (-0.40, 0.80)
# An object's footprint must stay this far inside the table's edges [m].
TABLE_EDGE_MARGIN_M = 0.06
# Where an object waits while the background view is taken: under the
# middle of the table top, hidden from a camera above it. Not far away: the
# renderer's shadow map spans the whole scene, and an object 10 m down made
# the background's shadows coarser than the view's.
X_W_PARKED = RigidTransform([0.75, 0.20, 0.35])

ARM_JOINTS = ("left_s0", "left_s1", "left_e0", "left_e1", "left_w0", "left_w1", "left_w2")
FINGER_JOINTS = ("left_gripper_l_finger_joint", "left_gripper_r_finger_joint")
# The left arm raised out to the side, out of the camera's view of the table.
ARM_HOME_Q = (1.2, -1.2, 0.0, 2.0, 0.0, 0.8, 0.0)


def home_positions() -> np.ndarray:
    """The robot's 9 joint positions at home: arm raised, gripper open."""
    return np.array([*ARM_HOME_Q, 0.05, 0.05])


def _set_pd_gains(plant: MultibodyPlant, robot: ModelInstanceIndex, scenario: Scenario) -> None:
    control = scenario.control
    gains = [*zip(control.arm_kp, control.arm_kd, strict=True)]
    gains += [(control.finger_kp, control.finger_kd)] * len(FINGER_JOINTS)
    for name, (kp, kd) in zip(ARM_JOINTS + FINGER_JOINTS, gains, strict=True):
        actuator = plant.GetJointActuatorByName(name, robot)
        actuator.set_controller_gains(PdControllerGains(p=kp, d=kd))


def make_robot_plant() -> MultibodyPlant:
    """The robot alone, welded at the world origin (for IK and gravity
    compensation): the same 9 joints in the same order as in the station."""
    plant = MultibodyPlant(time_step=0.0)
    parser = Parser(plant)
    ConfigureParser(parser)
    (robot,) = parser.AddModels(url=ROBOT_URL)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", robot))
    plant.Finalize()
    return plant


def ConfigureParser(parser: Parser) -> None:
    """Registers ``package://fgm_drake_models`` with a parser."""
    parser.package_map().AddPackageXml(str(package_xml()))


def check_placement_on_table(scenario: Scenario) -> None:
    """Raises ValueError when the placement ranges leave the table top."""
    x_lo, x_hi = TABLE_TOP_X_M[0] + TABLE_EDGE_MARGIN_M, TABLE_TOP_X_M[1] - TABLE_EDGE_MARGIN_M
    y_lo, y_hi = TABLE_TOP_Y_M[0] + TABLE_EDGE_MARGIN_M, TABLE_TOP_Y_M[1] - TABLE_EDGE_MARGIN_M
    x_range, y_range = scenario.placement.x_m, scenario.placement.y_m
    if x_range[0] < x_lo or x_range[1] > x_hi or y_range[0] < y_lo or y_range[1] > y_hi:
        raise ValueError(
            f"scenario.placement puts objects off the table: x {x_range}, y {y_range} m, but "
            f"the table top (less a {TABLE_EDGE_MARGIN_M} m margin) spans x "
            f"[{x_lo:.2f}, {x_hi:.2f}] and y [{y_lo:.2f}, {y_hi:.2f}] m"
        )


# Objects are put down this far above the table top, then settle [m].
_DROP_HEIGHT_M = 5e-4
# The six ways a model can lie on a face: which of its axes points up.
_RESTING_FACES = (RollPitchYaw(0, 0, 0), RollPitchYaw(math.pi, 0, 0),
                  RollPitchYaw(math.pi / 2, 0, 0), RollPitchYaw(-math.pi / 2, 0, 0),
                  RollPitchYaw(0, math.pi / 2, 0), RollPitchYaw(0, -math.pi / 2, 0))


def X_W_object(x_m: float, y_m: float, yaw_rad: float,
               depth_below_origin_m: float = 0.0,
               R_face: RotationMatrix | None = None) -> RigidTransform:
    """An object's pose on the table top: turned by ``yaw_rad`` after
    ``R_face``, its origin ``depth_below_origin_m`` above the table, so the
    lowest point of its geometry rests on it."""
    R_WO = RotationMatrix(RollPitchYaw(0.0, 0.0, yaw_rad)).multiply(
        R_face if R_face is not None else RotationMatrix())
    return RigidTransform(R_WO, [x_m, y_m, TABLE_TOP_Z_M + depth_below_origin_m + _DROP_HEIGHT_M])


def _single_free_body(
    plant: MultibodyPlant, instance: ModelInstanceIndex, where: str
) -> RigidBody:
    bodies = [plant.get_body(index) for index in plant.GetBodyIndices(instance)]
    if len(bodies) != 1:
        raise ValueError(
            f"{where} must hold exactly one body (a free object), it has {len(bodies)}: "
            f"{[b.name() for b in bodies]}"
        )
    return bodies[0]


@dataclass
class CapturedView:
    """One RGB-D capture: (H, W, 3) uint8 RGB, (H, W) float32 depth [m]
    (noisy when the scenario says so), (H, W) int label image (None when
    the capture skipped it)."""

    color: np.ndarray
    depth: np.ndarray
    label: np.ndarray | None


@dataclass
class GraspStation:
    """The built diagram and handles to its parts."""

    scenario: Scenario
    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: SceneGraph
    controller_plant: MultibodyPlant
    # The robot's desired state: Drake's TrajectorySource (the default) or,
    # with ``python_controllers=True``, our JointTrajectoryPlayer.
    player: TrajectorySource | JointTrajectoryPlayer
    robot: ModelInstanceIndex
    object_name: str
    object_instance: ModelInstanceIndex
    object_body: RigidBody
    object_label: int
    # The object's inertia as simulated (the file's, or its geometry's).
    object_inertia: SpatialInertia
    object_model: PreparedModel
    sensor: RgbdSensor
    depth_noise: KinectDepthNoise | None
    segmenter: RgbdSegmenter
    planner: FuzzyGmmGraspPlanner
    to_gripper_pose: GraspToGripperPose
    camera_info: CameraInfo
    meshcat: Meshcat | None

    def create_context(self) -> Context:
        """A default context with the arm at home and the gripper open (and
        its trajectory source holding home)."""
        if isinstance(self.player, TrajectorySource):
            # The source keeps its trajectory in the system, not the context.
            self.player.UpdateTrajectory(hold_trajectory(home_positions()))
        context = self.diagram.CreateDefaultContext()
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        self.plant.SetPositions(plant_context, self.robot, home_positions())
        self.object_body.SetSpatialInertiaInBodyFrame(plant_context, self.object_inertia)
        return context

    def resting_pose(self, x_m: float, y_m: float, yaw_rad: float,
                     R_face: RotationMatrix | None = None) -> RigidTransform:
        """The object's pose on the table, turned by ``yaw_rad`` after
        ``R_face``, with the lowest point of its collision geometry on the
        table top, wherever the model's origin is, and its origin at
        ``(x_m, y_m)`` [m] (or, for a model whose origin lies off its own
        footprint, the middle of the footprint). ``placement.support:
        origin``: the origin at ``(x_m, y_m)`` on the table top."""
        if self.scenario.placement.support == "origin":
            return X_W_object(x_m, y_m, yaw_rad, 0.0, R_face)
        R_WO = RotationMatrix(RollPitchYaw(0.0, 0.0, yaw_rad)).multiply(
            R_face if R_face is not None else RotationMatrix())
        lower, upper = geometry_bounds(self.plant, self.scene_graph.model_inspector(),
                                       self.object_body, R_WO)
        shift = np.zeros(2)
        if np.any(lower[:2] > 0) or np.any(upper[:2] < 0):
            shift = (lower[:2] + upper[:2]) / 2
        return X_W_object(x_m - shift[0], y_m - shift[1], yaw_rad, -lower[2], R_face)

    def set_robot_trajectory(self, context: Context, trajectory: PiecewisePolynomial) -> None:
        """Makes the robot's PD actuators follow ``trajectory`` (9 rows: arm
        [rad], fingers [m]; time [s] on the context's clock) from now on,
        holding its end points outside its time span."""
        if isinstance(self.player, JointTrajectoryPlayer):
            self.player.set_trajectory(self.player.GetMyMutableContextFromRoot(context),
                                       trajectory)
            return
        if trajectory.rows() != len(home_positions()):
            raise ValueError(f"the trajectory has {trajectory.rows()} rows; expected "
                             f"{len(home_positions())}")
        self.player.UpdateTrajectory(trajectory)
        # The source's output is cached against the context's time, which the
        # new trajectory does not change: setting the time anew discards it.
        context.SetTime(context.get_time())

    def remove_renderers(self, context: Context) -> None:
        """Removes the render engines from ``context`` (not from the
        diagram): no image can be rendered from it afterwards. SceneGraph
        moves every render engine's geometry at each pose update, so a
        simulation that renders nothing more runs faster without them; the
        physics is the same."""
        scene_graph_context = self.scene_graph.GetMyMutableContextFromRoot(context)
        names = {self.sensor.default_color_render_camera().core().renderer_name(),
                 self.sensor.default_depth_render_camera().core().renderer_name()}
        for name in sorted(names):
            if self.scene_graph.HasRenderer(scene_graph_context, name):
                self.scene_graph.RemoveRenderer(scene_graph_context, name)

    def robot_positions(self, context: Context) -> np.ndarray:
        """The robot's 9 joint positions (7 arm [rad], 2 fingers [m])."""
        return self.plant.GetPositions(self.plant.GetMyContextFromRoot(context), self.robot)

    def set_object_pose(self, context: Context, X_WO: RigidTransform) -> None:
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        self.plant.SetFreeBodyPose(plant_context, self.object_body, X_WO)
        self.plant.SetFreeBodySpatialVelocity(plant_context, self.object_body,
                                              SpatialVelocity.Zero())

    def object_pose(self, context: Context) -> RigidTransform:
        plant_context = self.plant.GetMyContextFromRoot(context)
        return self.plant.EvalBodyPoseInWorld(plant_context, self.object_body)

    def set_noise_seed(self, context: Context, seed: int) -> None:
        if self.depth_noise is not None:
            self.depth_noise.set_seed(self.depth_noise.GetMyMutableContextFromRoot(context), seed)

    def capture(self, context: Context, *, label: bool = True) -> CapturedView:
        """Renders the camera's current view; ``label=False`` skips the
        label image (a render of its own that only measurements need)."""
        color = color_array(self.diagram.GetOutputPort("color_image").Eval(context))
        depth = depth_array(self.diagram.GetOutputPort("depth_image").Eval(context))
        label_image = None
        if label:
            label_image = np.array(
                self.diagram.GetOutputPort("label_image").Eval(context).data[..., 0])
        return CapturedView(color, depth, label_image)

    def capture_background(self, context: Context, seed: int, *,
                           label: bool = True) -> CapturedView:
        """Takes the background view with the object parked out of sight and
        fixes the segmenter's background inputs with it; the object returns
        to where it was. ``label=False`` skips the label image."""
        X_WO = self.object_pose(context)
        self.set_object_pose(context, X_W_PARKED)
        self.set_noise_seed(context, seed)
        view = self.capture(context, label=label)
        self.diagram.GetInputPort("background_color_image").FixValue(
            context, self.diagram.GetOutputPort("color_image").Eval(context)
        )
        self.diagram.GetInputPort("background_depth_image").FixValue(
            context, self.diagram.GetOutputPort("depth_image").Eval(context)
        )
        self.set_object_pose(context, X_WO)
        return view

    def object_mask(self, view: CapturedView) -> np.ndarray:
        """The true object mask of a view, from the label image."""
        return view.label == self.object_label

    def plan(self, context: Context) -> GraspPlan:
        return self.diagram.GetOutputPort("grasp_plan").Eval(context)

    def X_WC(self, context: Context) -> RigidTransform:
        return self.diagram.GetOutputPort("X_WC").Eval(context)


def _object_render_label(plant: MultibodyPlant, scene_graph, body: RigidBody) -> int:
    inspector = scene_graph.model_inspector()
    labels = set()
    for geometry_id in plant.GetVisualGeometriesForBody(body):
        properties = inspector.GetPerceptionProperties(geometry_id)
        if properties is not None and properties.HasProperty("label", "id"):
            labels.add(int(properties.GetProperty("label", "id")))
    if len(labels) != 1:
        raise ValueError(
            f"object {body.name()} has render labels {sorted(labels)}; expected one"
        )
    return labels.pop()


def MakeGraspStation(
    scenario: Scenario, object_spec: str | ObjectModel, *, meshcat: Meshcat | None = None,
    python_controllers: bool = False,
) -> GraspStation:
    """Builds the station diagram for one object of a scenario (a catalogue
    name, a model file, or an :class:`ObjectModel` with a scale).

    The robot's commands come from Drake's own C++ systems: a
    ``TrajectorySource`` (positions and velocities) for the PD actuators'
    desired state and ``InverseDynamics`` in gravity-compensation mode for
    the actuation. They run at every time step; ``python_controllers=True``
    uses our Python :class:`JointTrajectoryPlayer` and
    :class:`GravityCompensation` instead (the same commands, slower; kept to
    compare against).

    Raises ValueError for an unknown object, a missing or unreadable model
    or mesh file, a model with other than one body, or a placement off the
    table. Meshes Drake cannot use and scaled models are prepared first
    (:func:`fgm_drake.systems.object_models.prepare_model`).
    """
    scenario.validate()
    check_placement_on_table(scenario)
    model = object_spec if isinstance(object_spec, ObjectModel) else ObjectModel(file=object_spec)
    prepared = prepare_model(model.file, model.scale, model.name or None)
    object_name = prepared.name
    if not scenario.camera.X_BC.GetDeterministicValue().IsExactlyIdentity():
        raise ValueError("scenario.camera.X_BC must be identity (the colour camera is the body)")

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(scenario.plant_config, scenario.scene_graph_config,
                                           builder)
    parser = Parser(plant)
    ConfigureParser(parser)
    (robot,) = parser.AddModels(url=ROBOT_URL)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", robot))
    (table,) = parser.AddModels(url=TABLE_URL)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table", table), X_W_TABLE)
    parser.SetAutoRenaming(True)
    try:
        if prepared.url is not None:
            instances = parser.AddModels(url=prepared.url)
        else:
            instances = parser.AddModels(file_name=prepared.file_name)
    except RuntimeError as error:
        raise ValueError(f"cannot load object model {prepared.source}: {error}") from None
    if len(instances) != 1:
        raise ValueError(f"{prepared.source} must hold one model, it has {len(instances)}")
    object_instance = instances[0]
    object_body = _single_free_body(plant, object_instance, prepared.source)
    _set_pd_gains(plant, robot, scenario)
    plant.Finalize()
    if not object_body.is_floating_base_body():
        raise ValueError(f"object {object_name} must be a free body (not welded)")
    object_inertia = object_body.default_spatial_inertia()
    if scenario.object_inertia == "checked":
        object_inertia, why = checked_inertia(plant, scene_graph.model_inspector(), object_body)
        if why is not None:
            warn_once(f"inertia {prepared.source}", (
                f"object {object_name}: the inertia of body {object_body.name()} in "
                f"{prepared.source} cannot be right ({why}); using its collision geometry's at "
                f"{object_inertia.get_mass():.3g} kg (scenario.object_inertia: file keeps it)"))

    lcm_buses = LcmBuses()
    lcm_buses.Add("default", DrakeLcm("memq://null"))
    ApplyCameraConfig(config=scenario.camera, builder=builder, lcm_buses=lcm_buses,
                      plant=plant, scene_graph=scene_graph)
    sensor: RgbdSensor = builder.GetSubsystemByName(f"rgbd_sensor_{scenario.camera.name}")
    intrinsics = sensor.default_color_render_camera().core().intrinsics()
    camera_info = CameraInfo(intrinsics.width(), intrinsics.height(), intrinsics.focal_x(),
                             intrinsics.focal_y(), intrinsics.center_x(), intrinsics.center_y())

    depth_port = sensor.GetOutputPort("depth_image_32f")
    depth_noise = None
    if scenario.depth_noise.enabled:
        noise = scenario.depth_noise
        depth_noise = builder.AddNamedSystem("depth_noise", KinectDepthNoise(
            sigma_base_m=noise.sigma_base_m, sigma_quadratic_per_m=noise.sigma_quadratic_per_m,
            sigma_offset_m=noise.sigma_offset_m, quantization_per_m=noise.quantization_per_m,
            seed=scenario.random_seed))
        builder.Connect(depth_port, depth_noise.get_input_port())
        depth_port = depth_noise.get_output_port()

    segmenter = builder.AddNamedSystem("segmenter", RgbdSegmenter(scenario.planner))
    planner = builder.AddNamedSystem(
        "planner", FuzzyGmmGraspPlanner(scenario.gripper, scenario.planner))
    known_table = (TABLE_TOP_Z_M if scenario.calibration_error.correction == "table_plane"
                   else None)
    to_pose = builder.AddNamedSystem("grasp_to_gripper_pose", GraspToGripperPose(known_table))
    info_source = builder.AddNamedSystem(
        "camera_info", ConstantValueSource(AbstractValue.Make(camera_info)))

    builder.Connect(sensor.GetOutputPort("color_image"), segmenter.GetInputPort("color_image"))
    builder.Connect(depth_port, segmenter.GetInputPort("depth_image"))
    builder.Connect(segmenter.GetOutputPort("mask"), planner.GetInputPort("mask"))
    builder.Connect(depth_port, planner.GetInputPort("depth_image"))
    builder.Connect(info_source.get_output_port(), planner.GetInputPort("camera_info"))
    builder.Connect(planner.GetOutputPort("grasp_plan"), to_pose.GetInputPort("grasp_plan"))
    builder.Connect(sensor.GetOutputPort("body_pose_in_world"), to_pose.GetInputPort("X_WC"))

    controller_plant = make_robot_plant()
    if python_controllers:
        player = builder.AddNamedSystem("joint_trajectory_player",
                                        JointTrajectoryPlayer(home_positions()))
        gravity = builder.AddNamedSystem("gravity_compensation",
                                         GravityCompensation(controller_plant))
    else:
        # [q_d, v_d], the velocities zero outside the trajectory's span, as
        # JointTrajectoryPlayer gives them.
        player = builder.AddNamedSystem("joint_trajectory_player", TrajectorySource(
            hold_trajectory(home_positions()), output_derivative_order=1,
            zero_derivatives_beyond_limits=True))
        if not np.array_equal(controller_plant.MakeActuationMatrix(),
                              np.eye(controller_plant.num_velocities())):
            raise ValueError("the robot's actuators must drive its joints one to one, in order")
        # -tau_g, which with an identity actuation matrix is the actuation.
        gravity = builder.AddNamedSystem("gravity_compensation", InverseDynamics(
            controller_plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation))
    builder.Connect(player.get_output_port(), plant.get_desired_state_input_port(robot))
    builder.Connect(plant.get_state_output_port(robot), gravity.get_input_port())
    builder.Connect(gravity.get_output_port(), plant.get_actuation_input_port(robot))
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")

    builder.ExportInput(segmenter.GetInputPort("background_color_image"),
                        "background_color_image")
    builder.ExportInput(segmenter.GetInputPort("background_depth_image"),
                        "background_depth_image")
    builder.ExportOutput(sensor.GetOutputPort("color_image"), "color_image")
    builder.ExportOutput(depth_port, "depth_image")
    builder.ExportOutput(sensor.GetOutputPort("label_image"), "label_image")
    builder.ExportOutput(sensor.GetOutputPort("body_pose_in_world"), "X_WC")
    builder.ExportOutput(segmenter.GetOutputPort("mask"), "mask")
    builder.ExportOutput(planner.GetOutputPort("grasp_plan"), "grasp_plan")
    for name in ("X_WG", "opening", "found"):
        builder.ExportOutput(to_pose.GetOutputPort(name), name)
    for index in range(plant.num_model_instances()):
        instance = ModelInstanceIndex(index)
        if plant.num_positions(instance) > 0:
            builder.ExportOutput(plant.get_state_output_port(instance),
                                 f"{plant.GetModelInstanceName(instance)}.state")

    if meshcat is not None:
        ApplyVisualizationConfig(scenario.visualization, builder, meshcat=meshcat,
                                 lcm_buses=lcm_buses)

    diagram = builder.Build()
    diagram.set_name(f"grasp_station_{object_name}")
    return GraspStation(
        scene_graph=scene_graph,
        controller_plant=controller_plant,
        player=player,
        scenario=scenario,
        diagram=diagram,
        plant=plant,
        robot=robot,
        object_name=object_name,
        object_instance=object_instance,
        object_body=object_body,
        object_label=_object_render_label(plant, scene_graph, object_body),
        object_inertia=object_inertia,
        object_model=prepared,
        sensor=sensor,
        depth_noise=depth_noise,
        segmenter=segmenter,
        planner=planner,
        to_gripper_pose=to_pose,
        camera_info=camera_info,
        meshcat=meshcat,
    )


def sample_object_pose(station: GraspStation, rng: np.random.Generator) -> RigidTransform:
    """A resting pose of the station's object from its scenario's placement
    distribution: x, y, yaw, then (``resting_face: random``) the face down."""
    placement = station.scenario.placement
    x_m, y_m = rng.uniform(*placement.x_m), rng.uniform(*placement.y_m)
    yaw_rad = math.radians(rng.uniform(*placement.yaw_deg))
    R_face = None
    if placement.resting_face == "random":
        R_face = RotationMatrix(_RESTING_FACES[rng.integers(len(_RESTING_FACES))])
    return station.resting_pose(x_m, y_m, yaw_rad, R_face)


def sample_calibration_error(scenario: Scenario, rng: np.random.Generator) -> RigidTransform:
    """A calibration error ``X_CCb``: per-axis Gaussian translation [m] and
    rotation (roll, pitch, yaw) [deg] with the scenario's deviations."""
    error = scenario.calibration_error
    translation = rng.normal(0.0, error.translation_sigma_m, 3)
    angles = np.radians(rng.normal(0.0, error.rotation_sigma_deg, 3))
    return RigidTransform(RotationMatrix(RollPitchYaw(angles)), translation)
