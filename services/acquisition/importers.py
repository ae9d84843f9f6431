"""`myolink data import`: the shared real datasets into the interchange format (docs/architecture.md, "Recording").

Each importer handles the defects its README lists; the output goes wherever the user says
(never into the repository: the data's licences do not allow that).
"""

from __future__ import annotations

import csv
import hashlib
import re
from pathlib import Path

import numpy as np

from common.dataset import save_recording
from services.acquisition.arm_importers import import_arm_imu_s2s


def fsr_counts_to_newton(counts: np.ndarray) -> np.ndarray:
    """The dataset author's FSR calibration: V = counts·5/1023, F = 0.9719V³ + 2.0156V² + 12.813V."""
    v = np.asarray(counts, dtype=np.float64) * 5.0 / 1023.0
    return 0.9719 * v**3 + 2.0156 * v**2 + 12.813 * v


def import_grip_force(src: Path, dest: Path) -> list[Path]:
    """grip-force-myo-fsr: Myo 8 ch at 200 Hz with FSR force.

    Raw recordings get their force in newtons; the four stored normalised (v1, v3, v4, v9) keep a
    0..1 force (`force_units = "normalized"`). Identical arrays (v10_2 = v10, v10_3 = v8 in the
    originals) are imported once. The force is an Arduino 20 Hz signal held to 200 Hz: kept as is.
    """
    groups: dict[str, str] = {}
    table = src / "recordings.csv"
    if table.exists():
        with open(table) as f:
            groups = {row["recording"]: row.get("group_assumed", "") for row in csv.DictReader(f)}
    seen: dict[str, str] = {}
    out = []
    for f in sorted((src / "npz").glob("*.npz")):
        with np.load(f, allow_pickle=False) as z:
            emg, force = z["emg"], z["force"]
            normalized = bool(z["normalized"]) if "normalized" in z.files else False
            fs = float(z["fs"]) if "fs" in z.files else 200.0
        digest = hashlib.sha1(emg.tobytes() + force.tobytes()).hexdigest()
        if digest in seen:
            continue
        seen[digest] = f.stem
        force_n = force.astype(np.float64) if normalized else fsr_counts_to_newton(force)
        out.append(
            save_recording(
                dest / f"{f.stem}.npz",
                emg,
                fs,
                force=force_n,
                label=np.str_("power"),
                group=np.str_(groups.get(f.stem, re.sub(r"_\d+$", "", f.stem))),
                units=np.str_("normalized" if normalized else "myo_counts"),
                force_units=np.str_("normalized" if normalized else "N"),
            )
        )
    return out


GESTURE_3DC = {"neutral_rest": "rest", "power_grip": "power", "open_hand": "open",
               "chuck_grip_tripod": "tripod", "pinch_grip": "pinch"}  # fmt: skip
_KEY_3DC = re.compile(r"^(?P<set>train|test)_rep(?P<rep>\d+)_c(?P<cls>\d+)_(?P<name>.+)$")


def import_gestures_3dc(src: Path, dest: Path) -> list[Path]:
    """gestures-3dc: 3DC armband, 10 ch at 1000 Hz; one file per (participant, set, repetition, class)."""
    out = []
    for f in sorted(src.glob("Participant*.npz")):
        participant = f.stem.replace("Participant", "P")
        with np.load(f, allow_pickle=False) as z:
            fs = float(z["fs"]) if "fs" in z.files else 1000.0
            for key in sorted(z.files):
                m = _KEY_3DC.match(key)
                if not m:
                    continue
                label = GESTURE_3DC.get(m["name"], m["name"])
                name = f"{participant}_{m['set']}_rep{m['rep']}_{label}"
                out.append(
                    save_recording(
                        dest / f"{name}.npz",
                        z[key],
                        fs,
                        label=np.str_(label),
                        group=np.str_(participant),
                        units=np.str_("3dc_counts"),
                        set=np.str_(m["set"]),
                        rep=np.int64(int(m["rep"])),
                    )
                )
    return out


IMPORTERS = {
    "grip-force-myo-fsr": import_grip_force,
    "gestures-3dc": import_gestures_3dc,
    "arm-imu-s2s": import_arm_imu_s2s,
}


def import_dataset(src: str | Path, dest: str | Path, kind: str | None = None) -> list[Path]:
    src, dest = Path(src), Path(dest)
    kind = kind or src.name
    if kind not in IMPORTERS:
        raise ValueError(f"no importer for {kind!r}; known: {', '.join(IMPORTERS)} (use --kind)")
    if not src.is_dir():
        raise ValueError(f"{src}: no such dataset folder")
    files = IMPORTERS[kind](src, dest)
    if not files:
        raise ValueError(f"{src}: nothing to import (is this a {kind} folder?)")
    return files
