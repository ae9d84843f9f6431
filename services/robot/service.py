"""Robot: joint targets and hand intent in, 1 kHz control of the simulated arm and hand, state out.

Watchdogs (docs/architecture.md, "Runtime conventions"): stale joint targets → hold the current position and damp; stale intent
while holding an object → keep at least f_min, never release or crush; when inputs return the
commanded position moves at no more than the joint velocity limits and the force at
`force_rate_n_s`, so recovery has no jump.
"""

from __future__ import annotations

import threading

import numpy as np

from common import streams
from common.errors import UserError
from common.messages import HandIntent, Header, JointTarget, RobotState
from common.messages.robot import RobotScene
from common.outbox import Outbox
from common.service import Service
from common.world.blocks import box_for_scale
from common.world.scenario import LIFT_MIN_M
from services.robot import viewer_scene
from services.robot.config import RobotConfig
from services.robot.control import ACTIVE, GRASP_LIMIT_N, TOUCH_N, VELOCITY_LIM, clip
from services.robot.sim import RobotSim

COMMAND_SPEED_SHARE = 0.8  # of each joint's velocity limit, for the rate-limited command
MAX_CATCH_UP = 5  # physics steps per tick at most; beyond that, time is dropped (and counted)
# steps the physics may run ahead of wall time to take an input at once: the joint target and
# the intent of one sEMG block arrive within a step of each other, the second needs a step too
MAX_AHEAD = 2


class RobotService(Service[RobotConfig]):
    name = "robot"
    config_type = RobotConfig

    def start(self) -> None:
        try:
            box = box_for_scale(self.config.bbt_scale)
        except ValueError as e:
            raise UserError(f"robot.bbt_scale: {e}") from None
        self.sim = RobotSim(self.config.scene, box)
        self._lock = threading.Lock()
        self._target: JointTarget | None = None
        self._target_new = False
        self._intent: HandIntent | None = None
        self._intent_new = False
        self._applied_arm: JointTarget | None = None
        self._applied_intent: HandIntent | None = None
        self._arm_applied_ns = self._hand_applied_ns = 0
        self.q_cmd = self.sim.q.copy()
        # the command's largest move in one tick: under the joint limits by COMMAND_SPEED_SHARE,
        # the headroom the PD's lag needs (at the full limit, joint 1 overshot it by 12-18 %)
        self._max_step = COMMAND_SPEED_SHARE * VELOCITY_LIM * self.sim.dt
        self.force_cmd = 0.0
        self.gesture = "open"
        self.arm_mode = self.hand_mode = "hold"
        self._steps_per_state = max(1, round(self.config.rate_hz / self.config.state_rate_hz))
        # set by the input callbacks with express_inputs: the loop steps at once, between its ticks
        self._wake = threading.Event() if self.config.express_inputs else None
        self._states_per_scene = max(1, round(self.config.state_rate_hz / self.config.scene_rate_hz))
        self._states_per_round = max(1, round(self.config.assistant_round_s * self.config.state_rate_hz))
        self._rules = self.config.assistant_rules()
        self._scene_pub = self.bus.publisher(streams.ROBOT_SCENE)
        self._body_names = viewer_scene.body_names(self.sim.model)
        self._shapes = viewer_scene.shapes(self.sim.model)
        self._scenes = 0
        self._step_count = 0
        self._z0 = {o.name: float(o.centre[2]) for o in self.sim.objects}
        self.outcome = {"grasped": 0.0, "lifted_m": 0.0, "held_s": 0.0, "dropped": 0.0,
                        "released_on_pedestal": 0.0, "pinch_held_s": 0.0, "cube_dropped": 0.0,
                        "held_sim_s": 0.0, "pinch_held_sim_s": 0.0}  # fmt: skip
        self._last_outcome_ns: int | None = None
        self._release_judged = False  # the assistant has put the cylinder back since the last grasp
        self._flags: set[str] = set()
        self._recovering_since = 0
        self._started_ns = self.bus.clock()
        self._pub = self.bus.publisher(streams.ROBOT_STATE)
        self._outbox = Outbox("robot-publish", self.log)  # messages are built and sent off the tick
        self._targets = self.bus.subscribe(streams.JOINT_TARGET, self._on_target)
        self._intents = self.bus.subscribe(streams.HAND_INTENT, self._on_intent)

    def _on_target(self, msg: JointTarget) -> None:
        with self._lock:
            self._target, self._target_new = msg, True
        if self._wake is not None:
            self._wake.set()

    def _on_intent(self, msg: HandIntent) -> None:
        with self._lock:
            self._intent, self._intent_new = msg, True
        if self._wake is not None:
            self._wake.set()

    def wake_event(self) -> threading.Event | None:
        return self._wake

    # -- the loop: 1 ms physics, stepped steps_per_wake at a time ------------------------------
    def loop_rate_hz(self) -> float:
        return self.config.rate_hz / self.config.steps_per_wake

    def step(self, now: int) -> None:
        """Run as many 1 ms physics steps as wall time asks for (at most MAX_CATCH_UP), so the
        simulation keeps real time even when the OS delays a wake-up on a loaded machine. The
        loop ticks every `steps_per_wake` steps; with `express_inputs` a new input wakes it at
        once (`wake_event`) and steps the physics on with it, up to MAX_AHEAD steps ahead of wall
        time (read without the lock: a stale False leaves it to the next tick)."""
        due = int((now - self._started_ns) / (self.sim.dt * 1e9)) - self._step_count
        if due > MAX_CATCH_UP:
            self.bus.counters.add("sim_steps_dropped", due - MAX_CATCH_UP)
            self._step_count += due - MAX_CATCH_UP
            due = MAX_CATCH_UP
        if (self._target_new or self._intent_new) and due > -MAX_AHEAD:
            due = max(due, 1)
        if due <= 0:
            return
        # a late wake-up steps all it owes at once: catching up in wake-sized pieces
        self._advance(now, due)  # cost CPU a loaded machine did not have (docs/results.md)

    def _advance(self, now: int, nstep: int) -> None:
        """One wake-up: take the newest inputs, set the servos, step the physics `nstep` times."""
        c = self.config
        sim = self.sim
        with self._lock:
            target, new_target, self._target_new = self._target, self._target_new, False
            intent, new_intent, self._intent_new = self._intent, self._intent_new, False
        arm_age = self._targets.age_ns(now)
        if target is not None and arm_age is not None and arm_age < c.max_target_age_ms * 1e6:
            if new_target:
                sim.reference.update(np.array(target.joint_rad), sim.time)
                self._applied_arm, self._arm_applied_ns = target, now
            self.arm_mode = "tracking"
        elif self.arm_mode != "hold":
            self.arm_mode = "hold"
            self.bus.counters.add("arm_holds")
            self.log.warning("joint targets stale: holding position")
            # hold where the arm is now; re-taking the position every tick would leave only the
            # damping, and the arm would sink under the unmodelled weight of what it holds
            sim.reference.hold(sim.q, sim.time)
        # the commanded position never moves faster than the joint limits (smooth recovery)
        q_ref, qd_ref = sim.reference_for(nstep)
        self.q_cmd = self.q_cmd + clip(q_ref - self.q_cmd, -self._max_step * nstep, self._max_step * nstep)
        self._hand(intent, new_intent, now, nstep)
        sim.advance(self.q_cmd, qd_ref, self.gesture, self.force_cmd, self.arm_mode == "hold", nstep)
        before, self._step_count = self._step_count, self._step_count + nstep
        per_state = self._steps_per_state
        if self._step_count // per_state != before // per_state:
            if c.lab_assistant and (self._step_count // per_state) % self._states_per_round == 0:
                self._assistant_round()
            self._track_outcome(now)
            self._publish(now)
            if (self._step_count // per_state) % self._states_per_scene == 0:
                self._publish_scene(now)

    def _assistant_round(self) -> None:
        for name in self.sim.put_back_displaced(self._rules):
            self.bus.counters.add("objects_reset")
            self._flags.add("objects_reset")  # the report's per-cycle outcome reads up to here
            self.log.info("lab assistant: %s put back on its mark", name)
            if name == "cylinder":  # its outcome stands as the robot left it, until the next grasp
                self._release_judged = True

    def _hand(self, intent: HandIntent | None, new: bool, now: int, nstep: int = 1) -> None:
        c = self.config
        age = self._intents.age_ns(now)
        holding = self.gesture in ("power", "pinch")
        fresh = intent is not None and age is not None and age < c.max_intent_age_ms * 1e6
        if fresh and self.hand_mode == "hold" and holding and not self._recovering_since:
            self._recovering_since = now  # intents are back: trust them only once they are steady
        recovering = bool(self._recovering_since) and now - self._recovering_since < c.recovery_s * 1e9
        if fresh and recovering and intent.gesture not in ("power", "pinch"):
            # a restarted hand tracker's first decisions come from half-filled windows:
            # a release only counts once it persists past the recovery window
            wanted = max(self.force_cmd, c.f_min_n)
        elif fresh:
            self._recovering_since = 0
            self.hand_mode = "tracking"
            if new:
                self._applied_intent, self._hand_applied_ns = intent, now
            self.gesture = intent.gesture
            wanted = c.k_h * intent.force_n if intent.gesture in ("power", "pinch") else 0.0
            limit = GRASP_LIMIT_N.get(intent.gesture, 0.0)
            if wanted > limit:
                self._flags.add("force_clamped")
                self.bus.counters.add("force_clamped")
            wanted = min(wanted, limit)
            if ACTIVE.get(intent.gesture):
                wanted = max(wanted, c.f_min_n)
        else:
            if self.hand_mode != "hold":
                self.bus.counters.add("hand_holds")
                self.log.warning("hand intent stale: %s", "keeping the grip" if holding else "hand at rest")
            self.hand_mode = "hold"
            # never release or crush: keep the grip at no less than f_min
            wanted = max(self.force_cmd, c.f_min_n) if holding else 0.0
        dmax = c.force_rate_n_s * self.sim.dt * nstep
        self.force_cmd += min(max(wanted - self.force_cmd, -dmax), dmax)

    def _track_outcome(self, now: int) -> None:
        """The task's outcome so far. Held times count wall time (a real robot keeps real time:
        when this machine drops physics steps, the object is still in the hand between the states
        before and after), and simulated time beside it (`*_sim_s`)."""
        sim = self.sim
        if sim.scene != "default":  # the main job's outcome is about its cylinder and cube
            return
        o = self.outcome
        sim_dt = 1.0 / self.config.state_rate_hz
        wall_dt = sim_dt if self._last_outcome_ns is None else min((now - self._last_outcome_ns) / 1e9, 1.0)
        self._last_outcome_ns = now
        z = float(sim.object_pos("cylinder")[2])
        lift = z - self._z0["cylinder"]
        contacts = sim.object_contacts("cylinder")
        if contacts >= 2 and self.gesture == "power":
            o["grasped"] = 1.0
        o["lifted_m"] = max(o["lifted_m"], lift)
        if lift > LIFT_MIN_M and contacts >= 2:
            o["held_s"] += wall_dt
            o["held_sim_s"] += sim_dt
        if o["lifted_m"] > LIFT_MIN_M and lift < -0.01 and self.gesture == "power":
            o["dropped"] = 1.0
        if self.gesture == "power":
            self._release_judged = False
        # a state, not a latch (knocked off later, it reads 0 again), until the assistant resets it
        if o["lifted_m"] > LIFT_MIN_M and not self._release_judged:
            o["released_on_pedestal"] = float(abs(lift) < 0.01 and contacts == 0)
        tips = sim.fingertip_forces()
        if self.gesture == "pinch" and min(tips["index"], tips["thumb"]) > TOUCH_N:
            o["pinch_held_s"] += wall_dt
            o["pinch_held_sim_s"] += sim_dt
        if float(sim.object_pos("cube")[2]) < self._z0["cube"] - 0.01:  # off its pedestal
            o["cube_dropped"] = 1.0

    def _publish(self, now: int) -> None:
        """Snapshot the state on the tick (copies); the outbox's thread builds and sends it."""
        sim = self.sim
        if sim.last_clamped.any():
            self._flags.add("torque_clamped")
        if sim.crushing:
            self._flags.add("contact_force_limited")
        intent, arm = self._applied_intent, self._applied_arm
        snapshot = {
            "header": Header.derived_from(intent.header) if intent is not None else Header(stamp_ns=now),
            "q": sim.q, "qd": sim.qd, "tau": sim.last_tau, "finger_q": sim.finger_q,
            "tips": sim.fingertip_forces(), "desired": self.force_cmd, "gesture": self.gesture,
            "objects": {o.name: (sim.object_pos(o.name), sim.object_quat(o.name)) for o in sim.objects},
            "arm_mode": self.arm_mode, "hand_mode": self.hand_mode, "flags": sorted(self._flags),
            "arm_command": arm.header if arm is not None else None,
            "arm_applied_ns": self._arm_applied_ns, "hand_applied_ns": self._hand_applied_ns,
        }  # fmt: skip
        self._flags.clear()
        if not self._outbox.submit(self._send_state, snapshot):
            self.bus.counters.add("states_dropped")

    def _send_state(self, s: dict) -> None:
        tips = s["tips"]
        self._pub.put(
            RobotState(
                header=s["header"],
                joint_rad=s["q"].tolist(),
                joint_vel_rad_s=s["qd"].tolist(),
                torque_nm=s["tau"].tolist(),
                finger_rad=s["finger_q"].tolist(),
                fingertip_force_n=tips,
                grasp_force_n=float(sum(tips.values())),
                desired_force_n=s["desired"],
                gesture=s["gesture"],
                object_pos_m={name: pos.tolist() for name, (pos, _) in s["objects"].items()},
                object_quat_wxyz={name: quat.tolist() for name, (_, quat) in s["objects"].items()},
                arm_mode=s["arm_mode"],
                hand_mode=s["hand_mode"],
                flags=s["flags"],
                arm_command=s["arm_command"],
                arm_applied_ns=s["arm_applied_ns"],
                hand_applied_ns=s["hand_applied_ns"],
            )
        )

    def _publish_scene(self, now: int) -> None:
        """Poses for viewers (snapshotted on the tick, sent by the outbox); the geometry again
        every 20th time (a viewer that joins late gets it)."""
        sim = self.sim
        pos, quat = viewer_scene.body_frames(sim.model, sim.data)
        tip_pos = {f: sim.data.site_xpos[i].copy() for f, i in sim.tip_site.items()}
        shapes = self._shapes if self._scenes % 20 == 0 else []
        self._scenes += 1
        snapshot = {"now": now, "pos": pos, "quat": quat, "tips": sim.fingertip_forces(), "tip_pos": tip_pos,
                    "q": sim.q, "finger_q": sim.finger_q, "shapes": shapes}  # fmt: skip
        if not self._outbox.submit(self._send_scene, snapshot):
            self.bus.counters.add("scenes_dropped")

    def _send_scene(self, s: dict) -> None:
        self._scene_pub.put(RobotScene(
            header=Header(stamp_ns=s["now"]),
            bodies=viewer_scene.poses(self._body_names, s["pos"], s["quat"]),
            shapes=s["shapes"],
            fingertip_force_n=s["tips"],
            fingertip_pos_m={f: p.tolist() for f, p in s["tip_pos"].items()},
            joint_rad=s["q"].tolist(),
            finger_rad=s["finger_q"].tolist(),
        ))  # fmt: skip

    def stop(self) -> None:
        self._outbox.close()
        if self._outbox.dropped or self._outbox.failed:
            self.log.warning(
                "outbox: %d messages dropped, %d failed", self._outbox.dropped, self._outbox.failed
            )

    def status(self) -> str:
        return "ok" if self.arm_mode == "tracking" and self.hand_mode == "tracking" else "degraded"

    def gauges(self) -> dict[str, float]:
        wall_s = max((self.bus.clock() - self._started_ns) / 1e9, 1e-9)
        return {**self.outcome, "desired_force_n": self.force_cmd, "sim_time_s": self.sim.time,
                "sim_vs_wall": self.sim.time / wall_s,
                "crush_guard_trips": self.sim.crush_guard.trips}  # fmt: skip
