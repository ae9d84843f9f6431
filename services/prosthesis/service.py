"""Prosthesis: hand intent in, 100 Hz grasp force control of the simulated hand, state out.

The desired grasp force comes from `hand/intent` (the sEMG estimate), is clamped to the hand's
and the object's limits (counted and flagged) and shared by the fingers of the grasp; a rising target is rate-limited (`target_rate_n_s`) so that a jump in the intent cannot
overshoot into a crush. Watchdog
(docs/architecture.md, "Runtime conventions"): stale intent → hold the current grip: the targets stay where they were, never rise
past the object's limit and never drop to release. `ctl/prosthesis/mode` switches the force law;
`ctl/prosthesis/sensor_fault` makes a pressure sensor fail, to exercise the fallback.
"""

from __future__ import annotations

import threading
from functools import lru_cache

import numpy as np

from common import streams
from common.errors import UserError
from common.messages import HandIntent, Header, ProsthesisState
from common.service import Service
from services.prosthesis.config import ProsthesisConfig
from services.prosthesis.control import LIMIT_MARGIN, MODES, FingerParams, clamp_target
from services.prosthesis.hand_control import GRASP_FINGERS, HandController
from services.prosthesis.mechanism import FINGERS, FingerGeometry, joint_angles, phalanx_segments
from services.prosthesis.mpc import MPC_SOLVERS
from services.prosthesis.objects import OBJECTS
from services.prosthesis.plant import ProstheticHand


class ProsthesisService(Service[ProsthesisConfig]):
    name = "prosthesis"
    config_type = ProsthesisConfig

    def start(self) -> None:
        c = self.config
        if c.object not in OBJECTS:
            raise UserError(f"prosthesis.object {c.object!r} is not one of {sorted(OBJECTS)}")
        if c.mode not in MODES:
            raise UserError(f"prosthesis.mode {c.mode!r} is not one of {MODES}")
        if c.mpc_solver not in MPC_SOLVERS:
            raise UserError(f"prosthesis.mpc_solver {c.mpc_solver!r} is not one of {MPC_SOLVERS}")
        self.obj = OBJECTS[c.object]
        self.limit_n = min(c.hand_limit_n, self.obj.limit_n)
        self.hand = ProstheticHand(self.obj, seed=c.seed, plant=c.plant)
        params = FingerParams.for_plant(c.plant, mpc_solver=c.mpc_solver)
        self.controller = HandController(c.mode, limit_n=self.limit_n, params=params)
        self._mpc_failures = 0  # already counted in health's `mpc_failures`
        self._lock = threading.Lock()
        self._intent: HandIntent | None = None
        self._intent_new = False
        self._applied: HandIntent | None = None
        self._applied_ns = 0
        self.targets = np.zeros(self.hand.n_fingers)  # what the controllers track (rate-limited)
        self.wanted = np.zeros(self.hand.n_fingers)  # what the intent asks for (clamped)
        self.gesture = "open"
        self.hand_mode = "hold"
        self._flags: set[str] = set()
        self._readings = self.hand.read()
        self._states = 0
        self._pub = self.bus.publisher(streams.PROSTHESIS_STATE)
        self._intents = self.bus.subscribe(streams.HAND_INTENT, self._on_intent)
        self.bus.answer("mode", self._ctl_mode)
        self.bus.answer("sensor_fault", self._ctl_sensor_fault)

    def _on_intent(self, msg: HandIntent) -> None:
        with self._lock:
            self._intent, self._intent_new = msg, True

    def _ctl_mode(self, request: dict) -> dict:
        mode = request.get("mode")
        if mode is not None:
            if mode not in MODES:
                raise ValueError(f"unknown mode {mode!r}; expected one of {MODES}")
            with self._lock:
                self.controller.set_mode(mode)
            self.log.info("force control mode: %s", mode)
        return {"mode": self.controller.mode, "modes": list(MODES)}

    def _ctl_sensor_fault(self, request: dict) -> dict:
        finger = self.controller.names.index(request.get("finger", "index"))
        phalanx = int(request.get("phalanx", 1))
        kind = request.get("kind", "zero")
        if kind not in ("ok", "zero", "saturated"):
            raise ValueError("kind must be ok, zero or saturated")
        with self._lock:
            self.hand.faults[finger, phalanx] = kind
        return {"finger": self.controller.names[finger], "phalanx": phalanx, "kind": kind}

    def step(self, now: int) -> None:
        c = self.config
        with self._lock:
            intent, new, self._intent_new = self._intent, self._intent_new, False
        age = self._intents.age_ns(now)
        if intent is not None and age is not None and age < c.max_intent_age_ms * 1e6:
            self.hand_mode = "tracking"
            if new:
                self._applied, self._applied_ns = intent, now
                self._set_targets(intent)
        elif self.hand_mode != "hold":
            self.hand_mode = "hold"  # keep the grip as it is: targets unchanged
            self.wanted = self.targets.copy()
            self.bus.counters.add("intent_holds")
            self.log.warning("hand intent stale: holding the current grip")
        step = c.target_rate_n_s / c.rate_hz
        rising = np.minimum(self.wanted, self.targets + step)
        self.targets = np.where(self.wanted > self.targets, rising, self.wanted)  # releases are immediate
        with self._lock:
            for f in self.controller.fingers:
                f.mpc.last_solve_s = 0.0
            u = self.controller.step(self.targets, self._readings.x_mm, self._readings.pressure_n)
            slowest = max(f.mpc.last_solve_s for f in self.controller.fingers)
        failures = self.controller.mpc_failures()
        if failures > self._mpc_failures:  # each fell back to a move at the rated speed
            self.bus.counters.add("mpc_failures", failures - self._mpc_failures)
            self._mpc_failures = failures
        if any(f.fault for f in self.controller.fingers):
            self._flags.add("sensor_fault")
        self._readings = self.hand.step(u, 1.0 / c.rate_hz)
        self._publish(u, slowest)

    def _set_targets(self, intent: HandIntent) -> None:
        total = self.config.k_p * intent.force_n
        active = GRASP_FINGERS.get(intent.gesture, ())
        per_finger, flag = clamp_target(total / max(len(active), 1), self.limit_n)
        if flag:
            self._flags.add(flag)
            self.bus.counters.add(flag)
        if per_finger is None:
            return  # keep the last usable target
        if active:
            per_finger = max(per_finger, min(self.config.contact_hold_n, LIMIT_MARGIN * self.limit_n))
        self.gesture = intent.gesture
        self.wanted = self.controller.targets_for(intent.gesture, per_finger * len(active))

    def _publish(self, u: np.ndarray, solve_s: float) -> None:
        intent = self._applied
        header = (
            Header.derived_from(intent.header) if intent is not None else Header(stamp_ns=self.bus.clock())
        )
        r = self._readings
        self._pub.put(
            ProsthesisState(
                header=header,
                fingers=list(self.controller.names),
                cylinder_mm=r.x_mm.tolist(),
                command_mm=u.tolist(),
                force_n=r.pressure_n.sum(axis=1).tolist(),
                target_n=self.targets.tolist(),
                phases=self.controller.phases,
                mode=self.controller.mode,
                gesture=self.gesture,
                object=self.obj.name,
                hand_mode=self.hand_mode,
                true_force_n=self.hand.truth_force_n().tolist(),
                flags=sorted(self._flags),
                applied_ns=self._applied_ns,
                solve_us=solve_s * 1e6,
                joints_mm=self._joints_mm() if self._states % 5 == 0 else [],
            )
        )
        self._flags.clear()
        self._states += 1

    def _joints_mm(self) -> list[list[float]]:
        """Each finger's joint points for its cylinder position now (the unloaded mechanism)."""
        return [
            list(_joint_points_mm(g, x)) for g, x in zip(FINGERS, self._readings.x_mm.tolist(), strict=True)
        ]

    def status(self) -> str:
        faulty = any(f.fault for f in self.controller.fingers)
        return "ok" if self.hand_mode == "tracking" and not faulty else "degraded"

    def gauges(self) -> dict[str, float]:
        truth = self.hand.truth_force_n()
        return {"grasp_force_n": float(truth.sum()), "target_n": float(self.targets.sum())}

    def notes(self) -> list[str]:
        return [
            f"{n}: {f.fault}"
            for n, f in zip(self.controller.names, self.controller.fingers, strict=True)
            if f.fault
        ]


@lru_cache(maxsize=8192)  # the encoder reads 0.01 mm: at most stroke / 0.01 positions per finger
def _joint_points_mm(finger: FingerGeometry, x_mm: float) -> tuple[float, ...]:
    """One finger's joint points (x0, y0, x1, y1, ...) for a cylinder position, rounded for viewers:
    the same few positions come back at 20 Hz (an open hand: always 0), so each is worked out once."""
    segments = phalanx_segments(finger, joint_angles(finger, x_mm))
    points = [segments[0][0], *(end for _, end in segments)]
    return tuple(round(float(v), 2) for pt in points for v in pt)
