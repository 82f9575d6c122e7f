"""Scenario files: the schema, loaded with Drake's ``yaml_load_typed``.

In the style of Drake's ``examples/hardware_sim``: one YAML file holds
several named scenarios (sharing structure through anchors and ``<<:``
merge keys), each a :class:`Scenario`; unknown keys are errors that name the
key. Poses use ``pydrake.common.schema.Transform`` (``!Rpy {deg: [...]}``).
(No ``from __future__ import annotations``: the loader reads field types.)
"""


import copy
import dataclasses
import math
import typing
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from pydrake.common.schema import Transform
from pydrake.common.yaml import yaml_load, yaml_load_typed
from pydrake.geometry import SceneGraphConfig
from pydrake.multibody.parsing import AddModel, AddWeld, ModelDirective
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.sensors import CameraConfig
from pydrake.visualization import VisualizationConfig

from fgm_drake.config import GripperSpec, PlannerConfig
from fgm_drake.kinect import KINECT_V1_INTRINSICS, KINECT_V1_NOISE
from fgm_drake.models import PACKAGE_NAME
from fgm_drake.models.dimensions import BIN_WELD_XYZ, FINGER_SPEED_LIMIT_M_PER_S, TABLE_WELD_XYZ
from fgm_drake.systems.object_models import COLLISION_MODES

# The scenario the demo runs when none is named.
DEFAULT_SCENARIO = "default"

# The robot's model instance: the station drives the instance of this name.
ROBOT_MODEL = "baxter_like"
ROBOT_URL = f"package://{PACKAGE_NAME}/baxter_like/baxter_like.sdf"
TABLE_URL = f"package://{PACKAGE_NAME}/table/table.sdf"
BIN_URL = f"package://{PACKAGE_NAME}/bin/bin.sdf"
FLOOR_URL = f"package://{PACKAGE_NAME}/floor/floor.sdf"


def _model(name: str, url: str, parent: str, child: str,
           xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> list[ModelDirective]:
    """Directives that add a model and weld its frame ``child`` to ``parent``."""
    weld = AddWeld(parent=parent, child=f"{name}::{child}")
    weld.X_PC = Transform()
    weld.X_PC.translation = list(xyz)
    return [ModelDirective(add_model=AddModel(name=name, file=url)),
            ModelDirective(add_weld=weld)]


def robot_and_table() -> list[ModelDirective]:
    """The robot's base at the world origin and the table in front of it
    (models/dimensions.py): every scenario's default world."""
    return (_model(ROBOT_MODEL, ROBOT_URL, "world", "base")
            + _model("table", TABLE_URL, "world", "table", TABLE_WELD_XYZ))


def clearing_world() -> list[ModelDirective]:
    """The default world, the bin cleared objects go into (on the table)
    and the floor (objects knocked off the table land on it)."""
    return (robot_and_table() + _model("bin", BIN_URL, "world", "bin", BIN_WELD_XYZ)
            + _model("floor", FLOOR_URL, "world", "floor"))


def _kinect_camera() -> CameraConfig:
    """A Kinect v1 near the robot's head, 55 degrees down at the table."""
    config = CameraConfig()
    config.name = "kinect"
    kinect = KINECT_V1_INTRINSICS
    config.width, config.height = kinect.width, kinect.height
    config.focal = CameraConfig.FocalLength(x=kinect.fx, y=kinect.fy)
    config.center_x, config.center_y = kinect.cx, kinect.cy
    config.z_near, config.z_far = 0.5, 5.0
    config.clipping_near, config.clipping_far = 0.05, 10.0
    config.rgb = config.depth = config.label = True
    config.renderer_class = "RenderEngineVtk"
    config.fps = 30.0
    # Near the robot's head (x 0.12 m, 1.62 m above the floor), looking 57
    # degrees down at the middle of the object region, 1.03 m away: the
    # paper's setup (scenarios/paper.yaml), so a scenario that names only
    # its objects sees them.
    config.X_PB = Transform()
    config.X_PB.translation = [0.12, 0.20, 1.62]
    config.X_PB.set_rotation_rpy_deg([-146.93, 0.0, -90.0])
    return config


# A mesh entry's length units, as metres per unit.
MESH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
# What an object's collision may be: "decomposed" (a non-convex collision
# mesh becomes convex pieces of its true shape) or "hull" (Drake's own hull).
OBJECT_COLLISIONS = COLLISION_MODES


@dataclass
class ObjectModel:
    """An object given by file or by a mesh alone, with what the file itself
    cannot say."""

    # A catalogue name, or the path / package:// URL of an SDF or URDF file
    # holding one free body (or of a mesh, as `mesh` takes).
    file: str = ""
    # Or a mesh alone (OBJ, STL, PLY, GLB, glTF, DAE, OFF): the object is
    # made of it, visual and collision, its inertia from the geometry.
    # (Checks and records then name the entry by it: `file` takes its value.)
    mesh: str = ""
    # Uniform scale applied to the model's geometry and poses (the file is
    # not edited; its declared mass is kept, its inertia scales by scale^2).
    scale: float = 1.0
    # The length unit of the file's numbers: m, cm or mm (a factor on top of
    # `scale`); empty: metres.
    units: str = ""
    # A mesh's mass [kg] (`mass` is the same, as the example spells
    # it; give one). Neither: its volume at `density_kg_m3`.
    mass_kg: float | None = None
    mass: float | None = None
    # A mesh's density [kg/m^3] when no mass is given (null: 1000).
    density_kg_m3: float | None = None
    # "decomposed" or "hull" (see OBJECT_COLLISIONS); empty: the scenario's
    # object_collision.
    collision: str = ""
    # The object's name in records; default: the file's stem.
    name: str = ""

    @property
    def label(self) -> str:
        return self.name or Path(self.file or self.mesh).stem

    @property
    def total_scale(self) -> float:
        """``scale`` times the units' metres per unit."""
        return self.scale * MESH_UNITS.get(self.units or "m", math.nan)

    @property
    def total_mass_kg(self) -> float | None:
        """The mass given [kg] (``mass_kg`` or ``mass``), None for none."""
        return self.mass_kg if self.mass_kg is not None else self.mass

    def validate(self) -> None:
        """Raises ValueError naming the entry and the field that makes no
        sense. A mesh entry's ``file`` becomes its ``mesh``, so that every
        check and record names it."""
        label = self.label or "an entry"
        if self.mesh:
            if self.file and self.file != self.mesh:
                raise ValueError(f"scenario.objects: {label} gives both file {self.file!r} and "
                                 f"mesh {self.mesh!r}; keep one")
            self.file = self.mesh
        if not self.file:
            raise ValueError("scenario.objects has an entry with no file (give file: or mesh:)")
        if self.units and self.units not in MESH_UNITS:
            raise ValueError(f"scenario.objects: {label} has units {self.units!r}; give one of "
                             f"{', '.join(MESH_UNITS)} (or a scale)")
        if not (math.isfinite(self.scale) and self.scale > 0):
            raise ValueError(f"scenario.objects: {label} has scale {self.scale}; "
                             "give a scale > 0")
        if self.mass_kg is not None and self.mass is not None:
            raise ValueError(f"scenario.objects: {label} gives both mass_kg and mass; keep one")
        for field_name in ("mass_kg", "mass", "density_kg_m3"):
            value = getattr(self, field_name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f"scenario.objects: {label} has {field_name} {value}; give a "
                                 f"value > 0 ({'kg/m^3' if 'density' in field_name else 'kg'})"
                                 " or leave it out")
        if self.collision and self.collision not in OBJECT_COLLISIONS:
            raise ValueError(f"scenario.objects: {label} has collision {self.collision!r}; "
                             f"give one of {', '.join(OBJECT_COLLISIONS)}")


def _default_scene_graph_config() -> SceneGraphConfig:
    """Contact for models that declare none (what a model declares is kept).

    Compliant hydroelastic at 1e7 Pa: chosen by measurement on the
    third-party development set (benchmarks/third_party.py), where rigid
    (as our own objects are) rests a light mesh object on the rigid table
    by point contact, one point per piece with no torsional friction, and
    it creeps for seconds instead of settling. Drake's parsers give mu = 1
    to a collision that declares no friction, so the friction here only
    serves geometry added in code.
    """
    config = SceneGraphConfig()
    properties = config.default_proximity_properties
    properties.compliance_type = "compliant"
    properties.hydroelastic_modulus = 1e7
    properties.resolution_hint = 0.004
    properties.dynamic_friction = properties.static_friction = 0.9
    return config


# How a scene's objects are laid out (ObjectPlacement.arrangement).
ARRANGEMENTS = ("apart", "dropped")


@dataclass
class ObjectPlacement:
    """Where objects are placed on the table, drawn uniformly per trial."""

    # Range [min, max] of the object's x in the world frame [m]; the robot's
    # base is at the world origin, +x forward.
    x_m: list[float] = field(default_factory=lambda: [0.62, 0.74])
    # Range [min, max] of the object's y in the world frame [m] (+y left).
    y_m: list[float] = field(default_factory=lambda: [0.10, 0.30])
    # Range [min, max] of the object's yaw about the table normal [deg].
    yaw_deg: list[float] = field(default_factory=lambda: [-180.0, 180.0])
    # Which face rests on the table: "model" (the model's own +z up) or
    # "random" (one of the six faces of the model frame, drawn per trial).
    resting_face: str = "model"
    # What touches the table top: "geometry" (the lowest point of the
    # collision geometry, wherever the model's origin is) or "origin" (the
    # model's origin, for models whose origin is their base).
    support: str = "geometry"
    # How a scene of several objects (objects_per_scene > 1) is laid out:
    # "apart" (each put down on the table at least 1 cm from the others) or
    # "dropped" (a pile: one after another, each at x_m, y_m in a uniformly
    # random orientation, its lowest point drop_height_m above the highest
    # object beneath it, and left to fall and settle; systems/pile.py).
    arrangement: str = "apart"
    # Range [min, max] of a dropped object's fall: its lowest point's height
    # above the highest point of the objects under it, or the table [m].
    drop_height_m: list[float] = field(default_factory=lambda: [0.05, 0.25])


@dataclass
class DepthNoise:
    """Kinect v1 axial noise: sigma = base + quadratic (z - offset)^2, then
    disparity quantisation in steps of quantization z^2 (all metres). The
    defaults are the core's ``fgm_drake.kinect.KINECT_V1_NOISE``."""

    # Whether to add noise at all.
    enabled: bool = True
    # sigma at the offset distance [m].
    sigma_base_m: float = KINECT_V1_NOISE.sigma_base_m
    # Growth of sigma with the square of distance [1/m].
    sigma_quadratic_per_m: float = KINECT_V1_NOISE.sigma_quadratic_per_m
    # Distance where sigma is smallest [m].
    sigma_offset_m: float = KINECT_V1_NOISE.sigma_offset_m
    # Quantisation step per squared metre [1/m]; 0 = off.
    quantization_per_m: float = KINECT_V1_NOISE.quantization_per_m


# How a scenario's robot may correct its camera's calibration error.
CALIBRATION_CORRECTIONS = ("none", "table_plane", "self_calibration")


@dataclass
class CalibrationError:
    """Camera-to-robot calibration error, drawn per trial (standard deviations)."""

    # Per-axis translation error [m].
    translation_sigma_m: float = 0.0
    # Per-axis rotation error [deg].
    rotation_sigma_deg: float = 0.0
    # How the robot corrects it: "none" (the paper), or "table_plane": the
    # robot knows the table is level at its height, and turns and lifts its
    # believed camera pose so the table the planner fitted lies there; or
    # "self_calibration": before the views the camera sees the robot's own
    # arm at a known pose, and its depth, registered onto the arm's expected
    # view and the table top onto the known plane, estimates the error
    # (fgm_drake.systems.self_calibration).
    correction: str = "none"


# How a grasp's first move may be played (RobotControl.transfer).
TRANSFERS = ("simulated", "kinematic")


@dataclass
class RobotControl:
    """Gains of the implicit PD actuators and the motion's pacing."""

    # Arm joint stiffness [N m / rad], shoulder to wrist (7 values).
    arm_kp: list[float] = field(
        default_factory=lambda: [800.0, 800.0, 400.0, 400.0, 120.0, 120.0, 60.0])
    # Arm joint damping [N m s / rad] (7 values).
    arm_kd: list[float] = field(
        default_factory=lambda: [60.0, 60.0, 30.0, 30.0, 6.0, 6.0, 3.0])
    # Finger stiffness [N / m] and damping [N s / m]: closing on a 1-5 cm
    # object the fingers squeeze with about 15-40 N (the 40 N effort limit),
    # the Baxter gripper's 20-40 N.
    finger_kp: float = 2500.0
    finger_kd: float = 30.0
    # Share of each joint's velocity limit that the trajectory may use.
    velocity_fraction: float = 0.5
    # The same share for the first move only, from home to the pre-grasp
    # pose through free space (null: velocity_fraction). Faster there
    # shortens the simulation; nothing is touched or judged on that move
    # but contacts.
    transfer_velocity_fraction: float | None = None
    # How that first move is played: "simulated" (stepped like the rest)
    # or "kinematic" (the arm set along its trajectory every 10 ms and
    # checked for contact, nothing stepped; the simulation resumes at the
    # pre-grasp pose from the trajectory's state, the object where it
    # settled). Kinematic skips a third of a trial's simulated time.
    transfer: str = "simulated"
    # Joint speeds while carrying an object to the bin, as a fraction of
    # their limits (null: velocity_fraction).
    carry_velocity_fraction: float | None = None
    # The fingers' speed in every move [m/s] (their joints allow 0.2).
    finger_speed_m_per_s: float = 0.1
    # Height of the pre-grasp pose above the grasp, along the approach [m].
    pregrasp_height_m: float = 0.10
    # Where IK started from home finds no pre-grasp pose (a local solver can
    # miss one the arm reaches), it is started again from this many arm
    # positions drawn within the joint limits with this seed (0 = never).
    ik_restarts: int = 8
    ik_restart_seed: int = 0
    # How far the lift raises the gripper [m].
    lift_height_m: float = 0.15
    # How long the gripper closes, and how long the object is held up [s].
    close_duration_s: float = 0.8
    hold_duration_s: float = 3.0
    # Clearing a table (objects_per_scene > 1): when a look finds nothing
    # to pick, the robot pushes a blocked object clear of its neighbours
    # with its closed fingers, at most this many times a scene (0 = never).
    max_pushes: int = 3


@dataclass
class Scenario:
    """One experiment: what to grasp, how often, with what camera and planner."""

    # The objects to try: names from models/objects/objects.yaml (tape,
    # screwdriver, glue, mouse, pliers, scissors, stapler, flashlight, clip,
    # pen, wrench, hammer, umbrella) or paths / package:// URLs of any SDF
    # or URDF file holding one free body, or of a mesh.
    # An entry may also be a mapping {file: ..., scale: 0.67, name: ...} or
    # {mesh: ~/cad/mug.stl, mass_kg: 0.25, units: mm} (see ObjectModel).
    objects: list[ObjectModel | str] = field(default_factory=lambda: ["glue", "tape"])
    # Trials per object.
    trials_per_object: int = 2
    # Attempts per trial: after a failed lift (missed, slipped, dropped) the
    # robot goes home, lets the object settle, looks again, re-plans and
    # tries again, up to this many attempts in all. The trial's outcome is
    # the first attempt's (the paper's metric); records keep every attempt.
    max_attempts: int = 1
    # Objects on the table at once. With more than 1 each trial is a scene:
    # this many objects drawn from `objects`, placed apart, picked one by
    # one into the bin (systems/clutter.py; the directives must add the bin).
    objects_per_scene: int = 1
    # The scenes of a clutter scenario (objects_per_scene > 1).
    scenes: int = 10
    # Seed of every random draw of the scenario (poses, noise, errors).
    random_seed: int = 0
    # The fixed world, as Drake's model directives (add_model, add_weld):
    # the robot (its instance named baxter_like), the table and, for
    # clutter clearing, the bin. The objects are added by the station.
    directives: list[ModelDirective] = field(default_factory=robot_and_table)
    # Object pose distribution on the table.
    placement: ObjectPlacement = field(default_factory=ObjectPlacement)
    # The RGB-D camera (Drake's CameraConfig; X_PB is its pose in world).
    camera: CameraConfig = field(default_factory=_kinect_camera)
    # Depth noise added to the camera's depth image.
    depth_noise: DepthNoise = field(default_factory=DepthNoise)
    # Camera-to-robot calibration error injected between truth and belief.
    calibration_error: CalibrationError = field(default_factory=CalibrationError)
    # The parallel gripper.
    gripper: GripperSpec = field(default_factory=GripperSpec)
    # The robot's PD gains and motion pacing.
    control: RobotControl = field(default_factory=RobotControl)
    # The planner (m = fuzziness, tau = quality_threshold, f = width_scale,
    # N = n_pairs, K_max = k_max, mixture = fuzzy or em).
    # The fingers are checked against the space hidden behind the object
    # too (finger_check "hidden"; the core's plan_grasp defaults to
    # "points"), and grasps at the gripper's full opening are passed over
    # (selection "hold"; the core's default is the paper's): each measured
    # better on every trial set (scenarios/paper.yaml).
    planner: PlannerConfig = field(
        default_factory=lambda: PlannerConfig(finger_check="hidden", selection="hold"))
    # The MultibodyPlant (time step, contact model). 4 ms gave the same
    # outcomes as 2 ms on 30 trials of 11 objects, in half the wall time.
    # Live output ports: the contact results are computed when read, not
    # at every step (the same physics; a step costs 7-8 % less).
    plant_config: MultibodyPlantConfig = field(
        default_factory=lambda: MultibodyPlantConfig(
            time_step=0.004, discrete_contact_approximation="lagged",
            use_sampled_output_ports=False,
        )
    )
    # The simulator (integration accuracy, target real-time rate).
    simulator_config: SimulatorConfig = field(
        default_factory=lambda: SimulatorConfig(target_realtime_rate=0.0)
    )
    # Contact properties for geometry whose model declares none (Drake's
    # SceneGraphConfig.default_proximity_properties).
    scene_graph_config: SceneGraphConfig = field(default_factory=_default_scene_graph_config)
    # Non-convex collision meshes of the objects (a volume below 0.9 of
    # their convex hull's): "decomposed" into convex pieces (CoACD, cached
    # per mesh) or "hull" (Drake's convex hull of each, as before).
    # An object entry's own `collision` overrides it.
    object_collision: str = "decomposed"
    # The objects' inertia: "checked" (replaced by that of the collision
    # geometry at the declared mass, with a warning, where it is not
    # physically valid or more than 10x off) or "file" (as declared).
    object_inertia: str = "checked"
    # What Meshcat shows when visualisation is on.
    visualization: VisualizationConfig = field(
        default_factory=lambda: VisualizationConfig(publish_contacts=False)
    )

    def validate(self) -> None:
        """Raises ValueError naming the first field that makes no sense."""
        if not self.objects:
            raise ValueError("scenario.objects is empty; name at least one object")
        for model in self.object_models():
            model.validate()
        labels = [model.label for model in self.object_models()]
        for model in self.object_models():
            if labels.count(model.label) > 1:
                raise ValueError(f"scenario.objects names {model.label!r} twice; give the "
                                 "entries different files or a name each ({file: ..., name: ...})")
        if self.placement.resting_face not in ("model", "random"):
            raise ValueError("scenario.placement.resting_face must be 'model' or 'random', got "
                             f"{self.placement.resting_face!r}")
        if self.placement.support not in ("geometry", "origin"):
            raise ValueError("scenario.placement.support must be 'geometry' or 'origin', got "
                             f"{self.placement.support!r}")
        if self.placement.arrangement not in ARRANGEMENTS:
            raise ValueError("scenario.placement.arrangement must be one of "
                             f"{', '.join(map(repr, ARRANGEMENTS))}, got "
                             f"{self.placement.arrangement!r}")
        if self.placement.arrangement == "dropped" and self.objects_per_scene < 2:
            raise ValueError("scenario.placement.arrangement 'dropped' makes a pile of a "
                             "scene's objects; set objects_per_scene >= 2 (or arrangement: "
                             "apart)")
        drop = self.placement.drop_height_m
        if not (len(drop) == 2 and all(math.isfinite(h) for h in drop)
                and 0 <= drop[0] <= drop[1]):
            raise ValueError("scenario.placement.drop_height_m must be [min, max] [m] with "
                             f"0 <= min <= max, got {drop}")
        if self.object_collision not in OBJECT_COLLISIONS:
            raise ValueError("scenario.object_collision must be one of "
                             f"{', '.join(OBJECT_COLLISIONS)}, got {self.object_collision!r}")
        if self.object_inertia not in ("checked", "file"):
            raise ValueError("scenario.object_inertia must be 'checked' or 'file', got "
                             f"{self.object_inertia!r}")
        if self.objects_per_scene < 1:
            raise ValueError(
                f"scenario.objects_per_scene must be >= 1, got {self.objects_per_scene}")
        if self.objects_per_scene > len(self.objects):
            raise ValueError(
                f"scenario.objects_per_scene is {self.objects_per_scene} but objects names only "
                f"{len(self.objects)}; a scene draws its objects without replacement")
        if self.objects_per_scene > 1 and self.scenes < 1:
            raise ValueError(f"scenario.scenes must be >= 1, got {self.scenes}")
        if self.objects_per_scene > 1 and not any(
                d.add_model is not None and d.add_model.name == "bin" for d in self.directives):
            raise ValueError("scenario.objects_per_scene > 1 clears the table into a bin, but "
                             "scenario.directives add no model named 'bin' (add "
                             "package://fgm_drake_models/bin/bin.sdf, welded to the world)")
        if self.max_attempts < 1:
            raise ValueError(f"scenario.max_attempts must be >= 1, got {self.max_attempts}")
        if self.trials_per_object < 1:
            raise ValueError(
                f"scenario.trials_per_object must be >= 1, got {self.trials_per_object}"
            )
        for name in ("x_m", "y_m", "yaw_deg"):
            bounds = getattr(self.placement, name)
            finite = len(bounds) == 2 and all(math.isfinite(b) for b in bounds)
            if not finite or bounds[0] > bounds[1]:
                raise ValueError(
                    f"scenario.placement.{name} must be [min, max] with min <= max, got {bounds}"
                )
        if self.calibration_error.correction not in CALIBRATION_CORRECTIONS:
            raise ValueError("scenario.calibration_error.correction must be one of "
                             f"{', '.join(map(repr, CALIBRATION_CORRECTIONS))}, got "
                             f"{self.calibration_error.correction!r}")
        for name in ("translation_sigma_m", "rotation_sigma_deg"):
            value = getattr(self.calibration_error, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"scenario.calibration_error.{name} must be >= 0, got {value}")
        if self.depth_noise.enabled and (
            self.depth_noise.sigma_base_m < 0 or self.depth_noise.quantization_per_m < 0
        ):
            raise ValueError("scenario.depth_noise sigma and quantization must be >= 0")
        camera = self.camera
        if not (camera.rgb and camera.depth):
            raise ValueError("scenario.camera needs rgb: true and depth: true for the planner")
        control = self.control
        if len(control.arm_kp) != 7 or len(control.arm_kd) != 7:
            raise ValueError("scenario.control.arm_kp and arm_kd need 7 values, one per joint")
        if not 0 < control.velocity_fraction <= 1:
            raise ValueError(
                f"scenario.control.velocity_fraction must be in (0, 1], got "
                f"{control.velocity_fraction}")
        for name in ("transfer_velocity_fraction", "carry_velocity_fraction"):
            fraction = getattr(control, name)
            if fraction is not None and not 0 < fraction <= 1:
                raise ValueError(
                    f"scenario.control.{name} must be in (0, 1] or null, got {fraction}")
        if control.transfer not in TRANSFERS:
            raise ValueError(f"scenario.control.transfer must be one of {', '.join(TRANSFERS)}, "
                             f"got {control.transfer!r}")
        if not 0 < control.finger_speed_m_per_s <= FINGER_SPEED_LIMIT_M_PER_S:
            raise ValueError(
                f"scenario.control.finger_speed_m_per_s must be in (0, "
                f"{FINGER_SPEED_LIMIT_M_PER_S}] (the finger joints' limit), got "
                f"{control.finger_speed_m_per_s}")
        for name in ("ik_restarts", "ik_restart_seed", "max_pushes"):
            value = getattr(control, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"scenario.control.{name} must be a whole number >= 0, "
                                 f"got {value!r}")
        self.gripper.validate()
        self.planner.validate()

    def object_models(self) -> list[ObjectModel]:
        """Every entry of ``objects`` as an :class:`ObjectModel`."""
        return [entry if isinstance(entry, ObjectModel) else ObjectModel(file=entry)
                for entry in self.objects]

    def object_labels(self) -> list[str]:
        """The objects' names as records and trial ids give them."""
        return [model.label for model in self.object_models()]


def scenario_names(filename: str | Path) -> list[str]:
    """The names of the scenarios in a file (its top-level keys)."""
    filename = Path(filename)
    if not filename.is_file():
        raise ValueError(f"scenario file {filename} does not exist")
    try:
        data = yaml_load(filename=str(filename))
    except yaml.YAMLError as error:
        raise ValueError(yaml_error_message(filename, error)) from None
    except OSError as error:
        raise ValueError(f"cannot read scenario file {filename}: {error.strerror}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{filename} must map scenario names to scenarios")
    duplicate = duplicate_key_message(filename)
    if duplicate:
        raise ValueError(duplicate)
    return [name for name in data if not str(name).startswith("_")]


_MERGE_TAG = "tag:yaml.org,2002:merge"


def duplicate_key_message(filename: Path) -> str | None:
    """The first key (in the file's order) given twice in one mapping of a
    YAML file, named with its place and both lines; None when there is none.

    YAML loaders keep the last value of a duplicated key without a word. A
    key that overrides one merged in (``<<: *setup`` then ``planner: ...``)
    is not a duplicate: the merge is one key of the mapping, its keys are
    the anchor's."""
    root = yaml.compose(filename.read_text(), Loader=yaml.SafeLoader)
    visited: set[int] = set()
    pending = [(root, "")] if root is not None else []
    duplicates = []
    while pending:
        node, path = pending.pop()
        if id(node) in visited:
            continue  # an alias of a node already checked
        visited.add(id(node))
        if isinstance(node, yaml.SequenceNode):
            pending += [(item, f"{path}[{i}]") for i, item in enumerate(node.value)]
        if not isinstance(node, yaml.MappingNode):
            continue
        first: dict[tuple[str, str], yaml.Mark] = {}
        for key, value in node.value:
            if key.tag == _MERGE_TAG or not isinstance(key, yaml.ScalarNode):
                pending.append((value, path))
                continue
            name = f"{path}.{key.value}" if path else key.value
            if (key.tag, key.value) in first:
                duplicates.append((first[key.tag, key.value], key.start_mark, name))
            else:
                first[key.tag, key.value] = key.start_mark
            pending.append((value, name))
    if not duplicates:
        return None
    one, two, name = min(duplicates, key=lambda d: (d[1].line, d[1].column))
    where = (f"lines {one.line + 1} and {two.line + 1}" if one.line != two.line else
             f"line {one.line + 1}, columns {one.column + 1} and {two.column + 1}")
    return (f"{filename}, {where}: the key {name!r} is given twice (the second would "
            "replace the first); keep one")


def load_scenario(filename: str | Path, name: str = DEFAULT_SCENARIO) -> Scenario:
    """Loads and validates the scenario ``name`` of a YAML file.

    Raises ValueError for a missing file, an unknown scenario name (listing
    the known ones), an unknown key (naming it), or a bad value.
    """
    filename = Path(filename)
    names = scenario_names(filename)
    if name not in names:
        raise ValueError(f"{filename} has no scenario {name!r}; it has {', '.join(names)}")
    try:
        scenario = yaml_load_typed(
            schema=Scenario, filename=str(filename), child_name=name, defaults=Scenario()
        )
    except (RuntimeError, ValueError, TypeError) as error:
        field_name = _mistyped_field(yaml_load(filename=str(filename))[name], Scenario)
        where = f", {field_name}" if field_name else ""
        raise ValueError(f"{filename}, scenario {name!r}{where}: {error}") from None
    try:
        scenario.validate()
    except ValueError as error:
        raise ValueError(f"{filename}, scenario {name!r}: {error}") from None
    return scenario


def _mistyped_field(data: object, schema: type, path: str = "") -> str | None:
    """The dotted name of the first plain number, text or flag in ``data``
    whose YAML value has the wrong type for ``schema`` (for the message:
    the typed loader's own error may not say which field it was)."""
    if not (isinstance(data, dict) and dataclasses.is_dataclass(schema)):
        return None
    hints = typing.get_type_hints(schema)
    for key, value in data.items():
        expected = hints.get(key)
        name = f"{path}{key}"
        if expected in (int, float) and (isinstance(value, bool)
                                         or not isinstance(value, int | float)):
            return name
        if expected is int and isinstance(value, float):
            return name
        if expected in (str, bool) and not isinstance(value, expected):
            return name
        if isinstance(expected, type):
            found = _mistyped_field(value, expected, f"{name}.")
            if found:
                return found
    return None


def yaml_error_message(filename: Path, error: yaml.YAMLError) -> str:
    """One line for a YAML syntax error: the file, the line and column, the problem."""
    mark = getattr(error, "problem_mark", None) or getattr(error, "context_mark", None)
    where = f", line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    problem = getattr(error, "problem", None) or str(error).splitlines()[0]
    context = getattr(error, "context", None)
    context_mark = getattr(error, "context_mark", None)
    if context and context_mark is not None and context_mark is not mark:
        problem += f" ({context} that starts at line {context_mark.line + 1})"
    return f"{filename}{where}: YAML syntax error: {problem}"


def with_changes(scenario: Scenario, **changes: object) -> Scenario:
    """A deep copy of a scenario with some top-level fields replaced,
    validated; changing the copy's nested settings leaves the original be."""
    changed = dataclasses.replace(copy.deepcopy(scenario), **changes)
    changed.validate()
    return changed
