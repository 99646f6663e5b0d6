#!/usr/bin/env python3
"""Generates Shelly's URDF and its link meshes from the RoboComp InnerModel numbers.

Run from anywhere:  python3 meshes/tools/gen_shelly.py
Writes meshes/shelly/shelly.urdf and meshes/shelly/stl/*.stl (binary STL, metres).
The outputs are committed; the build never runs this script (standard library only).

Source of the numbers: docs/robot/shelly-kinematics-facts.md (RoboLab's InnerModel XML
of 2015: millimetres, radians, Y up, p_parent = Rx(rx) Ry(ry) Rz(rz) p_child + t).

Handedness. RoboComp labels its frame x = right, y = up, z = forward, which with
right-handed matrices is the mirror image of the physical robot. This generator writes the
*physically correct* (REP 103: x forward, y left, z up) model: with the reflection
P: (x, y, z)_InnerModel -> (z, -x, y)_REP103 (det P = -1) every translation becomes P t,
every fixed rotation P R P^T, every joint axis -P a; joint angles and limits are unchanged
because P Rot(a, q) P^T = Rot(-P a, q). Every position is then P times RoboComp's (the tests
check this against the facts' measured home hand position).

Geometry is written in each link's own frame, in InnerModel coordinates mapped through P
(triangle winding is reversed after the reflection so normals stay outward).
"""
import math
import os
import struct

HERE = os.path.dirname(os.path.abspath(__file__))
OUT_DIR = os.path.normpath(os.path.join(HERE, "..", "shelly"))
STL_DIR = os.path.join(OUT_DIR, "stl")
PI = math.pi
HALF_PI = math.pi / 2.0
MM = 0.001

# ----------------------------------------------------------------------------- 3x3 algebra


def matmul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def matvec(a, v):
    return [sum(a[i][k] * v[k] for k in range(3)) for i in range(3)]


def transpose(a):
    return [[a[j][i] for j in range(3)] for i in range(3)]


def rx(t):
    c, s = math.cos(t), math.sin(t)
    return [[1, 0, 0], [0, c, -s], [0, s, c]]


def ry(t):
    c, s = math.cos(t), math.sin(t)
    return [[c, 0, s], [0, 1, 0], [-s, 0, c]]


def rz(t):
    c, s = math.cos(t), math.sin(t)
    return [[c, -s, 0], [s, c, 0], [0, 0, 1]]


def clean(x):
    """Snaps round-off (|x| < 1e-15, or within 1e-15 of +-1) so the URDF reads exactly."""
    for target in (0.0, 1.0, -1.0):
        if abs(x - target) < 1e-15:
            return target
    return x


P = [[0, 0, 1], [-1, 0, 0], [0, 1, 0]]  # InnerModel -> REP 103, det = -1


def im_rotation(rxv, ryv, rzv):
    return matmul(matmul(rx(rxv), ry(ryv)), rz(rzv))


def to_rep103_rotation(r):
    return [[clean(v) for v in row] for row in matmul(matmul(P, r), transpose(P))]


def to_rep103_vector(t):
    return [clean(v) for v in matvec(P, t)]


def rpy_from_matrix(r):
    """URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    sp = -r[2][0]
    if abs(sp) >= 1.0 - 1e-12:
        pitch = math.copysign(HALF_PI, sp)
        yaw = 0.0
        roll = math.atan2(-r[1][2], r[1][1])
    else:
        pitch = math.asin(sp)
        roll = math.atan2(r[2][1], r[2][2])
        yaw = math.atan2(r[1][0], r[0][0])
    back = matmul(matmul(rz(yaw), ry(pitch)), rx(roll))
    err = max(abs(back[i][j] - r[i][j]) for i in range(3) for j in range(3))
    assert err < 1e-12, "rpy round trip failed: %g" % err
    return [clean(roll), clean(pitch), clean(yaw)]


# ----------------------------------------------------------------------------- meshes (InnerModel mm)


def box_triangles(center, size):
    cx, cy, cz = center
    hx, hy, hz = size[0] / 2.0, size[1] / 2.0, size[2] / 2.0
    v = [[cx + sx * hx, cy + sy * hy, cz + sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]

    def idx(sx, sy, sz):
        return ((sx > 0) << 2) | ((sy > 0) << 1) | (sz > 0)

    tris = []
    # Each face as two counter-clockwise (outward) triangles.
    faces = [
        ((1, -1, -1), (1, 1, -1), (1, 1, 1), (1, -1, 1)),      # +x
        ((-1, -1, -1), (-1, -1, 1), (-1, 1, 1), (-1, 1, -1)),  # -x
        ((-1, 1, -1), (-1, 1, 1), (1, 1, 1), (1, 1, -1)),      # +y
        ((-1, -1, -1), (1, -1, -1), (1, -1, 1), (-1, -1, 1)),  # -y
        ((-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)),      # +z
        ((-1, -1, -1), (-1, 1, -1), (1, 1, -1), (1, -1, -1)),  # -z
    ]
    for f in faces:
        a, b, c, d = (v[idx(*corner)] for corner in f)
        tris.append((a, b, c))
        tris.append((a, c, d))
    return tris


def normalize(v):
    n = math.sqrt(sum(x * x for x in v))
    return [x / n for x in v]


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def cylinder_triangles(p0, p1, radius, segments=24):
    axis = [p1[i] - p0[i] for i in range(3)]
    w = normalize(axis)
    helper = [1.0, 0.0, 0.0] if abs(w[0]) < 0.9 else [0.0, 1.0, 0.0]
    u = normalize(cross(w, helper))
    v = cross(w, u)
    ring0, ring1 = [], []
    for k in range(segments):
        a = 2.0 * PI * k / segments
        off = [radius * (math.cos(a) * u[i] + math.sin(a) * v[i]) for i in range(3)]
        ring0.append([p0[i] + off[i] for i in range(3)])
        ring1.append([p1[i] + off[i] for i in range(3)])
    tris = []
    for k in range(segments):
        k1 = (k + 1) % segments
        tris.append((ring0[k], ring0[k1], ring1[k1]))
        tris.append((ring0[k], ring1[k1], ring1[k]))
        tris.append((list(p0), ring0[k1], ring0[k]))
        tris.append((list(p1), ring1[k], ring1[k1]))
    return tris


def write_stl(name, tris_mm):
    """Writes binary STL in metres, REP 103 coordinates; reverses winding after P."""
    path = os.path.join(STL_DIR, name)
    with open(path, "wb") as f:
        header = ("Shelly link mesh %s, metres, generated by meshes/tools/gen_shelly.py" % name).encode()
        f.write(header[:80].ljust(80, b" "))
        f.write(struct.pack("<I", len(tris_mm)))
        for a, b, c in tris_mm:
            pa, pb, pc = (to_rep103_vector([x * MM for x in p]) for p in (a, b, c))
            pa, pb, pc = pa, pc, pb  # reflection flips orientation
            n = cross([pb[i] - pa[i] for i in range(3)], [pc[i] - pa[i] for i in range(3)])
            ln = math.sqrt(sum(x * x for x in n)) or 1.0
            f.write(struct.pack("<3f", *[x / ln for x in n]))
            for p in (pa, pb, pc):
                f.write(struct.pack("<3f", *p))
            f.write(struct.pack("<H", 0))
    return "stl/" + name


# ----------------------------------------------------------------------------- the tree
# Each entry: (child link, parent link, joint name, (tx, ty, tz mm), (rx, ry, rz rad),
#              joint: None (fixed) or (axis 'x'|'y'|'z', min, max, motor class))
# Joint home positions are in the facts; ik reads them from the <shelly:home> element.

FAULHABER = "faulhaber"
RX64 = "rx64"
FINGER_DXL = "finger_dynamixel"
HEAD_DXL = "head_dynamixel"

# Assumed motor limits at the joint (after gearing), stated here because the facts give none:
# - Faulhaber DC motors with planetary gearheads (shoulders, elbow, forearm): about 1.5 rad/s
#   output speed and 10 N.m continuous output torque, typical of a 30 mm motor with a ~100:1
#   gearhead.
# - Dynamixel RX-64 (wrist): datasheet no-load speed 0.157 s/60 deg at 18 V (6.7 rad/s) and
#   stall torque 6.3 N.m; we use 5.0 rad/s and 5.0 N.m (loaded speed, below stall).
# - Finger and head Dynamixels (RX-28 class assumed): 5.0 rad/s and 2.5 N.m.
MOTORS = {
    FAULHABER: (10.0, 1.5),
    RX64: (5.0, 5.0),
    FINGER_DXL: (2.5, 5.0),
    HEAD_DXL: (2.5, 3.0),
}

HOME = {
    "rightShoulder1": -0.1, "rightShoulder2": -0.1, "rightShoulder3": 0.1, "rightElbow": 0.15,
    "rightForeArm": 0.1, "rightWrist1": 0.0, "rightWrist2": 0.0, "rightFinger1": 0.0,
    "rightFinger2": 0.0, "leftShoulder1": 0.1, "leftShoulder2": 0.1, "leftShoulder3": -0.1,
    "leftElbow": -0.15, "leftForeArm": 0.0, "head_yaw_joint": 0.0, "head_pitch_joint": 0.0,
}

# The tag plate: 85 x 85 mm (the facts), 3 mm thick; its near edge this far up the hand (mm).
PLATE_SIZE = 85.0
PLATE_NEAR_EDGE = 40.0
# Tilt of the plate's normal from grasp_frame's +y towards -z (back towards the wrist, where
# the head camera is in most side grasps), degrees; the plate turns about its near edge.
# --plate-tilt-deg overrides it (for studies: `shelly study grasp --urdf` on the result).
PLATE_TILT_DEG = 0.0  # see the plate's TREE entry for the study of 20 deg

TREE = [
    ("base_trans", "base_link", None, (0, 0, 0), (0, 0, 0), None),
    ("base_body", "base_trans", None, (0, 0, 0), (-HALF_PI, 0, 0), None),
    # Body (under the robot frame, Y up) and torso (under base_body, Z up)
    ("chest_screen", "base_link", None, (0, 935, 35), (0, 0, 0), None),
    ("torso", "base_body", None, (0, 0, 0), (0, 0, 0), None),
    # Right arm
    ("rightShoulder1_link", "base_body", "rightShoulder1", (174, 0, 1192), (0, HALF_PI, HALF_PI), ("z", -3.14, 0.54, FAULHABER)),
    ("rightShoulder2_link", "rightShoulder1_link", "rightShoulder2", (0, 0, 41), (HALF_PI, 0, 0), ("x", -3.14, 0.34, FAULHABER)),
    ("rightShoulder3_link", "rightShoulder2_link", "rightShoulder3", (0, 0, 234), (0, 0, -HALF_PI), ("z", -1.8, 1.8, FAULHABER)),
    ("rightElbow_link", "rightShoulder3_link", "rightElbow", (0, -28, 20), (0, 0, 0), ("x", 0.01, 2.6, FAULHABER)),
    ("rightForeArm_link", "rightElbow_link", "rightForeArm", (0, 28, 166), (0, 0, 0), ("z", -1.8, 1.8, FAULHABER)),
    ("rightWrist1_link", "rightForeArm_link", "rightWrist1", (0, 0, 60), (0, 0, 0), ("x", -HALF_PI, HALF_PI, RX64)),
    ("rightWrist2_link", "rightWrist1_link", "rightWrist2", (0, 0, 60), (0, 0, 0), ("y", -0.1, HALF_PI, RX64)),
    ("rightFinger1_link", "rightWrist2_link", "rightFinger1", (20, 0, 95), (0, 0, 0), ("y", -HALF_PI, 0.0, FINGER_DXL)),
    ("rightFinger2_link", "rightWrist2_link", "rightFinger2", (-20, 0, 95), (0, 0, 0), ("y", 0.0, HALF_PI, FINGER_DXL)),
    ("ThandMesh2_pre", "rightWrist2_link", None, (0, -25, 55), (0, 0, 0), None),
    ("grabPositionHandR", "ThandMesh2_pre", None, (0, 0, 0), (0, 0, PI), None),
    # Tag plate on the back of the hand, facing grasp_frame's +y (InnerModel +y of the wrist-2
    # frame: the wrist-2 and finger pivot axes), i.e. up in a side grasp of a vertical handle
    # with +y up, where the head camera looks down on it. Placed on evidence (issue 10):
    # - its outer face 16 mm off the fingers' mid-plane: the fingers swing in the x-z plane
    #   within |y| <= 10 mm, the hand's box reaches y = 12 mm, the 3 mm plate is at y 13-16 mm;
    # - its near edge PLATE_NEAR_EDGE = 40 mm up the hand from the wrist-2 axis (it was 7.5 mm,
    #   and hit rightWrist1_link past rightWrist2 = 0.284 rad): rotating the hand about that
    #   axis by any q in the joint's [-0.1, pi/2] keeps every plate point z >= 40 mm outside the
    #   wrist-2 motor's box (|x| <= 20.1, z <= 12 mm in the wrist-2 frame), which a point can
    #   only enter when z <= 20.1 sin q + 12 cos q <= 23.3 mm. tests/collision/hand_test.cpp
    #   samples the wrist joints densely with exhaustive FCL.
    # - flat (PLATE_TILT_DEG = 0). A tilt about its near edge (--plate-tilt-deg) was studied:
    #   `shelly study grasp` at the 0.70 m table, over the 297 collision-free side grasps with
    #   grasp_frame +y up, found the whole tag in view of the head (pointed at it) in 243
    #   (82 %) flat, median 55 deg between the tag's normal and the camera ray, and in 296
    #   (99.7 %) tilted 20 deg back towards the wrist, median 38 deg; but perception's tabletop
    #   simulator (tag presented to the camera by IK) then finds no frame with the tag in view
    #   in seeds 1-40, against 7 of seeds 1-12 flat (3 of 12 before the move). Grasps with +y
    #   down (665 of 962) turn the plate away from the camera either way.
    ("hand_tag_plate", "rightWrist2_link", None, "PLATE_ORIGIN", "PLATE_ROTATION", None),
    # The second tag plate (tag36h11 id 26; 25 is the first, 24 the left arm's tray, 0-4
    # perception's five-tag test image), the first's mirror image through the fingers'
    # mid-plane: on the back of the hand facing grasp_frame's -y (InnerModel -y of the wrist-2
    # frame), so that grasps with grasp_frame +y down, where the first plate faces the floor,
    # show a tag to the head (issue 10: none of the 665 +y-down side grasps of the 0.70 m
    # study showed the first). Its outer face 16 mm off the mid-plane (y -16..-13 mm), its near
    # edge PLATE_NEAR_EDGE up the hand: the wrist-2 joint turns about y, so the first plate's
    # argument above holds unchanged (every point z >= 40 mm stays outside the wrist-2 motor's
    # box, whose y extent +-20.5 mm covers both plates); tests/collision/hand_test.cpp sweeps it.
    # Unlike the first, it can touch the upper arm (rightShoulder2_link) with the arm folded:
    # elbow within 35 mrad of its 2.6 rad limit and rightWrist1 at pi/2 (10 of the 23 355 states
    # of hand_test's elbow sweep); that pair is checked, not allowed.
    ("hand_tag2_plate", "rightWrist2_link", None, "PLATE2_ORIGIN", "PLATE2_ROTATION", None),
    # Left arm (5 DOF). The facts give no tip transform: we assume the tray frame 120 mm
    # beyond the forearm joint along its axis.
    ("leftShoulder1_link", "base_body", "leftShoulder1", (-174, 0, 1192), (0, -HALF_PI, HALF_PI), ("z", -0.54, 3.14, FAULHABER)),
    ("leftShoulder2_link", "leftShoulder1_link", "leftShoulder2", (0, 0, 41), (-HALF_PI, 0, 0), ("x", -0.34, 3.14, FAULHABER)),
    ("leftShoulder3_link", "leftShoulder2_link", "leftShoulder3", (0, 0, 234), (0, 0, HALF_PI), ("z", -1.8, 1.8, FAULHABER)),
    ("leftElbow_link", "leftShoulder3_link", "leftElbow", (0, 28, 20), (0, 0, 0), ("x", -2.6, 0.0, FAULHABER)),
    ("leftForeArm_link", "leftElbow_link", "leftForeArm", (0, -28, 166), (0, 0, 0), ("z", -2.3, 2.3, FAULHABER)),
    ("grabPositionHandL", "leftForeArm_link", None, (0, 0, 120), (0, 0, 0), None),
    # Head
    ("head_base_pre", "base_body", None, (0, 0, 0), (HALF_PI, 0, 0), None),
    ("base_head", "head_base_pre", None, (0, 1225, 0), (-HALF_PI, 0, 0), None),
    ("head_yaw_link", "base_head", "head_yaw_joint", (0, 0, 0), (0, 0, 0), ("z", -1.0, 1.0, HEAD_DXL)),
    ("head_rot_tilt_pose", "head_yaw_link", None, (0, 0, 175), (HALF_PI, 0, 0), None),
    ("head_pre_tilt", "head_rot_tilt_pose", None, (0, 0, 0), (0, HALF_PI, 0), None),
    ("head_pitch_link", "head_pre_tilt", "head_pitch_joint", (0, 0, 0), (0, 0, 0), ("z", -1.0, 1.0, HEAD_DXL)),
    ("head_post_tilt", "head_pitch_link", None, (0, 0, 0), (0, -HALF_PI, 0), None),
    ("rgbd_transform0", "head_post_tilt", None, (0, 82, 0), (0, 0, 0), None),
    ("rgbd_transform", "rgbd_transform0", None, (0, 0, 15), (0, 0, 0), None),
]

# The gripper (InnerModel mm, in each finger's own frame, which at q = 0 is the wrist-2 frame
# shifted to the finger's pivot at x = +-FINGER_PIVOT_X, z = FINGER_PIVOT_Z). The facts give the
# pivots and that the fingers open 26 mm; the finger shape is our assumption: 70 mm long, 20 mm
# wide (y), a 12 mm body and a 2 mm pad, so the pads' faces are 26 mm apart at q = 0.
FINGER_PIVOT_X = 20.0
FINGER_PIVOT_Z = 95.0
FINGER_LENGTH = 70.0
FINGER_WIDTH = 20.0
FINGER_HALF_THICKNESS = 7.0   # pad face to outer face 14 mm; the pad face 7 mm inside the pivot
PAD_THICKNESS = 2.0
PAD_START = 45.0              # the pad covers the distal FINGER_LENGTH - PAD_START = 25 mm
PAD_CENTRE_S = (PAD_START + FINGER_LENGTH) / 2.0  # 57.5 mm from the pivot along the finger
# The grasp frame: midway between the two pads' face centres with the fingers open (q = 0), on
# the fingers' mid-plane y = 0: InnerModel (0, 0, FINGER_PIVOT_Z + PAD_CENTRE_S) = (0, 0, 152.5)
# in the wrist-2 frame, 26 mm between the pad faces.
GRASP_ORIGIN_IM = (0.0, 0.0, FINGER_PIVOT_Z + PAD_CENTRE_S)


def finger_shapes(inward):
    """Body and pad of a finger whose inner (pad) side is InnerModel x * inward > 0."""
    h, t = FINGER_HALF_THICKNESS, PAD_THICKNESS
    body_x = -inward * t / 2.0  # the body spans [-h + t, h] for inward = -1 (mirrored for +1)
    # The pad reaches 0.1 mm into the body so that no corner of one box is a corner of the
    # other: each box stays a closed convex shell of its own (perception's mesh padding).
    overlap = 0.1
    pad_x = inward * (h - (t + overlap) / 2.0)
    return [("box", (body_x, 0, FINGER_LENGTH / 2.0), (2 * h - t, FINGER_WIDTH, FINGER_LENGTH)),
            ("box", (pad_x, 0, (PAD_START + FINGER_LENGTH) / 2.0), (t + overlap, FINGER_WIDTH, FINGER_LENGTH - PAD_START))]


# Arm link sizes (InnerModel mm), no fatter than the motors they hold. The facts give the
# joints' offsets and the motor families, not the shells; what we assume:
# - Faulhaber joints (shoulders, elbow, forearm): a 2342 CR class motor (23 mm diameter,
#   42 mm long; Faulhaber's series number is diameter and length in mm) with a 26 mm planetary
#   gearhead, in a tube with 11 mm of wall and bracket around the gearhead: the upper arm and
#   the forearm tubes 48 / 44 mm across (the forearm's gearmotor turns the wrist about the
#   forearm's own axis, the upper arm's the elbow housing about its axis).
# - The elbow housing (rightShoulder3_link) holds the elbow gearmotor across the arm, its
#   axis at y = -28, z = 20 (the facts' elbow offset): a box ELBOW_HOUSING_X long along that
#   axis, 48 mm (the tube) in z around the axis and 76 mm in y from the axis' far side to
#   the upper arm tube's.
# - Dynamixel RX-64 (wrist-1 motor in rightForeArm_link, wrist-2 motor in rightWrist1_link):
#   40.2 x 61.1 x 41.0 mm with the output shaft across the 41 mm side, its axis 12 mm from the
#   61.1 mm side's end: the box spans 49 mm below the joint axis it drives to 12 mm beyond.
UPPER_ARM_R = 24.0
FOREARM_R = 22.0
ELBOW_HOUSING_X = 60.0
RX64_SHAFT_X = (41.0, 40.2, 61.1)  # shaft along x (wrist 1)
RX64_SHAFT_Y = (40.2, 41.0, 61.1)  # shaft along y (wrist 2)

# Links with geometry, in the link's InnerModel frame (mm). Frame-only links
# (base_trans, base_body, ThandMesh2_pre, grabPositionHandR, head_* poses, rgbd_optical_frame)
# carry none by design: they are coordinate frames, not bodies.
GEOMETRY = {
    # Robot frame, Y up: omnidirectional base (cylinder) and the box on it.
    "base_link": [("cyl", (0, 0, 0), (0, 250, 0), 250), ("box", (0, 330, -120), (350, 150, 250))],
    # Screen slab 300 wide x 400 high x 50 thick, centred on its frame.
    "chest_screen": [("box", (0, 0, 0), (300, 400, 50))],
    # base_body frame, Z up: column (behind the screen), shoulder bar (stopping 24 mm short
    # of the shoulder hubs, which turn on their own axis), neck bar.
    "torso": [("cyl", (0, 60, 405), (0, 60, 1160), 45), ("box", (0, 0, 1180), (260, 60, 40)),
              ("cyl", (0, 0, 1160), (0, 0, 1225), 25)],
    "rightShoulder1_link": [("cyl", (0, 0, -20), (0, 0, 41), 45)],
    # The arm below the shoulder, sized from the motors (ARM_* above; it was 80 / 70 mm thick
    # and the upper arm hit the forearm past elbow 1.195 rad of its 2.6 rad limit).
    "rightShoulder2_link": [("cyl", (0, 0, 0), (0, 0, 234), UPPER_ARM_R)],
    "rightShoulder3_link": [("box", (0, -14, 20), (ELBOW_HOUSING_X, 76, 48))],
    "rightElbow_link": [("cyl", (0, 10, 0), (0, 28, 166), FOREARM_R)],
    "rightForeArm_link": [("cyl", (0, 0, 0), (0, 0, 11), FOREARM_R), ("box", (0, 0, 41.5), RX64_SHAFT_X)],
    "rightWrist1_link": [("box", (0, 0, 41.5), RX64_SHAFT_Y)],
    # The hand: the two finger Dynamixels (RX-28 class, 35.6 x 50.6 x 35.5 mm) side by side
    # under a 24 mm thick shell, 76 mm across the closing direction (it was 80 mm, which with
    # the wrist-1 motor's real size let the folded wrist, rightWrist1 -pi/2 with rightWrist2
    # pi/2, touch rightForeArm_link).
    "rightWrist2_link": [("box", (0, 0, 50), (76, 24, 100))],
    # Fingers: see FINGER_* above. Each is a body (12 mm thick in the closing direction) with a
    # 2 mm pad on its inner face over the distal 25 mm; rightFinger1 (InnerModel x = +20) closes
    # towards -x, rightFinger2 (x = -20) towards +x.
    "rightFinger1_link": finger_shapes(-1),
    "rightFinger2_link": finger_shapes(+1),
    # 85 x 85 mm white plate, 3 mm thick, its outer face on the frame's z = 0 plane.
    "hand_tag_plate": [("box", (0, 0, -1.5), (85, 85, 3))],
    "hand_tag2_plate": [("box", (0, 0, -1.5), (85, 85, 3))],
    "leftShoulder1_link": [("cyl", (0, 0, -20), (0, 0, 41), 45)],
    "leftShoulder2_link": [("cyl", (0, 0, 0), (0, 0, 234), UPPER_ARM_R)],
    "leftShoulder3_link": [("box", (0, 14, 20), (ELBOW_HOUSING_X, 76, 48))],
    "leftElbow_link": [("cyl", (0, -10, 0), (0, -28, 166), FOREARM_R)],
    "leftForeArm_link": [("cyl", (0, 0, 0), (0, 0, 100), FOREARM_R)],
    # Tray: 250 x 180 mm, 8 mm thick.
    "grabPositionHandL": [("box", (0, 0, 0), (250, 8, 180))],
    "head_yaw_link": [("cyl", (0, 0, 0), (0, 0, 150), 30)],
    # Head shell around the pitch axis, in the head_post_tilt frame (z forward, y up).
    "head_post_tilt": [("box", (0, 60, -20), (200, 150, 160))],
    # Xtion-class camera bar.
    "rgbd_transform": [("box", (0, 0, 0), (180, 30, 40))],
}


def fmt(values):
    return " ".join(repr(float(v)) for v in values)


def plate_pose(tilt_deg):
    """The plate's origin (mm) and InnerModel rotation for a tilt (see PLATE_TILT_DEG)."""
    a = math.radians(tilt_deg)
    h = PLATE_SIZE / 2.0
    return (0.0, 16.0 + h * math.sin(a), PLATE_NEAR_EDGE + h * math.cos(a)), (-HALF_PI - a, 0.0, 0.0)


def plate2_pose(tilt_deg):
    """The second plate's: the first's mirrored through the fingers' mid-plane (y -> -y), its
    outer face's normal InnerModel -y (the same tilt back towards the wrist)."""
    a = math.radians(tilt_deg)
    h = PLATE_SIZE / 2.0
    return (0.0, -16.0 - h * math.sin(a), PLATE_NEAR_EDGE + h * math.cos(a)), (HALF_PI + a, 0.0, 0.0)


def main():
    global OUT_DIR, STL_DIR, TREE
    import argparse
    ap = argparse.ArgumentParser(description="Writes Shelly's URDF and meshes.")
    ap.add_argument("--out-dir", default=OUT_DIR, help="output folder (default: meshes/shelly)")
    ap.add_argument("--plate-tilt-deg", type=float, default=PLATE_TILT_DEG,
                    help="the tag plate's tilt (default %g)" % PLATE_TILT_DEG)
    args = ap.parse_args()
    OUT_DIR = args.out_dir
    STL_DIR = os.path.join(OUT_DIR, "stl")
    origin, rotation = plate_pose(args.plate_tilt_deg)
    origin2, rotation2 = plate2_pose(args.plate_tilt_deg)
    placed = {"PLATE_ORIGIN": origin, "PLATE_ROTATION": rotation,
              "PLATE2_ORIGIN": origin2, "PLATE2_ROTATION": rotation2}
    TREE = [(c, p, j, placed.get(t, t) if isinstance(t, str) else t,
             placed.get(r, r) if isinstance(r, str) else r, jt)
            for c, p, j, t, r, jt in TREE]
    os.makedirs(STL_DIR, exist_ok=True)
    mesh_files = {}
    for link, shapes in GEOMETRY.items():
        tris = []
        for s in shapes:
            if s[0] == "box":
                tris += box_triangles(s[1], s[2])
            else:
                tris += cylinder_triangles(s[1], s[2], s[3])
        mesh_files[link] = write_stl(link + ".stl", tris)

    lines = []
    w = lines.append
    w('<?xml version="1.0"?>')
    w("<!-- Shelly (Ursus 3.x), RoboLab, University of Extremadura.")
    w("     GENERATED by meshes/tools/gen_shelly.py from docs/robot/shelly-kinematics-facts.md;")
    w("     edit the generator, not this file.")
    w("     Units: metres, radians, seconds, newton-metres. Frames: REP 103 (x forward, y left, z up).")
    w("     Handedness: PHYSICALLY CORRECT. RoboComp's InnerModel labels x = right, y = up, z = forward,")
    w("     the mirror image of the robot; every InnerModel number went through the reflection")
    w("     P: (x, y, z) -> (z, -x, y): translations P t, rotations P R P^T, joint axes -P a.")
    w("     Joint angles and limits are RoboComp's, unchanged. Positions are P times RoboComp's.")
    w("     Velocity/effort limits are ASSUMPTIONS (the facts give none), at the joint after gearing:")
    w("       Faulhaber + planetary gearhead (shoulders, elbows, forearms): 1.5 rad/s, 10 N.m;")
    w("       Dynamixel RX-64 (right wrist): 5.0 rad/s, 5.0 N.m (datasheet 6.7 rad/s no-load, 6.3 N.m stall);")
    w("       finger and head Dynamixels (RX-28 class): 5.0 / 3.0 rad/s, 2.5 N.m.")
    w("     Mesh paths are relative to this file's directory. Frame-only links carry no geometry. -->")
    w('<robot name="shelly" xmlns:shelly="https://robolab.unex.es/shelly">')
    w("  <!-- Home configuration from the facts (radians); read by shelly_ik. -->")
    w("  <shelly:home %s/>" % " ".join('%s="%r"' % (k, v) for k, v in HOME.items()))

    links = ["base_link"] + [e[0] for e in TREE] + ["rgbd_optical_frame", "hand_tag", "hand_tag2", "grasp_frame"]
    for link in links:
        if link in mesh_files:
            f = mesh_files[link]
            w('  <link name="%s">' % link)
            w('    <visual><geometry><mesh filename="%s"/></geometry></visual>' % f)
            w('    <collision><geometry><mesh filename="%s"/></geometry></collision>' % f)
            w("  </link>")
        else:
            w('  <link name="%s"/>' % link)

    for child, parent, jname, t, r, joint in TREE:
        t_m = to_rep103_vector([x * MM for x in t])
        rpy = rpy_from_matrix(to_rep103_rotation(im_rotation(*r)))
        if joint is None:
            w('  <joint name="%s_to_%s" type="fixed">' % (parent, child))
        else:
            w('  <joint name="%s" type="revolute">' % jname)
        w('    <parent link="%s"/>' % parent)
        w('    <child link="%s"/>' % child)
        w('    <origin xyz="%s" rpy="%s"/>' % (fmt(t_m), fmt(rpy)))
        if joint is not None:
            axis, lo, hi, motor = joint
            a_im = {"x": [1, 0, 0], "y": [0, 1, 0], "z": [0, 0, 1]}[axis]
            a = [clean(-v) for v in matvec(P, a_im)]
            effort, vel = MOTORS[motor]
            w('    <axis xyz="%s"/>' % fmt(a))
            w('    <limit lower="%r" upper="%r" effort="%r" velocity="%r"/>' % (lo, hi, effort, vel))
        w("  </joint>")

    # REP 103 optical frame: z forward, x right, y down, relative to rgbd_transform (x fwd, y left, z up).
    w('  <joint name="rgbd_transform_to_rgbd_optical_frame" type="fixed">')
    w('    <parent link="rgbd_transform"/>')
    w('    <child link="rgbd_optical_frame"/>')
    w('    <origin xyz="0.0 0.0 0.0" rpy="%s"/>' % fmt([-HALF_PI, 0.0, -HALF_PI]))
    w("  </joint>")
    # The AprilTag's own frame (AprilTag convention: x right and y down in the tag image, z into
    # the plate), centred on the plate's outer face. In the plate link the outer face is the
    # plane x = 0 with outward normal +x (InnerModel z through P).
    w('  <joint name="hand_tag_plate_to_hand_tag" type="fixed">')
    w('    <parent link="hand_tag_plate"/>')
    w('    <child link="hand_tag"/>')
    w('    <origin xyz="0.0 0.0 0.0" rpy="%s"/>' % fmt([-HALF_PI, 0.0, HALF_PI]))
    w("  </joint>")
    # The second tag's frame, the same on its own plate (the plate links differ by a proper
    # rotation, so the tag image is not mirrored: the detector decodes id 26 only unmirrored).
    w('  <joint name="hand_tag2_plate_to_hand_tag2" type="fixed">')
    w('    <parent link="hand_tag2_plate"/>')
    w('    <child link="hand_tag2"/>')
    w('    <origin xyz="0.0 0.0 0.0" rpy="%s"/>' % fmt([-HALF_PI, 0.0, HALF_PI]))
    w("  </joint>")
    # The grasp frame (issue 10's contract), written in REP 103 terms directly: in the wrist-2
    # frame's InnerModel coordinates it would be left-handed, the mirror image. Every grasp
    # target and grasp error is about this frame.
    for child, _, _, t, _, _ in TREE:
        if child in ("rightFinger1_link", "rightFinger2_link"):
            assert abs(abs(t[0]) - FINGER_PIVOT_X) < 1e-12 and t[1] == 0 and t[2] == FINGER_PIVOT_Z
    x_g = to_rep103_vector([-1.0, 0.0, 0.0])  # closing: rightFinger1 (InnerModel x +20) -> rightFinger2 (x -20)
    z_g = to_rep103_vector([0.0, 0.0, 1.0])   # approach: along the open fingers, out of the palm
    y_g = cross(z_g, x_g)                     # = P (0, 1, 0): parallel to the finger pivots' axes
    r_g = [[x_g[i], y_g[i], z_g[i]] for i in range(3)]
    w("  <!-- grasp_frame: origin midway between the centres of the two fingertip pads' faces with the")
    w("       fingers open (q = 0), on the fingers' mid-plane; the pads' faces are 26 mm apart there.")
    w("       +z: the approach direction, out of the palm along the open fingers (wrist-2 link's +x);")
    w("       +x: the closing direction, from rightFinger1 towards rightFinger2 (wrist-2 link's +y);")
    w("       +y = z x x: parallel to the finger pivot axes (wrist-2 link's +z), i.e. along a bar the")
    w("       fingers close on. Pads: 25 x 20 mm, the distal 45-70 mm of each 70 mm finger.")
    w("       Closing (rightFinger1 = -theta, rightFinger2 = +theta), measured with FCL on these meshes")
    w("       (tests/collision/hand_test.cpp): the pads touch a 12 mm square bar (the mug handle's, faces")
    w("       across x and z) along y through the origin at theta = 0.1091 rad, a round 12 mm bar at")
    w("       0.1195 rad; the empty fingers touch each other at 0.1886 rad. -->")
    w('  <joint name="rightWrist2_link_to_grasp_frame" type="fixed">')
    w('    <parent link="rightWrist2_link"/>')
    w('    <child link="grasp_frame"/>')
    w('    <origin xyz="%s" rpy="%s"/>' % (fmt(to_rep103_vector([x * MM for x in GRASP_ORIGIN_IM])),
                                          fmt(rpy_from_matrix(r_g))))
    w("  </joint>")
    w("</robot>")
    with open(os.path.join(OUT_DIR, "shelly.urdf"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("wrote %s and %d meshes" % (os.path.join(OUT_DIR, "shelly.urdf"), len(mesh_files)))


if __name__ == "__main__":
    main()
