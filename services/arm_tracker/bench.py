"""`myolink bench arm`: the arm tracker's CPU per IMU sample, through the service as it runs live,
and a digest of its joint targets.

The synthetic operator's four IMU streams (100 Hz each, the reach-grasp-lift scenario after its
calibration postures, calibrated offline as `eval arm` does) are encoded once, then delivered to
an ArmTrackerService on a FakeBus, which runs the real codec and checks; only the deliveries are
timed (process_time). Two code versions that print the same digest computed the same joint
targets to the bit. Only APIs older versions have too are used, so the file can be run against
another checkout: `PYTHONPATH=<checkout> python services/arm_tracker/bench.py --json`.
`--frames` delivers each tick as one `sensors/imus` frame instead of four per-segment samples
(the same digest: the same targets), still counted per IMU sample (four a frame).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

CALIBRATION_S = 15.0  # the scenario's three postures end before this


def operator_ticks(
    seconds: float, seed: int = 0, as_frames: bool = False
) -> tuple[list[tuple[int, list[bytes]]], dict]:
    """(stamp, the four encoded ImuSamples, or one ImuFrame) per tick after the calibration, and
    its calibration."""
    from common.arm_model import CALIBRATION_POSTURES_RAD, SEGMENTS
    from common.messages import Header, ImuSample, encode
    from common.world.operator import SyntheticConfig, SyntheticOperator
    from services.arm_tracker.calibration import calibrate, mean_rotation

    op = SyntheticOperator(SyntheticConfig(seed=seed, loop=True))
    frames = []
    for _ in range(int((CALIBRATION_S + seconds) * op.emg_rate_hz / 10)):
        frames += op.advance(10)[1]
    captured, end_s = [], 0.0
    for k in range(len(CALIBRATION_POSTURES_RAD)):
        phase = [f for f in frames if f.phase == f"calibration_{k}"]
        window = [f for f in phase if f.t_s > phase[-1].t_s - 1.0]
        captured.append({s: mean_rotation([f.sensors[s][0] for f in window]) for s in SEGMENTS})
        end_s = max(end_s, phase[-1].t_s)
    ticks = []
    for f in frames:
        if end_s < f.t_s <= end_s + seconds:
            stamp = 10**12 + round(f.t_s * 1e9)
            if as_frames:
                from common.messages import ImuFrame, ImuReading

                parts = [
                    ImuReading(segment=s, quat_wxyz=q.tolist())
                    for s, q in zip(SEGMENTS, f.quat_wxyz, strict=True)
                ]
                ticks.append((stamp, [encode(ImuFrame(header=Header(stamp_ns=stamp), readings=parts))]))
                continue
            msgs = [
                encode(ImuSample(header=Header(stamp_ns=stamp), segment=s, quat_wxyz=q.tolist()))
                for s, q in zip(SEGMENTS, f.quat_wxyz, strict=True)
            ]
            ticks.append((stamp, msgs))
    return ticks, calibrate(captured).to_json()


def run_arm_bench(seconds: float = 30.0, repeats: int = 3, frames: bool = False) -> dict:
    """CPU µs per IMU sample delivered to the service (median of repeats), and the targets' digest."""
    from common import streams
    from common.arm_model import SEGMENTS
    from common.testing import FakeBus
    from services.arm_tracker.config import ArmTrackerConfig
    from services.arm_tracker.service import ArmTrackerService

    ticks, calibration = operator_ticks(seconds, as_frames=frames)
    imu = [streams.IMU_FRAME] if frames else [streams.IMU.at(s) for s in SEGMENTS]
    per_sample_us, digests, targets = [], set(), 0
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "calibration.json"
        path.write_text(json.dumps(calibration))
        for _ in range(repeats):
            bus = FakeBus(service="arm_tracker")
            svc = ArmTrackerService(ArmTrackerConfig(calibration_file=str(path)), bus)
            svc.start()
            cpu = 0.0
            for stamp, msgs in ticks:
                bus.clock.ns = stamp
                svc.step(stamp)  # the watchdog: not timed
                t0 = time.process_time()
                for stream, payload in zip(imu, msgs, strict=True):
                    bus.inject(stream, payload)
                cpu += time.process_time() - t0
            per_sample_us.append(cpu * 1e6 / (len(ticks) * len(SEGMENTS)))
            out = bus.published(streams.JOINT_TARGET)
            targets = len(out)
            h = hashlib.sha256()
            for t in out:
                h.update(np.array(t.joint_rad).tobytes() + np.array(t.clamped).tobytes())
            digests.add(h.hexdigest()[:16])
    return {
        "seconds": seconds,
        "imu_messages": "frames" if frames else "per_segment",
        "imu_samples": len(ticks) * len(SEGMENTS),
        "joint_targets": targets,
        "repeats": repeats,
        "cpu_us_per_imu_sample": round(statistics.median(per_sample_us), 1),
        "cpu_us_per_imu_sample_all": [round(x, 1) for x in per_sample_us],
        "digest": sorted(digests),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=30.0)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--frames", action="store_true", help="one sensors/imus frame per tick")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    result = run_arm_bench(args.seconds, args.repeats, args.frames)
    print(json.dumps(result) if args.json else "\n".join(f"{k}: {v}" for k, v in result.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
