"""Arm tracker: the four IMUs → calibrated joint angles → `arm/joint_target` at the IMU rate.

The IMUs come either as one `sensors/imus` frame per sampling instant or as four
`sensors/imu/<segment>` streams (both are subscribed; the same data give the same targets to the
bit). Joint targets are computed in the IMU callback as soon as a tick's last segment arrives
(no polling delay). The loop only watches for stale inputs: then nothing is published, health
says degraded, and the filter restarts cleanly when data return.

Calibration: the three cued postures always give shoulder and wrist (AX = XB); the elbow–forearm
pair follows `calibration_method`, and a method that needs cued movements (flexion, twist) solves
once their windows have been cued too. A refusal is logged, counted and named in health.
"""

from __future__ import annotations

import collections
import json
import threading
from pathlib import Path

import numpy as np

from common import streams
from common.arm_model import SEGMENTS
from common.messages import CalibrationCue, Header, ImuFrame, ImuSample, JointTarget
from common.rotations import quat_to_matrix
from common.service import Service
from services.arm_tracker.calibration import (
    Calibration,
    CalibrationError,
    ForearmCalibration,
    calibrate,
    mean_rotation,
)
from services.arm_tracker.config import ArmTrackerConfig
from services.arm_tracker.forearm import calibrate_forearm, relative
from services.arm_tracker.pipeline import JointPipeline

# what each elbow–forearm method needs besides the three postures (cued movement windows)
WINDOWS_NEEDED = {"axxb": (), "posture": (), "functional": ("flexion", "twist"), "combined": ("twist",)}


class ArmTrackerService(Service[ArmTrackerConfig]):
    name = "arm_tracker"
    config_type = ArmTrackerConfig

    def start(self) -> None:
        c = self.config
        self._lock = threading.Lock()
        self._headers: dict[str, Header] = {}  # each segment's newest sample's header
        self._rotations: dict[str, np.ndarray] = {}  # quat_to_matrix of each segment's newest sample
        self._received_ns: dict[str, int] = {}  # when each segment's newest sample arrived (our clock)
        keep = int(c.capture_window_s * c.imu_rate_hz)
        self._history = {s: collections.deque(maxlen=max(keep, 1)) for s in SEGMENTS}
        self._captured: dict[int, dict[str, np.ndarray]] = {}
        # synchronised ticks (upper arm, forearm, hand), for the elbow's posture and movement windows
        self._ticks: collections.deque = collections.deque(
            maxlen=max(int(c.window_history_s * c.imu_rate_hz), 1)
        )
        self._posture_ticks: dict[int, list[tuple[np.ndarray, ...]]] = {}
        self._windows: dict[str, list[tuple[np.ndarray, ...]]] = {}
        self.refused: str | None = None  # the last calibration refusal, until one succeeds
        self._last_published_ns = 0
        self._stale: list[str] = list(SEGMENTS)
        self.calibration: Calibration | None = None
        self.pipeline: JointPipeline | None = None
        self._load_calibration()
        self._pub = self.bus.publisher(streams.JOINT_TARGET)
        self.bus.subscribe(streams.IMU_FRAME, self._on_frame)
        for seg in SEGMENTS:
            self.bus.subscribe(streams.IMU.at(seg), self._on_imu)
        self.bus.subscribe(streams.CUE, self._on_cue, sporadic=True)
        self.bus.answer("calibrate", self._ctl_calibrate)
        self.bus.answer("calibration", lambda _r: self._calibration_report())

    # -- calibration ----------------------------------------------------------------------------
    def _load_calibration(self) -> None:
        path = Path(self.config.calibration_file)
        if not path.exists():
            self.log.info("no calibration yet (%s): waiting for the calibration postures", path)
            return
        try:
            cal = Calibration.from_json(json.loads(path.read_text()))
        except (CalibrationError, json.JSONDecodeError) as e:
            self.log.warning("ignoring calibration file %s: %s", path, e)
            return
        if cal.method != self.config.calibration_method:
            self.log.warning(
                "ignoring calibration file %s: made with %s, configured %s; waiting for the calibration",
                path,
                cal.method,
                self.config.calibration_method,
            )
            return
        self._use(cal)
        self.log.info("loaded calibration from %s", path)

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
            keep = self._history["forearm"].maxlen or 1
            self._posture_ticks[posture] = list(self._ticks)[-keep:]
        self.log.info("captured calibration posture %d", posture)
        return self._solve_when_ready() or {"captured": True, "postures": sorted(self._captured)}

    def _on_cue(self, cue: CalibrationCue) -> None:
        if cue.window:
            self._capture_window(cue.window, cue.window_s)
        else:
            self._capture(cue.posture)

    def _capture_window(self, name: str, seconds: float) -> dict:
        """Keep the synchronised ticks of a calibration movement that has just ended."""
        n = round(seconds * self.config.imu_rate_hz)
        with self._lock:
            ticks = list(self._ticks)[-n:] if n > 0 else []
        if len(ticks) < max(n // 2, 3):
            self.bus.counters.add("capture_refused")
            self.log.warning(
                "calibration movement %r not captured: %d synchronised samples of the %d asked for",
                name,
                len(ticks),
                n,
            )
            return {"captured": False, "error": f"{len(ticks)} synchronised samples of the {n} asked for"}
        self._windows[name] = ticks
        self.log.info("captured calibration movement %r (%.1f s)", name, len(ticks) / self.config.imu_rate_hz)
        return self._solve_when_ready() or {"captured": True, "windows": sorted(self._windows)}

    def _solve_when_ready(self) -> dict | None:
        needed = WINDOWS_NEEDED[self.config.calibration_method]
        missing = [w for w in needed if w not in self._windows]
        if len(self._captured) == 3 and not missing:
            return self._solve()
        if len(self._captured) == 3:
            self.log.info(
                "three postures captured; %s calibration waits for the %s movement(s) (cued by a scenario "
                "that has them, e.g. reach_grasp_lift_functional)",
                self.config.calibration_method,
                " and ".join(missing),
            )
        return None

    def _elbow(self) -> ForearmCalibration:
        """The elbow–forearm pair from posture 0 (neutral), posture 1 (bent) and the windows."""
        parts = {"neutral": self._posture_ticks.get(0, []), "bent": self._posture_ticks.get(1, [])}
        parts |= {w: self._windows.get(w, []) for w in ("flexion", "twist")}
        if not parts["neutral"]:
            raise CalibrationError("no synchronised samples of posture 0 (neutral) for the elbow calibration")
        ticks, slices, at = [], {}, 0
        for name, part in parts.items():
            slices[name] = slice(at, at + len(part)) if part else None
            ticks += part
            at += len(part)
        S_u, S_f, S_h = (np.array([t[k] for t in ticks]) for k in range(3))
        up = np.asarray(self.config.neutral_forearm_axis_world, dtype=float)
        return calibrate_forearm(
            self.config.calibration_method,
            relative(S_u, S_f),
            S_f,
            self.config.imu_rate_hz,
            neutral=slices["neutral"],
            world_up=up / np.linalg.norm(up),
            bent=slices["bent"],
            flexion_window=slices["flexion"],
            twist_window=slices["twist"],
            S_distal=S_h,
        )

    def _solve(self) -> dict:
        postures = [self._captured[k] for k in sorted(self._captured)]
        self._captured.clear()
        try:
            cal = calibrate(postures)
            if self.config.calibration_method != "axxb":
                cal.elbow = self._elbow()
        except CalibrationError as e:
            self.bus.counters.add("calibration_rejected")
            self.refused = f"{self.config.calibration_method}: {e}"
            self.log.warning("calibration rejected (%s)", self.refused)
            return {"calibrated": False, "method": self.config.calibration_method, "error": str(e)}
        finally:
            self._windows.clear()
            self._posture_ticks.clear()
        self.refused = None
        self._use(cal)
        path = Path(self.config.calibration_file)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(cal.to_json(), indent=2))
        self.bus.counters.add("calibrations")
        self.log.info(
            "calibrated (%s): condition %s, residual %s%s (saved to %s)",
            cal.method,
            cal.condition,
            cal.residual_deg,
            f", elbow {cal.elbow.quality}" if cal.elbow is not None else "",
            path,
        )
        return {"calibrated": True, **cal.to_json()}

    def _ctl_calibrate(self, request: dict) -> dict:
        if "posture" in request:
            return self._capture(int(request["posture"]))
        if request.get("reset"):
            self._captured.clear()
            self._windows.clear()
            self._posture_ticks.clear()
            return {"reset": True}
        return {"error": 'send {"posture": k} while the operator holds posture k (k = 0, 1, 2)'}

    def _calibration_report(self) -> dict:
        if self.calibration is None:
            return {
                "calibrated": False,
                "method": self.config.calibration_method,
                "captured": sorted(self._captured),
                "windows": sorted(self._windows),
                "refused": self.refused,
            }
        return {"calibrated": True, **self.calibration.to_json()}

    # -- tracking -------------------------------------------------------------------------------
    def _on_imu(self, msg: ImuSample) -> None:
        R = quat_to_matrix(msg.quat_wxyz)
        with self._lock:
            self._take(msg.segment, R, msg.header)
            out = self._tick()
        if out is not None:
            self._publish(*out)

    def _on_frame(self, frame: ImuFrame) -> None:
        rotations = [(r.segment, quat_to_matrix(r.quat_wxyz)) for r in frame.readings]
        with self._lock:
            for segment, R in rotations:
                self._take(segment, R, frame.header)
            out = self._tick()
        if out is not None:
            self._publish(*out)

    def _take(self, segment: str, R: np.ndarray, header: Header) -> None:
        """One segment's newest orientation (under the lock)."""
        self._headers[segment] = header
        self._rotations[segment] = R
        self._received_ns[segment] = self.bus.clock()  # staleness is judged on our clock
        self._history[segment].append(R)

    def _tick(self) -> tuple[np.ndarray, np.ndarray, list[Header]] | None:
        """The joint targets once every segment of a new tick is in (under the lock), else None."""
        if len(self._headers) < len(SEGMENTS):
            return None
        stamps = [h.stamp_ns for h in self._headers.values()]
        newest = max(stamps)
        if newest <= self._last_published_ns or newest - min(stamps) > self.config.sync_tolerance_ms * 1e6:
            return None  # wait for the rest of this tick
        self._last_published_ns = newest
        S = dict(self._rotations)  # each converted once, as it arrived
        self._ticks.append((S["upper_arm"], S["forearm"], S["hand"]))
        if self.pipeline is None or self._stale:
            return None
        q, clamped = self.pipeline(S)
        # a frame's four segments share one header: derive from it once
        headers = list({id(h): h for h in self._headers.values()}.values())
        return q, clamped, headers

    def _publish(self, q: np.ndarray, clamped: np.ndarray, headers: list[Header]) -> None:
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
            needed = WINDOWS_NEEDED[self.config.calibration_method]
            waits = "the three calibration postures" + (
                f" and the {' and '.join(needed)} movements" if needed else ""
            )
            out.append(f"uncalibrated ({self.config.calibration_method}): waiting for {waits}")
        if self.refused:
            out.append(f"calibration refused: {self.refused}")
        if self._stale:
            out.append(f"stale input: {', '.join(self._stale)}")
        return out

    def gauges(self) -> dict[str, float]:
        now = self.bus.clock()
        age = [now - t for t in self._received_ns.values()]
        return {"max_input_age_ms": max(age) / 1e6 if age else -1.0}
