"""`myolink eval arm`: calibration and tracking accuracy and delay on the synthetic operator.

Offline and deterministic: the operator is run in-process, postures are captured over the last
second of each calibration phase (as the live cue does), and each filter is scored against the
true joint angles after calibration: RMSE per joint, and delay as the lag that best aligns the
estimated joint velocities with the true ones (cross-correlation, sub-sample peak).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from common.arm_model import CALIBRATION_POSTURES_RAD, JOINT_LIMITS_RAD, SEGMENTS
from common.rotations import angle_between
from services.arm_tracker.calibration import calibrate, mean_rotation
from services.arm_tracker.filters import FILTERS
from services.arm_tracker.pipeline import JointPipeline

JOINT_NAMES = [
    "shoulder_yaw",
    "shoulder_pitch",
    "shoulder_roll",
    "elbow",
    "wrist_yaw",
    "wrist_pitch",
    "wrist_roll",
]


def delay_ms(estimate: np.ndarray, truth: np.ndarray, rate_hz: float, max_lag_s: float = 0.3) -> float:
    """Lag of `estimate` behind `truth` (n, joints), from the summed velocity cross-correlation."""
    de, dt = np.diff(estimate, axis=0), np.diff(truth, axis=0)
    max_lag = int(max_lag_s * rate_hz)
    n = len(dt)
    lags = np.arange(-max_lag, max_lag + 1)
    xc = np.array(
        [np.sum(de[lag:] * dt[: n - lag]) if lag >= 0 else np.sum(de[:lag] * dt[-lag:]) for lag in lags]
    )
    k = int(np.argmax(xc))
    frac = 0.0
    if 0 < k < len(lags) - 1:  # parabolic peak: sub-sample resolution at 100 Hz
        y0, y1, y2 = xc[k - 1], xc[k], xc[k + 1]
        denom = y0 - 2 * y1 + y2
        frac = 0.5 * (y0 - y2) / denom if denom != 0 else 0.0
    return float((lags[k] + frac) * 1000.0 / rate_hz)


def evaluate_arm(
    seconds: float = 60.0, seed: int = 0, scenario: str = "reach_grasp_lift"
) -> tuple[dict, dict]:
    from tqdm import tqdm

    from common.world.operator import SyntheticConfig, SyntheticOperator

    op = SyntheticOperator(SyntheticConfig(seed=seed, scenario=scenario, loop=True))
    frames = []
    steps = int(seconds * op.emg_rate_hz / 10)
    for _ in tqdm(range(steps), desc="synthetic operator", unit="blk", mininterval=1.0, leave=False):
        frames += op.advance(10)[1]
    captured = []
    calib_end = 0.0
    for k in range(len(CALIBRATION_POSTURES_RAD)):
        phase = [f for f in frames if f.phase == f"calibration_{k}" and f.t_s < op.script.total_s]
        end = phase[-1].t_s
        window = [f for f in phase if f.t_s > end - 1.0]
        captured.append({s: mean_rotation([f.sensors[s][0] for f in window]) for s in SEGMENTS})
        calib_end = max(calib_end, end)
    cal = calibrate(captured)
    calib_err = {s: float(np.rad2deg(angle_between(cal.X[s], op.mounts[s]))) for s in SEGMENTS}
    calib_err["forearm_wrist"] = float(np.rad2deg(angle_between(cal.forearm_wrist, op.mounts["forearm"])))
    run = [f for f in frames if f.t_s > calib_end]
    truth = np.clip(np.array([f.q_true for f in run]), JOINT_LIMITS_RAD[:, 0], JOINT_LIMITS_RAD[:, 1])
    result = {
        "seconds": seconds,
        "seed": seed,
        "calib_error_deg": {"max": max(calib_err.values()), **calib_err},
        "calib_condition": cal.condition,
        "calib_residual_deg": cal.residual_deg,
        "filters": {},
    }
    traces = {"t_s": np.array([f.t_s for f in run]), "truth": truth}
    for name in FILTERS:
        pipe = JointPipeline(cal, name, op.imu_rate_hz)
        est = np.array([pipe({s: f.sensors[s][0] for s in SEGMENTS})[0] for f in run])
        err = np.rad2deg(est - truth)
        rmse = np.sqrt((err**2).mean(axis=0))
        result["filters"][name] = {
            "joint_rmse_deg": {
                "mean": float(rmse.mean()),
                **{j: float(v) for j, v in zip(JOINT_NAMES, rmse, strict=True)},
            },
            "delay_ms": delay_ms(est, truth, op.imu_rate_hz),
        }
        traces[name] = est
    # the flat keys, for our filter
    ours = result["filters"]["one_euro"]
    result["joint_rmse_deg"] = ours["joint_rmse_deg"]
    result["delay_ms"] = {name: f["delay_ms"] for name, f in result["filters"].items()}
    return result, traces


def plot_tracking(traces: dict, path: str | Path) -> Path:
    from common.plots import figure, save

    fig, axes = figure(4, 1, size=(10, 9))
    t = traces["t_s"]
    for ax, j in zip(axes[:, 0], [1, 3, 4, 5], strict=True):
        ax.plot(t, np.rad2deg(traces["truth"][:, j]), "k", lw=1.5, label="true human angle")
        ax.plot(t, np.rad2deg(traces["lowpass"][:, j]), lw=1, label="10 Hz low-pass (paper)")
        ax.plot(t, np.rad2deg(traces["one_euro"][:, j]), lw=1, label="One-Euro (ours)")
        ax.set_ylabel(f"{JOINT_NAMES[j]} (°)")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time (s)")
    return save(fig, path)
