"""The arm-recording interchange format (docs/arm_recordings.md): one `.npz` per trial.

Shared by acquisition (its importers write it) and the arm tracker (`eval arm --data` reads it).
Keys: `fs`; per segment `quat_<segment>` (N, 4) w-x-y-z sensor-to-world, optional
`gyro_<segment>` (N, 3) rad/s, `accel_<segment>` (N, 3) m/s², `cluster_quat_<segment>` (N, 4)
(a drift-free optical orientation sharing the sensor's axes: the perfect-IMU control); `world_up`
(3,) the world frame's vertical (the fusions differ: z up, or y up for The MotionMonitor); optional
`ref_<joint>` (N,) radians in our joint convention (NaN where unknown); `events` (JSON text);
scalars `group`, `trial`, `side`, `source`. Every problem is reported with the file's name.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from common.errors import UserError

# human joint angles a reference may hold: the 7-joint names of common/arm_model.py where they
# apply, plus the forearm's pronation–supination (a rotation inside our rigid forearm link)
REFERENCE_JOINTS = ("elbow", "forearm_pronation")
EVENT_KINDS = ("posture", "movement", "mark")


class ArmDatasetError(UserError, ValueError):
    pass


@dataclass
class ArmEvent:
    """A named span of the trial: a held posture (with the joint angles it stands for, where
    known), a movement window (with the joints it exercises), or a bare time mark."""

    name: str
    kind: str
    t_start_s: float
    t_end_s: float
    joints_rad: dict[str, float] = field(default_factory=dict)  # posture: known angles
    joints: list[str] = field(default_factory=list)  # movement: the joints it moves

    def to_json(self) -> dict:
        return {
            "name": self.name,
            "kind": self.kind,
            "t_start_s": self.t_start_s,
            "t_end_s": self.t_end_s,
            "joints_rad": self.joints_rad,
            "joints": self.joints,
        }


@dataclass
class ArmRecording:
    name: str
    fs: float
    quat: dict[str, np.ndarray]  # segment → (N, 4) w-x-y-z, sensor-to-world
    gyro: dict[str, np.ndarray] = field(default_factory=dict)
    accel: dict[str, np.ndarray] = field(default_factory=dict)
    cluster_quat: dict[str, np.ndarray] = field(default_factory=dict)
    reference_rad: dict[str, np.ndarray] = field(default_factory=dict)
    events: list[ArmEvent] = field(default_factory=list)
    world_up: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    group: str = ""
    trial: str = ""
    side: str = ""
    source: str = ""

    @property
    def n_samples(self) -> int:
        return int(next(iter(self.quat.values())).shape[0])

    def event(self, name: str) -> ArmEvent | None:
        return next((e for e in self.events if e.name == name), None)

    def events_of(self, kind: str) -> list[ArmEvent]:
        return [e for e in self.events if e.kind == kind]

    def samples(self, event: ArmEvent) -> slice:
        return slice(max(0, round(event.t_start_s * self.fs)), round(event.t_end_s * self.fs))


def save_arm_recording(path: str | Path, rec: ArmRecording) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, np.ndarray] = {"fs": np.float64(rec.fs)}
    for prefix, d in (
        ("quat", rec.quat),
        ("gyro", rec.gyro),
        ("accel", rec.accel),
        ("cluster_quat", rec.cluster_quat),
    ):
        arrays |= {f"{prefix}_{s}": np.asarray(a, np.float64) for s, a in d.items()}
    arrays |= {f"ref_{j}": np.asarray(a, np.float64) for j, a in rec.reference_rad.items()}
    arrays["world_up"] = np.asarray(rec.world_up, np.float64)
    arrays["events"] = np.str_(json.dumps([e.to_json() for e in rec.events]))
    for key in ("group", "trial", "side", "source"):
        arrays[key] = np.str_(getattr(rec, key))
    np.savez(p, **arrays)
    return p


def _prefixed(z: np.lib.npyio.NpzFile, prefix: str) -> dict[str, np.ndarray]:
    return {k[len(prefix) :]: np.asarray(z[k]) for k in z.files if k.startswith(prefix)}


def load_arm_recording(path: str | Path) -> ArmRecording:
    p = Path(path)
    name = p.name
    try:
        with np.load(p, allow_pickle=False) as z:
            if "fs" not in z.files:
                raise ArmDatasetError(f"{name}: no 'fs' (sampling rate) entry")
            quat = {k: v for k, v in _prefixed(z, "quat_").items()}
            cluster = _prefixed(z, "cluster_quat_")
            rec = ArmRecording(
                name=p.stem,
                fs=float(z["fs"]),
                quat=quat,
                gyro=_prefixed(z, "gyro_"),
                accel=_prefixed(z, "accel_"),
                cluster_quat=cluster,
                reference_rad=_prefixed(z, "ref_"),
                world_up=np.asarray(z["world_up"], np.float64)
                if "world_up" in z.files
                else np.array([0.0, 0.0, 1.0]),
                events=[ArmEvent(**e) for e in json.loads(str(z["events"]))] if "events" in z.files else [],
                **{k: str(z[k]) if k in z.files else "" for k in ("group", "trial", "side", "source")},
            )
    except FileNotFoundError:
        raise ArmDatasetError(f"{name}: no such file ({p})") from None
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, TypeError) as e:
        if isinstance(e, ArmDatasetError):
            raise
        raise ArmDatasetError(f"{name}: not a readable arm recording ({type(e).__name__}: {e})") from None
    _validate(rec, name)
    return rec


def _validate(rec: ArmRecording, name: str) -> None:
    if not rec.quat:
        raise ArmDatasetError(f"{name}: no 'quat_<segment>' arrays: not an arm recording")
    if not (np.isfinite(rec.fs) and rec.fs > 0):
        raise ArmDatasetError(f"{name}: fs must be a positive rate in Hz, got {rec.fs}")
    n = rec.n_samples
    for prefix, d, width in (
        ("quat", rec.quat, 4),
        ("cluster_quat", rec.cluster_quat, 4),
        ("gyro", rec.gyro, 3),
        ("accel", rec.accel, 3),
    ):
        for s, a in d.items():
            if a.shape != (n, width):
                raise ArmDatasetError(f"{name}: {prefix}_{s} must be ({n}, {width}), got {a.shape}")
    for j, a in rec.reference_rad.items():
        if a.shape != (n,):
            raise ArmDatasetError(f"{name}: ref_{j} must have one value per sample ({n}), got {a.shape}")
    if rec.world_up.shape != (3,) or not np.isclose(np.linalg.norm(rec.world_up), 1.0, atol=1e-3):
        raise ArmDatasetError(f"{name}: world_up must be a unit 3-vector, got {rec.world_up}")
    for e in rec.events:
        if e.kind not in EVENT_KINDS:
            raise ArmDatasetError(
                f"{name}: event {e.name!r} has kind {e.kind!r}; known: {', '.join(EVENT_KINDS)}"
            )


def list_arm_recordings(folder: str | Path) -> list[Path]:
    p = Path(folder)
    if p.is_file():
        return [p]
    if not p.is_dir():
        raise ArmDatasetError(f"{p}: no such arm-recording folder or file")
    files = sorted(p.glob("*.npz"))
    if not files:
        raise ArmDatasetError(
            f"{p}: no .npz arm recordings in this folder (import them with `myolink data import`)"
        )
    return files
