"""`myolink eval arm --data DIR`: the arm tracker on real recordings (docs/arm_recordings.md).

Per trial: calibrate the elbow–forearm pair from the trial's own events with each method of
`forearm.py`, track the whole trial, and score elbow flexion and pronation against the optical
reference (already zeroed at the neutral posture by the importer): RMSE and Pearson r over the
trial and per event, the lag of the estimate behind the reference (velocity cross-correlation,
as `eval arm` measures delay), and RMSE/r once that lag is removed. The same table for the
marker-cluster orientations as sensor input (the perfect-IMU control), where the trial has them,
and for the IMUs with their heading drift against the clusters removed (`imu_drift_removed`: what
the drift costs each joint, measured; the clusters are an oracle no live set-up has). Per method,
the live path's mapping into the K-Arm (robot_mapping.py): its own error on the reference angles,
and the estimate as the robot receives it (clamped) against the reference.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from common.arm_dataset import ArmRecording
from common.rotations import exp_so3_many, log_so3, log_so3_many
from services.arm_tracker.calibration import CalibrationError, mean_rotation
from services.arm_tracker.evaluate import delay_ms
from services.arm_tracker.forearm import (
    ForearmCalibration,
    calibrate_forearm,
    calibrate_forearm_axxb,
    matrices,
    relative,
)
from services.arm_tracker.robot_mapping import mapping_error, to_robot

METHODS = ("axxb", "posture", "functional", "combined")
JOINTS = ("elbow", "forearm_pronation")  # the columns of ForearmCalibration.angles
NEUTRAL, BENT = "N_self", "Alt_self"
FLEXION_WINDOW, TWIST_WINDOW = "FE", "PS"


def _calibrate(method: str, rec: ArmRecording, S: dict[str, np.ndarray], M: np.ndarray) -> ForearmCalibration:
    if method == "axxb":
        postures, seen = [], []
        for e in rec.events_of("posture"):
            known = (e.joints_rad.get("elbow"), e.joints_rad.get("forearm_pronation"))
            if None in known or known in seen:  # a repeat of a held posture adds no rotation
                continue
            seen.append(known)
            sl = rec.samples(e)
            postures.append(
                (mean_rotation(list(S["upper_arm"][sl])), mean_rotation(list(S["forearm"][sl])), known)
            )
        return calibrate_forearm_axxb(
            [p[0] for p in postures], [p[1] for p in postures], [p[2] for p in postures]
        )
    neutral = rec.event(NEUTRAL)
    if neutral is None:
        raise CalibrationError(
            f"{method} calibration needs the neutral posture {NEUTRAL}: this trial has none"
        )

    def window(name: str) -> slice | None:
        e = rec.event(name)
        return rec.samples(e) if e is not None else None

    return calibrate_forearm(
        method,
        M,
        S["forearm"],
        rec.fs,
        neutral=rec.samples(neutral),
        world_up=rec.world_up,
        bent=window(BENT),
        flexion_window=window(FLEXION_WINDOW),
        twist_window=window(TWIST_WINDOW),
    )


def _shift(est: np.ndarray, ref: np.ndarray, lag: int) -> tuple[np.ndarray, np.ndarray]:
    """Align est[k + lag] with ref[k] (lag > 0: the estimate is late)."""
    if lag > 0:
        return est[lag:], ref[:-lag]
    if lag < 0:
        return est[:lag], ref[-lag:]
    return est, ref


def _scores(est: np.ndarray, ref: np.ndarray) -> dict[str, float]:
    ok = np.isfinite(est) & np.isfinite(ref)
    e, r = est[ok], ref[ok]
    if len(e) < 3:
        return {"rmse_deg": float("nan"), "r": float("nan")}
    rmse = float(np.rad2deg(np.sqrt(np.mean((e - r) ** 2))))
    corr = float(np.corrcoef(e, r)[0, 1]) if np.std(e) > 0 and np.std(r) > 0 else float("nan")
    return {"rmse_deg": rmse, "r": corr}


def affine_fit(est: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    """est ≈ gain·ref + offset (radians), least squares over the samples both have."""
    ok = np.isfinite(est) & np.isfinite(ref)
    if ok.sum() < 3 or np.std(ref[ok]) == 0:
        return float("nan"), float("nan")
    gain, offset = np.linalg.lstsq(np.column_stack([ref[ok], np.ones(ok.sum())]), est[ok], rcond=None)[0]
    return float(gain), float(offset)


def _affine(est: np.ndarray, ref: np.ndarray, fit: tuple[float, float]) -> dict:
    gain, offset = fit
    return {"gain": gain, "offset_deg": float(np.rad2deg(offset)), **_scores((est - offset) / gain, ref)}


def score_joint(est: np.ndarray, ref: np.ndarray, rec: ArmRecording) -> dict:
    ok = np.isfinite(ref)
    lag_ms = delay_ms(est[ok, None], ref[ok, None], rec.fs)
    lag = round(lag_ms * rec.fs / 1000.0)
    out = {"lag_ms": lag_ms, **_scores(est, ref)}
    # diagnostic, fitted on the reference itself: how much of the error is a gain and an offset
    out["affine_self"] = _affine(est, ref, affine_fit(est, ref))
    out |= {f"{k}_lag_removed": v for k, v in _scores(*_shift(est, ref, lag)).items()}
    phases = {}
    for e in rec.events:
        if e.kind == "mark":
            continue
        sl = rec.samples(e)
        idx = np.arange(len(est))[sl]
        shifted = np.clip(idx + lag, 0, len(est) - 1)
        phases[e.name] = _scores(est[sl], ref[sl]) | {
            f"{k}_lag_removed": v for k, v in _scores(est[shifted], ref[sl]).items()
        }
    out["phases"] = phases
    return out


def heading_drift_deg(S_imu: np.ndarray, S_cluster: np.ndarray, world_up: np.ndarray) -> dict[str, float]:
    """The IMU's heading against its marker cluster (the rotation vector of S_imu S_clusterᵀ along the
    world vertical), over the trial: its change is what the fusion's heading drift adds."""
    D = np.einsum("nij,nkj->nik", S_imu, S_cluster)
    yaw = np.rad2deg(np.unwrap([log_so3(R) @ world_up for R in D]))
    return {"start": float(yaw[0]), "end": float(yaw[-1]), "range": float(np.ptp(yaw))}


def remove_heading_drift(
    S_imu: np.ndarray, S_cluster: np.ndarray, world_up: np.ndarray, since: slice
) -> np.ndarray:
    """The IMU's orientations with its heading change against the cluster since `since` (the
    neutral posture, where the calibration is taken) turned back about the world vertical."""
    yaw = np.unwrap(log_so3_many(np.einsum("nij,nkj->nik", S_imu, S_cluster)) @ world_up)
    yaw -= np.mean(yaw[since])
    return exp_so3_many(np.outer(-yaw, world_up)) @ S_imu


def _drift_removed(rec: ArmRecording) -> dict[str, np.ndarray]:
    from common.rotations import matrix_to_quat

    neutral = rec.event(NEUTRAL)
    since = rec.samples(neutral) if neutral is not None else slice(0, 1)
    out = {}
    for s in ("upper_arm", "forearm"):
        S = remove_heading_drift(matrices(rec.quat[s]), matrices(rec.cluster_quat[s]), rec.world_up, since)
        out[s] = np.array([matrix_to_quat(R) for R in S])
    return out


def _robot(cal: ForearmCalibration, q: np.ndarray, rec: ArmRecording) -> dict:
    """The mapping's own error on the reference, and the clamped estimate the robot receives."""
    ref = np.column_stack([rec.reference_rad[j] for j in JOINTS])
    sent, _ = to_robot(q)
    return {
        "mapping_on_reference": mapping_error(cal, ref),
        "as_sent": {j: _scores(sent[:, k], ref[:, k]) for k, j in enumerate(JOINTS)},
    }


def evaluate_recording(rec: ArmRecording) -> tuple[dict, dict]:
    """Result (JSON-ready) and traces (for the plot) of one trial."""
    sources = {"imu": rec.quat}
    if {"upper_arm", "forearm"} <= set(rec.cluster_quat) and {"upper_arm", "forearm"} <= set(rec.quat):
        sources["cluster"] = rec.cluster_quat
        sources["imu_drift_removed"] = _drift_removed(rec)
    result: dict = {
        "trial": rec.name,
        "scored": [j for j in JOINTS if j in rec.reference_rad],
        "samples": rec.n_samples,
        "sources": {},
    }
    traces: dict = {"t_s": np.arange(rec.n_samples) / rec.fs, "reference": rec.reference_rad}
    for source, quats in sources.items():
        if not {"upper_arm", "forearm"} <= set(quats):
            raise CalibrationError(f"{rec.name}: needs upper_arm and forearm orientations ({source})")
        S = {s: matrices(q) for s, q in quats.items() if s in ("upper_arm", "forearm")}
        M = relative(S["upper_arm"], S["forearm"])
        per_method = {}
        for method in METHODS:
            try:
                cal = _calibrate(method, rec, S, M)
            except CalibrationError as e:
                per_method[method] = {"available": False, "reason": str(e)}
                continue
            q = cal.angles(M)
            if source != "imu_drift_removed":
                traces[(source, method)] = q
            per_method[method] = {
                "available": True,
                "calibration": cal.quality,
                "joints": {
                    j: score_joint(q[:, k], rec.reference_rad[j], rec)
                    for k, j in enumerate(JOINTS)
                    if j in rec.reference_rad
                },
            }
            if all(j in rec.reference_rad for j in JOINTS):
                per_method[method]["robot"] = _robot(cal, q, rec)
        result["sources"][source] = per_method
    if "cluster" in sources:
        result["heading_drift_deg"] = {
            s: heading_drift_deg(matrices(rec.quat[s]), matrices(rec.cluster_quat[s]), rec.world_up)
            for s in rec.quat
            if s in rec.cluster_quat
        }
    return result, traces


def held_out_affine(trials: list[tuple[ArmRecording, dict, dict]]) -> None:
    """Per trial, source and method: the estimate corrected by the gain and offset fitted on the
    participant's *other* trials (same source and method), scored against this trial's reference.
    A diagnostic of whether the proportional error is the person's and their mounts' (it carries
    over) or the trial's; it uses a reference, so it has no live counterpart. Adds `affine_held_out`
    to each joint's scores where another trial exists."""
    for rec, result, traces in trials:
        for other, _, other_traces in trials:
            if other is rec or other.group != rec.group:
                continue
            for key, q in traces.items():
                if not isinstance(key, tuple) or key not in other_traces:
                    continue
                source, method = key
                joints = result["sources"][source][method].get("joints", {})
                for k, j in enumerate(JOINTS):
                    if j not in joints or j not in other.reference_rad:
                        continue
                    fit = affine_fit(other_traces[key][:, k], other.reference_rad[j])
                    joints[j]["affine_held_out"] = {"from": other.name} | _affine(
                        q[:, k], rec.reference_rad[j], fit
                    )


def plot_recording(traces: dict, path: str | Path, title: str) -> Path:
    from common.plots import figure, save

    fig, axes = figure(len(JOINTS), 1, size=(11, 7))
    t = traces["t_s"]
    for k, (ax, joint) in enumerate(zip(axes[:, 0], JOINTS, strict=True)):
        if joint in traces["reference"]:
            ax.plot(t, np.rad2deg(traces["reference"][joint]), "k", lw=1.6, label="optical reference")
        for key, q in traces.items():
            if isinstance(key, tuple):
                ax.plot(
                    t,
                    np.rad2deg(q[:, k]),
                    lw=0.9,
                    ls="-" if key[0] == "imu" else ":",
                    label=f"{key[1]} ({key[0]})",
                )
        ax.set_ylabel(f"{joint} (°)")
    axes[0, 0].set_title(title)
    axes[0, 0].legend(loc="upper right", fontsize=7, ncol=2)
    axes[-1, 0].set_xlabel("time (s)")
    return save(fig, path)
