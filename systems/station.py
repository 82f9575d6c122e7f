"""The grasp station: a scenario turned into a named Diagram.

``MakeGraspStation(scenario, objects)`` returns the Diagram (a
:class:`GraspStation`, which adds look-ups and the trial's steps to it). It
builds the plant from the
scenario's model directives (the Baxter-like robot, the table and, where a
scenario asks for it, the bin), adds the free objects, the scene graph, a
VTK ``RgbdSensor`` from the scenario's ``CameraConfig`` (headless),
Kinect-like depth noise, and the three planner systems connected::

    rgbd_sensor --color--> RgbdSegmenter --mask/labels--> FuzzyGmmGraspPlanner
         |       --depth--> KinectDepthNoise --^                 |  grasp_plan
         |                                                       v
         +--body_pose_in_world (X_WC)---------------> GraspToGripperPose --> X_WG, opening

Exported ports are named ``"<system>.<port>"`` as ``MakeHardwareStation``
names them (``<camera>`` is ``scenario.camera.name``, e.g. ``kinect``):
inputs ``segmenter.background_color_image`` and
``segmenter.background_depth_image`` (fixed by
:meth:`GraspStation.capture_background`); outputs ``<camera>.color_image``,
``<camera>.depth_image`` (noisy when the scenario says so),
``<camera>.label_image``, ``<camera>.X_WC``, ``segmenter.mask``,
``segmenter.labels``, ``planner.grasp_plan``, ``grasp_to_gripper_pose.X_WG``,
``.opening`` and ``.found``, ``plant.contact_results`` and each moving model
instance's ``<instance>.state``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Meshcat, SceneGraph
from pydrake.lcm import DrakeLcm
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.parsing import ModelDirectives, Parser, ProcessModelDirectives
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant
from pydrake.multibody.tree import (
    ModelInstanceIndex,
    PdControllerGains,
    RigidBody,
    SpatialInertia,
)
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, OutputPort
from pydrake.systems.lcm import LcmBuses
from pydrake.systems.primitives import ConstantValueSource, TrajectorySource
from pydrake.systems.sensors import ApplyCameraConfig, CameraInfo, ImageDepth32F, ImageRgba8U
from pydrake.trajectories import PiecewisePolynomial
from pydrake.visualization import ApplyVisualizationConfig

from fgm_drake.models import package_xml
from fgm_drake.models.dimensions import (
    FINGER_STROKE_M,
    TABLE_TOP_X_M,
    TABLE_TOP_Y_M,
    TABLE_TOP_Z_M,
    TABLE_WELD_XYZ,
)
from fgm_drake.planner import GraspPlan
from fgm_drake.systems.background import BackgroundCache
from fgm_drake.systems.control import hold_trajectory
from fgm_drake.systems.motion import GraspMotion, plan_grasp_motion
from fgm_drake.systems.object_models import (  # noqa: F401 - object_catalogue re-exported
    PreparedModel,
    checked_inertia,
    geometry_bounds,
    object_catalogue,
    prepare_object,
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
from fgm_drake.systems.scenario import ROBOT_MODEL, ObjectModel, Scenario

logger = logging.getLogger(__name__)

# The segmenter's background inputs, which capture_background fixes; a
# perception context taken over by a simulation that has none gets empty
# images, which the segmenter refuses.
_BACKGROUND_INPUTS = ("segmenter.background_color_image", "segmenter.background_depth_image")
_NO_BACKGROUND = {_BACKGROUND_INPUTS[0]: ImageRgba8U(), _BACKGROUND_INPUTS[1]: ImageDepth32F()}
# Where an object waits while the background view is taken: under the
# middle of the table top, hidden from a camera above it. Not far away: the
# renderer's shadow map spans the whole scene, and an object 10 m down made
# the background's shadows coarser than the view's.
X_W_PARKED = RigidTransform([TABLE_WELD_XYZ[0], TABLE_WELD_XYZ[1], 0.35])
# An object's footprint must stay this far inside the table's edges [m].
TABLE_EDGE_MARGIN_M = 0.06

ARM_JOINTS = ("left_s0", "left_s1", "left_e0", "left_e1", "left_w0", "left_w1", "left_w2")
FINGER_JOINTS = ("left_gripper_l_finger_joint", "left_gripper_r_finger_joint")
# The left arm raised out to the side, out of the camera's view of the table.
ARM_HOME_Q = (1.2, -1.2, 0.0, 2.0, 0.0, 0.8, 0.0)


def home_positions() -> np.ndarray:
    """The robot's 9 joint positions at home: arm raised, gripper open."""
    return np.array([*ARM_HOME_Q, FINGER_STROKE_M, FINGER_STROKE_M])


def _set_pd_gains(plant: MultibodyPlant, robot: ModelInstanceIndex, scenario: Scenario) -> None:
    control = scenario.control
    gains = [*zip(control.arm_kp, control.arm_kd, strict=True)]
    gains += [(control.finger_kp, control.finger_kd)] * len(FINGER_JOINTS)
    for name, (kp, kd) in zip(ARM_JOINTS + FINGER_JOINTS, gains, strict=True):
        actuator = plant.GetJointActuatorByName(name, robot)
        actuator.set_controller_gains(PdControllerGains(p=kp, d=kd))


def make_robot_plant(scenario: Scenario | None = None) -> MultibodyPlant:
    """The robot alone, its base welded at the world origin (for IK and
    gravity compensation): the same 9 joints in the same order as in the
    station. The robot's file is the one the scenario's directives add."""
    plant = MultibodyPlant(time_step=0.0)
    parser = Parser(plant)
    ConfigureParser(parser)
    (robot,) = parser.AddModels(url=robot_url(scenario or Scenario()))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", robot))
    plant.Finalize()
    return plant


def robot_url(scenario: Scenario) -> str:
    """The file the scenario's directives add as the robot (``ROBOT_MODEL``)."""
    for directive in scenario.directives:
        if directive.add_model is not None and directive.add_model.name == ROBOT_MODEL:
            return directive.add_model.file
    raise ValueError(f"scenario.directives add no model named {ROBOT_MODEL!r}; the station "
                     "drives the robot of that name (keep the default directives' robot)")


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


@dataclass(frozen=True)
class StationObject:
    """One free object of a station."""

    name: str
    instance: ModelInstanceIndex
    body: RigidBody
    # The inertia as simulated (the file's, or its collision geometry's).
    inertia: SpatialInertia
    # Its render label in the camera's label image.
    render_label: int
    model: PreparedModel


class GraspStation(Diagram):
    """The station: the Diagram itself, built by :func:`MakeGraspStation`,
    with what scripts need to find in it. Its subsystems are named
    (``plant``, ``scene_graph``, ``segmenter``, ``planner``,
    ``grasp_to_gripper_pose``, ``depth_noise``, ``joint_trajectory_player``,
    ``rgbd_sensor_<camera>``), its ports are exported as
    ``"<system>.<port>"`` (module docstring); simulate it as any Diagram
    (``Simulator(station, station.create_context())``).

    ``plant``, ``scene_graph``, ``robot`` and ``objects`` are its parts;
    ``controller_plant`` the robot alone (IK, gravity compensation);
    ``camera_info`` the camera's intrinsics; ``meshcat`` the viewer it
    publishes to, or None."""

    def __init__(self, builder: DiagramBuilder, name: str, *, scenario: Scenario,
                 plant: MultibodyPlant, scene_graph: SceneGraph, robot: ModelInstanceIndex,
                 objects: tuple[StationObject, ...], controller_plant: MultibodyPlant,
                 camera_info: CameraInfo, meshcat: Meshcat | None) -> None:
        Diagram.__init__(self)
        builder.BuildInto(self)
        self.set_name(name)
        self.scenario = scenario
        self.plant, self.scene_graph, self.robot = plant, scene_graph, robot
        self.objects = objects
        self.controller_plant = controller_plant
        self.camera_info = camera_info
        self.meshcat = meshcat
        # The context the camera renders in for simulation contexts, which
        # hold no render engines (perception_context), made on first use;
        # the simulation context it was last brought up to, and what of it.
        self._perception: Context | None = None
        self._perceived_context: Context | None = None
        self._perceived: dict = {}
        # create_context()'s context with its render engines removed, which
        # simulation_context() clones.
        self._simulation_template: Context | None = None
        # The clean background images, kept while the robot is out of view
        # (capture_background), made on first use.
        self._background: BackgroundCache | None = None

    def __repr__(self) -> str:
        return f"GraspStation({self.get_name()!r})"

    @property
    def object(self) -> StationObject:
        """The object of a one-object station (the first of several)."""
        return self.objects[0]

    @property
    def camera(self) -> str:
        return self.scenario.camera.name

    def port(self, name: str) -> OutputPort:
        """The exported output ``name``; a bare camera port name
        (``color_image``, ``depth_image``, ``label_image``, ``X_WC``) is the
        camera's."""
        if "." not in name:
            name = f"{self.camera}.{name}"
        return self.GetOutputPort(name)

    @property
    def segmenter(self) -> RgbdSegmenter:
        return self.GetSubsystemByName("segmenter")

    @property
    def planner(self) -> FuzzyGmmGraspPlanner:
        return self.GetSubsystemByName("planner")

    @property
    def to_gripper_pose(self) -> GraspToGripperPose:
        return self.GetSubsystemByName("grasp_to_gripper_pose")

    @property
    def depth_noise(self) -> KinectDepthNoise | None:
        if not self.HasSubsystemNamed("depth_noise"):
            return None
        return self.GetSubsystemByName("depth_noise")

    @property
    def player(self) -> TrajectorySource:
        """The robot's desired state: Drake's TrajectorySource, which keeps
        its trajectory in the system (:meth:`set_robot_trajectory`)."""
        return self.GetSubsystemByName("joint_trajectory_player")

    @property
    def sensor(self):
        return self.GetSubsystemByName(f"rgbd_sensor_{self.camera}")

    def create_context(self) -> Context:
        """A default context with the arm at home and the gripper open (and
        its trajectory source holding home)."""
        # The source keeps its trajectory in the system, not the context.
        self.player.UpdateTrajectory(hold_trajectory(home_positions()))
        context = self.CreateDefaultContext()
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        self.plant.SetPositions(plant_context, self.robot, home_positions())
        for item in self.objects:
            item.body.SetSpatialInertiaInBodyFrame(plant_context, item.inertia)
        return context

    def simulation_context(self) -> Context:
        """A context as :meth:`create_context` makes it, without render
        engines: a simulation steps faster without them (SceneGraph moves
        every engine's geometry at each pose update), and a clone of one
        made once costs a few milliseconds where a new context clones the
        engines. Its images, segmentation and plans are made in the
        station's perception context (:meth:`perception_context`) brought
        to its state, through :meth:`capture`, :meth:`capture_background`,
        :meth:`plan`, :meth:`X_WG`, :meth:`mask` and :meth:`labels`; its
        own ports cannot render."""
        if self._simulation_template is None:
            self._simulation_template = self.create_context()
            self.remove_renderers(self._simulation_template)
        self.player.UpdateTrajectory(hold_trajectory(home_positions()))
        return self._simulation_template.Clone()

    def has_renderers(self, context: Context) -> bool:
        """Whether the camera can render in ``context``."""
        scene_graph_context = self.scene_graph.GetMyContextFromRoot(context)
        return all(self.scene_graph.HasRenderer(scene_graph_context, name)
                   for name in self._renderer_names())

    def _renderer_names(self) -> list[str]:
        sensor = self.sensor
        return sorted({sensor.default_color_render_camera().core().renderer_name(),
                       sensor.default_depth_render_camera().core().renderer_name()})

    def perception_context(self, context: Context) -> Context:
        """The context to render, segment and plan in for ``context``: the
        context itself where it holds the render engines, else the
        station's perception context, a mirror of ``context``: its time,
        and the state and parameters of every system of the diagram but
        SceneGraph (whose geometry state holds the mirror's render engines;
        its poses follow the plant's state), each system's copied where it
        changed since the last call, so that what the mirror computed
        stands until then. No list of systems is kept in step: a system
        added to the station is mirrored as well. (Parameters pydrake cannot
        read, such as some of the plant's, are copied with the system's
        other state and parameters, and on a new simulation context.) The
        images are those ``context`` would render: the same poses give the
        same pixels in any context."""
        if self.has_renderers(context):
            return context
        if self._perception is None:
            self._perception = self.create_context()
        perception = self._perception
        if context is not self._perceived_context:
            # A new simulation: its background, where it took one, or
            # none (the segmenter then refuses to run, as it would on it).
            self._perceived_context, self._perceived = context, {}
            for name in _BACKGROUND_INPUTS:
                port = self.GetInputPort(name)
                port.FixValue(perception, port.Eval(context) if port.HasValue(context)
                              else _NO_BACKGROUND[name])
        # Each part set only where it changed: setting one invalidates
        # what depends on it (the renders on the poses, the plan on the
        # planner's label).
        perceived = self._perceived
        if perceived.get("time") != context.get_time():
            perception.SetTime(context.get_time())
            perceived["time"] = context.get_time()
        for index, system in enumerate(self.GetSystems()):
            if isinstance(system, SceneGraph):
                continue
            source = system.GetMyContextFromRoot(context)
            key = _context_key(source)
            if perceived.get(index) != key:
                system.GetMyMutableContextFromRoot(perception).SetStateAndParametersFrom(source)
                perceived[index] = key
        return perception

    def resting_pose(self, x_m: float, y_m: float, yaw_rad: float,
                     R_face: RotationMatrix | None = None, index: int = 0) -> RigidTransform:
        """Object ``index``'s pose on the table, turned by ``yaw_rad`` after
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
                                       self.objects[index].body, R_WO)
        shift = np.zeros(2)
        if np.any(lower[:2] > 0) or np.any(upper[:2] < 0):
            shift = (lower[:2] + upper[:2]) / 2
        return X_W_object(x_m - shift[0], y_m - shift[1], yaw_rad, -lower[2], R_face)

    def set_robot_trajectory(self, context: Context, trajectory: PiecewisePolynomial) -> None:
        """Makes the robot's PD actuators follow ``trajectory`` (9 rows: arm
        [rad], fingers [m]; time [s] on the context's clock) from now on,
        holding its end points outside its time span."""
        if trajectory.rows() != len(home_positions()):
            raise ValueError(f"the trajectory has {trajectory.rows()} rows; expected "
                             f"{len(home_positions())}")
        self.player.UpdateTrajectory(trajectory)
        # The source's output is cached against the context's time, which the
        # new trajectory does not change: setting the time anew discards it.
        context.SetTime(context.get_time())

    def start_robot_trajectory(self, context: Context,
                               trajectory: PiecewisePolynomial) -> float:
        """Shifts ``trajectory`` (its clock starting at 0 [s]) to start now
        on the context's clock and makes the robot follow it
        (:meth:`set_robot_trajectory`); returns that start time [s]."""
        t0 = context.get_time()
        trajectory.shiftRight(t0)
        self.set_robot_trajectory(context, trajectory)
        return t0

    def remove_renderers(self, context: Context) -> None:
        """Removes the render engines from ``context`` (not from the
        diagram): no image can be rendered from it afterwards. SceneGraph
        moves every render engine's geometry at each pose update, so a
        simulation that renders nothing more runs faster without them; the
        physics is the same."""
        scene_graph_context = self.scene_graph.GetMyMutableContextFromRoot(context)
        for name in self._renderer_names():
            if self.scene_graph.HasRenderer(scene_graph_context, name):
                self.scene_graph.RemoveRenderer(scene_graph_context, name)

    def robot_positions(self, context: Context) -> np.ndarray:
        """The robot's 9 joint positions (7 arm [rad], 2 fingers [m])."""
        return self.plant.GetPositions(self.plant.GetMyContextFromRoot(context), self.robot)

    def grasp_motion(self, q_start: np.ndarray, X_WG: RigidTransform,
                     opening_m: float) -> GraspMotion:
        """:func:`~fgm_drake.systems.motion.plan_grasp_motion` for this
        station's arm and scenario (its control and gripper): from joint
        positions ``q_start`` (9,) to the tool pose ``X_WG``, opening
        ``opening_m`` [m]. Raises Unreachable as it does."""
        return plan_grasp_motion(self.controller_plant, q_start, X_WG, opening_m,
                                 self.scenario.control, self.scenario.gripper.max_opening_m)

    def set_object_pose(self, context: Context, X_WO: RigidTransform, index: int = 0) -> None:
        """Puts object ``index`` at ``X_WO``, at rest."""
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        body = self.objects[index].body
        self.plant.SetFreeBodyPose(plant_context, body, X_WO)
        self.plant.SetFreeBodySpatialVelocity(plant_context, body, SpatialVelocity.Zero())

    def object_pose(self, context: Context, index: int = 0) -> RigidTransform:
        """Object ``index``'s pose in the world."""
        plant_context = self.plant.GetMyContextFromRoot(context)
        return self.plant.EvalBodyPoseInWorld(plant_context, self.objects[index].body)

    def set_noise_seed(self, context: Context, seed: int) -> None:
        depth_noise = self.depth_noise
        if depth_noise is not None:
            depth_noise.set_seed(depth_noise.GetMyMutableContextFromRoot(context), seed)

    def capture(self, context: Context, *, label: bool = True) -> CapturedView:
        """Renders the camera's current view; ``label=False`` skips the
        label image (a render of its own that only measurements need).
        A context without render engines renders in the perception
        context (:meth:`perception_context`)."""
        context = self.perception_context(context)
        color = color_array(self.port("color_image").Eval(context))
        depth = depth_array(self.port("depth_image").Eval(context))
        label_image = None
        if label:
            label_image = np.array(self.port("label_image").Eval(context).data[..., 0])
        return CapturedView(color, depth, label_image)

    def capture_background(self, context: Context, seed: int, *,
                           label: bool = True) -> CapturedView:
        """Takes the background view with every object parked out of sight
        and fixes the segmenter's background inputs with it; the objects
        return to where they were. ``label=False`` skips the label image.

        Without labels, while no robot geometry can be seen, the clean
        images of the station's first such background are used again with
        this view's depth noise (:mod:`~fgm_drake.systems.background`): the
        images a render gives, without its two renders."""
        poses = [self.object_pose(context, index) for index in range(len(self.objects))]
        for index in range(len(self.objects)):
            self.set_object_pose(context, X_W_PARKED, index)
        self.set_noise_seed(context, seed)
        if self._background is None:
            self._background = BackgroundCache(self)
        static = not label and self._background.moving_geometry_unseen(context)
        kept = self._background.images(context) if static else None
        perception = self.perception_context(context)
        if kept is not None:
            color, depth = (value.get_value() for value in kept)
            if self.depth_noise is not None:
                # The noise system's own computation at the seed just set.
                depth = self.depth_noise.noisy(depth, int(seed), context.get_time())
            view = CapturedView(color_array(color), depth_array(depth), None)
            values = (color, depth)
        else:
            view = self.capture(context, label=label)
            values = tuple(self.port(image).Eval(perception)
                           for image in ("color_image", "depth_image"))
            if static:
                self._background.keep(context, values[0], self.sensor.GetOutputPort(
                    "depth_image_32f").Eval(self.sensor.GetMyContextFromRoot(perception)))
        for name, value in zip(_BACKGROUND_INPUTS, values, strict=True):
            self.GetInputPort(name).FixValue(context, value)
            if perception is not context:
                self.GetInputPort(name).FixValue(perception, value)
        for index, X_WO in enumerate(poses):
            self.set_object_pose(context, X_WO, index)
        return view

    def object_mask(self, view: CapturedView, index: int = 0) -> np.ndarray:
        """Object ``index``'s true mask in a view, from the label image."""
        return view.label == self.objects[index].render_label

    def plan(self, context: Context) -> GraspPlan:
        return self.port("planner.grasp_plan").Eval(self.perception_context(context))

    def mask(self, context: Context) -> np.ndarray:
        """The segmenter's object mask (H, W) bool of the current view."""
        return np.asarray(self.port("segmenter.mask").Eval(self.perception_context(context)),
                          bool)

    def labels(self, context: Context) -> np.ndarray:
        """The segmenter's object segments (H, W) int (0: none) of the current view."""
        return np.asarray(self.port("segmenter.labels").Eval(self.perception_context(context)))

    def X_WC(self, context: Context) -> RigidTransform:
        return self.port("X_WC").Eval(context)

    def X_WC_believed(self, context: Context) -> RigidTransform:
        """Where the robot believes the camera is
        (:meth:`GraspToGripperPose.believed_X_WC`)."""
        to_pose = self.to_gripper_pose
        return to_pose.believed_X_WC(to_pose.GetMyContextFromRoot(context), self.X_WC(context))

    def X_WG(self, context: Context) -> RigidTransform:
        """The planned gripper pose in the world, through the believed camera pose."""
        return self.port("grasp_to_gripper_pose.X_WG").Eval(self.perception_context(context))


def _context_key(context: Context) -> tuple:
    """A system's state and parameters in ``context`` as a comparable tuple:
    its continuous and discrete state vectors, its numeric parameter
    groups, and each abstract parameter (a pose by its matrix, a number,
    string or flag as itself, one pydrake cannot read as None, anything
    else by its repr)."""
    key = [context.get_continuous_state_vector().CopyToVector().tobytes()]
    key += [context.get_discrete_state(i).value().tobytes()
            for i in range(context.num_discrete_state_groups())]
    parameters = context.get_parameters()
    key += [parameters.get_numeric_parameter(i).value().tobytes()
            for i in range(parameters.num_numeric_parameter_groups())]
    for i in range(parameters.num_abstract_parameters()):
        try:
            value = parameters.get_abstract_parameter(i).get_value()
        except RuntimeError:  # a C++ type without Python bindings
            key.append(None)
            continue
        if isinstance(value, RigidTransform):
            key.append(value.GetAsMatrix34().tobytes())
        elif isinstance(value, int | float | str | bool):
            key.append(value)
        else:
            key.append(repr(value))
    return tuple(key)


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


def _add_object(parser: Parser, model: ObjectModel, scenario: Scenario
                ) -> tuple[PreparedModel, ModelInstanceIndex, RigidBody]:
    """Parses one object model (prepared first where Drake cannot use it)."""
    prepared = prepare_object(model, scenario.object_collision)
    try:
        if prepared.url is not None:
            instances = parser.AddModels(url=prepared.url)
        else:
            instances = parser.AddModels(file_name=prepared.file_name)
    except RuntimeError as error:
        raise ValueError(f"cannot load object model {prepared.source}: {error}") from None
    if len(instances) != 1:
        raise ValueError(f"{prepared.source} must hold one model, it has {len(instances)}")
    body = _single_free_body(parser.plant(), instances[0], prepared.source)
    return prepared, instances[0], body


def _simulated_inertia(plant: MultibodyPlant, scene_graph: SceneGraph, scenario: Scenario,
                       prepared: PreparedModel, body: RigidBody) -> SpatialInertia:
    inertia = body.default_spatial_inertia()
    if scenario.object_inertia != "checked":
        return inertia
    inertia, why = checked_inertia(plant, scene_graph.model_inspector(), body)
    if why is not None:
        warn_once(f"inertia {prepared.source}", (
            f"object {prepared.name}: the inertia of body {body.name()} in "
            f"{prepared.source} cannot be right ({why}); using its collision geometry's at "
            f"{inertia.get_mass():.3g} kg (scenario.object_inertia: file keeps it)"))
    return inertia


def MakeGraspStation(
    scenario: Scenario, objects: str | ObjectModel | Sequence[str | ObjectModel], *,
    meshcat: Meshcat | None = None,
) -> GraspStation:
    """Builds the station, a Diagram (:class:`GraspStation`), for a
    scenario's world and its objects (each a catalogue name, a model file,
    or an :class:`ObjectModel` with a scale; one or several).

    The robot's commands come from Drake's own C++ systems: a
    ``TrajectorySource`` (positions and velocities) for the PD actuators'
    desired state and ``InverseDynamics`` in gravity-compensation mode for
    the actuation; they run at every time step.

    Raises ValueError for an unknown object, a missing or unreadable model
    or mesh file, a model with other than one body, directives without the
    robot, or a placement off the table. Meshes Drake cannot use and scaled
    models are prepared first
    (:func:`fgm_drake.systems.object_models.prepare_object`).
    """
    scenario.validate()
    check_placement_on_table(scenario)
    specs = [objects] if isinstance(objects, str | ObjectModel) else list(objects)
    if not specs:
        raise ValueError("a station needs at least one object")
    models = [spec if isinstance(spec, ObjectModel) else ObjectModel(file=spec)
              for spec in specs]
    if not scenario.camera.X_BC.GetDeterministicValue().IsExactlyIdentity():
        raise ValueError("scenario.camera.X_BC must be identity (the colour camera is the body)")
    controller_plant = make_robot_plant(scenario)

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(scenario.plant_config, scenario.scene_graph_config,
                                           builder)
    parser = Parser(plant)
    ConfigureParser(parser)
    try:
        ProcessModelDirectives(ModelDirectives(directives=scenario.directives), plant, parser)
    except RuntimeError as error:
        raise ValueError(f"scenario.directives: {error}") from None
    robot = plant.GetModelInstanceByName(ROBOT_MODEL)
    parser.SetAutoRenaming(True)
    added = [_add_object(parser, model, scenario) for model in models]
    _set_pd_gains(plant, robot, scenario)
    plant.Finalize()
    station_objects = []
    for prepared, instance, body in added:
        if not body.is_floating_base_body():
            raise ValueError(f"object {prepared.name} must be a free body (not welded)")
        station_objects.append(StationObject(
            name=prepared.name, instance=instance, body=body,
            inertia=_simulated_inertia(plant, scene_graph, scenario, prepared, body),
            render_label=_object_render_label(plant, scene_graph, body), model=prepared))

    lcm_buses = LcmBuses()
    lcm_buses.Add("default", DrakeLcm("memq://null"))
    ApplyCameraConfig(config=scenario.camera, builder=builder, lcm_buses=lcm_buses,
                      plant=plant, scene_graph=scene_graph)
    camera = scenario.camera.name
    sensor = builder.GetSubsystemByName(f"rgbd_sensor_{camera}")
    intrinsics = sensor.default_color_render_camera().core().intrinsics()
    camera_info = CameraInfo(intrinsics.width(), intrinsics.height(), intrinsics.focal_x(),
                             intrinsics.focal_y(), intrinsics.center_x(), intrinsics.center_y())

    depth_port = sensor.GetOutputPort("depth_image_32f")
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
    builder.Connect(segmenter.GetOutputPort("labels"), planner.GetInputPort("labels"))
    builder.Connect(depth_port, planner.GetInputPort("depth_image"))
    builder.Connect(info_source.get_output_port(), planner.GetInputPort("camera_info"))
    builder.Connect(planner.GetOutputPort("grasp_plan"), to_pose.GetInputPort("grasp_plan"))
    builder.Connect(sensor.GetOutputPort("body_pose_in_world"), to_pose.GetInputPort("X_WC"))

    # [q_d, v_d], the velocities zero outside the trajectory's span, as
    # control.JointTrajectoryPlayer gives them.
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

    builder.ExportOutput(plant.get_contact_results_output_port(), "plant.contact_results")
    for port in ("background_color_image", "background_depth_image"):
        builder.ExportInput(segmenter.GetInputPort(port), f"segmenter.{port}")
    builder.ExportOutput(sensor.GetOutputPort("color_image"), f"{camera}.color_image")
    builder.ExportOutput(depth_port, f"{camera}.depth_image")
    builder.ExportOutput(sensor.GetOutputPort("label_image"), f"{camera}.label_image")
    builder.ExportOutput(sensor.GetOutputPort("body_pose_in_world"), f"{camera}.X_WC")
    for port in ("mask", "labels"):
        builder.ExportOutput(segmenter.GetOutputPort(port), f"segmenter.{port}")
    builder.ExportOutput(planner.GetOutputPort("grasp_plan"), "planner.grasp_plan")
    for port in ("X_WG", "opening", "found"):
        builder.ExportOutput(to_pose.GetOutputPort(port), f"grasp_to_gripper_pose.{port}")
    for index in range(plant.num_model_instances()):
        instance = ModelInstanceIndex(index)
        if plant.num_positions(instance) > 0:
            builder.ExportOutput(plant.get_state_output_port(instance),
                                 f"{plant.GetModelInstanceName(instance)}.state")

    if meshcat is not None:
        ApplyVisualizationConfig(scenario.visualization, builder, meshcat=meshcat,
                                 lcm_buses=lcm_buses)

    name = f"grasp_station_{'_'.join(item.name for item in station_objects)}"
    return GraspStation(builder, name, scenario=scenario, plant=plant, scene_graph=scene_graph,
                        robot=robot, objects=tuple(station_objects),
                        controller_plant=controller_plant, camera_info=camera_info,
                        meshcat=meshcat)


def sample_object_pose(station: GraspStation, rng: np.random.Generator,
                       index: int = 0) -> RigidTransform:
    """A resting pose of object ``index`` from the scenario's placement
    distribution: x, y, yaw, then (``resting_face: random``) the face down."""
    placement = station.scenario.placement
    x_m, y_m = rng.uniform(*placement.x_m), rng.uniform(*placement.y_m)
    yaw_rad = math.radians(rng.uniform(*placement.yaw_deg))
    R_face = None
    if placement.resting_face == "random":
        R_face = RotationMatrix(_RESTING_FACES[rng.integers(len(_RESTING_FACES))])
    return station.resting_pose(x_m, y_m, yaw_rad, R_face, index)


def sample_calibration_error(scenario: Scenario, rng: np.random.Generator) -> RigidTransform:
    """A calibration error ``X_CCb``: per-axis Gaussian translation [m] and
    rotation (roll, pitch, yaw) [deg] with the scenario's deviations."""
    error = scenario.calibration_error
    translation = rng.normal(0.0, error.translation_sigma_m, 3)
    angles = np.radians(rng.normal(0.0, error.rotation_sigma_deg, 3))
    return RigidTransform(RotationMatrix(RollPitchYaw(angles)), translation)
