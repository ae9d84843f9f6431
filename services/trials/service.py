"""Trials: runs an online test against the live system and scores it.

The loop: wait until the robot's arm has tracked for `warmup_s` → publish a trial's target on
`protocol/target` → score what comes back (Fitts and TAC: the robot's joints on `robot/state`,
timed by the robot's own send stamps, so a delay injected on the way back to the operator does
not bias the times; Motion Test: the decoder's gestures on `hand/intent`; Box and Blocks: the
blocks' positions on `robot/state` over its one trial, counted at the end) → the next trial when
it is done or timed out, with a rest cue (trial −1) between. At the end the per-trial rows and the
metrics go to `out` (JSON); `myolink eval fitts|tac|motion` and the `up` summary read them.
"""

from __future__ import annotations

import json
from pathlib import Path

import msgspec
import numpy as np

from common import streams
from common.messages import HandIntent, Header, RobotState, TrialTarget
from common.service import Service
from common.world.blocks import box_for_scale
from services.trials.bbt import BlocksSeen, carries, score
from services.trials.config import TrialsConfig
from services.trials.protocols import TRIALS, MotionTrial, PostureTrial, TrialSpec, summarise

MAX_TRIALS = 500  # planned ahead; a run ends long before


class TrialsService(Service[TrialsConfig]):
    name = "trials"
    config_type = TrialsConfig

    def start(self) -> None:
        cfg = self.config
        n = cfg.n_trials or MAX_TRIALS
        self.specs: list[TrialSpec] = TRIALS[cfg.task](cfg, n, np.random.default_rng(cfg.seed))
        self._pub = self.bus.publisher(streams.TARGET)
        self._state = self.bus.subscribe(streams.ROBOT_STATE, trace=False)
        self._intent = self.bus.subscribe(streams.HAND_INTENT) if cfg.task == "motion" else None
        self.rows: list[dict] = []
        self._tracking_since: int | None = None
        self._trial: PostureTrial | MotionTrial | None = None
        self._cue_ns = 0
        self._rest_until_ns: int | None = None
        self._next = 0
        self._last_msg: TrialTarget | None = None
        self._held: tuple[int, str] | None = None  # (next decision's time, ns; the gesture held)
        self._last_intent_ns = 0
        self._bbt = BlocksSeen() if cfg.task == "bbt" else None

    def _robot_sent_ns(self, msg: RobotState, recv_ns: int) -> int:
        """When the robot published this state, on our clock (its hop's send stamp, through the
        measured offset when one is known)."""
        sent = next(
            (h.send_ns for h in reversed(msg.header.hops) if h.service == "robot" and h.send_ns > 0), None
        )
        if sent is None:
            return recv_ns
        remote = self.bus.clocks.clocks.get("robot")
        return sent - round(remote.offset_at(recv_ns)) if remote is not None else sent

    def step(self, now: int) -> None:
        cfg = self.config
        states = self._state.drain()
        decisions = self._decisions(self._intent.drain(), now) if self._intent is not None else []
        if self._tracking_since is None:
            if any(s.arm_mode == "tracking" for s in states):
                self._tracking_since = now
            return
        if now - self._tracking_since < cfg.warmup_s * 1e9:
            return
        if self._trial is None:
            if self._rest_until_ns is not None and now < self._rest_until_ns:
                self._republish(now)
                return
            if self._next >= len(self.specs):
                self.finished = True
                return
            self._begin(self.specs[self._next], now)
            self._next += 1
            return
        trial, spec = self._trial, self._trial.spec
        done = False
        if self._bbt is not None:
            for s in states:
                self._bbt.add((self._robot_sent_ns(s, now) - self._cue_ns) / 1e9, s)
        elif isinstance(trial, PostureTrial):
            for s in states:
                t = (self._robot_sent_ns(s, now) - self._cue_ns) / 1e9
                if t >= 0 and trial.feed(t, np.asarray(s.joint_rad, dtype=float)):
                    done = True
                    break
        else:
            for t_ns, gesture in decisions:
                if trial.feed((t_ns - self._cue_ns) / 1e9, gesture):
                    done = True
                    break
        if done or now - self._cue_ns > spec.timeout_s * 1e9:
            self.rows.append(trial.row())
            self._trial = None
            self._rest_until_ns = now + round(cfg.rest_s * 1e9) if cfg.task in ("motion", "bbt") else None
            if self._bbt is not None:  # one trial: the test is over
                self._next = len(self.specs)
            if self._rest_until_ns is not None:
                self._publish(TrialTarget(header=Header(stamp_ns=now), task=cfg.task, trial=-1, label="rest"))
        else:
            self._republish(now)

    def _decisions(self, intents: list[HandIntent], now: int) -> list[tuple[int, str]]:
        """The decoder's decisions up to now, one per decision period (our clock, ns): intents
        leave the hand tracker only when they change (send-on-delta), so each stands for every
        decision until the next one, and none once intents stop coming (max_intent_age_ms)."""
        out: list[tuple[int, str]] = []
        for m in intents:
            t = self._recv_ns(m, now)
            out += self._held_until(t)
            self._held, self._last_intent_ns = (t, m.gesture), t
        return out + self._held_until(now)

    def _held_until(self, end_ns: int) -> list[tuple[int, str]]:
        if self._held is None:
            return []
        motion = self.config.motion
        period = round(motion.decision_period_ms * 1e6)
        end_ns = min(end_ns, self._last_intent_ns + round(motion.max_intent_age_ms * 1e6))
        t, gesture = self._held
        out = []
        while t < end_ns:
            out.append((t, gesture))
            t += period
        self._held = (t, gesture)
        return out

    def _recv_ns(self, msg: HandIntent, now: int) -> int:
        hop = msg.header.hops[-1] if msg.header.hops else None
        return hop.recv_ns if hop is not None and hop.service == self.name else now

    def _begin(self, spec: TrialSpec, now: int) -> None:
        cfg = self.config
        self._trial = (PostureTrial(spec) if cfg.task != "motion"
                       else MotionTrial(spec, cfg.motion.correct_needed))  # fmt: skip
        self._cue_ns = now
        self._target = TrialTarget(header=Header(stamp_ns=now), task=cfg.task, trial=spec.index,
                                   joint_rad=spec.joint_rad, tolerance_rad=spec.tolerance_rad,
                                   gesture=spec.gesture, force_n=spec.force_n, dwell_s=spec.dwell_s,
                                   timeout_s=spec.timeout_s, label=spec.label)  # fmt: skip
        self._publish(self._target)
        self.log.info("trial %d: %s", spec.index, spec.label)

    def _publish(self, msg: TrialTarget) -> None:
        self._pub.put(msg)
        self._last_msg = msg

    def _republish(self, now: int) -> None:
        """The current target again twice a second: a display (or operator) that joins late sees it."""
        m = self._last_msg
        if m is not None and now - m.header.stamp_ns > 500_000_000:
            self._publish(msgspec.structs.replace(m, header=Header(stamp_ns=now)))

    def stop(self) -> None:
        if self._bbt is not None:
            result = self._bbt_result(cut_off=self._trial is not None)
        else:
            rows = list(self.rows)
            if self._trial is not None:  # cut off by the end of the run: listed, not counted
                rows.append(self._trial.row() | {"unfinished": True})
            result = {"task": self.config.task, "metrics": summarise(self.config.task, rows), "rows": rows,
                      "config": {"warmup_s": self.config.warmup_s, "seed": self.config.seed}}  # fmt: skip
        if self.config.out:
            path = Path(self.config.out)
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(result, indent=2))

    def _bbt_result(self, cut_off: bool) -> dict:
        """The Box and Block Test's count and its per-carry rows (services/trials/bbt.py)."""
        cfg = self.config
        box = box_for_scale(cfg.bbt.scale)
        t, positions, gestures = self._bbt.arrays()
        scored = (
            score(carries(t, positions, gestures, box.far_side), 0.0, cfg.bbt.duration_s) if len(t) else {}
        )
        rows = scored.pop("rows", [])
        metrics = scored | {"duration_s": cfg.bbt.duration_s, "box_scale": cfg.bbt.scale,
                            "cut_off": cut_off, "states": len(t)}  # fmt: skip
        return {"task": "bbt", "metrics": metrics, "rows": rows,
                "config": {"warmup_s": cfg.warmup_s, "seed": cfg.seed, "scale": cfg.bbt.scale}}  # fmt: skip

    def gauges(self) -> dict[str, float]:
        if self._bbt is not None:
            return {"states": float(self._bbt.count)}
        m = summarise(self.config.task, self.rows) if self.rows else {}
        return {"trials": float(len(self.rows)), "completed": float(m.get("completed", 0)),
                "throughput_bps": float(m.get("throughput_bps") or 0.0)}  # fmt: skip
