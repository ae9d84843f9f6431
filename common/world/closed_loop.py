"""The closed-loop synthetic operator: a person who watches the robot and corrects (pure, no bus).

The scripted operator (`operator.py`) plays its scenario whatever the robot does, so a delay can
only show through the robot's physics. This one first plays its scenario's calibration phases
(the arm tracker needs them), then goes to a home posture and follows the targets it is shown
(`protocol/target`), looking at the robot (`robot/state`) as a person looks at it:

- **Perception**: it sees the robot's joints, speeds and grasp force `perception_delay_s` late
  (online visual corrections of a reach start ~100–150 ms after a perturbation: Saunders & Knill
  2003; Miall et al. 1993 put the visual feedback loop's delay at 130–150 ms), with Gaussian noise.
- **Reaction**: a new target is acted on `reaction_time_s` after it appears (simple visual
  reaction time ~200–250 ms: Welford 1980), movement starts `motor_delay_s` after a decision.
- **Reaching**: minimum-jerk sub-movements (Flash & Hogan 1985) toward where it *sees* the robot
  must go: goal = own goal + (target − seen robot posture). Each ends with signal-dependent
  endpoint noise, σ = `motor_noise` × amplitude (+ a floor) (Harris & Wolpert 1998; a move made
  slower than its natural pace, as the main job's cued reaches are, lands closer in proportion:
  Schmidt et al. 1979), so a small
  target needs corrective sub-movements (Meyer et al. 1988's optimised sub-movement model, from
  which Fitts' law follows rather than being built in). A correction is planned once the view has
  settled (seen speed below `settle_speed_rad_s`) or after `max_wait_s`, and only from a look
  taken at least `min_interval_s` after the previous sub-movement ended (not before the
  perception delay has passed as well).
- **Grip**: on a grasp target the effort starts at the target force and is corrected from the
  seen grasp force the way a reach is: in discrete steps that wait for their effect. A step is
  judged on the mean force seen over `grip_view_s` (a chattering contact reads noisy), only once
  the previous change of effort has had time to show through the whole loop (its ramp, the
  robot's and the decoder's lag, `grip_settle_s`, and the perception delay), and moves the effort
  by `grip_correct_fraction` of the seen error when that error exceeds `grip_deadband`. The
  effort stays within ±`grip_max_offset` of the target (anti-windup), and the regulation
  starts only once the grasp is seen (force ≥ `grip_contact_fraction` × target). So each step
  sees the last one's full effect: the error shrinks by (1 − fraction × loop gain) per step,
  which converges for any loop gain below 2 / fraction, and a loop that disagrees (a slipping
  object, a decoder that reads low) costs at most the bound. An integral controller on the
  delayed view wound up during the force ramp and, in one live run, drove the grip to 40 N.

In the Box and Block mode (`follow = "bbt"`) its goals are its own: `block_carrier.py` turns the
blocks it sees into the waypoints of one carry after another, each reached as above (with its
own goal kept within `bbt.max_offset_rad` of the waypoint: anti-windup against a robot held up
by the box).

What it does is planned ahead of the samples it synthesises (decisions act `motor_delay_s`
later, more than the sEMG model's electromechanical lead plus one synthesis chunk), so it
offers the scripted `Script`'s interface: `evaluate(t)` for any time up to that horizon.
Seeded: its noise comes from its own generator.
"""

from __future__ import annotations

import bisect
import collections
import dataclasses
from dataclasses import dataclass, field
from typing import Literal

import msgspec
import numpy as np

from common.arm_model import N_JOINTS
from common.world.block_carrier import BbtOperatorConfig, BlockCarrier
from common.world.blocks import box_for_scale
from common.world.scenario import Phase, Scenario, Script, ScriptState, min_jerk

# the main job's reach posture (its scenario's "reach" phase): the online tests' centre
HOME_POSTURE_RAD = (0.514, 0.315, -0.113, 1.158, -0.25, 0.002, -0.225)
GESTURE_PHASES = ("rest", "open", "power", "pinch")  # one pseudo phase per gesture after calibration


class ClosedLoopConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    perception_delay_s: float = (
        0.12  # visual feedback delay (Miall 1993: 130–150 ms; Saunders & Knill 2003: ~110)
    )
    perception_noise_rad: float = 0.005  # ~0.3° reading a joint off the screen
    reaction_time_s: float = 0.22  # a new target → the decision to move (Welford 1980: 200–250 ms)
    motor_delay_s: float = 0.1  # decision → movement onset; > the sEMG lead + one synthesis chunk
    mean_speed_rad_s: float = 1.5  # a sub-movement of amplitude A lasts max(min_move_s, A / this)
    min_move_s: float = 0.3
    motor_noise: float = 0.08  # endpoint σ per unit amplitude (Harris & Wolpert 1998: σ ∝ amplitude)
    motor_noise_floor_rad: float = 0.004
    settle_speed_rad_s: float = 0.15  # the view has settled below this joint speed
    min_interval_s: float = 0.15  # end of a sub-movement → earliest next decision
    max_wait_s: float = 0.8  # correct anyway after waiting this long for the view to settle
    correct_fraction: float = 0.5  # correct when a seen error exceeds this fraction of the tolerance
    # grip regulation (see the module doc): discrete, waited-for, bounded corrections
    grip_correct_fraction: float = 0.5  # of the seen force error, per correction
    grip_deadband: float = 0.08  # no correction within this fraction of the target force
    grip_max_offset: float = 0.25  # effort within target × (1 ± this)
    grip_settle_s: float = 0.4  # after a change's ramp: the robot's and the decoder's lag
    grip_view_s: float = 0.25  # the seen force is averaged over this window
    grip_contact_fraction: float = 0.3  # regulate once this fraction of the target is seen
    gesture_force_n: float = 8.0  # force of a grasp gesture whose target names none
    home_posture_rad: list[float] = msgspec.field(
        default_factory=lambda: list(HOME_POSTURE_RAD)
    )  # the main job's reach
    home_move_s: float = 1.5
    # "scenario": the main job: each phase of the scenario is a target it is cued at the phase's
    # start (posture, gesture, force), reached with the phase's move_s and corrected from what it
    # sees; "targets": after calibration, go home and follow an online test's targets
    # (protocol/target; `myolink eval` sets it)
    # "bbt": after calibration, go home and, once the Box and Block Test's cue shows, carry
    # blocks over the partition (common/world/block_carrier.py; `myolink eval bbt` sets it)
    follow: Literal["targets", "scenario", "bbt"] = "scenario"
    bbt: BbtOperatorConfig = msgspec.field(default_factory=BbtOperatorConfig)
    # "scenario": how close it wants the robot to each posture; it corrects a seen error over half
    # of it. 0.05 rad left up to 1.4° per joint (~1.5 cm at the hand from the shoulder), about the
    # open hand's clearance around the cylinder
    scenario_tolerance_rad: float = 0.03


@dataclass
class Seen:
    """One look at the robot, on the operator's time base."""

    t_s: float
    joint_rad: np.ndarray
    joint_vel_rad_s: np.ndarray
    grasp_force_n: float
    objects: dict[str, np.ndarray] = field(default_factory=dict)  # the blocks (Box and Block mode)


@dataclass
class Goal:
    """What the operator is trying to do, as it last read it from the target stream."""

    trial: int
    joint_rad: np.ndarray
    mask: np.ndarray  # joints that are part of the target
    tolerance_rad: np.ndarray
    gesture: str
    force_n: float
    shown_s: float
    move_s: float | None = None  # the first sub-movement's duration (None: its natural pace)
    # the operator's own goal stays within this of the target (None: unbounded): a robot held
    # up by the box would otherwise wind the corrections up (seen live: the arm flung 60 cm off)
    max_offset_rad: float | None = None


@dataclass
class _Segment:
    start_s: float
    duration_s: float
    q0: np.ndarray
    q1: np.ndarray


@dataclass
class Plan:
    """The intent as a function of time: joint sub-movements, gesture and force changes."""

    segments: list[_Segment] = field(default_factory=list)
    segment_starts: list[float] = field(default_factory=list)  # each segment's start_s, for bisect
    gesture_times: list[float] = field(default_factory=list)
    phases: list[int] = field(default_factory=list)  # index into the script's phases: what it does from then
    force_times: list[float] = field(default_factory=list)
    forces: list[tuple[float, float]] = field(default_factory=list)  # (from, to) over FORCE_RAMP_S

    def add_segment(self, segment: _Segment) -> None:
        self.segments.append(segment)
        self.segment_starts.append(segment.start_s)


def last_at_or_before(times: list[float], t: np.ndarray) -> np.ndarray:
    """Per time in `t`, the index of the last of `times` (sorted) at or before it, −1 before the
    first: bisect on the list as it stands, since the plan's lists grow all session long and
    turning one into an array on every call would cost more the longer the session runs."""
    return np.fromiter((bisect.bisect_right(times, x) - 1 for x in t.tolist()), dtype=np.intp, count=len(t))


FORCE_RAMP_S = 0.5


def calibration_phases(scenario: Scenario) -> list[Phase]:
    """The scenario's leading calibration postures and movements (what the arm tracker needs)."""
    out = []
    for ph in scenario.phases:
        if ph.calibration is None and ph.window is None:
            break
        out.append(ph)
    return out


class ClosedLoopScript:
    """A `Script` whose future is decided by what the operator sees (see the module doc)."""

    def __init__(self, cfg: ClosedLoopConfig, scenario: Scenario, rng: np.random.Generator) -> None:
        self.cfg = cfg
        cal = calibration_phases(scenario)
        pseudo = [Phase(name=f"closed_loop_{g}", duration_s=1e9, gesture=g) for g in GESTURE_PHASES]
        # following the scenario, its own phases name what it does (the reports look for them by
        # name); following a test's targets, one pseudo phase per gesture does
        own = scenario.phases if cfg.follow == "scenario" else cal
        self.scenario = Scenario(name=f"{scenario.name}+closed_loop", phases=[*own, *pseudo])
        self._pseudo0 = len(own)
        self.calibration = Script(Scenario(name="calibration", phases=cal), loop=False) if cal else None
        self.calibrated_s = self.calibration.total_s if self.calibration else 0.0
        self.total_s = 1e12
        self.loop = False
        self._rng = rng
        self._seen: collections.deque[Seen] = collections.deque(maxlen=400)
        self.goal: Goal | None = None
        self._acted_trial: int | None = None
        self._effort_n = 0.0
        self._effort_changed_s = -np.inf  # when the last change of effort was planned to start
        self._phase_move_s = 0.0
        self.submovements = 0
        start = (
            self.calibration.evaluate(np.array([self.calibrated_s - 1e-6])).q[0]
            if self.calibration
            else np.zeros(N_JOINTS)
        )
        home = np.asarray(cfg.home_posture_rad, dtype=float)
        self.plan = Plan()
        self._cues = self._scenario_cues(scenario, len(cal)) if cfg.follow == "scenario" else None
        self.ready_s = self.calibrated_s + (0.0 if self._cues is not None else cfg.home_move_s)
        if self._cues is None:
            self.plan.add_segment(_Segment(self.calibrated_s, cfg.home_move_s, start, home))
            self._own_goal = home.copy()
        else:
            self.plan.add_segment(_Segment(self.calibrated_s, 1e-3, start, start))
            self._own_goal = start.copy()
        self._set_gesture(self.calibrated_s, "rest", 0.0)
        self.carrier = (BlockCarrier(cfg.bbt, box_for_scale(cfg.bbt.bbt_scale), np.random.default_rng(rng.integers(1 << 32)))
                        if cfg.follow == "bbt" else None)  # fmt: skip
        self._bbt_go_s: float | None = None  # when the test's cue was seen (None: not running)
        self._bbt_steps = 0

    def _scenario_cues(self, scenario: Scenario, first: int) -> list[tuple[float, float, Goal]]:
        """(start in the scenario's time, move_s, goal) per phase after the calibration: the main
        job as a sequence of targets the operator cues itself with."""
        script = Script(scenario, loop=True)
        tol = np.full(N_JOINTS, self.cfg.scenario_tolerance_rad)
        cues = []
        for k in range(first, len(scenario.phases)):
            ph = scenario.phases[k]
            posture, force = script.target_of(k)
            goal = Goal(k, posture, np.ones(N_JOINTS, bool), tol, ph.gesture, force, 0.0)
            cues.append((float(script.starts[k]), ph.move_s, goal))
        self._first_cue_phase = first
        self._period_s = script.total_s
        self._cycle_start_s = float(script.starts[first])
        self._cue_starts = [c[0] for c in cues]
        return cues

    def _phase_of(self, trial: int) -> int | None:
        """Following the scenario, the phase a self-cued trial is (None: a test's target)."""
        return None if self._cues is None else self._first_cue_phase + trial % len(self._cues)

    def _cue_self(self, now_s: float) -> None:
        """The scenario's phase running at now_s (it repeats from the first phase after calibration)."""
        cues = self._cues
        span = self._period_s - self._cycle_start_s
        local = (now_s - self.calibrated_s) % span + self._cycle_start_s
        cycle = int((now_s - self.calibrated_s) // span)
        k = bisect.bisect_right(self._cue_starts, local + 1e-9) - 1  # cues are in start order
        start_s, move_s, goal = cues[k]
        trial = cycle * len(cues) + k
        if self.goal is None or self.goal.trial != trial:
            self._phase_move_s = move_s
            shown = now_s - (local - start_s)  # the phase's start: its cue
            self.goal = dataclasses.replace(goal, trial=trial, shown_s=shown)

    # -- what it perceives --------------------------------------------------------------------
    def see(
        self, t_s: float, joint_rad: list[float], joint_vel_rad_s: list[float], grasp_force_n: float,
        objects: dict[str, list[float]] | None = None,
    ) -> None:  # fmt: skip
        """The robot as published, arriving at operator time t_s (perception delay still to come)."""
        q, qd = np.asarray(joint_rad, dtype=float), np.asarray(joint_vel_rad_s, dtype=float)
        if q.shape != (N_JOINTS,) or qd.shape != (N_JOINTS,) or not np.isfinite(q).all():
            return
        seen = {}
        if self.carrier is not None and objects:
            seen = {n: np.asarray(p, dtype=float) for n, p in objects.items() if len(p) == 3}
        self._seen.append(Seen(t_s, q, qd, float(grasp_force_n), seen))

    def show(self, t_s: float, goal: Goal) -> None:
        """A target appears (a new trial) or changes. In the Box and Block mode a test's target
        is its cue (carry from now on) and a rest (trial < 0) its end."""
        if self.carrier is not None:
            if goal.trial >= 0 and self._bbt_go_s is None:
                self._bbt_go_s = t_s
            elif goal.trial < 0:
                self._bbt_go_s = None
            return
        if self.goal is None or goal.trial != self.goal.trial:
            goal.shown_s = t_s
            self.goal = goal

    def _looks(self) -> tuple[Seen, ...]:
        """The looks so far, copied in one step: `see` runs on the bus's thread, and a deque
        iterated in Python while another thread appends raises (it ended acquisition twice in
        one live run)."""
        return tuple(self._seen)

    def _view(self, now_s: float) -> Seen | None:
        """The newest look older than the perception delay, with the reading's noise."""
        t_view = now_s - self.cfg.perception_delay_s
        best = None
        for s in reversed(self._looks()):
            if s.t_s <= t_view:
                best = s
                break
        if best is None:
            return None
        noise = self.cfg.perception_noise_rad * self._rng.standard_normal(N_JOINTS)
        return Seen(best.t_s, best.joint_rad + noise, best.joint_vel_rad_s, best.grasp_force_n, best.objects)

    def _carry(self, now_s: float) -> None:
        """The Box and Block mode: the carrier's next step, as this operator's own goal."""
        go = self._bbt_go_s
        if go is None or now_s < go + self.cfg.reaction_time_s:
            return
        view = self._view(now_s)
        if view is None or not view.objects:
            return
        nxt = self.carrier.next_goal(now_s, view.joint_rad, view.joint_vel_rad_s, view.objects,
                                     self.cfg.settle_speed_rad_s)  # fmt: skip
        if nxt is None:
            return
        step, first = nxt
        self._bbt_steps += 1
        force = self.cfg.bbt.force_n if step.posture.gesture == "pinch" else 0.0
        # a carry's first step waits for a reaction time; the others are a planned sequence
        shown = now_s if first else now_s - self.cfg.reaction_time_s
        self.goal = Goal(self._bbt_steps, step.joint_rad, np.ones(N_JOINTS, bool),
                         np.full(N_JOINTS, step.tolerance_rad), step.posture.gesture, force, shown,
                         step.move_s, self.cfg.bbt.max_offset_rad)  # fmt: skip

    # -- what it decides ----------------------------------------------------------------------
    def update(self, now_s: float) -> None:
        """Decide with what is seen at now_s; what is decided starts motor_delay_s later."""
        cfg = self.cfg
        if now_s < self.ready_s:
            return
        if self._cues is not None:
            self._cue_self(now_s)
        if self.carrier is not None:
            self._carry(now_s)
        goal = self.goal
        if goal is None:
            return
        act_s = now_s + cfg.motor_delay_s
        if goal.trial != self._acted_trial:
            if now_s < goal.shown_s + cfg.reaction_time_s:
                return
            self._acted_trial = goal.trial
            force = goal.force_n or (cfg.gesture_force_n if goal.gesture in ("power", "pinch") else 0.0)
            self._effort_n = force
            self._effort_changed_s = act_s
            self._set_gesture(act_s, goal.gesture, force, self._phase_of(goal.trial))
            view = self._view(now_s)
            if goal.mask.any():
                # a cued move of the main job is a planned reach to a known posture, as long as the
                # phase says; only corrections are judged from the view
                seen_q = view.joint_rad if view is not None and self._cues is None else self._own_goal
                duration = self._phase_move_s if self._cues is not None else goal.move_s
                self._submove(act_s, np.where(goal.mask, goal.joint_rad - seen_q, 0.0), duration)
            return
        view = self._view(now_s)
        if view is None:
            return
        self._regulate_grip(now_s, act_s, goal)
        if not goal.mask.any():
            return
        last = self.plan.segments[-1]
        ended_s = last.start_s + last.duration_s
        # judge a sub-movement only from a look taken after it ended (the eyes see the robot
        # perception_delay_s late): from an older look the robot, still catching up with the arm,
        # seems short of the target, and the correction falls short too (1–2° left at the main
        # job's pre-reach live, toward where the move came from; ~half that with this wait, in a
        # delay-line model with the robot 200 ms late)
        if now_s < ended_s + cfg.perception_delay_s + cfg.min_interval_s:
            return
        settled = float(np.max(np.abs(view.joint_vel_rad_s[goal.mask]))) < cfg.settle_speed_rad_s
        if not settled and now_s < ended_s + cfg.max_wait_s:
            return
        error = np.where(goal.mask, goal.joint_rad - view.joint_rad, 0.0)
        if np.any(np.abs(error[goal.mask]) > cfg.correct_fraction * goal.tolerance_rad[goal.mask]):
            self._submove(act_s, error)

    def _submove(self, start_s: float, correction: np.ndarray, duration_s: float | None = None) -> None:
        """A minimum-jerk sub-movement of the operator's own arm by `correction` (what it saw
        missing), landing with signal-dependent noise."""
        cfg = self.cfg
        q0 = self.q_at(start_s)
        amplitude = np.abs(correction)
        # a move made slower than its natural pace lands closer (Schmidt et al. 1979: endpoint
        # spread ∝ amplitude / movement time); at its natural pace (every online test's move) the
        # spread is motor_noise × amplitude
        natural_s = max(cfg.min_move_s, float(amplitude.max()) / cfg.mean_speed_rad_s)
        pace = min(1.0, natural_s / duration_s) if duration_s else 1.0
        sigma = cfg.motor_noise * pace * amplitude + np.where(amplitude > 0, cfg.motor_noise_floor_rad, 0.0)
        q1 = self._own_goal + correction + sigma * self._rng.standard_normal(N_JOINTS)
        goal = self.goal
        if goal is not None and goal.max_offset_rad is not None:  # anti-windup (Goal.max_offset_rad)
            q1 = np.clip(q1, goal.joint_rad - goal.max_offset_rad, goal.joint_rad + goal.max_offset_rad)
        duration = duration_s or max(cfg.min_move_s, float(np.max(np.abs(q1 - q0))) / cfg.mean_speed_rad_s)
        self.plan.add_segment(_Segment(start_s, duration, q0, q1))
        self._own_goal = q1
        self.submovements += 1

    def _seen_force(self, now_s: float) -> float | None:
        """The mean grasp force seen over the last `grip_view_s` (perception delay included)."""
        t_view = now_s - self.cfg.perception_delay_s
        forces = [s.grasp_force_n for s in self._looks() if t_view - self.cfg.grip_view_s <= s.t_s <= t_view]
        return float(np.mean(forces)) if forces else None

    def _regulate_grip(self, now_s: float, act_s: float, goal: Goal) -> None:
        """One waited-for, bounded grip correction (see the module doc)."""
        cfg = self.cfg
        if goal.gesture not in ("power", "pinch") or goal.force_n <= 0:
            return
        # the last change has shown in what is seen: its ramp, the loop's lag and the eyes' delay
        shown_s = self._effort_changed_s + FORCE_RAMP_S + cfg.grip_settle_s + cfg.perception_delay_s
        if now_s < shown_s + cfg.grip_view_s:
            return
        seen = self._seen_force(now_s)
        if seen is None or seen < cfg.grip_contact_fraction * goal.force_n:
            return
        error = goal.force_n - seen
        if abs(error) <= cfg.grip_deadband * goal.force_n:
            return
        bound = cfg.grip_max_offset * goal.force_n
        effort = float(np.clip(self._effort_n + cfg.grip_correct_fraction * error,
                               goal.force_n - bound, goal.force_n + bound))  # fmt: skip
        if abs(effort - self._effort_n) > 0.05:
            self._effort_n = effort
            self._effort_changed_s = act_s
            self._set_force(act_s, effort)

    def _set_gesture(self, t_s: float, gesture: str, force_n: float, phase: int | None = None) -> None:
        """From t_s on it does `gesture` (as scenario phase `phase`, or its gesture's pseudo phase)."""
        p = self.plan
        code = phase if phase is not None else self._pseudo0 + GESTURE_PHASES.index(gesture)
        if not p.phases or p.phases[-1] != code:
            p.gesture_times.append(t_s)
            p.phases.append(code)
        self._set_force(t_s, force_n)

    def _set_force(self, t_s: float, force_n: float) -> None:
        p = self.plan
        was = float(self.force_at(np.array([t_s]))[0]) if p.forces else 0.0
        p.force_times.append(t_s)
        p.forces.append((was, force_n))

    # -- the Script interface -------------------------------------------------------------------
    def q_at(self, t_s: float) -> np.ndarray:
        return self._joints(np.array([t_s]))[0]

    def _joints(self, t: np.ndarray) -> np.ndarray:
        segs = self.plan.segments
        idx = last_at_or_before(self.plan.segment_starts, t)
        q = np.empty((len(t), N_JOINTS))
        for k in np.unique(idx):
            sel = idx == k
            if k < 0:
                q[sel] = segs[0].q0
                continue
            s = segs[k]
            r = min_jerk((t[sel] - s.start_s) / max(s.duration_s, 1e-6))[:, None]
            q[sel] = s.q0 + (s.q1 - s.q0) * r
        return q

    def force_at(self, t: np.ndarray) -> np.ndarray:
        p = self.plan
        idx = last_at_or_before(p.force_times, t)
        out = np.zeros(len(t))
        for k in np.unique(idx):
            if k < 0:
                continue
            sel = idx == k
            f0, f1 = p.forces[k]
            out[sel] = f0 + (f1 - f0) * min_jerk((t[sel] - p.force_times[k]) / FORCE_RAMP_S)
        return np.maximum(out, 0.0)

    def _gesture_index(self, t: np.ndarray) -> np.ndarray:
        p = self.plan
        idx = last_at_or_before(p.gesture_times, t)
        if not p.phases:
            return np.full(len(t), self._pseudo0)
        return np.array([p.phases[i] for i in np.clip(idx, 0, None).tolist()])

    def evaluate(self, t: np.ndarray) -> ScriptState:
        t = np.asarray(t, dtype=float)
        after = t >= self.calibrated_s
        q = np.empty((len(t), N_JOINTS))
        force = np.zeros(len(t))
        phase = np.zeros(len(t), dtype=int)
        if self.calibration is not None and (~after).any():
            cal = self.calibration.evaluate(t[~after])
            q[~after], force[~after], phase[~after] = cal.q, cal.force_n, cal.phase_index
        if after.any():
            q[after] = self._joints(t[after])
            force[after] = self.force_at(t[after])
            phase[after] = self._gesture_index(t[after])
        return ScriptState(q=q, force_n=force, phase_index=phase)

    def phase_at(self, t: float) -> int:
        if self.calibration is not None and t < self.calibrated_s:
            return self.calibration.phase_at(t)
        return int(self._gesture_index(np.array([t]))[0])

    def onset_s(self, t: float) -> float:
        if self.calibration is not None and t < self.calibrated_s:
            return self.calibration.onset_s(t)
        times = self.plan.gesture_times
        k = bisect.bisect_right(times, t) - 1
        return times[k] if k >= 0 else self.calibrated_s
