"""Arm tracker: four IMU streams → calibrated joint angles → `arm/joint_target` at the IMU rate.

Joint targets are computed in the IMU callback as soon as the fourth sample of a tick arrives
(no polling delay). The loop only watches for stale inputs: then nothing is published, health
says degraded, and the filter restarts cleanly when data return.
"""

from __future__ import annotations

import collections
import json
import threading
from pathlib import Path

import numpy as np

from common import streams
from common.arm_model import SEGMENTS
from common.messages import Header, ImuSample, JointTarget
from common.rotations import quat_to_matrix
from common.service import Service
from services.arm_tracker.calibration import Calibration, CalibrationError, calibrate, mean_rotation
from services.arm_tracker.config import ArmTrackerConfig
from services.arm_tracker.pipeline import JointPipeline


class ArmTrackerService(Service[ArmTrackerConfig]):
    name = "arm_tracker"
    config_type = ArmTrackerConfig

    def start(self) -> None:
        c = self.config
        self._lock = threading.Lock()
        self._latest: dict[str, ImuSample] = {}
        self._received_ns: dict[str, int] = {}  # when each segment's newest sample arrived (our clock)
        keep = int(c.capture_window_s * c.imu_rate_hz)
        self._history = {s: collections.deque(maxlen=max(keep, 1)) for s in SEGMENTS}
        self._captured: dict[int, dict[str, np.ndarray]] = {}
        self._last_published_ns = 0
        self._stale: list[str] = list(SEGMENTS)
        self.calibration: Calibration | None = None
        self.pipeline: JointPipeline | None = None
        self._load_calibration()
        self._pub = self.bus.publisher(streams.JOINT_TARGET)
        for seg in SEGMENTS:
            self.bus.subscribe(streams.IMU.at(seg), self._on_imu)
        self.bus.subscribe(streams.CUE, lambda cue: self._capture(cue.posture), sporadic=True)
        self.bus.answer("calibrate", self._ctl_calibrate)
        self.bus.answer("calibration", lambda _r: self._calibration_report())

    # -- calibration ----------------------------------------------------------------------------
    def _load_calibration(self) -> None:
        path = Path(self.config.calibration_file)
        if not path.exists():
            self.log.info("no calibration yet (%s): waiting for the calibration postures", path)
            return
        try:
            self._use(Calibration.from_json(json.loads(path.read_text())))
            self.log.info("loaded calibration from %s", path)
        except (CalibrationError, json.JSONDecodeError) as e:
            self.log.warning("ignoring calibration file %s: %s", path, e)

    def _use(self, cal: Calibration) -> None:
        with self._lock:
            self.calibration = cal
            self.pipeline = JointPipeline(cal, self.config.filter, self.config.imu_rate_hz)

    def _capture(self, posture: int) -> dict:
        with self._lock:
            missing = [s for s in SEGMENTS if not self._history[s]]
            if missing:
                self.bus.counters.add("capture_refused")
                self.log.warning(
                    "calibration posture %d not captured: no IMU data from %s", posture, ", ".join(missing)
                )
                return {"captured": False, "error": f"no IMU data from {', '.join(missing)}"}
            self._captured[posture] = {s: mean_rotation(list(self._history[s])) for s in SEGMENTS}
        self.log.info("captured calibration posture %d", posture)
        if len(self._captured) == 3:
            return self._solve()
        return {"captured": True, "postures": sorted(self._captured)}

    def _solve(self) -> dict:
        postures = [self._captured[k] for k in sorted(self._captured)]
        self._captured.clear()
        try:
            cal = calibrate(postures)
        except CalibrationError as e:
            self.bus.counters.add("calibration_rejected")
            self.log.warning("calibration rejected: %s", e)
            return {"calibrated": False, "error": str(e)}
        self._use(cal)
        path = Path(self.config.calibration_file)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(cal.to_json(), indent=2))
        self.bus.counters.add("calibrations")
        self.log.info(
            "calibrated: condition %s, residual %s (saved to %s)", cal.condition, cal.residual_deg, path
        )
        return {"calibrated": True, **cal.to_json()}

    def _ctl_calibrate(self, request: dict) -> dict:
        if "posture" in request:
            return self._capture(int(request["posture"]))
        if request.get("reset"):
            self._captured.clear()
            return {"reset": True}
        return {"error": 'send {"posture": k} while the operator holds posture k (k = 0, 1, 2)'}

    def _calibration_report(self) -> dict:
        if self.calibration is None:
            return {"calibrated": False, "captured": sorted(self._captured)}
        return {"calibrated": True, **self.calibration.to_json()}

    # -- tracking -------------------------------------------------------------------------------
    def _on_imu(self, msg: ImuSample) -> None:
        R = quat_to_matrix(np.asarray(msg.quat_wxyz))
        with self._lock:
            self._latest[msg.segment] = msg
            self._received_ns[msg.segment] = self.bus.clock()  # staleness is judged on our clock
            self._history[msg.segment].append(R)
            if self.pipeline is None or len(self._latest) < len(SEGMENTS):
                return
            stamps = [m.header.stamp_ns for m in self._latest.values()]
            newest = max(stamps)
            if (
                newest <= self._last_published_ns
                or newest - min(stamps) > self.config.sync_tolerance_ms * 1e6
            ):
                return  # wait for the rest of this tick
            if self._stale:
                return
            self._last_published_ns = newest
            S = {s: quat_to_matrix(np.asarray(m.quat_wxyz)) for s, m in self._latest.items()}
            q, clamped = self.pipeline(S)
            headers = [m.header for m in self._latest.values()]
        if clamped.any():
            self.bus.counters.add("clamped")
        self._pub.put(
            JointTarget(
                header=Header.derived_from(*headers),
                joint_rad=q.tolist(),
                clamped=clamped.tolist(),
                filter=self.config.filter,
            )
        )

    def step(self, now: int) -> None:
        limit = self.config.max_input_age_ms * 1e6
        stale = [s for s in SEGMENTS if s not in self._received_ns or now - self._received_ns[s] > limit]
        with self._lock:
            if stale and not self._stale:
                self.log.warning("IMU input stale (%s): holding off joint targets", ", ".join(stale))
                self.bus.counters.add("stale_episodes")
            if not stale and self._stale and self.pipeline is not None:
                self.pipeline.reset()  # restart the filter on fresh data instead of blending old state
                self.log.info("IMU input back: tracking resumes")
            self._stale = stale

    def status(self) -> str:
        return "degraded" if self._stale or self.calibration is None else "ok"

    def notes(self) -> list[str]:
        out = []
        if self.calibration is None:
            out.append("uncalibrated: waiting for the three calibration postures")
        if self._stale:
            out.append(f"stale input: {', '.join(self._stale)}")
        return out

    def gauges(self) -> dict[str, float]:
        now = self.bus.clock()
        age = [now - t for t in self._received_ns.values()]
        return {"max_input_age_ms": max(age) / 1e6 if age else -1.0}
