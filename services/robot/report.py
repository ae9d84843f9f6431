"""The main job's task report, from its recording: outcome, tracking, force, latency (docs/architecture.md, "Testing").

Joint tracking compares the robot's joints with the operator's true angles at the same source
time (the robot state carries the applied joint target's origin stamp), from the moment the arm
has first reached the operator (every joint within ENGAGED_DEG): until then the robot is on its
way from its home pose to where the operator stands once the tracker has calibrated, a move of
tens of degrees at the commanded speed limit, not a tracking error (`engage_s`, and the RMSE with
that move in, `joint_rmse_with_engage_deg`, are reported beside it); force compares the hand's
measured fingertip force with the operator's true grasp force while a power grasp is held, and
with the controller's own desired force: during the constant-force hold (the paper's force
accuracy, RMSE as % of the mean desired force) and at its peak over the whole grasp.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from common import keys, streams
from common.arm_model import VELOCITY_LIMIT_RAD_S
from common.latency import analyse
from common.mcap_io import McapReader, of_streams
from common.messages import ArmTruth, HandIntent, HandTruth, RobotState
from common.world.operator import HOLD_SLOPE_N_S
from common.world.scenario import LIFT_MIN_M
from services.robot.control import TOUCH_N

HOLD_PHASE = "hold_constant"  # the scenario's constant-force hold (the fatigue hold)
ENGAGED_DEG = 2.0  # the arm has reached the operator once every joint is this close


def task_report(recording: str | Path) -> dict:
    truth_t, truth_q, truth_p, hand_t, hand_f, hand_g, hand_p = [], [], [], [], [], [], []
    states: list[RobotState] = []
    state_log_ns: list[int] = []  # the recorder's receive times: one clock for states and truth
    phase_log: list[tuple[int, str]] = []
    intents: list[HandIntent] = []
    read = of_streams(streams.TRUTH_ARM.name, streams.TRUTH_HAND.name, streams.ROBOT_STATE.name,
                      streams.HAND_INTENT.name)  # fmt: skip
    for m in McapReader(recording).messages(only=read):
        _, stream = keys.stream_of(m.key)
        if stream == streams.TRUTH_ARM.name:
            arm: ArmTruth = m.decode()
            for msg in arm.samples():
                truth_t.append(msg.header.stamp_ns)
                truth_q.append(msg.joint_rad)
                truth_p.append(msg.phase)
        elif stream == streams.TRUTH_HAND.name:
            hand: HandTruth = m.decode()
            newest_ns = hand.header.stamp_ns
            for h in hand.samples():
                hand_t.append(h.header.stamp_ns)
                hand_f.append(h.force_n)
                hand_g.append(h.gesture)
                hand_p.append(h.phase)
                # when a sample on its own would have arrived: the batch's arrival less its age
                phase_log.append((m.log_time_ns - (newest_ns - h.header.stamp_ns), h.phase))
        elif stream == streams.ROBOT_STATE.name:
            states.append(m.decode())
            state_log_ns.append(m.log_time_ns)
        elif stream == streams.HAND_INTENT.name:
            intents.append(m.decode())
    report: dict = {}
    if states:
        last = states[-1]
        report["outcome_final_object_pos_m"] = last.object_pos_m
    tracked = [s for s in states if s.arm_command is not None and s.arm_mode == "tracking"]
    if tracked and truth_t:
        report["tracking"] = joint_tracking(tracked, np.array(truth_t), np.array(truth_q), truth_p)
    if states:
        speed = np.abs(np.array([s.joint_vel_rad_s for s in states])) / np.array(VELOCITY_LIMIT_RAD_S)
        report.setdefault("tracking", {})["max_joint_speed_ratio"] = float(speed.max())
    if (
        states and phase_log and "cylinder" in states[0].object_pos_m
    ):  # the main job's objects (not the BBT's)
        truth = (np.array(hand_t), np.array(hand_f), hand_p) if hand_t else None
        report["cycles"] = cycle_outcomes(states, np.array(state_log_ns), phase_log, truth)
    if hand_t and intents:
        report["gesture"] = gesture_delays(np.array(hand_t), hand_g, intents)
    if states and hand_t:
        ht, hf, hg = np.array(hand_t), np.array(hand_f), np.array(hand_g)
        pairs = []
        for s in states:
            if s.gesture != "power" or not s.header.origin:
                continue
            i = min(int(np.searchsorted(ht, min(o.stamp_ns for o in s.header.origin))), len(ht) - 1)
            if hg[i] == "power":
                pairs.append((s.grasp_force_n, hf[i], s.desired_force_n))
        if pairs:
            p = np.array(pairs)
            report["force"] = {
                "rmse_n": float(np.sqrt(np.mean((p[:, 0] - p[:, 1]) ** 2))),
                "desired_vs_truth_rmse_n": float(np.sqrt(np.mean((p[:, 2] - p[:, 1]) ** 2))),
                "max_grasp_n": float(max(s.grasp_force_n for s in states)),
                "max_desired_n": float(max(s.desired_force_n for s in states)),
                **force_vs_desired(states, ht, hf, hand_p),
                "note": "measured fingertip force (contacts) and the controller's desired force vs the operator's true force; "
                "hold_rmse_pct: measured vs desired during the constant-force hold, % of the mean desired; "
                "peak_ratio: peak measured / peak desired over the power grasp",
            }
    lat = analyse(recording)
    lat.pop("_samples", None)
    act = lat.get("actuation_ms", {})
    report["latency"] = {
        "end_to_end_ms": act.get("sEMG → finger actuation", {}),
        "sEMG_to_prosthesis_ms": act.get("sEMG → prosthesis actuation", {}),
        "motion_to_joint_ms": act.get("IMU → arm joint actuation", {}),
        "per_hop_ms": {
            k: v["hops"]
            for k, v in lat["streams"].items()
            if k
            in {
                s.name
                for s in (
                    streams.ROBOT_STATE,
                    streams.PROSTHESIS_STATE,
                    streams.HAND_INTENT,
                    streams.JOINT_TARGET,
                )
            }
        },
        "clock": lat["clock"],
        "clock_offsets_us": lat["clock_offsets_us"],
        "clock_offset_bounds_us": lat["clock_offset_bounds_us"],
        "note": "transport and processing only; the features' own filter delays (50 ms MAV, 250 ms envelope, One-Euro) come on top",
    }
    return report


def joint_tracking(tracked: list[RobotState], truth_t: np.ndarray, truth_q: np.ndarray,
                   truth_phase: list[str]) -> dict:  # fmt: skip
    """Joint RMSE of the tracked robot states against the operator's true angles at each
    state's command source time: from engagement on (the headline), with the move to the
    operator in, and per phase of the scenario (from engagement on)."""
    src = np.array([min(o.stamp_ns for o in s.arm_command.origin) for s in tracked])
    idx = np.clip(np.searchsorted(truth_t, src), 0, len(truth_t) - 1)
    err = np.rad2deg(np.array([s.joint_rad for s in tracked]) - truth_q[idx])
    near = np.flatnonzero(np.abs(err).max(axis=1) < ENGAGED_DEG)
    first = int(near[0]) if len(near) else len(err)

    def rmse(e: np.ndarray) -> dict:
        r = np.sqrt((e**2).mean(axis=0))
        return {"mean": float(r.mean()), "per_joint": r.round(3).tolist()}

    out: dict = {
        "engage_s": float((src[min(first, len(src) - 1)] - src[0]) / 1e9),
        "joint_rmse_with_engage_deg": rmse(err),
        "engaged_deg": ENGAGED_DEG,
    }
    if first == len(err):
        out["joint_rmse_deg"] = {"mean": None, "per_joint": [], "note": "the arm never reached the operator"}
        return out
    out["joint_rmse_deg"] = rmse(err[first:])
    phases = np.array(truth_phase)[idx[first:]] if len(truth_phase) == len(truth_t) else None
    if phases is not None:
        out["joint_rmse_deg_per_phase"] = {
            str(p): round(rmse(err[first:][phases == p])["mean"], 3) for p in dict.fromkeys(phases.tolist())
        }
    return out


def cycle_starts(phase_log: list[tuple[int, str]]) -> list[int]:
    """Where each cycle of a repeating scenario starts: the operator's phase returns to the first."""
    first = phase_log[0][1]
    return [
        t for k, (t, p) in enumerate(phase_log) if p == first and (k == 0 or phase_log[k - 1][1] != first)
    ]


def cycle_outcomes(
    states: list[RobotState],
    state_ns: np.ndarray,
    phase_log: list[tuple[int, str]],
    truth: tuple[np.ndarray, np.ndarray, list[str]] | None = None,
) -> list[dict]:
    """The task's outcome per cycle of a repeating scenario (`cycle_starts`), from the recorded
    robot states (the recorder's receive times, one clock for both): the cylinder grasped (a power grasp with two fingers
    pressing), lifted, held (lifted and pressed, seconds), dropped while in the power grasp,
    back on its pedestal once released (every state from the grasp's end to the cycle's end); the cube pinched (index and thumb pressing,
    seconds) and left on its pedestal; and how many objects the assistant put back. An object
    that falls shows in the states before the assistant's next round, so every state counts.
    With the operator's hand truth (source times, forces, phases), each cycle's force figures
    too (`force_vs_desired` over its states): a long run's peak hides which cycle overshot."""
    starts = cycle_starts(phase_log)
    home = {name: pos[2] for name, pos in states[0].object_pos_m.items()}
    dt = np.diff(state_ns, append=state_ns[-1]) / 1e9
    out = []
    for c, t0 in enumerate(starts):
        t1 = starts[c + 1] if c + 1 < len(starts) else int(state_ns[-1]) + 1
        idx = np.flatnonzero((state_ns >= t0) & (state_ns < t1))
        if not len(idx):
            continue
        row = {"cycle": c, "start_s": (t0 - starts[0]) / 1e9, "complete": c + 1 < len(starts), "grasped": False, "lifted_m": 0.0, "held_s": 0.0,
               "dropped": False, "released_on_pedestal": None, "pinch_held_s": 0.0, "cube_dropped": False,
               "objects_reset": 0}  # fmt: skip
        last_power = None
        for i in idx:
            s = states[i]
            lift = s.object_pos_m["cylinder"][2] - home["cylinder"]
            pressing = sum(f > TOUCH_N for f in s.fingertip_force_n.values())
            row["objects_reset"] += "objects_reset" in s.flags
            if s.gesture == "power":
                last_power = i
                row["grasped"] |= pressing >= 2
                row["lifted_m"] = max(row["lifted_m"], lift)
                row["held_s"] += dt[i] if lift > LIFT_MIN_M and pressing >= 2 else 0.0
                row["dropped"] |= row["lifted_m"] > LIFT_MIN_M and lift < -0.01
            tips = s.fingertip_force_n
            if s.gesture == "pinch" and min(tips.get("index", 0.0), tips.get("thumb", 0.0)) > TOUCH_N:
                row["pinch_held_s"] += dt[i]
            # fallen shows in the states before the assistant's next round (once a second) puts
            # it back, so every state counts; one put back stands on its mark again
            row["cube_dropped"] |= s.object_pos_m["cube"][2] < home["cube"] - 0.01
        if last_power is not None and row["lifted_m"] > LIFT_MIN_M:
            after = [i for i in idx if i > last_power]
            row["released_on_pedestal"] = bool(after) and all(
                abs(states[i].object_pos_m["cylinder"][2] - home["cylinder"]) < 0.01 for i in after
            )
        row["lifted_m"] = round(row["lifted_m"], 4)
        row["held_s"], row["pinch_held_s"] = round(row["held_s"], 2), round(row["pinch_held_s"], 2)
        if truth is not None:
            force = force_vs_desired([states[i] for i in idx], *truth)
            for k in ("peak_ratio", "hold_rmse_pct"):
                row[k] = None if force[k] is None else round(force[k], 3)
        out.append(row)
    return out


def force_vs_desired(states: list[RobotState], truth_t: np.ndarray, truth_f: np.ndarray,
                     truth_phase: list[str]) -> dict:  # fmt: skip
    """The force loop against its own command: during the hold (the robot states whose source
    time falls where the operator holds a constant force: phase HOLD_PHASE, |dF/dt| under the
    operator's HOLD_SLOPE_N_S), RMSE of measured minus desired as % of the mean desired; over
    every power-grasp state, peak measured / peak desired."""
    power = [s for s in states if s.gesture == "power"]
    if not power:
        return {"hold_rmse_pct": None, "peak_ratio": None}
    peak_desired = max(s.desired_force_n for s in power)
    out = {
        "hold_rmse_pct": None,
        "hold_n": 0,
        "peak_ratio": max(s.grasp_force_n for s in power) / peak_desired if peak_desired > 0 else None,
    }
    if len(truth_t) < 2:
        return out
    slope = np.abs(np.gradient(truth_f, truth_t / 1e9))
    steady = (np.array(truth_phase) == HOLD_PHASE) & (slope < HOLD_SLOPE_N_S)
    pairs = []
    for s in power:
        if not s.header.origin:
            continue
        i = min(int(np.searchsorted(truth_t, min(o.stamp_ns for o in s.header.origin))), len(truth_t) - 1)
        if steady[i]:
            pairs.append((s.grasp_force_n, s.desired_force_n))
    if pairs:
        measured, desired = np.array(pairs).T
        rmse = float(np.sqrt(np.mean((measured - desired) ** 2)))
        out.update(hold_rmse_pct=100.0 * rmse / float(desired.mean()), hold_n=len(pairs),
                   hold_rmse_n=rmse, hold_mean_desired_n=float(desired.mean()))  # fmt: skip
    return out


def gesture_delays(truth_t: np.ndarray, truth_g: list[str], intents: list[HandIntent]) -> dict:
    """For each change of the true gesture: time (source clock) until the decoder's intent, for
    data measured after the change, first shows the new gesture and keeps it for 5 decisions.

    The hand tracker sends an intent only when it changes (send-on-delta), so "keeps it for 5
    decisions" is read in time: no intent with another gesture within 4 decision periods after
    it (the period: the shortest spacing of intents, one sEMG block). An intent stands for every
    decision after it until the next one: where the one in force at the change already shows the
    new gesture (the sEMG leads the truth by the operator's electromechanical delay, so a decoder
    can switch on data from just before it), the first decision after the change is the first
    sEMG block at or after it, on the intents' block grid, not the next intent sent (a heartbeat
    up to 40 ms later). On a stream with every decision in it, that is the same as 5 agreeing
    intents in a row."""
    src = np.array([min((o.stamp_ns for o in i.header.origin), default=i.header.stamp_ns) for i in intents])
    decided = np.array([i.gesture for i in intents])
    order = np.argsort(src, kind="stable")
    src, decided = src[order], decided[order]
    spacing = np.diff(src)
    period = float(np.min(spacing[spacing > 0])) if np.any(spacing > 0) else 0.0
    delays, per_change = [], []
    changes = [k for k in range(1, len(truth_g)) if truth_g[k] != truth_g[k - 1]]
    for k in changes:
        per_change.append(None)
        start = truth_t[k]
        end = truth_t[changes[changes.index(k) + 1]] if k != changes[-1] else src[-1]
        idx = np.flatnonzero((src >= start) & (src < end))
        candidates = [(int(src[j]), decided[j]) for j in idx]
        standing = np.flatnonzero(src < start)
        if len(standing) and period > 0:
            s0, step = int(src[standing[-1]]), round(period)  # integer ns: stamps are ~1e18
            first_block = s0 - (s0 - int(start)) // step * step
            if first_block < end and (not len(idx) or first_block < src[idx[0]]):
                candidates.insert(0, (first_block, decided[standing[-1]]))
        for t, gesture in candidates:
            span = (src >= t) & (src <= t + 4 * period + period / 2)
            if gesture == truth_g[k] and np.all(decided[span] == truth_g[k]):
                delays.append((t - start) / 1e6)
                per_change[-1] = f"{truth_g[k - 1]}->{truth_g[k]} {delays[-1]:.1f}"
                break
    missed = len(changes) - len(delays)
    stats = {"p50": float(np.median(delays)), "max": float(max(delays))} if delays else {}
    return {"changes": len(changes), "missed": missed, "delay_ms": stats, "per_change": per_change,
            "note": "source-time delay from a true gesture change to 5 agreeing decisions on data after it"}  # fmt: skip
