"""The closed-loop operator: it acts on what it sees, when it can have seen it."""

from __future__ import annotations

import numpy as np

from common.world.closed_loop import ClosedLoopConfig, ClosedLoopScript, Goal
from common.world.operator import SyntheticConfig, SyntheticOperator
from common.world.scenario import Script, load_scenario

DT = 0.01  # the robot's state arrives at 100 Hz


def operator(seed: int = 0, **cfg) -> ClosedLoopScript:
    """An operator following an online test's targets (as `myolink eval` runs it)."""
    cfg.setdefault("follow", "targets")
    return ClosedLoopScript(
        ClosedLoopConfig(**cfg), load_scenario("reach_grasp_lift"), np.random.default_rng(seed)
    )


def elbow_goal(
    op: ClosedLoopScript, trial: int, offset_rad: float, t_s: float, tol_rad: float = 0.04
) -> Goal:
    q = np.asarray(op.cfg.home_posture_rad, dtype=float)
    q[3] += offset_rad
    tol = np.zeros(7)
    tol[3] = tol_rad
    return Goal(trial, q, tol > 0, tol, "rest", 0.0, t_s)


def reach(
    op: ClosedLoopScript, delay_s: float, offsets: list[float], tol_rad: float = 0.04
) -> list[float | None]:
    """Each offset a trial: the robot follows the operator's arm `delay_s` late (through a 50 ms
    lag); a trial is done when the robot's elbow has stayed within the tolerance for 0.3 s."""
    t = op.calibrated_s + op.cfg.home_move_s + 0.5
    history: list[np.ndarray] = []
    robot = op.q_at(t)
    times: list[float | None] = []
    for k, offset in enumerate(offsets):
        goal = elbow_goal(op, k, offset, t, tol_rad)
        op.show(t, goal)
        cue, inside_since, done = t, None, None
        while t - cue < 6.0 and done is None:
            if round(t / DT) % 5 == 0:  # the source decides once per 50 ms chunk
                op.update(t)
            history.append(op.q_at(t))
            command = history[max(0, len(history) - 1 - round(delay_s / DT))]
            moved = robot + (command - robot) * (DT / 0.05)
            op.see(t, moved.tolist(), ((moved - robot) / DT).tolist(), 0.0)
            robot = moved
            inside = abs(robot[3] - goal.joint_rad[3]) <= tol_rad
            inside_since = (inside_since if inside_since is not None else t) if inside else None
            if inside_since is not None and t - inside_since >= 0.3:
                done = inside_since - cue
            t += DT
        times.append(done)
    return times


def test_it_reaches_targets_it_can_only_see_through_the_robot_and_a_delay_slows_it():
    offsets = [0.4, -0.4, 0.25, -0.5, 0.3, -0.3, 0.45, -0.2]
    fast = reach(operator(1), 0.0, offsets)
    slow = reach(operator(1), 0.3, offsets)
    assert all(t is not None for t in fast), fast
    assert np.mean([t for t in slow if t is not None]) > np.mean(fast) + 0.15


def test_its_first_move_starts_after_reaction_and_motor_delay_not_before():
    op = operator(0)
    t0 = op.calibrated_s + op.cfg.home_move_s + 0.5
    home = op.q_at(t0)
    for k in range(60):  # it watches a robot sitting at home
        op.see(t0 - 0.6 + k * DT, home.tolist(), [0.0] * 7, 0.0)
    op.show(t0, elbow_goal(op, 0, 0.5, t0))
    for t in np.arange(t0, t0 + 1.0, 0.05):
        op.update(float(t))
    onset = t0 + op.cfg.reaction_time_s + op.cfg.motor_delay_s
    assert np.allclose(op.q_at(onset - 0.06), home)  # still, up to one 50 ms decision step
    assert op.q_at(onset + 0.3)[3] > home[3] + 0.05


def test_what_it_already_planned_never_changes_so_the_synthesised_semg_stays_true():
    op = operator(2)
    t0 = op.calibrated_s + op.cfg.home_move_s + 0.5
    op.show(t0, elbow_goal(op, 0, 0.4, t0))
    for k in range(120):
        t = t0 + k * 0.05
        horizon = np.linspace(t - 0.05, t + op.cfg.motor_delay_s - 0.001, 20)
        before = op.evaluate(horizon).q
        op.see(t, op.q_at(t - 0.2).tolist(), [0.0] * 7, 0.0)  # a robot 200 ms behind
        op.update(t)
        assert np.allclose(op.evaluate(horizon).q, before)


def test_grip_effort_rises_while_it_sees_less_force_than_asked():
    op = operator(3)
    t0 = op.calibrated_s + op.cfg.home_move_s + 0.5
    op.show(t0, Goal(0, np.zeros(7), np.zeros(7, bool), np.zeros(7), "power", 10.0, t0))
    for k in range(80):
        t = t0 + k * 0.05
        op.see(t, op.q_at(t).tolist(), [0.0] * 7, 6.0)  # the object slips: only 6 N reach it
        op.update(t)
    assert op.force_at(np.array([t0 + 4.5]))[0] > 11.0


def test_the_operator_turns_closed_loop_without_changing_the_scripted_one():
    scripted = SyntheticOperator(SyntheticConfig(seed=4))
    closed = SyntheticOperator(SyntheticConfig(seed=4, operator="closed_loop"))
    a, _ = scripted.advance(1000)
    b, frames = closed.advance(1000)
    assert np.array_equal(a, b)  # the calibration phases come first, sample for sample
    assert frames[-1].phase == "calibration_0"
    assert SyntheticOperator(SyntheticConfig(seed=4)).advance(1000)[0].tobytes() == a.tobytes()


def test_following_the_main_job_it_corrects_a_robot_that_misses_the_scenarios_postures():
    scenario = load_scenario("reach_grasp_lift")
    op = ClosedLoopScript(ClosedLoopConfig(follow="scenario"), scenario, np.random.default_rng(0))
    script = Script(scenario)
    bias = np.deg2rad([3.0, -3.0, 2.0, 4.0, 0.0, 2.0, -2.0])  # a tracker that is off by this
    t, robot, misses = 0.0, op.q_at(0.0), []
    while t < 33.0:  # calibration, reach, grasp, lift, into the hold
        if round(t / DT) % 5 == 0:
            op.update(t)
        robot = robot + (op.q_at(t) + bias - robot) * (DT / 0.05)
        op.see(t, robot.tolist(), [0.0] * 7, 0.0)
        if t > 26.0:  # holding still, long after the lift's move
            misses.append(np.abs(robot - script.evaluate(np.array([t])).q[0]).max())
        t += DT
    assert np.median(misses) < 0.5 * np.abs(bias).max()  # a scripted operator's robot misses by the bias
    assert op.evaluate(np.array([24.0])).force_n[0] > 10.0  # and it grasps when the scenario does


def test_following_the_scenario_it_names_what_it_does_by_the_scenarios_phases():
    scenario = load_scenario("reach_grasp_lift")
    op = ClosedLoopScript(ClosedLoopConfig(follow="scenario"), scenario, np.random.default_rng(0))
    script = Script(scenario)
    for k in range(int(40 / 0.05)):
        op.update(k * 0.05)
    t = np.array([5.0, 13.0, 20.0, 27.0, 37.0])
    names = [op.scenario.phases[i].name for i in op.evaluate(t).phase_index]
    # the scenario's phase at each time, as late as the operator's reaction and motor delay
    lag = op.cfg.reaction_time_s + op.cfg.motor_delay_s + 0.05
    assert names == [scenario.phases[script.phase_at(x - lag)].name for x in t]


def grip_loop(
    op: ClosedLoopScript, loop_gain: float, lag_s: float = 0.35, force_n: float = 12.0, seconds: float = 20.0
) -> tuple[np.ndarray, np.ndarray]:
    """A grasp target; the robot's measured force is `loop_gain` × the operator's effort `lag_s`
    late (the decoder, the hand's force loop) through a 0.15 s first-order lag, seen at 100 Hz.
    Returns the operator's effort and the measured force over the run."""
    t0 = op.calibrated_s + op.cfg.home_move_s + 0.5
    op.show(t0, Goal(0, np.zeros(7), np.zeros(7, bool), np.zeros(7), "power", force_n, t0))
    q, still = op.q_at(t0).tolist(), [0.0] * 7
    t = t0 + DT * np.arange(int(seconds / DT))
    measured, forces = 0.0, []
    for k in range(0, len(t), 5):  # it decides every 50 ms; what it decides acts 100 ms on
        op.update(t[k])
        drives = loop_gain * op.force_at(t[k : k + 5] - lag_s)
        for tk, drive in zip(t[k : k + 5], drives, strict=True):
            measured += (drive - measured) * DT / 0.15
            op.see(tk, q, still, measured)
            forces.append(measured)
    return op.force_at(t), np.array(forces)


def test_grip_regulation_settles_and_stays_bounded_whatever_the_loop_gain():
    for gain in (0.6, 1.0, 3.0):  # a decoder or hand that reads low, right, far too high
        efforts, forces = grip_loop(operator(5), gain, seconds=15.0)
        assert efforts.max() <= 12.0 * 1.25 + 1e-6 and efforts[500:].min() >= 12.0 * 0.75 - 1e-6
        late = forces[-500:]  # the last 5 s: settled, not oscillating
        assert late.max() - late.min() < 0.1 * 12.0
        if 0.8 <= gain <= 1.25:  # within the bound's reach: on target, within the deadband
            assert abs(late.mean() - 12.0) <= 0.08 * 12.0 + 0.3


def test_grip_regulation_waits_for_its_last_correction_to_show():
    op = operator(6)
    efforts, _ = grip_loop(op, 0.7, seconds=8.0)
    changes = np.flatnonzero(np.abs(np.diff(efforts)) > 1e-9)
    starts = changes[np.r_[True, np.diff(changes) > 1]] * DT  # each change's ramp begins
    gaps = np.diff(starts)
    cfg = op.cfg
    assert len(gaps) >= 2  # it did correct
    # a correction is judged only after the last one's ramp, the loop's lag and the eyes' delay
    assert gaps.min() >= 0.5 + cfg.grip_settle_s + cfg.perception_delay_s + cfg.grip_view_s - 0.02


def test_the_main_jobs_slow_cued_reach_lands_closer_than_a_move_at_its_natural_pace():
    scenario = load_scenario("reach_grasp_lift")
    script = Script(scenario)
    k = next(i for i, p in enumerate(scenario.phases) if p.name == "reach")
    end_s = float(script.starts[k + 1]) + 0.5  # the reach is over (its cue comes ~0.3 s late)
    misses = []
    for seed in range(8):
        op = ClosedLoopScript(ClosedLoopConfig(follow="scenario"), scenario, np.random.default_rng(seed))
        for step in range(int(end_s / 0.05)):  # it sees nothing: no corrections, only the planned moves
            op.update(step * 0.05)
        misses.append(op.q_at(end_s) - np.asarray(scenario.phases[k].posture_rad))
    spread = np.std(misses, axis=0)
    cfg = ClosedLoopConfig()
    natural = cfg.motor_noise * np.abs(
        np.subtract(scenario.phases[k].posture_rad, scenario.phases[k - 1].posture_rad)
    )
    # 1.5 s for a move whose natural pace is 0.3 s: about a fifth of the spread, plus the floor
    assert np.all(spread < 0.5 * natural + 2 * cfg.motor_noise_floor_rad)


def test_it_judges_a_move_only_from_a_look_taken_after_the_move_ended():
    """A robot that follows 50 ms late through a 0.12 s lag, its state arriving 200 ms old: judged
    from a look taken before its move ended, the operator sees the robot short of the pre-reach
    posture and its correction falls short (3.4° left over at worst in these seeds; 1.9° judged
    from a look taken after the move ended)."""
    scenario = load_scenario("reach_grasp_lift")
    k = next(i for i, p in enumerate(scenario.phases) if p.name == "reach")
    reach_s = float(Script(scenario).starts[k])
    step_s, late = 0.02, 10  # the state arrives 10 steps old
    misses = []
    for seed in range(4):
        op = ClosedLoopScript(ClosedLoopConfig(), scenario, np.random.default_rng(seed))
        robot, sent, t = op.q_at(0.0), [], 0.0
        while t < reach_s + 0.3:  # until the reach's own move starts
            if round(t / step_s) % 3 == 0:
                op.update(t)
            robot = robot + (op.q_at(t - 0.05) - robot) * (step_s / 0.12)
            sent.append(robot.tolist())
            op.see(t, sent[max(0, len(sent) - 1 - late)], [0.0] * 7, 0.0)
            t += step_s
        misses.append(np.abs(op.q_at(reach_s + 0.3) - np.asarray(scenario.phases[k - 1].posture_rad)).max())
    assert np.degrees(max(misses)) < 2.5
