"""The robot model and controllers without the bus (real MuJoCo)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from services.robot.config import RobotConfig
from services.robot.control import FRICTION_NM, KD, KP, POSTURES, Reference, arm_setpoint, hand_servo
from services.robot.mjcf import DH, FINGER_TORQUE_NM, TORQUE_LIMIT_NM, build
from services.robot.sim import RobotSim

NSTEP = RobotConfig().steps_per_wake  # physics steps per wake-up, as the service runs
ONES = np.ones(4)


def dh_flange(q: np.ndarray) -> np.ndarray:
    """Forward kinematics straight from the DH table: T = Π Rz(θ) Tz(d) Tx(a) Rx(α)."""
    T = np.eye(4)
    for (alpha, a, d, off), qi in zip(DH, q, strict=True):
        th = qi + off
        ct, st, ca, sa = math.cos(th), math.sin(th), math.cos(alpha), math.sin(alpha)
        T = T @ np.array(
            [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]]
        )
    return T


@pytest.mark.parametrize("seed", range(5))
def test_mjcf_flange_matches_the_dh_table(seed):
    m = build()
    d = mujoco.MjData(m)
    q = np.random.default_rng(seed).uniform(-1.0, 1.0, 7)
    d.qpos[:7] = q
    mujoco.mj_kinematics(m, d)
    flange = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "flange")
    base = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "base")
    T = dh_flange(q)
    assert np.allclose(d.xpos[flange] - d.xpos[base], T[:3, 3], atol=1e-6)
    assert np.allclose(d.xmat[flange].reshape(3, 3), T[:3, :3], atol=1e-6)


def test_gravity_compensated_pd_holds_a_posture_under_load():
    sim = RobotSim()
    q = np.array([0.4, 0.3, 0.0, 1.1, 0.0, 0.0, 0.0])
    sim.data.qpos[sim.arm_q] = q
    mujoco.mj_forward(sim.model, sim.data)
    sim.reference = Reference(q)
    for _ in range(2000):
        sim.step("open", 0.0)
    assert np.rad2deg(np.abs(sim.q - q)).max() < 0.5


def test_the_servos_apply_the_pd_with_its_feed_forward():
    """MuJoCo's servo force for the setpoint equals Kp(q* − q) + Kd(q̇* − q̇) + friction + payload."""
    sim = RobotSim()
    rng = np.random.default_rng(1)
    sim.data.qvel[sim.arm_v] = rng.uniform(-0.2, 0.2, 7)
    q, qd = sim.q, sim.qd
    q_ref, qd_ref, payload = q + rng.uniform(-0.01, 0.01, 7), rng.uniform(-0.5, 0.5, 7), rng.uniform(-1, 1, 7)
    sim.data.ctrl[:7] = arm_setpoint(q_ref, qd_ref, payload)
    mujoco.mj_forward(sim.model, sim.data)
    want = KP * (q_ref - q) + KD * (qd_ref - qd) + FRICTION_NM * np.tanh(qd_ref / 0.05) + payload
    assert np.allclose(sim.data.actuator_force[:7], want, rtol=1e-9, atol=1e-9)


def test_torques_are_clamped_to_the_motor_limits_and_flagged():
    sim = RobotSim()
    sim.advance(sim.q + 3.0, np.zeros(7), "open", 0.0)  # 3 rad off on every joint
    assert np.all(np.abs(sim.last_tau) <= np.array(TORQUE_LIMIT_NM) + 1e-9) and sim.last_clamped.all()


def test_the_hand_grasps_lifts_and_places_the_cylinder_on_the_scenario():
    from common.world.scenario import Script, load_scenario

    sim = RobotSim()
    sc = load_scenario("reach_grasp_lift")
    script = Script(sc, loop=False)
    start = sim.object_pos("cylinder")
    z0 = start[2]
    lifted, t = 0.0, 0.0
    names = [p.name for p in sc.phases]
    end = script.starts[names.index("pinch_pre_reach") + 1]  # the hand is away
    hold = (script.starts[names.index("hold_constant")] + 1.0, script.starts[names.index("place")])
    carry_err = []
    while t < end:
        st = script.evaluate(np.array([t]))
        if round(t * 1000) % 10 < NSTEP:
            sim.reference.update(st.q[0], sim.time)
            if hold[0] <= t < hold[1]:
                carry_err.append(np.abs(sim.q - st.q[0]))
        sim.step(sc.phases[int(st.phase_index[0])].gesture, float(st.force_n[0]), nstep=NSTEP)
        lifted = max(lifted, sim.object_pos("cylinder")[2] - z0)
        t += 0.001 * NSTEP
    assert lifted > 0.05
    # the cylinder's weight is fed forward: no joint sags under it (joint 7 sat 1.8° off before)
    assert np.rad2deg(np.max(carry_err)) < 0.2
    assert abs(sim.object_pos("cylinder")[2] - z0) < 0.01, "placed back on its pedestal"
    # the grasp draws it in against the palm, so it comes down off-centre; it must still stand
    # on its pedestal once the hand has gone (on a narrower one it toppled off as the hand withdrew)
    cylinder = next(o for o in sim.objects if o.name == "cylinder")
    assert np.abs(sim.object_pos("cylinder")[:2] - start[:2]).max() < cylinder.pedestal_half_m


def test_the_hand_pinches_the_cube_between_index_and_thumb_and_leaves_it_on_its_pedestal():
    """From above the cube (pinch_pre_reach) through reach, pinch, release and the swing to rest,
    targets at 100 Hz."""
    from common.world.scenario import Script, load_scenario

    sc = load_scenario("reach_grasp_lift")
    names = [p.name for p in sc.phases]
    script = Script(sc, loop=False)
    sim = RobotSim()
    t = script.starts[names.index("pinch_pre_reach")] + 2.0  # its move is done
    q0 = script.evaluate(np.array([t])).q[0]
    sim.data.qpos[sim.arm_q] = q0
    mujoco.mj_forward(sim.model, sim.data)
    sim.reference = Reference(q0)
    cube0 = sim.object_pos("cube")
    grasp_from = script.starts[names.index("pinch_grasp")] + 1.0
    release_at = script.starts[names.index("pinch_release")]
    pinched, moved = [], 0.0
    while t < script.starts[names.index("rest")] + 2.5:
        st = script.evaluate(np.array([t]))
        if round(t * 1000) % 10 < NSTEP:
            sim.reference.update(st.q[0], sim.time)
            if grasp_from <= t < release_at:
                tips = sim.fingertip_forces()
                pinched.append(min(tips["index"], tips["thumb"]) > 0.2)
        sim.step(sc.phases[int(st.phase_index[0])].gesture, float(st.force_n[0]), nstep=NSTEP)
        moved = max(moved, float(np.linalg.norm(sim.object_pos("cube") - cube0)))
        t += 0.001 * NSTEP
    assert np.mean(pinched) > 0.95, "index and thumb both press on the cube through the pinch"
    assert moved < 0.02, f"the cube was pushed {moved * 100:.1f} cm"
    assert abs(sim.object_pos("cube")[2] - cube0[2]) < 0.005, "left on its pedestal"


def test_a_finger_past_its_crush_level_backs_off_and_recovers_once_the_force_falls():
    from services.robot.control import CRUSH_SHARE, GRASP_LIMIT_N, CrushGuard

    level = CRUSH_SHARE * GRASP_LIMIT_N["power"]
    guard = CrushGuard(4)
    wedged = np.array([3.0, 3.0, 3.0, level + 5.0])  # the thumb wedged
    assert guard.update("power", wedged) and guard.update("power", wedged)
    assert guard.scale.tolist() == [1.0, 1.0, 1.0, 0.25] and guard.trips == 1
    calm = np.array([3.0, 3.0, 3.0, 0.5 * level])
    for _ in range(3):
        assert not guard.update("power", calm)
    assert guard.scale[3] == pytest.approx(0.55) and (guard.scale[:3] == 1.0).all()
    for _ in range(10):
        guard.update("power", calm)
    assert (guard.scale == 1.0).all()
    # the scale really reaches the finger's servo: a backed-off finger pushes less
    q = POSTURES["power"] + 0.1  # below the torque limits
    jac = np.tile(np.eye(3, 4), (4, 1, 1))
    tips, centre = np.zeros((4, 3)), np.array([0.0, 0.0, 0.05])

    def servo_force(scale=ONES):  # what MuJoCo's servo applies at rest: gain·(ctrl − q)
        ctrl, gain = hand_servo("power", 1.0, jac, tips, centre, scale)
        return gain * (ctrl - q)

    full, half = servo_force(), servo_force(np.array([1.0, 1.0, 1.0, 0.5]))
    assert np.abs(full).max() < FINGER_TORQUE_NM
    assert np.allclose(half[:12], full[:12]) and np.allclose(half[12:], 0.5 * full[12:])
