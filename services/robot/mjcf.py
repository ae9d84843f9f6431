"""The robot's MJCF, generated from the K-Arm DH table (docs/algorithms.md) and Allegro-like dimensions.

No robot model ships in our package sources, so the arm is built link by link: body i carries
hinge joint i about its local z axis (standard DH: frame i−1's z), and its child sits at the DH
transform Rz(offset)·Tz(d)·Tx(a)·Rx(α). The hand is mounted at the flange (frame 7): its fingers
point along the flange's x axis, spread along y and curl towards +z; the thumb sits on the +z
side and curls back towards the fingers. A table holds a cylinder (power grasp) and a small box
(pinch); both are placed where the hand is at the scenario's reach postures, computed here.
"""

from __future__ import annotations

import math

import numpy as np

from common.kinematics import BASE_POS, DH, GRASP_CENTRE_M, PINCH_CENTRE_M

LINK_MASS_KG = [3.0, 2.8, 2.4, 1.8, 1.4, 1.0, 0.6]  # + hand ≈ 1.2 kg: 15 kg with the hand
TORQUE_LIMIT_NM = [80, 80, 40, 40, 15, 15, 10]
FINGERS = ("index", "middle", "ring", "thumb")
FINGER_LINKS_M = (0.054, 0.0384, 0.0444)  # Allegro proximal, medial, distal (+ tip sphere)
FINGER_TORQUE_NM = 0.7
# The joint servos' gains (N·m/rad, N·m·s/rad): arm per joint, fingers all alike. The arm's PD
# and the hand's posture spring run as MuJoCo actuators, every physics step, in C.
ARM_KP = (400, 400, 200, 200, 60, 60, 30.0)
ARM_KD = (40, 40, 20, 20, 5, 5, 3.0)
HAND_KP, HAND_KD = 0.6, 0.02
# Every robot body's weight is carried by gravity compensation in MuJoCo's step (`gravcomp`),
# routed through the joints' actuators (`actuatorgravcomp`), so the motor limits bound it too.
GRAVCOMP = 'gravcomp="1"'
FINGER_FRC = f'actuatorfrcrange="{-FINGER_TORQUE_NM} {FINGER_TORQUE_NM}"'
# Each finger link carries a touch sensor (a tactile skin, as on sensorised Allegro hands): the
# normal force of every contact within its site, summed in MuJoCo's C core each step. In a power
# grasp the cylinder rests on the links as much as on the tips, and what a real hand reports as
# its grasp force is the squeeze of the whole finger.
TOUCH_LINKS = ("p", "m", "d")
# The hand's contacts are softer than the rest of the scene's (20 ms against 10 ms), as a padded
# finger is. With 4 ms, a finger link closing on the cylinder (its motor's reflected inertia,
# armature 1e-3 kg·m², is ~10× the link's own) was stopped within a step or two: 20–55 N on one
# link for 1–3 ms under a 3–12 N command, and while the grasp drew the cylinder in, the stiff
# contacts chattered (a link's force on and off every other millisecond). Traced per finger and
# link, per step, by replaying a recording's commands into the robot (docs/results.md); replayed,
# the closing peak was 35 N with 10 ms and 22 N with 20 ms under a 19.4 N peak command.
HAND_SOLREF_S = 0.02
# The rest of the scene's contacts: 10 ms (was 4 ms). Setting the cylinder down on its stiff
# pedestal stopped it within a step, and that impulse went through the grasp: every finger at
# once, 40 N for 1 ms under a 12 N command (`myolink bench robot --replay`, docs/results.md).
SCENE_SOLREF_S = 0.01
TOUCH_R = 0.012  # 2.5 mm around the link capsules (the distal site also covers the tip sphere)
TOUCH_SITE = 'group="4" rgba="0 0 0 0"'  # invisible: a sensor volume, no geometry


def _quat_zx(theta: float, alpha: float) -> tuple[float, float, float, float]:
    """Quaternion of Rz(theta)·Rx(alpha)."""
    cz, sz = math.cos(theta / 2), math.sin(theta / 2)
    cx, sx = math.cos(alpha / 2), math.sin(alpha / 2)
    return (cz * cx, cz * sx, sz * sx, sz * cx)


def _f(v) -> str:
    return " ".join(f"{x:.6g}" for x in v)


def _finger(name: str, pos, quat, spread_axis: str) -> str:
    l1, l2, l3 = FINGER_LINKS_M
    r = 0.0095
    return f"""
<body name="{name}_base" pos="{_f(pos)}" quat="{_f(quat)}" {GRAVCOMP}>
  <joint name="{name}_j0" axis="{spread_axis}" range="-0.45 0.45" damping="0.05" armature="0.001" {FINGER_FRC}/>
  <!-- flush with the palm's face: standing 8 mm proud of it, the bases and the thumb post made a
       pocket that kept hold of a released cylinder and carried it off -->
  <geom type="box" pos="0 0 -0.008" size="0.01 0.012 0.008" mass="0.02" rgba=".2 .2 .2 1"/>
  <body name="{name}_p" pos="0.012 0 0" {GRAVCOMP}>
    <joint name="{name}_j1" axis="0 -1 0" range="-0.2 1.6" damping="0.05" armature="0.001" {FINGER_FRC}/>
    <geom type="capsule" fromto="0 0 0 {l1} 0 0" size="{r}" mass="0.04" rgba=".25 .25 .25 1"/>
    <site name="{name}_touch_p" type="capsule" fromto="0 0 0 {l1} 0 0" size="{TOUCH_R}" {TOUCH_SITE}/>
    <body name="{name}_m" pos="{l1} 0 0" {GRAVCOMP}>
      <joint name="{name}_j2" axis="0 -1 0" range="-0.2 1.7" damping="0.04" armature="0.001" {FINGER_FRC}/>
      <geom type="capsule" fromto="0 0 0 {l2} 0 0" size="{r}" mass="0.03" rgba=".25 .25 .25 1"/>
      <site name="{name}_touch_m" type="capsule" fromto="0 0 0 {l2} 0 0" size="{TOUCH_R}" {TOUCH_SITE}/>
      <body name="{name}_d" pos="{l2} 0 0" {GRAVCOMP}>
        <joint name="{name}_j3" axis="0 -1 0" range="-0.2 1.7" damping="0.03" armature="0.001" {FINGER_FRC}/>
        <geom type="capsule" fromto="0 0 0 {l3} 0 0" size="{r}" mass="0.02" rgba=".25 .25 .25 1"/>
        <geom name="{name}_tip" type="sphere" pos="{l3} 0 0" size="0.012" mass="0.01" rgba=".9 .9 .9 1"
              friction="1.5 0.02 0.001"/>
        <site name="{name}_tip" pos="{l3} 0 0" size="0.004"/>
        <site name="{name}_touch_d" type="capsule" fromto="0 0 0 {l3} 0 0" size="{TOUCH_R + 0.003}" {TOUCH_SITE}/>
      </body>
    </body>
  </body>
</body>"""


def hand_xml() -> str:
    """Palm along x (0.10 m), fingers from its front edge, thumb on the +z side near the base."""
    fingers = "".join(
        _finger(n, (0.10, y, 0.0), (1, 0, 0, 0), "0 0 1")
        for n, y in (("index", 0.032), ("middle", 0.0), ("ring", -0.032))
    )
    # thumb: rotated 180° about x so its curl (towards its own +z) points back at the fingers (-z)
    thumb = _finger("thumb", (0.03, 0.0, 0.13), (0, 1, 0, 0), "0 0 1")
    return f"""
<body name="palm" pos="0 0 0" childclass="hand" {GRAVCOMP}>
  <geom type="box" pos="0.05 0 -0.012" size="0.05 0.048 0.012" mass="0.6" rgba=".3 .3 .35 1" friction="1.2 0.02 0.001"/>
  <geom type="box" pos="0.03 0 0.06" size="0.015 0.012 0.07" mass="0.1" rgba=".3 .3 .35 1"/>
  <site name="grasp_centre" pos="{_f(GRASP_CENTRE_M)}" size="0.006"/>
  <site name="pinch_centre" pos="{_f(PINCH_CENTRE_M)}" size="0.006"/>
  {fingers}
  {thumb}
</body>"""


JOINT_RANGE_RAD = [(-2.6, 2.6), (-1.6, 1.6), (-2.6, 2.6), (0.0, 2.5), (-2.6, 2.6), (-1.4, 1.4), (-1.0, 1.0)]


def arm_xml() -> str:
    """Nested bodies link1..link7, then the flange with the hand."""
    parts: list[str] = []
    pos, quat = (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)  # link1 sits at the base frame
    for i, (alpha, a, d, off) in enumerate(DH):
        nxt = (a * math.cos(off), a * math.sin(off), d)  # the next frame's origin, in this body
        lo, hi = JOINT_RANGE_RAD[i]
        r = 0.05 if i < 3 else 0.04
        parts.append(
            f'<body name="link{i + 1}" pos="{_f(pos)}" quat="{_f(quat)}" {GRAVCOMP}>'
            f'<joint name="j{i + 1}" axis="0 0 1" range="{lo} {hi}" damping="1.0" frictionloss="0.3" armature="0.05"'
            f' actuatorfrcrange="{-TORQUE_LIMIT_NM[i]} {TORQUE_LIMIT_NM[i]}"/>'
            + (
                f'<geom type="capsule" fromto="0 0 0 {_f(nxt)}" size="{r}" mass="{LINK_MASS_KG[i]}" rgba=".7 .72 .75 1"/>'
                if math.hypot(*nxt) > 1e-6  # a zero-length DH link (a = d = 0) is a joint housing
                else f'<geom type="sphere" size="{r * 1.2}" mass="{LINK_MASS_KG[i]}" rgba=".6 .62 .65 1"/>'
            )
        )
        pos, quat = nxt, _quat_zx(off, alpha)
    parts.append(f'<body name="flange" pos="{_f(pos)}" quat="{_f(quat)}" {GRAVCOMP}>{hand_xml()}</body>')
    return "".join(parts) + "</body>" * len(DH)


def actuators_xml() -> str:
    """Joint-space PD servos in MuJoCo's C core: force = kp·ctrl − kp·q − kd·q̇, so ctrl is a
    setpoint that also carries the velocity and feed-forward terms (control.py, `servo_setpoint`).
    The hand's gains change with the grasp at run time (`RobotSim`); the joints' actuatorfrcrange
    clamps the sum, gravity compensation included, at the motor limits."""
    arm = "".join(
        f'<general name="m{i + 1}" joint="j{i + 1}" gainprm="{kp:g}" biastype="affine" biasprm="0 {-kp:g} {-kd:g}"/>'
        for i, (kp, kd) in enumerate(zip(ARM_KP, ARM_KD, strict=True))
    )
    hand = "".join(
        f'<general name="{f}_m{k}" joint="{f}_j{k}" gainprm="{HAND_KP:g}" biastype="affine" '
        f'biasprm="0 {-HAND_KP:g} {-HAND_KD:g}"/>'
        for f in FINGERS
        for k in range(4)
    )
    return arm + hand


def sensors_xml() -> str:
    """Touch sensors in FINGERS × TOUCH_LINKS order (sim.py sums each finger's three)."""
    return "".join(
        f'<touch name="{f}_touch_{k}" site="{f}_touch_{k}"/>' for f in FINGERS for k in TOUCH_LINKS
    )


def robot_xml(objects: str = "") -> str:
    return f"""<mujoco model="myolink-karm">
  <compiler angle="radian" autolimits="true"/>
  <!-- sleep: an object at rest on its support (under 1 mm/s) leaves the step until something
       touches it, moves it (a changed qpos wakes it) or pushes it; the robot never sleeps -->
  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="10">
    <flag sleep="enable"/>
  </option>
  <default>
    <geom condim="4" solref="{SCENE_SOLREF_S} 1" friction="1 0.01 0.001"/>
    <!-- the robot's own geoms never collide with each other, only with the world and objects -->
    <default class="robot"><geom contype="2" conaffinity="1"/><joint actuatorgravcomp="true"/>
      <!-- the hand's pads: their contacts take the hand's softness (priority), see HAND_SOLREF_S -->
      <default class="hand"><geom priority="1" solref="{HAND_SOLREF_S} 1" friction="1.2 0.02 0.001"/></default>
    </default>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="3 3 0.1" rgba=".8 .8 .8 1"/>
    <body name="base" pos="{_f(BASE_POS)}" childclass="robot">
      <geom type="cylinder" pos="0 0 -0.45" size="0.08 0.45" rgba=".4 .4 .4 1"/>
      {arm_xml()}
    </body>
    {objects}
  </worldbody>
  <actuator>{actuators_xml()}</actuator>
  <sensor>{sensors_xml()}</sensor>
</mujoco>"""


def build(objects: str = ""):
    import mujoco

    return mujoco.MjModel.from_xml_string(robot_xml(objects))


def site_pose(q_arm: np.ndarray, site: str) -> tuple[np.ndarray, np.ndarray]:
    """World position and rotation of a hand site for arm joints q (fingers open)."""
    import mujoco

    m = build()
    d = mujoco.MjData(m)
    d.qpos[:7] = q_arm
    mujoco.mj_kinematics(m, d)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, site)
    return d.site_xpos[sid].copy(), d.site_xmat[sid].reshape(3, 3).copy()
