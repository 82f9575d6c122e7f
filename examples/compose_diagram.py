"""Compose the planner's Drake systems into a Diagram of your own.

Shows that ``RgbdSegmenter``, ``FuzzyGmmGraspPlanner`` and
``GraspToGripperPose`` work in any Diagram, without ``MakeGraspStation``:
here a plant of our own (the project's table and a roll of tape on it), a
VTK ``RgbdSensor`` of our own above the table, and the three systems wired
to it with a ``DiagramBuilder``. The background images the segmenter
compares against are rendered from the same diagram with the object hidden
under the table top, then fixed on the diagram's inputs; the world-frame
gripper target ``X_WG`` is then one ``Eval`` of an output port away.

Run it (headless; a few seconds)::

    python examples/compose_diagram.py
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
)
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource
from pydrake.systems.sensors import CameraInfo, RgbdSensor

from fgm_drake.models import package_xml
from fgm_drake.systems import FuzzyGmmGraspPlanner, GraspToGripperPose, RgbdSegmenter

TABLE_TOP_Z = 0.76  # the table model's top, above its origin [m]

builder = DiagramBuilder()

# --- The world: a plant with a table welded to the world and one free object.
plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
parser = Parser(plant)
parser.package_map().AddPackageXml(str(package_xml()))  # package://fgm_drake_models
(table,) = parser.AddModelsFromUrl("package://fgm_drake_models/table/table.sdf")
(tape,) = parser.AddModelsFromUrl("package://fgm_drake_models/objects/tape.sdf")
plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table", table))
plant.Finalize()
tape_body = plant.GetBodyByName("tape", tape)

# --- The camera: a 640x480 RGB-D sensor 0.7 m above the table top, looking
# down at it (camera frame: +z out of the lens, +x right, +y down in the image).
scene_graph.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams()))
intrinsics = CameraInfo(width=640, height=480, fov_y=np.radians(45.0))
core = RenderCameraCore("vtk", intrinsics, ClippingRange(0.05, 5.0), RigidTransform())
X_WC = RigidTransform(RollPitchYaw(np.pi, 0.0, np.pi / 2), [0.0, 0.0, TABLE_TOP_Z + 0.7])
camera = builder.AddSystem(RgbdSensor(
    parent_id=scene_graph.world_frame_id(), X_PB=X_WC,
    color_camera=ColorRenderCamera(core, show_window=False),
    depth_camera=DepthRenderCamera(core, DepthRange(0.1, 4.0))))
builder.Connect(scene_graph.get_query_output_port(), camera.query_object_input_port())

# --- The planner's three systems, wired to the camera.
segmenter = builder.AddSystem(RgbdSegmenter())
planner = builder.AddSystem(FuzzyGmmGraspPlanner())
to_pose = builder.AddSystem(GraspToGripperPose())
color, depth = camera.color_image_output_port(), camera.depth_image_32F_output_port()
builder.Connect(color, segmenter.GetInputPort("color_image"))
builder.Connect(depth, segmenter.GetInputPort("depth_image"))
builder.Connect(segmenter.GetOutputPort("mask"), planner.GetInputPort("mask"))
builder.Connect(depth, planner.GetInputPort("depth_image"))
# The planner needs the intrinsics as a CameraInfo value; RgbdSensor has no
# such port, so a constant source gives it.
info = builder.AddSystem(ConstantValueSource(AbstractValue.Make(intrinsics)))
builder.Connect(info.get_output_port(), planner.GetInputPort("camera_info"))
builder.Connect(planner.GetOutputPort("grasp_plan"), to_pose.GetInputPort("grasp_plan"))
# The camera's pose in the world (its body frame is the camera frame here).
builder.Connect(camera.body_pose_in_world_output_port(), to_pose.GetInputPort("X_WC"))
# The background images come from outside the diagram (fixed below).
builder.ExportInput(segmenter.GetInputPort("background_color_image"), "background_color")
builder.ExportInput(segmenter.GetInputPort("background_depth_image"), "background_depth")
builder.ExportOutput(planner.GetOutputPort("grasp_plan"), "grasp_plan")
builder.ExportOutput(to_pose.GetOutputPort("X_WG"), "X_WG")
builder.ExportOutput(to_pose.GetOutputPort("opening"), "opening")
diagram = builder.Build()

context = diagram.CreateDefaultContext()
plant_context = plant.GetMyMutableContextFromRoot(context)
camera_context = camera.GetMyContextFromRoot(context)

# --- The background view: the tape hidden under the table top, out of sight.
plant.SetFreeBodyPose(plant_context, tape_body, RigidTransform([0.0, 0.0, 0.3]))
diagram.GetInputPort("background_color").FixValue(
    context, color.Eval(camera_context))  # FixValue keeps a copy
diagram.GetInputPort("background_depth").FixValue(context, depth.Eval(camera_context))

# --- The view: the tape on the table, turned 30 degrees, a little off centre.
X_W_tape = RigidTransform(RotationMatrix.MakeZRotation(np.radians(30.0)),
                          [0.03, -0.02, TABLE_TOP_Z])
plant.SetFreeBodyPose(plant_context, tape_body, X_W_tape)

# --- Evaluating an output port runs the camera, the segmenter and the planner.
plan = diagram.GetOutputPort("grasp_plan").Eval(context)
X_WG = diagram.GetOutputPort("X_WG").Eval(context)
opening = diagram.GetOutputPort("opening").Eval(context)[0]
if not plan.found:
    raise SystemExit(f"no grasp: {plan.reason}")
print(f"grasp found with K={plan.k}, quality S(R) {plan.grasp.candidate.quality:.3f}, "
      f"opening {opening * 1000:.1f} mm")
print(f"gripper target X_WG: position {np.round(X_WG.translation(), 3)} m, "
      f"roll-pitch-yaw {np.round(np.degrees(RollPitchYaw(X_WG.rotation()).vector()), 1)} deg")
print("X_WG =\n" + np.array2string(X_WG.GetAsMatrix4(), precision=3, suppress_small=True))
print(f"the tape's centre in the world: {np.round(X_W_tape.translation(), 3)} m")
