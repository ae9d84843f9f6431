"""The run report's force and loop figures, on hand-made robot states (no simulation, no bus)."""

from __future__ import annotations

import numpy as np
import pytest

from common.messages import HandIntent, Header, RobotState
from common.messages.header import Origin
from services.robot.cli import loop_report
from services.robot.report import ENGAGED_DEG, HOLD_PHASE, force_vs_desired, gesture_delays, joint_tracking

MS = 1_000_000


def state(t_ms: int, measured: float, desired: float, gesture: str = "power") -> RobotState:
    """A robot state whose intent came from sEMG measured at t_ms (source clock)."""
    return RobotState(
        header=Header(stamp_ns=t_ms * MS + 30 * MS, origin=[Origin("sensors/emg", t_ms, t_ms * MS)]),
        joint_rad=[0.0] * 7, joint_vel_rad_s=[0.0] * 7, torque_nm=[0.0] * 7, finger_rad=[0.0] * 16,
        fingertip_force_n={}, grasp_force_n=measured, desired_force_n=desired, gesture=gesture,
        object_pos_m={}, arm_mode="tracking", hand_mode="tracking",
    )  # fmt: skip


def truth() -> tuple[np.ndarray, np.ndarray, list[str]]:
    """1 s of lifting with a changing force, then 2 s of a constant 15 N hold (10 ms samples)."""
    t_ms = np.arange(0, 3000, 10)
    force = np.where(t_ms < 1000, 10 + 5 * t_ms / 1000, 15.0)
    phase = ["lift_varying" if t < 1000 else HOLD_PHASE for t in t_ms]
    return t_ms * MS, force, phase


def test_hold_rmse_is_measured_against_desired_as_a_share_of_the_mean_desired():
    t, f, p = truth()
    # during the hold (true force 15 N): measured alternates 13 / 15 around a desired 14 N → RMSE
    # 1 N = 7.1 % of the desired (against the true force it would read 1.58 N)
    states = [state(k, 13.0 + 2 * (i % 2), 14.0) for i, k in enumerate(range(1500, 2900, 10))]
    out = force_vs_desired(states, t, f, p)
    assert out["hold_rmse_pct"] == pytest.approx(100 / 14)
    assert out["hold_n"] == len(states)


def test_the_hold_leaves_out_the_changing_force_and_other_gestures():
    t, f, p = truth()
    during_lift = [state(k, 30.0, 12.0) for k in range(0, 990, 10)]  # way off, but not the hold
    pinching = [state(k, 0.0, 5.0, gesture="pinch") for k in range(1500, 1600, 10)]
    held = [state(k, 15.0, 15.0) for k in range(1600, 2900, 10)]
    out = force_vs_desired(during_lift + pinching + held, t, f, p)
    assert out["hold_rmse_pct"] == pytest.approx(0.0)
    assert out["hold_n"] == len(held)


def test_peak_ratio_is_the_peak_measured_over_the_peak_desired_of_the_power_grasp():
    t, f, p = truth()
    states = [state(k, 15.0, 15.0) for k in range(0, 2900, 10)]
    states[40] = state(400, 30.0, 12.0)  # a spike while lifting: 30 N under a 15 N peak command
    states.append(state(2950, 50.0, 5.0, gesture="pinch"))  # the pinch is not the power grasp
    out = force_vs_desired(states, t, f, p)
    assert out["peak_ratio"] == pytest.approx(2.0)


def test_no_power_grasp_reports_no_force_figures():
    t, f, p = truth()
    out = force_vs_desired([state(k, 1.0, 5.0, gesture="pinch") for k in range(0, 100, 10)], t, f, p)
    assert out["hold_rmse_pct"] is None and out["peak_ratio"] is None


def test_loop_report_divides_overruns_by_ticks_and_carries_the_floor():
    out = loop_report({"overruns": 30, "ticks": 60_000}, {"overrun_rate": 0.0002})
    assert out["overrun_rate"] == pytest.approx(0.0005)
    assert out["floor_overrun_rate"] == 0.0002
    bare = loop_report({}, None)
    assert bare["overrun_rate"] is None and bare["floor_overrun_rate"] is None


def arm_state(t_ms: int, joint_deg: float) -> RobotState:
    """A tracked robot state whose applied joint target came from IMUs measured at t_ms."""
    s = state(t_ms, 0.0, 0.0, gesture="open")
    s.joint_rad = [float(np.radians(joint_deg))] * 7
    s.arm_command = Header(stamp_ns=t_ms * MS, origin=[Origin("sensors/imu", t_ms, t_ms * MS)])
    return s


def test_joint_rmse_counts_from_the_moment_the_arm_has_reached_the_operator():
    t_ms = np.arange(0, 3000, 10)
    truth_q = np.zeros((len(t_ms), 7))  # the operator stands still at 0°
    phases = ["pre_reach" if t < 2000 else "reach" for t in t_ms]
    # the robot comes from 30° in 1 s, then tracks 0.5° off
    approach = [arm_state(k, 30.0 * (1 - k / 1000)) for k in range(0, 1000, 10)]
    tracking = [arm_state(k, 0.5) for k in range(1000, 3000, 10)]
    out = joint_tracking(approach + tracking, t_ms * MS, truth_q, phases)
    first = next(k for k in range(0, 1000, 10) if 30.0 * (1 - k / 1000) < ENGAGED_DEG)
    assert out["engage_s"] == pytest.approx(first / 1000)
    assert out["joint_rmse_deg"]["mean"] == pytest.approx(
        np.sqrt(np.mean([(30.0 * (1 - k / 1000)) ** 2 for k in range(first, 1000, 10)] + [0.25] * 200))
    )
    assert out["joint_rmse_with_engage_deg"]["mean"] > 5 * out["joint_rmse_deg"]["mean"]
    assert out["joint_rmse_deg_per_phase"]["reach"] == pytest.approx(0.5)


def test_an_arm_that_never_reaches_the_operator_has_no_engaged_rmse():
    t_ms = np.arange(0, 1000, 10)
    states = [arm_state(k, 10.0) for k in range(0, 1000, 10)]
    out = joint_tracking(states, t_ms * MS, np.zeros((len(t_ms), 7)), ["reach"] * len(t_ms))
    assert out["joint_rmse_deg"]["mean"] is None and out["joint_rmse_with_engage_deg"][
        "mean"
    ] == pytest.approx(10.0)


def scene_state(
    t_ms: int, gesture: str, cylinder_z: float, tips: float, flags: tuple[str, ...] = ()
) -> RobotState:
    s = state(t_ms, 0.0, 0.0, gesture=gesture)
    s.object_pos_m = {"cylinder": [0.6, 0.0, cylinder_z], "cube": [0.6, 0.4, 0.76]}
    s.fingertip_force_n = {f: tips for f in ("index", "middle", "ring", "thumb")}
    s.flags = list(flags)
    return s


def test_each_cycle_has_its_own_outcome_judged_before_the_assistant_puts_things_back():
    from services.robot.report import cycle_outcomes

    z0 = 0.80
    # cycle 0: grasp, lift 9 cm for 2 s, set down on the pedestal; cycle 1: the assistant puts
    # back what cycle 0 left (as it does at a cycle's start), lifted, then the released cylinder
    # lies on the table (z − 3 cm) until the assistant puts it back
    one = ([scene_state(k, "open", z0, 0.0) for k in range(0, 500, 10)]
           + [scene_state(k, "power", z0 + 0.09, 5.0) for k in range(500, 2500, 10)]
           + [scene_state(k, "open", z0, 0.0) for k in range(2500, 3000, 10)])  # fmt: skip
    two = ([scene_state(3000, "open", z0, 0.0, ("objects_reset",))]
           + [scene_state(k, "power", z0 + 0.09, 5.0) for k in range(3010, 4000, 10)]
           + [scene_state(k, "open", z0 - 0.03, 0.0) for k in range(4000, 4500, 10)]
           + [scene_state(4500, "open", z0, 0.0, ("objects_reset",))]
           + [scene_state(k, "open", z0, 0.0) for k in range(4510, 5000, 10)])  # fmt: skip
    states = one + two
    log_ns = np.array([s.header.stamp_ns for s in states])
    phases = [
        (0, "calibration_0"),
        (1000 * MS, "reach"),
        (3000 * MS + 30 * MS, "calibration_0"),
        (3500 * MS, "reach"),
    ]
    cycles = cycle_outcomes(states, log_ns, phases)
    assert [c["complete"] for c in cycles] == [True, False]
    assert (
        cycles[0]["grasped"]
        and cycles[0]["released_on_pedestal"]
        and cycles[0]["held_s"] == pytest.approx(2.0)
    )
    assert cycles[0]["lifted_m"] == pytest.approx(0.09) and cycles[0]["objects_reset"] == 0
    assert cycles[1]["released_on_pedestal"] is False and cycles[1]["objects_reset"] == 2
    # a cube knocked off after a reset early in the cycle still counts as dropped
    states[-10].object_pos_m["cube"][2] = 0.70
    assert cycle_outcomes(states, log_ns, phases)[1]["cube_dropped"]


def test_each_cycle_reports_its_own_peak_ratio_and_hold_error():
    from services.robot.report import cycle_outcomes

    t, f, p = truth()  # one cycle's truth: lifting, then the constant hold
    cycle_ms = 3000
    truth_t = np.concatenate([t, t + cycle_ms * MS])
    truth_f, truth_p = np.concatenate([f, f]), p + p
    # cycle 0 tracks its command; cycle 1 overshoots 1.5× while closing and holds 1 N off
    one = [state(k, 15.0, 15.0) for k in range(0, 2900, 10)]
    two = [state(cycle_ms + k, 15.0 + (k >= 1000), 15.0) for k in range(0, 2900, 10)]
    two[5] = state(cycle_ms + 50, 22.5, 12.0)
    states = one + two
    for s in states:
        s.object_pos_m = {"cylinder": [0.6, 0.0, 0.8], "cube": [0.6, 0.4, 0.76]}
    log_ns = np.array([s.header.stamp_ns for s in states])
    phases = [(0, "lift_varying"), (1000 * MS, HOLD_PHASE), (cycle_ms * MS, "lift_varying")]
    phases.append(((cycle_ms + 1000) * MS, HOLD_PHASE))
    cycles = cycle_outcomes(states, log_ns, phases, (truth_t, truth_f, truth_p))
    assert [c["peak_ratio"] for c in cycles] == pytest.approx([1.0, 1.5])
    assert [c["hold_rmse_pct"] for c in cycles] == pytest.approx([0.0, 100 / 15], abs=1e-3)
    assert "peak_ratio" not in cycle_outcomes(states, log_ns, phases)[0], "no truth, no force figures"


def sent(t_ms: int, gesture: str) -> HandIntent:
    """A hand intent decided on the sEMG block whose newest sample is at t_ms (source clock)."""
    return HandIntent(header=Header(stamp_ns=t_ms * MS + 3 * MS, origin=[Origin("sensors/emg", t_ms, t_ms * MS)]),
                      gesture=gesture, force_n=0.0)  # fmt: skip


def rest_to_open(intents: list[HandIntent]) -> dict:
    """Truth at 10 ms: rest, then open from 1000 ms; blocks end at 4, 9, 14, ... ms."""
    t_ms = np.arange(0, 2000, 10)
    return gesture_delays(t_ms * MS, ["rest" if t < 1000 else "open" for t in t_ms], intents)


def test_a_switch_on_data_just_before_the_change_counts_from_the_first_block_after_it():
    # send-on-delta: "open" sent at 994 ms (the sEMG leads the truth), then only heartbeats 40 ms
    # apart: every decision from 1004 ms on is "open", so the delay is 4 ms, not the heartbeat's 34
    out = rest_to_open(
        [sent(t, "rest") for t in range(304, 994, 5)] + [sent(994, "open"), sent(1034, "open")]
    )
    assert out["delay_ms"]["p50"] == pytest.approx(4.0)
    assert out["missed"] == 0


def test_a_standing_intent_of_the_old_gesture_or_a_flicker_after_the_change_still_counts_late():
    late = [sent(t, "rest") for t in range(304, 1029, 5)] + [sent(1029, "open"), sent(1069, "open")]
    assert rest_to_open(late)["delay_ms"]["p50"] == pytest.approx(29.0)
    # "open" before the change, a "rest" at 1009 ms: the first 5 agreeing decisions start at 1014
    flicker = [sent(t, "rest") for t in range(304, 994, 5)] + [sent(994, "open"), sent(1009, "rest"), sent(1014, "open"), sent(1054, "open")]  # fmt: skip
    assert rest_to_open(flicker)["delay_ms"]["p50"] == pytest.approx(14.0)
