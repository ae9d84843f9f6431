"""arm-imu-s2s (`myolink data import --kind arm-imu-s2s`): IMUs on thorax, upper arm and forearm with
an optical reference, into the arm-recording format (docs/arm_recordings.md).

Layout, for any participant P<nnn>: `raw/P<nnn>_<trial>_Report2.txt` (IMU fusion quaternions),
`raw/P<nnn>_<trial>_Report3.txt` (marker clusters sharing each IMU's axes), optionally
`omc/P<nnn>_<trial>_OMC_IK_results.mot` (OpenSim IK angles, degrees, any subset of columns) and
`P<nnn>_event_dict.txt` (a Python dict literal of event times). A trial without a `.mot` is
imported without a reference (tracked, not scored).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import numpy as np

from common.arm_dataset import ArmEvent, ArmRecording, save_arm_recording

IMU_SEGMENTS = {"IMU1": "torso", "IMU2": "upper_arm", "IMU3": "forearm"}
POSTURE_WINDOW_S = 1.0  # the event dict gives one time per posture: take 1 s centred on it
# the study's postures (its README): neutral = arm hanging, elbow 0° by definition, forearm in
# mid position; "Alt" = elbow flexed to 90°. The third (Alt2) has no documented joint angles.
KNOWN_POSTURES_RAD = {
    "N": {"elbow": 0.0, "forearm_pronation": 0.0},
    "Alt": {"elbow": np.pi / 2, "forearm_pronation": 0.0},
}
# das3's columns → our joint names and the sign that makes them ours (elbow: flexion positive;
# pronation positive, as ISB for a right arm). PS_y's direction is not stated in the data's
# README: one comparison on P001 (r = -0.98 against our ISB pronation with the sign flipped)
# fixed it as "grows with pronation". A sign, not a fitted value; check it on a left arm.
REFERENCE_COLUMNS = {"EL_x": ("elbow", 1.0), "PS_y": ("forearm_pronation", 1.0)}
WORLD_UP = (0.0, 1.0, 0.0)  # The MotionMonitor's world: y up (the forearm hangs along -y)
NEUTRAL_EVENT = "N_self"  # the study's zero: every reference angle is taken relative to it
_REPORT = re.compile(r"^(?P<group>P\d{3})_(?P<trial>.+)_Report2\.txt$")


def read_report(path: Path) -> dict[str, np.ndarray]:
    """A MotionMonitor report: header lines, then `Sample #` and tab-separated columns."""
    lines = path.read_text().splitlines()
    try:
        head = next(k for k, line in enumerate(lines) if line.startswith("Sample #"))
    except StopIteration:
        raise ValueError(f"{path.name}: no 'Sample #' header line: not a MotionMonitor report") from None
    cols = [c.strip() for c in lines[head].split("\t") if c.strip()]
    rows = [line.split("\t")[: len(cols)] for line in lines[head + 1 :] if line.strip()]
    data = np.array([[float(x) if x.strip() else np.nan for x in r] for r in rows])
    out = {}
    for imu, segment in IMU_SEGMENTS.items():
        names = [f"{imu}_Q{i}" for i in range(4)]
        if all(n in cols for n in names):
            out[segment] = data[:, [cols.index(n) for n in names]]
    return out


def read_mot(path: Path) -> dict[str, np.ndarray]:
    lines = path.read_text().splitlines()
    try:
        end = next(k for k, line in enumerate(lines) if line.strip() == "endheader")
    except StopIteration:
        raise ValueError(f"{path.name}: no 'endheader' line: not an OpenSim .mot file") from None
    cols = lines[end + 1].split()
    data = np.loadtxt(lines[end + 2 :], ndmin=2)
    return {c: data[:, i] for i, c in enumerate(cols)}


def _fill_nan_rows(q: np.ndarray) -> np.ndarray:
    """The reports' last row may be NaN: hold the previous sample (the format wants finite data)."""
    q = q.copy()
    for k in range(len(q)):
        if not np.isfinite(q[k]).all():
            q[k] = q[k - 1] if k > 0 else np.array([1.0, 0, 0, 0])
    return q


def _events(times: dict[str, object]) -> list[ArmEvent]:
    events = []
    for name, value in times.items():
        t = float(value)
        if name.endswith("_self") or name.endswith("_asst"):
            base = name.rsplit("_", 1)[0]
            half = POSTURE_WINDOW_S / 2
            events.append(
                ArmEvent(name, "posture", t - half, t + half, dict(KNOWN_POSTURES_RAD.get(base, {})))
            )
        elif name.endswith("_start") and f"{name[:-6]}_end" in times:
            kind = name[:-6]
            joints = {"FE": ["elbow"], "PS": ["forearm_pronation"]}.get(kind, [])
            events.append(ArmEvent(kind, "movement", t, float(times[f"{kind}_end"]), joints=joints))
        elif not name.endswith("_end"):
            events.append(ArmEvent(name, "mark", t, t))
    return events


def _reference(
    mot: dict[str, np.ndarray], n: int, neutral: ArmEvent | None, fs: float
) -> dict[str, np.ndarray]:
    ref = {}
    for column, (joint, sign) in REFERENCE_COLUMNS.items():
        if column not in mot:
            continue
        deg = np.full(n, np.nan)
        m = min(n, len(mot[column]))
        deg[:m] = mot[column][:m]
        if neutral is not None:  # the model's elbow reads ~20° when straight: zero at the neutral posture
            k0, k1 = round(neutral.t_start_s * fs), round(neutral.t_end_s * fs)
            deg = deg - np.nanmean(deg[k0:k1])
        ref[joint] = sign * np.deg2rad(deg)
    return ref


def import_arm_imu_s2s(src: Path, dest: Path) -> list[Path]:
    out = []
    for report2 in sorted((src / "raw").glob("P*_Report2.txt")):
        m = _REPORT.match(report2.name)
        if not m:
            continue
        group, trial = m["group"], m["trial"]
        imu = read_report(report2)
        n = len(next(iter(imu.values())))
        report3 = report2.with_name(f"{group}_{trial}_Report3.txt")
        clusters = read_report(report3) if report3.exists() else {}
        dict_file = src / f"{group}_event_dict.txt"
        times = ast.literal_eval(dict_file.read_text()).get(trial, {}) if dict_file.exists() else {}
        events = _events(times)
        fs = 100.0
        neutral = next((e for e in events if e.name == NEUTRAL_EVENT), None)
        mot = src / "omc" / f"{group}_{trial}_OMC_IK_results.mot"
        ref = _reference(read_mot(mot), n, neutral, fs) if mot.exists() else {}
        rec = ArmRecording(
            name=f"{group}_{trial}",
            fs=fs,
            quat={s: _fill_nan_rows(q) for s, q in imu.items()},
            cluster_quat={s: _fill_nan_rows(q[:n]) for s, q in clusters.items() if len(q) >= n},
            reference_rad=ref,
            events=events,
            world_up=np.array(WORLD_UP),
            group=group,
            trial=trial,
            side="right",
            source="arm-imu-s2s (mmcinnes123/S2S_Calibration_2024)",
        )
        out.append(save_arm_recording(dest / f"{group}_{trial}.npz", rec))
    return out
