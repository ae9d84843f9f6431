"""The simulated robot: MuJoCo model + data. Physics and the joint servos step at 1 ms in
MuJoCo's C core; Python's control (setpoints, the grasp force loop, the payload) runs once per
`advance`, which may step the physics several times (the robot service wakes every 2 ms)."""

from __future__ import annotations

import time

import mujoco
import numpy as np

from common.world.blocks import BoxAndBlocks
from services.robot.assistant import AssistantRules, needs_reset
from services.robot.control import (
    ACTIVE_MASK,
    FINGER_RATE_RAD_S,
    NO_FINGER,
    POSTURES,
    TORQUE_LIM,
    TOUCH_N,
    CrushGuard,
    GraspForceLoop,
    Reference,
    arm_setpoint,
    hand_servo,
    step_posture,
)
from services.robot.mjcf import FINGERS, TOUCH_LINKS
from services.robot.scene import build_scene

NO_VELOCITY = np.zeros(7)
HELD_OBJECT = {"power": "cylinder", "pinch": "cube"}
PAYLOAD_RAMP = 0.1  # the payload feed-forward moves by this share per update (in or out over 0.1 s)
GRAVITY_UP = np.array([0.0, 0.0, 9.81])
GUARD_EVERY_STEPS = 10  # the crush guard acts every 10 ms (halving a finger's torques per update)


def _span(index: np.ndarray) -> slice:
    """The slice that selects these consecutive indices (the model lays each group out in order)."""
    lo = int(index[0])
    if not np.array_equal(index, np.arange(lo, lo + len(index))):
        raise ValueError(f"indices {index.tolist()} are not consecutive")
    return slice(lo, lo + len(index))


class RobotSim:
    def __init__(self, scene: str = "default", box: BoxAndBlocks | None = None) -> None:
        """`scene`: the main job's table ("default") or the Box and Block Test ("box_and_blocks";
        `box`: its geometry, by default the standard box)."""
        self.scene = scene
        self.box = box or BoxAndBlocks()
        self.model, self.objects = build_scene(scene, self.box)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.dt = m.opt.timestep
        jid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)  # noqa: E731
        self.arm_q = np.array([m.jnt_qposadr[jid(f"j{i}")] for i in range(1, 8)])
        self.arm_v = np.array([m.jnt_dofadr[jid(f"j{i}")] for i in range(1, 8)])
        self.hand_q = np.array([m.jnt_qposadr[jid(f"{f}_j{k}")] for f in FINGERS for k in range(4)])
        self.hand_v = np.array([m.jnt_dofadr[jid(f"{f}_j{k}")] for f in FINGERS for k in range(4)])
        # the 1 kHz step reads MuJoCo's arrays through views taken once, by slice: each attribute
        # access and index-array gather costs microseconds, dozens of them a tick
        d = self.data
        self._arm_qpos, self._arm_qvel = d.qpos[_span(self.arm_q)], d.qvel[_span(self.arm_v)]
        self._hand_qpos, self._hand_qvel = d.qpos[_span(self.hand_q)], d.qvel[_span(self.hand_v)]
        self._arm_force = d.qfrc_actuator[_span(self.arm_v)]  # servo + gravity, after the motor limits
        # Coriolis and centrifugal torques (MuJoCo's bias less the gravity its step compensates),
        # fed forward: without them joint 1 passed its speed limit by 4 % on a fast move
        self._arm_bias, self._arm_gravity = d.qfrc_bias[_span(self.arm_v)], d.qfrc_gravcomp[_span(self.arm_v)]
        self._finger_cols = [_span(self.hand_v[4 * i : 4 * i + 4]) for i in range(len(FINGERS))]
        self._site_xpos = d.site_xpos
        self._arm_ctrl, self._hand_ctrl = d.ctrl[:7], d.ctrl[7:]
        # the finger servos' gains change with the grasp (softened spring, crush guard): their
        # gain and position-bias entries, written in place (force = g·ctrl − g·q − kd·q̇)
        self._hand_gain = m.actuator_gainprm[7:, 0]
        self._hand_bias_kp = m.actuator_biasprm[7:, 1]
        # the touch sensors, FINGERS × TOUCH_LINKS (mjcf.sensors_xml), as a view: each finger's
        # measured force is the sum of its row, computed by MuJoCo in its step
        self._touch = d.sensordata[: len(FINGERS) * len(TOUCH_LINKS)].reshape(len(FINGERS), len(TOUCH_LINKS))
        self.tip_site = {f: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{f}_tip") for f in FINGERS}
        self._tip_sites = np.array([self.tip_site[f] for f in FINGERS])
        self.tip_geom = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{f}_tip"): f for f in FINGERS}
        self.centre_site = {
            "power": mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "grasp_centre"),
            "pinch": mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "pinch_centre"),
        }
        self.object_body = {
            o.name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, o.name) for o in self.objects
        }
        self._object_tree = {n: int(m.body_treeid[b]) for n, b in self.object_body.items()}
        self.object_geom = {
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, o.name): o.name for o in self.objects
        }
        mujoco.mj_forward(m, self.data)
        # each object's mark (where the scenario expects it) and its free joint's addresses
        self.home = {n: (d.xpos[b].copy(), d.xquat[b].copy()) for n, b in self.object_body.items()}
        free = {n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{n}_free") for n in self.object_body}
        self._free_adr = {n: (int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])) for n, j in free.items()}
        base = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "base")
        self._robot_geoms = {g for g in range(m.ngeom) if m.body_rootid[m.geom_bodyid[g]] == base}
        self.reference = Reference(self.q.copy())
        self.time = 0.0
        self._jac = np.zeros((3, m.nv))
        self._tip_jac = np.zeros((len(FINGERS), 3, 4))
        self.physics_ns = 0
        self.crush_guard = CrushGuard(len(FINGERS))
        self.force_loop = GraspForceLoop()
        # the held object's weight, fed forward through the arm (MuJoCo's bias forces know only
        # the robot): without it joint 7 sat 1.8° low carrying the 0.4 kg cylinder
        self.payload_share = 0.0
        self._payload_tau = np.zeros(7)
        self._payload_unit = np.zeros(7)  # the torques that carry the whole weight
        self._point_jac = np.zeros((3, m.nv))
        self._palm_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "palm")
        self._supports = {
            gid for gid in range(m.ngeom)
            if (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, gid) or "").endswith(("pedestal", "table", "floor"))
        }  # fmt: skip
        self.finger_ref = self._hand_qpos.copy()  # the posture reference, rate-limited
        self._finger_step = FINGER_RATE_RAD_S * self.dt
        self._posture_of = ""  # the gesture whose preset the reference has arrived at
        self.crushing = False  # some finger is past its crush level (flagged in robot/state)
        self._steps = 0

    @property
    def q(self) -> np.ndarray:
        return self._arm_qpos.copy()

    @property
    def qd(self) -> np.ndarray:
        return self._arm_qvel.copy()

    @property
    def finger_q(self) -> np.ndarray:
        return self._hand_qpos.copy()

    def object_pos(self, name: str) -> np.ndarray:
        return self.data.xpos[self.object_body[name]].copy()

    def object_quat(self, name: str) -> np.ndarray:
        return self.data.xquat[self.object_body[name]].copy()

    def put_back_displaced(self, rules: AssistantRules) -> list[str]:
        """The lab assistant's round (assistant.py): every object it would put back is set on
        its mark, at rest; returns their names."""
        d = self.data
        palm = d.xpos[self._palm_body]
        reset = []
        for name, body in self.object_body.items():
            qadr, vadr = self._free_adr[name]
            home_pos, home_quat = self.home[name]
            speed = float(np.linalg.norm(d.qvel[vadr : vadr + 3]))
            if needs_reset(rules, d.xpos[body], d.xquat[body], home_pos, home_quat, speed,
                           float(np.linalg.norm(palm - d.xpos[body])), self._touches(name, self._robot_geoms)):  # fmt: skip
                d.qpos[qadr : qadr + 3], d.qpos[qadr + 3 : qadr + 7] = home_pos, home_quat
                d.qvel[vadr : vadr + 6] = 0.0
                reset.append(name)
        if reset:
            mujoco.mj_forward(self.model, d)
        return reset

    def _touches(self, name: str, geoms: set[int]) -> bool:
        """The object is in contact with one of these geoms now."""
        d = self.data
        gid = next(g for g, n in self.object_geom.items() if n == name)
        for i in range(d.ncon):
            c = d.contact[i]
            if (c.geom1 == gid and c.geom2 in geoms) or (c.geom2 == gid and c.geom1 in geoms):
                return True
        return False

    @property
    def last_tau(self) -> np.ndarray:
        """The arm's joint torques of the last step (servo + gravity, after the motor limits)."""
        return self._arm_force.copy()

    @property
    def last_clamped(self) -> np.ndarray:
        """Per arm joint: its torque sat at the motor limit in the last step."""
        return np.abs(self._arm_force) >= TORQUE_LIM - 1e-9

    def reference_for(self, nstep: int) -> tuple[np.ndarray, np.ndarray]:
        """The reference for a wake-up of `nstep` steps: the servos hold one setpoint over them,
        so it stands for their middle."""
        return self.reference.at(self.time + 0.5 * (nstep - 1) * self.dt)

    def set_state(self, arm_q, finger_q, objects: dict[str, tuple[list[float], list[float]]]) -> None:
        """Pose the model from a recorded state (for rendering): joints and object poses."""
        d = self.data
        d.qpos[self.arm_q] = arm_q
        d.qpos[self.hand_q] = finger_q
        for name, (pos, quat) in objects.items():
            adr = self._free_adr[name][0]
            d.qpos[adr : adr + 3] = pos
            if quat:
                d.qpos[adr + 3 : adr + 7] = quat
        mujoco.mj_forward(self.model, d)

    def step(self, gesture: str, force_n: float, hold: bool = False, nstep: int = 1) -> None:
        """`nstep` 1 ms steps towards the reference (its point at the middle of the steps)."""
        q_ref, qd_ref = self.reference_for(nstep)
        self.advance(q_ref, qd_ref, gesture, force_n, hold, nstep)

    def advance(self, q_cmd: np.ndarray, qd_ref: np.ndarray, gesture: str, force_n: float,
                hold: bool = False, nstep: int = 1) -> None:  # fmt: skip
        """Set every servo for an explicit (rate-limited) command with the reference's velocity,
        then step the physics `nstep` times (the servos act at each step, in C)."""
        d = self.data
        dt = nstep * self.dt
        if hold:  # hold where the arm is and damp
            q_cmd, qd_ref = self.reference.last, NO_VELOCITY
        self._arm_ctrl[:] = arm_setpoint(
            q_cmd, qd_ref, self._payload_tau + self._arm_bias - self._arm_gravity
        )
        grasping = force_n > 0
        if grasping:  # the fingertip Jacobians and the grasp centre matter only for the push
            for i, cols in enumerate(self._finger_cols):
                mujoco.mj_jacSite(self.model, d, self._jac, None, self._tip_sites[i])
                self._tip_jac[i] = self._jac[:, cols]
        centre = self._site_xpos[self.centre_site.get(gesture, self.centre_site["power"])]
        touch_n = self._touch.sum(axis=1)  # each finger's measured force, as of the last step
        if gesture != self._posture_of:  # on its way to this gesture's preset until it arrives
            posture = POSTURES.get(gesture, POSTURES["rest"])
            # a finger that touches before the others waits where it is until they touch too:
            # closing on, its posture spring squeezed alone, and some cycles' closing peak passed
            # 1.3 × the command (docs/results.md, 2026-12-22, "the closing peak")
            touching = (touch_n > TOUCH_N) & (ACTIVE_MASK.get(gesture, NO_FINGER) > 0)
            held = np.repeat(touching, 4) if touching.any() and not self.force_loop.closed else None
            self.finger_ref = step_posture(self.finger_ref, posture, self._finger_step * nstep, held)
            if (self.finger_ref == posture).all():
                self._posture_of = gesture
        push = self.force_loop.update(gesture, force_n, touch_n, dt, self._posture_of == gesture)
        self._hand_ctrl[:], gain = hand_servo(
            gesture, force_n, self._tip_jac, self._site_xpos[self._tip_sites], centre,
            self.crush_guard.scale, self.finger_ref, push, self.force_loop.spring_share,
        )  # fmt: skip
        self._hand_gain[:] = gain
        self._hand_bias_kp[:] = -gain
        t0 = time.perf_counter_ns()
        mujoco.mj_step(self.model, d, nstep)
        self.physics_ns = time.perf_counter_ns() - t0  # MuJoCo's share (bench robot)
        self.time += dt
        before, self._steps = self._steps, self._steps + nstep
        if self._steps // GUARD_EVERY_STEPS != before // GUARD_EVERY_STEPS:  # every 10 ms
            self.crushing = self.crush_guard.update(gesture, self._touch.sum(axis=1))
            self._update_payload(gesture)

    def _update_payload(self, gesture: str) -> None:
        """Feed forward the weight of the object the hand holds, once it is off its support:
        the arm torques that carry m·g at the object's centre, through the palm's Jacobian."""
        name = HELD_OBJECT.get(gesture)
        if name not in self.object_body:  # a scene without it (the Box and Block Test has no cylinder)
            name = None
        held = name is not None and self.force_loop.closed and not self._supported(name)
        step = PAYLOAD_RAMP if held else -PAYLOAD_RAMP
        self.payload_share = min(max(self.payload_share + step, 0.0), 1.0)
        if name is not None:  # the object's weight through the arm as it stands now; letting
            body = self.object_body[name]  # go, the last one ramps out
            mujoco.mj_jac(
                self.model, self.data, self._point_jac, None, self.data.xipos[body], self._palm_body
            )
            self._payload_unit = self._point_jac[:, self.arm_v].T @ (self.model.body_mass[body] * GRAVITY_UP)
        self._payload_tau[:] = self.payload_share * self._payload_unit

    def _supported(self, name: str) -> bool:
        """The object touches its pedestal, the table or the floor, or sleeps: MuJoCo lets only
        an object at rest sleep, and one the hand touched would be awake (mjcf.py), so a
        sleeping object rests on a support, though its contacts with it are not computed."""
        tree = self._object_tree[name]
        return bool(self.data.tree_asleep[tree] >= 0) or self._touches(name, self._supports)

    def fingertip_forces(self) -> dict[str, float]:
        """Each finger's measured contact force, newtons: the normal force on its touch sensors
        (every link, the tip included), as of the last step."""
        return dict(zip(FINGERS, self._touch.sum(axis=1).tolist(), strict=True))

    def object_contacts(self, name: str) -> int:
        """How many hand geoms touch the object (fingers and palm)."""
        d = self.data
        gid = next(g for g, n in self.object_geom.items() if n == name)
        n = 0
        for i in range(d.ncon):
            c = d.contact[i]
            other = c.geom2 if c.geom1 == gid else c.geom1 if c.geom2 == gid else None
            if (
                other is not None
                and self.model.geom_bodyid[other] not in (0,)
                and other not in self.object_geom
            ):
                name_other = mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, other) or ""
                if not name_other.endswith("pedestal") and name_other != "table":
                    n += 1
        return n
