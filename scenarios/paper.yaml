# Scenarios of the paper's experiments, and the small default one that
# `make demo` runs. Each top-level key is a scenario; keys starting with `_`
# only hold shared settings. Every field is documented in
# systems/scenario.py (class Scenario, installed as fgm_drake.systems.scenario);
# anything left out takes the default written there. Load one with
#   fgm_drake.systems.scenario.load_scenario("scenarios/paper.yaml", "table2")

# The paper's setup (Sect. 5.2): a Kinect near the Baxter's head looking
# down at a table in front of the robot, the left arm grasping.
_setup: &setup
  random_seed: 1
  placement:
    # World frame, robot base at the origin [m]; yaw about the table normal [deg].
    x_m: [0.62, 0.74]
    y_m: [0.10, 0.30]
    yaw_deg: [-180, 180]
  camera:
    name: kinect
    # Kinect v1, registered colour and depth; its size and intrinsics
    # (640 x 480, fx = fy = 525 px) are the schema's defaults, from
    # fgm_drake/kinect.py (KINECT_V1_INTRINSICS).
    z_near: 0.5
    z_far: 5.0
    clipping_near: 0.05
    clipping_far: 10.0
    rgb: true
    depth: true
    label: true
    renderer_class: RenderEngineVtk
    # Near the robot's head (x 0.12 m, 1.62 m above the floor), looking
    # 57 degrees down at the middle of the object region, 1.03 m away.
    X_PB:
      translation: [0.12, 0.20, 1.62]
      rotation: !Rpy {deg: [-146.93, 0.0, -90.0]}
  depth_noise:
    # Kinect v1 axial noise (Nguyen, Izadi & Lovell 2012) and quantisation:
    # the schema's defaults, from fgm_drake/kinect.py (KINECT_V1_NOISE).
    enabled: true
  calibration_error:
    translation_sigma_m: 0.0
    rotation_sigma_deg: 0.0
  gripper:
    # The idealised Baxter electric gripper (robot-and-camera-facts.md).
    max_opening_m: 0.10
    finger_thickness_m: 0.010
    grasp_depth_m: 0.015
    min_clearance_m: 0.002
    opening_margin_m: 0.02
  plant_config:
    time_step: 0.004
    discrete_contact_approximation: lagged
  planner: &setup_planner
    # The paper's values: f = 2.5, N = 100, tau = 0.7, K from 1; fuzzy EM.
    mixture: fuzzy
    fuzziness: 1.2
    width_scale: 2.5
    n_pairs: 100
    quality_threshold: 0.7
    k_min: 1
    k_max: 6
    # Beyond the paper: the fingers must also clear the space the camera
    # cannot see behind the object (down its rays to the table), opening up
    # to 2 cm wider to do so: a grasp planned on visible points alone can
    # close a finger onto an overhang the camera does not see.
    finger_check: hidden
    # Beyond the paper: the feasible rectangles of the first feasible K and
    # the next two are ranked, grasps at the gripper's full opening (across
    # the widest part: the scissors' loops, the pliers' handles) last, the
    # rest in the paper's order: an object gripped across its widest part
    # at the full opening (blade-heavy scissors by their loops) swings out.
    selection: hold
    # Beyond the paper: a round Gaussian (axis ratio >= 0.9) has no minor
    # axis to close along; its rectangle is also judged at every 15 deg.
    round_turns: 12
    round_axis_ratio: 0.9
    # Beyond the paper: a rectangle the paper's rules refuse (too wide, a
    # finger on the object) is tried again refitted to what the pads would
    # close on (the object's extent along its closing line above the
    # fingertips, not its ellipse's width; a finger may go into a gap, such
    # as a cup's inside); a grasp whose palm would meet the object is
    # refused; and when the whole outline holds no grasp, its top layer
    # (the top 2.5 cm: a tall box's top face, a cup's rim) is searched.
    width_rule: grip
    palm_check: true
    top_layer_depth_m: 0.025
    # Beyond the paper: grasps whose pads would hold less than 2.5 mm of the
    # object's side (a 3 mm blade, the fingertips 2 mm above the table)
    # come last, the search going on for a thicker part (a spatula's handle).
    min_grip_height_m: 0.0025

# The main job's short batch: three objects, two trials each.
default:
  <<: *setup
  objects: [glue, tape, mouse]
  trials_per_object: 2

# Table 1: planning speed and the adaptive K, on the offline objects.
table1:
  <<: *setup
  objects: [screwdriver, glue, mouse, hammer, pliers, scissors, tape]
  trials_per_object: 10

# Table 2: grasp trials on the real-robot objects, 10 per object.
table2:
  <<: *setup
  objects: [tape, screwdriver, glue, mouse, pliers, scissors, stapler, flashlight, clip, pen,
            wrench]
  trials_per_object: 10

# Table 2 segmented without the background view (not in the paper): the
# objects are what stands above the table plane fitted to the depth image
# itself, as on a real camera's frame with no picture of the empty table.
table2_no_background:
  <<: *setup
  objects: [tape, screwdriver, glue, mouse, pliers, scissors, stapler, flashlight, clip, pen,
            wrench]
  trials_per_object: 10
  planner:
    <<: *setup_planner
    segmentation: plane

# Table 2 with camera-to-robot calibration error, where the paper blamed
# its failures: 5 mm and 1 degree standard deviation per axis.
table2_calibration_error:
  <<: *setup
  objects: [tape, screwdriver, glue, mouse, pliers, scissors, stapler, flashlight, clip, pen,
            wrench]
  trials_per_object: 10
  calibration_error:
    translation_sigma_m: 0.005
    rotation_sigma_deg: 1.0

# The same error, corrected (not in the paper): before the views the camera
# sees the robot's own arm at a known pose; its depth, registered onto the
# arm's expected view and the table top onto the known level plane at
# 0.76 m, estimates the error, which the robot takes out of its belief.
table2_calibration_error_corrected:
  <<: *setup
  objects: [tape, screwdriver, glue, mouse, pliers, scissors, stapler, flashlight, clip, pen,
            wrench]
  trials_per_object: 10
  calibration_error:
    translation_sigma_m: 0.005
    rotation_sigma_deg: 1.0
    correction: self_calibration

# The table plane alone: the believed camera pose is turned and lifted until
# the table the planner fitted lies at 0.76 m; a turn about the vertical and
# a horizontal shift stay.
table2_calibration_error_table_plane:
  <<: *setup
  objects: [tape, screwdriver, glue, mouse, pliers, scissors, stapler, flashlight, clip, pen,
            wrench]
  trials_per_object: 10
  calibration_error:
    translation_sigma_m: 0.005
    rotation_sigma_deg: 1.0
    correction: table_plane

# Clearing a cluttered table (not in the paper): 25 scenes, each 4 Table 2
# objects placed apart at once; the robot picks them one by one into the
# bin beside the object region (systems/clutter.py).
clutter:
  <<: *setup
  objects: [tape, screwdriver, glue, mouse, pliers, scissors, stapler, flashlight, clip, pen,
            wrench]
  objects_per_scene: 4
  scenes: 25
  placement:
    # The left arm's whole object region, less the table's edge and the bin.
    x_m: [0.56, 0.80]
    y_m: [0.0, 0.32]
    yaw_deg: [-180, 180]
  control:
    # Each pick is judged by where the object lands: no 3 s hold.
    hold_duration_s: 0.5
  plant_config:
    # Objects land on objects in the bin, rigid on rigid (point contact):
    # at 4 ms scene 000's simulation blew up (non-finite poses) and at 2 ms
    # it cleared; one scene of 25 (017) still blows up at 2 ms.
    time_step: 0.002
    discrete_contact_approximation: lagged
  directives:
  - add_model: {name: baxter_like, file: package://fgm_drake_models/baxter_like/baxter_like.sdf}
  - add_weld: {parent: world, child: baxter_like::base}
  - add_model: {name: table, file: package://fgm_drake_models/table/table.sdf}
  - add_weld:
      parent: world
      child: table::table
      X_PC: {translation: [0.75, 0.20, 0.0]}
  - add_model: {name: bin, file: package://fgm_drake_models/bin/bin.sdf}
  - add_weld:
      parent: world
      child: bin::bin
      X_PC: {translation: [0.66, 0.58, 0.76]}
  - add_model: {name: floor, file: package://fgm_drake_models/floor/floor.sdf}
  - add_weld: {parent: world, child: floor::floor}

# Clearing a pile (not in the paper; issue 31): 20 piles, each 10 of the
# Table 2 objects (drawn per pile) dropped one after another over a 20 x 20
# cm region, each from 5-25 cm above what lies under it, in a random
# orientation, so that they fall on each other; the simulation decides the
# heap (systems/pile.py). An object that ends off the table while the pile
# is made is dropped again; one the robot knocks off later is lost. The
# robot clears the heap as it clears `clutter`.
pile:
  <<: *setup
  objects: [tape, screwdriver, glue, mouse, pliers, scissors, stapler, flashlight, clip, pen,
            wrench]
  objects_per_scene: 10
  scenes: 20
  placement:
    # Around the middle of the camera's view of the table, clear of the bin.
    x_m: [0.58, 0.78]
    y_m: [0.10, 0.30]
    yaw_deg: [-180, 180]
    arrangement: dropped
    drop_height_m: [0.05, 0.25]
  planner:
    <<: *setup_planner
    # Objects lying on each other split where a colour boundary between
    # materials is also a depth step of 4 mm or more (a wrench under a
    # flashlight): on the first looks of the first 20 piles 54 % of objects
    # at IoU >= 0.8 against 44 % (benchmarks/results/segment_piles.md).
    split_color_edges: true
  control:
    # Each pick is judged by where the object lands: no 3 s hold.
    hold_duration_s: 0.5
    # Throughput (picks per hour): the move to the pre-grasp pose through
    # free space and the carry to the bin at the arm's own joint speed
    # limits (a pick's motions 13.7 -> 10.1 s; the descent, close and lift
    # stay at half).
    transfer_velocity_fraction: 1.0
    carry_velocity_fraction: 1.0
  plant_config:
    # Objects land on objects, rigid on rigid (point contact), as in clutter.
    time_step: 0.002
    discrete_contact_approximation: lagged
  directives:
  - add_model: {name: baxter_like, file: package://fgm_drake_models/baxter_like/baxter_like.sdf}
  - add_weld: {parent: world, child: baxter_like::base}
  - add_model: {name: table, file: package://fgm_drake_models/table/table.sdf}
  - add_weld:
      parent: world
      child: table::table
      X_PC: {translation: [0.75, 0.20, 0.0]}
  - add_model: {name: bin, file: package://fgm_drake_models/bin/bin.sdf}
  - add_weld:
      parent: world
      child: bin::bin
      X_PC: {translation: [0.66, 0.58, 0.76]}
  - add_model: {name: floor, file: package://fgm_drake_models/floor/floor.sdf}
  - add_weld: {parent: world, child: floor::floor}
