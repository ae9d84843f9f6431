"""The robot service's watchdogs, in process on the fake bus (real MuJoCo, the clock moved by hand)."""

from __future__ import annotations

import numpy as np
import pytest

from common import streams
from common.arm_model import VELOCITY_LIMIT_RAD_S
from common.messages import HandIntent, JointTarget
from common.testing import FakeBus, run_steps
from services.robot.config import RobotConfig
from services.robot.service import RobotService


@pytest.fixture
def robot():
    bus = FakeBus(service="robot")
    svc = RobotService(RobotConfig(), bus)
    svc.start()
    yield svc
    svc.stop()


def feed(
    svc: RobotService, seconds: float, q: np.ndarray | None = None, intent: HandIntent | None = None
) -> None:
    """Send targets and intents every 10 ms (as the trackers do) while the robot runs."""
    for _ in range(round(seconds / 0.01)):
        if q is not None:
            svc.bus.inject(streams.JOINT_TARGET, JointTarget(joint_rad=q.tolist()))
        if intent is not None:
            svc.bus.inject(streams.HAND_INTENT, intent)
        run_steps(svc, 0.01)


def test_stale_joint_targets_hold_the_arm_where_it_is_and_recover_without_a_jump(robot):
    q = robot.sim.q.copy()
    q[1] += 0.3
    feed(robot, 0.3, q=q, intent=HandIntent(gesture="open", force_n=0.0))
    assert robot.arm_mode == "tracking"
    run_steps(robot, 0.2)  # targets stop: older than max_target_age_ms (100 ms)
    assert robot.arm_mode == "hold" and robot.bus.counters.get("arm_holds") == 1
    held = robot.sim.q.copy()
    run_steps(robot, 0.5)
    assert np.abs(robot.sim.q - held).max() < np.radians(1.0), "the arm neither sinks nor drifts while held"
    states = robot.bus.published(streams.ROBOT_STATE)
    assert states[-1].arm_mode == "hold"
    # targets come back far away: the command moves at no more than the joint velocity limits
    far = held.copy()
    far[0] += 1.0
    before = robot.q_cmd.copy()
    feed(robot, 0.05, q=far)
    assert robot.arm_mode == "tracking"
    assert np.abs(far - robot.q_cmd).max() > 0.5, "it is still on its way"
    assert np.all(np.abs(robot.q_cmd - before) <= robot._max_step * 50 + 1e-9)  # 50 steps of 1 ms


def test_stale_intent_while_holding_keeps_at_least_f_min_and_a_restart_cannot_drop_the_grip(robot):
    c = robot.config
    feed(robot, 0.5, intent=HandIntent(gesture="power", force_n=10.0))
    assert robot.hand_mode == "tracking" and robot.gesture == "power"
    assert robot.force_cmd == pytest.approx(10.0, abs=0.5)
    run_steps(robot, 1.0)  # the hand tracker goes quiet (> max_intent_age_ms), long enough to ramp to 0
    assert robot.hand_mode == "hold" and robot.bus.counters.get("hand_holds") == 1
    assert robot.gesture == "power" and robot.force_cmd == pytest.approx(10.0, abs=0.5), "the grip is kept"
    # it comes back saying "open" (half-filled windows after a restart): not trusted yet
    feed(robot, c.recovery_s / 2, intent=HandIntent(gesture="open", force_n=0.0))
    assert robot.gesture == "power" and robot.force_cmd >= c.f_min_n
    # a release that persists past the recovery window is obeyed
    feed(robot, c.recovery_s, intent=HandIntent(gesture="open", force_n=0.0))
    assert robot.gesture == "open" and robot.force_cmd < c.f_min_n


def test_an_excessive_force_is_clamped_counted_and_flagged(robot):
    feed(robot, 1.5, intent=HandIntent(gesture="power", force_n=500.0))
    assert robot.force_cmd <= 35.0 + 1e-9
    assert robot.bus.counters.get("force_clamped") > 0
    assert any("force_clamped" in s.flags for s in robot.bus.published(streams.ROBOT_STATE))


def test_a_malformed_intent_is_rejected_by_the_codec_and_never_reaches_the_hand(robot):
    robot.bus.inject(streams.HAND_INTENT, HandIntent(gesture="power", force_n=float("nan")))
    robot.bus.inject(streams.HAND_INTENT, b"\x00garbage")
    run_steps(robot, 0.05)
    assert robot.bus.counters.get("rejected.invalid") == 1
    assert robot.bus.counters.get("rejected.integrity") == 1
    assert robot.hand_mode == "hold" and robot.force_cmd == 0.0


def test_a_far_target_is_reached_without_any_joint_passing_its_velocity_limit(robot):
    """The arm's first targets after calibration (or after a hold) are far from where it stands:
    the command moves there at the joint limits, and the joints themselves stay within them."""
    far = robot.sim.q.copy() + np.array([0.8, 0.5, 0.6, 0.5, 0.6, 0.5, 0.5])
    feed(robot, 1.0, q=far, intent=HandIntent(gesture="open", force_n=0.0))
    states = robot.bus.published(streams.ROBOT_STATE)
    speed = np.abs(np.array([s.joint_vel_rad_s for s in states])) / np.array(VELOCITY_LIMIT_RAD_S)
    assert speed.max() <= 1.0, f"joint speed {speed.max(axis=0).round(3).tolist()} × its limit"
    assert np.abs(robot.sim.q - far).max() < np.radians(1.0), "and it got there"


def test_with_express_inputs_a_new_input_wakes_the_loop_and_is_taken_at_once_not_at_the_next_tick(robot):
    """The loop ticks every 2 ms (two physics steps a tick); a new intent or joint target sets
    its wake-up event and the step it arrives in runs with it, at most MAX_AHEAD steps ahead of
    wall time; the next tick steps only what wall time still owes."""
    assert robot.loop_rate_hz() == 500.0
    plain = RobotService(RobotConfig(express_inputs=False), FakeBus(service="robot"))
    plain.start()
    assert plain.loop_rate_hz() == 500.0 and plain.wake_event() is None
    plain.stop()
    wake = robot.wake_event()
    clock = robot.bus.clock
    run_steps(robot, 0.1)
    stepped = []
    for _ in range(10):
        before = robot._step_count
        robot.step(clock.advance(0.002))
        stepped.append(robot._step_count - before)
    assert stepped == [2] * 10 and not wake.is_set()
    clock.advance(0.0005)  # half a step after the tick: an intent arrives
    robot.bus.inject(streams.HAND_INTENT, HandIntent(gesture="power", force_n=5.0))
    assert wake.is_set()
    before = robot._step_count
    robot.step(clock())
    assert robot._step_count - before == 1 and robot._applied_intent is not None
    assert robot._hand_applied_ns == clock()
    # the joint target of the same block, a little later in the same step: one more step ahead
    clock.advance(0.0002)
    robot.bus.inject(streams.JOINT_TARGET, JointTarget(joint_rad=robot.sim.q.tolist()))
    robot.step(clock())
    assert robot._step_count - before == 2 and robot._applied_arm is not None
    # a third input in that step waits for the tick: the physics is MAX_AHEAD steps ahead
    robot.bus.inject(streams.HAND_INTENT, HandIntent(gesture="power", force_n=6.0))
    robot.step(clock())
    assert robot._step_count - before == 2
    # the tick: wall time has reached the steps already taken, the waiting intent takes one more
    robot.step(clock.advance(0.0013))
    assert robot._step_count - before == 3
    robot.step(clock.advance(0.002))  # the next tick steps only what wall time still owes
    assert robot._step_count - before == 4 and robot._step_count * 1_000_000 == clock() - robot._started_ns
    robot.step(clock.advance(0.002))
    assert robot._step_count - before == 6  # on wall time: two steps a tick
