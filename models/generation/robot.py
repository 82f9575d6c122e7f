"""The Baxter-like robot: its joints (the facts table), links, gripper
and pads, and ``baxter_like/baxter_like.sdf``."""

from dimensions import (
    FINGER_SPEED_LIMIT_M_PER_S,
    FINGER_STROKE_M,
    PAD_SIZE_M,
    PAD_Z0_M,
    PALM_SIZE_M,
)

from .pieces import (
    BAXTER_RED,
    DARK,
    GRIPPER_GREY,
    HALF_PI,
    HEADER,
    MID_GREY,
    PAD_BLACK,
    POINT_STIFFNESS,
    SCREEN_BLUE,
    Piece,
    X,
    cyl_x,
    cyl_z,
    fmt,
    link_xml,
)

# ----------------------------------------------------------------------------
# The robot.
# ----------------------------------------------------------------------------

TORSO_HEIGHT = 0.93
# (joint, parent link, child link, xyz, rpy, (lower, upper), vel, effort)
# From the facts table; every revolute joint turns about its local +z.
ARM_JOINTS = [
    ("s0", "arm_mount", "upper_shoulder", (0.055695, 0, 0.011038), (0, 0, 0),
     (-1.70168, 1.70168), 1.5, 50.0),
    ("s1", "upper_shoulder", "lower_shoulder", (0.069, 0, 0.27035),
     (-HALF_PI, 0, 0), (-2.147, 1.047), 1.5, 100.0),
    ("e0", "lower_shoulder", "upper_elbow", (0.102, 0, 0),
     (HALF_PI, 0, HALF_PI), (-3.05418, 3.05418), 1.5, 50.0),
    ("e1", "upper_elbow", "lower_elbow", (0.069, 0, 0.26242),
     (-HALF_PI, -HALF_PI, 0), (-0.05, 2.618), 1.5, 50.0),
    ("w0", "lower_elbow", "upper_forearm", (0.10359, 0, 0),
     (HALF_PI, 0, HALF_PI), (-3.059, 3.059), 4.0, 15.0),
    ("w1", "upper_forearm", "lower_forearm", (0.01, 0, 0.2707),
     (-HALF_PI, -HALF_PI, 0), (-1.5708, 2.094), 4.0, 15.0),
    ("w2", "lower_forearm", "wrist", (0.115975, 0, 0),
     (HALF_PI, 0, HALF_PI), (-3.059, 3.059), 4.0, 15.0),
]
ARM_MOUNT_XYZ = (0.024645, 0.219645, 0.118588)
ARM_MOUNT_YAW = 0.7854
HAND_XYZ = (0, 0, 0.11355)
LINK_MASS = {
    "upper_shoulder": 5.70, "lower_shoulder": 3.23, "upper_elbow": 4.31,
    "lower_elbow": 2.07, "upper_forearm": 2.25, "lower_forearm": 1.61,
    "wrist": 0.35, "hand": 0.19,
}
JOINT_DAMPING = 0.7

# Gripper (idealised electric parallel gripper).
GRIPPER_OFFSET = 0.025        # gripper base frame beyond the hand flange
PALM_SIZE = PALM_SIZE_M
PAD_SIZE = PAD_SIZE_M
PAD_Z0 = PAD_Z0_M
FINGER_STROKE = FINGER_STROKE_M
FINGER_MASS = 0.02
GRIPPER_BASE_MASS = 0.30
TOOL_Z = PAD_Z0 + PAD_SIZE[2]      # fingertips, in the gripper base frame
# Stiff rubber pads. With 1e7 Pa a pad squeezing a 7 mm wrench near its
# tip sank in so far that the pressure field pushed the wrench up and out
# (0 of 4 lifted); 1e9 Pa held 6 of 6 (benchmarks/trials, scenario table2).
PAD_HYDRO = {"modulus": 1.0e9, "dissipation": 2.0}


def arm_link_pieces():
    """Shapes of each arm link in its own (joint) frame.

    Each link is drawn from its joint towards the next joint (whose origin in
    this frame is the next row of ARM_JOINTS); consecutive links leave small
    gaps so that no two links overlap at q = 0.
    """
    L = {}
    # Upper shoulder: vertical S0 column, clevis plates round the S1 hinge
    # (next joint at x 0.069, z 0.27035, hinge along local +y).
    L["upper_shoulder"] = [
        cyl_z("column", 0.06, 0.0, 0.20, BAXTER_RED),
        Piece("clevis_l", ("box", (0.10, 0.012, 0.13)), (0.05, 0.079, 0.255),
              rgba=DARK),
        Piece("clevis_r", ("box", (0.10, 0.012, 0.13)), (0.05, -0.079, 0.255),
              rgba=DARK),
    ]
    # Lower shoulder: S1 hinge drum (along z) + stub towards E0 along x.
    L["lower_shoulder"] = [
        Piece("hinge", ("cylinder", 0.055, 0.13), rgba=DARK),
        cyl_x("stub", 0.05, 0.055, 0.095, BAXTER_RED),
    ]
    # Upper elbow: long cylinder along z (E0 axis), clevis round the E1 hinge
    # (next joint at x 0.069, z 0.26242, hinge along local +y).
    L["upper_elbow"] = [
        cyl_z("tube", 0.055, 0.005, 0.19, BAXTER_RED),
        Piece("clevis_l", ("box", (0.10, 0.012, 0.12)), (0.05, 0.072, 0.245),
              rgba=DARK),
        Piece("clevis_r", ("box", (0.10, 0.012, 0.12)), (0.05, -0.072, 0.245),
              rgba=DARK),
    ]
    L["lower_elbow"] = [
        Piece("hinge", ("cylinder", 0.05, 0.12), rgba=DARK),
        cyl_x("stub", 0.045, 0.05, 0.095, BAXTER_RED),
    ]
    # Upper forearm: cylinder along z (W0), clevis round W1 (x 0.01, z 0.2707).
    L["upper_forearm"] = [
        cyl_z("tube", 0.045, 0.005, 0.20, BAXTER_RED),
        Piece("clevis_l", ("box", (0.08, 0.010, 0.10)), (0.01, 0.06, 0.255),
              rgba=DARK),
        Piece("clevis_r", ("box", (0.08, 0.010, 0.10)), (0.01, -0.06, 0.255),
              rgba=DARK),
    ]
    L["lower_forearm"] = [
        Piece("hinge", ("cylinder", 0.042, 0.10), rgba=DARK),
        cyl_x("stub", 0.04, 0.045, 0.105, BAXTER_RED),
    ]
    L["wrist"] = [cyl_z("tube", 0.04, 0.005, 0.105, DARK)]
    L["hand"] = [cyl_z("flange", 0.04, 0.0, 0.022, MID_GREY)]
    return L


def gripper_pieces(opening_l=0.0, opening_r=0.0, visual_only=False):
    """Gripper base (palm) and finger pieces in the gripper base frame."""
    kw = dict(collision=not visual_only)
    palm = [Piece("palm", ("box", PALM_SIZE), (0, 0, PALM_SIZE[2] / 2),
                  rgba=GRIPPER_GREY, mu=0.8, **kw)]
    zc = PAD_Z0 + PAD_SIZE[2] / 2
    hy = PAD_SIZE[1] / 2
    pad_kw = dict(rgba=PAD_BLACK, mu=1.0, **kw)
    if not visual_only:
        pad_kw["hydro"] = PAD_HYDRO
        pad_kw["stiffness"] = POINT_STIFFNESS
        pad_kw["dissipation"] = PAD_HYDRO["dissipation"]
    l_pad = Piece("pad", ("box", PAD_SIZE), (0, opening_l + hy, zc), **pad_kw)
    r_pad = Piece("pad", ("box", PAD_SIZE), (0, -opening_r - hy, zc),
                  **pad_kw)
    return palm, [l_pad], [r_pad]


def arm_fk(mount_xyz, mount_yaw, q):
    """Link frames (in the torso frame) of an arm at joint angles q."""
    T = X(mount_xyz, (0, 0, mount_yaw))
    frames = {"arm_mount": T}
    for (_, _, child, xyz, rpy, *_), qi in zip(ARM_JOINTS, q, strict=True):
        T = T @ X(xyz, rpy) @ X(rpy=(0, 0, qi))
        frames[child] = T
    frames["hand"] = T @ X(HAND_XYZ)
    frames["gripper_base"] = frames["hand"] @ X((0, 0, GRIPPER_OFFSET))
    return frames


# Fixed pose of the visual-only right arm: swung out to the robot's right and
# hanging down, well clear of the table and of the camera's view of it.
RIGHT_ARM_Q = (-0.6, 1.0, 0.0, 0.6, 0.0, 0.5, 0.0)


def robot_sdf():
    out = HEADER
    out += """<!--
  baxter_like: a Baxter-like robot for fgm_drake (one model).

  * Root link `base` lies on the floor at the model origin. Weld it to the
    world, e.g. plant.WeldFrames(plant.world_frame(),
    plant.GetFrameByName("base", robot)).
  * `torso` (the arm's base frame) is 0.93 m above the floor.
  * The LEFT arm has 7 revolute joints left_s0 ... left_w2 (origins, axes,
    limits from Rethink's published figures; every joint turns about +z of
    its frame), joint damping 0.7, and an actuator each (effort limits).
    Fixed joints: left_arm_mount_joint (torso -> link left_arm_mount) and
    left_hand_joint (left_wrist -> link left_hand, the hand flange frame).
    SDFormat forbids a joint and a link of the same name, so the fixed
    joints carry a `_joint` suffix and the links keep the names
    left_arm_mount / left_hand.
  * Idealised electric parallel gripper 0.025 m beyond the flange (+z of
    left_hand): link left_gripper_base (palm), fingers left_gripper_l_finger
    (prismatic left_gripper_l_finger_joint along +y, 0..0.05 m) and
    left_gripper_r_finger (left_gripper_r_finger_joint along -y, 0..0.05 m).
    Opening between the pads' inner faces = q_l + q_r (0..0.10 m).
    Pads are compliant-hydroelastic with mu = 1.0.
  * Frame left_gripper_tool (tool frame G), attached to left_gripper_base:
    origin on the centre line at the fingertips (0.145 m beyond the flange),
    +z = approach direction (palm -> fingertips), +y = axis along which the
    l finger opens, x = y cross z. Same orientation as left_hand.
  * Right arm and head: visual only, welded to the torso.
-->
"""
    out += '<sdf version="1.10" xmlns:drake="http://drake.mit.edu">\n'
    out += '  <model name="baxter_like">\n'

    # Base, pedestal, torso ---------------------------------------------------
    out += link_xml("base", [
        Piece("plate", ("box", (0.50, 0.50, 0.08)), (0, 0, 0.04),
              rgba=MID_GREY)], 30.0,
        comment="Root link: on the floor at the model origin.")
    out += link_xml("pedestal", [
        cyl_z("column", 0.09, 0.08, 0.58, MID_GREY)], 20.0,
        pose=("base", (0, 0, 0), (0, 0, 0)))
    out += ('    <joint name="pedestal_joint" type="fixed">'
            "<parent>base</parent><child>pedestal</child></joint>\n")
    out += link_xml("torso", [
        Piece("body", ("box", (0.24, 0.34, 0.45)), (-0.02, 0, -0.125),
              rgba=DARK)], 35.0,
        pose=("base", (0, 0, TORSO_HEIGHT), (0, 0, 0)),
        comment="Arm base frame, 0.93 m above the floor.")
    out += ('    <joint name="torso_joint" type="fixed">'
            "<parent>base</parent><child>torso</child></joint>\n")

    # Head (visual only) -----------------------------------------------------
    screen_T = X((0.04, 0, 0.0), (0, 0.35, 0))
    face = Piece("display", ("box", (0.002, 0.26, 0.16)), (0.016, 0, 0),
                 rgba=SCREEN_BLUE, collision=False).transformed(screen_T)
    head = [
        cyl_z("neck", 0.035, -0.586, -0.03, DARK, xy=(-0.06, 0),
              collision=False),
        cyl_z("pan", 0.08, -0.07, -0.03, DARK, xy=(-0.06, 0),
              collision=False),
        Piece("screen", ("box", (0.03, 0.30, 0.20)), (0.04, 0, 0),
              (0, 0.35, 0), rgba=DARK, collision=False),
        face,
    ]
    out += link_xml("head", head, 2.0, pose=("torso", (0.06, 0, 0.686),
                                             (0, 0, 0)),
                    comment="Head: visual only.")
    out += ('    <joint name="head_joint" type="fixed">'
            "<parent>torso</parent><child>head</child></joint>\n")

    # Right arm (visual only, fixed pose) ------------------------------------
    pieces_by_link = arm_link_pieces()
    rf = arm_fk((ARM_MOUNT_XYZ[0], -ARM_MOUNT_XYZ[1], ARM_MOUNT_XYZ[2]),
                -ARM_MOUNT_YAW, RIGHT_ARM_Q)
    right = []
    for link, pcs in pieces_by_link.items():
        for p in pcs:
            q = p.transformed(rf[link])
            q.name = f"{link}_{p.name}"
            q.collision = False
            right.append(q)
    palm, lp, rp = gripper_pieces(0.02, 0.02, visual_only=True)
    for nm, pcs in (("gripper_palm", palm), ("gripper_l", lp),
                    ("gripper_r", rp)):
        for p in pcs:
            q = p.transformed(rf["gripper_base"])
            q.name = nm
            right.append(q)
    out += link_xml("right_arm", right, 19.7,
                    pose=("torso", (0, 0, 0), (0, 0, 0)),
                    comment="Right arm: visual only, welded to the torso "
                            "(mirror of the left arm at a fixed pose).")
    out += ('    <joint name="right_arm_joint" type="fixed">'
            "<parent>torso</parent><child>right_arm</child></joint>\n")

    # Left arm ---------------------------------------------------------------
    mount = [cyl_z("disc", 0.065, -0.018, 0.004, DARK, collision=False)]
    out += link_xml("left_arm_mount", mount, 0.1,
                    pose=("torso", ARM_MOUNT_XYZ, (0, 0, ARM_MOUNT_YAW)))
    out += ('    <joint name="left_arm_mount_joint" type="fixed">'
            "<parent>torso</parent><child>left_arm_mount</child></joint>\n")
    for (jn, parent, child, xyz, rpy, (lo, hi), vel, eff) in ARM_JOINTS:
        pl, cl = f"left_{parent}", f"left_{child}"
        out += link_xml(cl, pieces_by_link[child], LINK_MASS[child],
                        pose=(pl, xyz, rpy))
        out += (f'    <joint name="left_{jn}" type="revolute">\n'
                f"      <parent>{pl}</parent>\n"
                f"      <child>{cl}</child>\n"
                f"      <axis>\n"
                f"        <xyz>0 0 1</xyz>\n"
                f"        <limit><lower>{fmt(lo)}</lower>"
                f"<upper>{fmt(hi)}</upper>"
                f"<effort>{fmt(eff)}</effort>"
                f"<velocity>{fmt(vel)}</velocity></limit>\n"
                f"        <dynamics><damping>{fmt(JOINT_DAMPING)}</damping>"
                f"</dynamics>\n"
                f"      </axis>\n"
                f"    </joint>\n")
    out += link_xml("left_hand", pieces_by_link["hand"], LINK_MASS["hand"],
                    pose=("left_wrist", HAND_XYZ, (0, 0, 0)),
                    comment="Hand flange frame.")
    out += ('    <joint name="left_hand_joint" type="fixed">'
            "<parent>left_wrist</parent><child>left_hand</child></joint>\n")

    # Gripper ----------------------------------------------------------------
    palm, lp, rp = gripper_pieces()
    out += link_xml("left_gripper_base", palm, GRIPPER_BASE_MASS,
                    pose=("left_hand", (0, 0, GRIPPER_OFFSET), (0, 0, 0)),
                    comment="Gripper base (palm), 0.025 m beyond the flange.")
    out += ('    <joint name="left_gripper_base_joint" type="fixed">'
            "<parent>left_hand</parent><child>left_gripper_base</child>"
            "</joint>\n")
    for side, pcs, axis in (("l", lp, "0 1 0"), ("r", rp, "0 -1 0")):
        ln = f"left_gripper_{side}_finger"
        out += link_xml(ln, pcs, FINGER_MASS,
                        pose=("left_gripper_base", (0, 0, 0), (0, 0, 0)),
                        comment=f"Finger on the {'+' if side == 'l' else '-'}"
                                "y side; at q = 0 the pads touch.")
        out += (f'    <joint name="{ln}_joint" type="prismatic">\n'
                f"      <parent>left_gripper_base</parent>\n"
                f"      <child>{ln}</child>\n"
                f"      <axis>\n"
                f"        <xyz>{axis}</xyz>\n"
                f"        <limit><lower>0</lower>"
                f"<upper>{fmt(FINGER_STROKE)}</upper>"
                f"<effort>40</effort>"
                f"<velocity>{fmt(FINGER_SPEED_LIMIT_M_PER_S)}</velocity></limit>\n"
                f"        <dynamics><damping>1</damping></dynamics>\n"
                f"      </axis>\n"
                f"    </joint>\n")
    out += ('    <frame name="left_gripper_tool" attached_to="left_gripper_base">'
            "\n"
            f'      <pose relative_to="left_gripper_base">0 0 {fmt(TOOL_Z)} '
            "0 0 0</pose>\n"
            "    </frame>\n")

    # Collision filters ------------------------------------------------------
    # Drake already filters bodies joined by a joint and welded together;
    # these groups make the intended rules explicit and also filter the
    # shoulder against the torso and the fingers against each other.
    groups = [
        ("body", ["base", "pedestal", "torso", "left_arm_mount"], ["body"]),
        ("l_upper_shoulder", ["left_upper_shoulder"], ["body"]),
        ("l_lower_shoulder", ["left_lower_shoulder"],
         ["body", "l_upper_shoulder"]),
        ("l_upper_elbow", ["left_upper_elbow"], ["l_lower_shoulder"]),
        ("l_lower_elbow", ["left_lower_elbow"], ["l_upper_elbow"]),
        ("l_upper_forearm", ["left_upper_forearm"], ["l_lower_elbow"]),
        ("l_lower_forearm", ["left_lower_forearm"], ["l_upper_forearm"]),
        ("l_wrist", ["left_wrist"], ["l_lower_forearm"]),
        ("l_gripper", ["left_hand", "left_gripper_base",
                       "left_gripper_l_finger", "left_gripper_r_finger"],
         ["l_gripper", "l_wrist"]),
    ]
    out += "    <!-- Self-collision filters. -->\n"
    for name, members, ignored in groups:
        out += f'    <drake:collision_filter_group name="{name}">\n'
        for m in members:
            out += f"      <drake:member>{m}</drake:member>\n"
        for g in ignored:
            out += (f"      <drake:ignored_collision_filter_group>{g}"
                    f"</drake:ignored_collision_filter_group>\n")
        out += "    </drake:collision_filter_group>\n"
    out += "  </model>\n</sdf>\n"
    return out
