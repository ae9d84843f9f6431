"""The prosthesis part of the main job's report: force tracking while the grasp was tracked."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from common import keys, streams
from common.mcap_io import McapReader
from common.messages import ProsthesisState


def prosthesis_report(recording: str | Path) -> dict:
    """RMSE of the true finger forces against their targets on fingers in `track`, per mode."""
    errors: dict[str, list[float]] = {}
    states = 0
    faults: set[str] = set()
    for m in McapReader(recording).messages():
        if keys.stream_of(m.key)[1] != streams.PROSTHESIS_STATE.name:
            continue
        s: ProsthesisState = m.decode()
        states += 1
        faults.update(f for f in s.flags if f.startswith("sensor"))
        for phase, target, truth in zip(s.phases, s.target_n, s.true_force_n, strict=False):
            if phase == "track" and target > 0:
                errors.setdefault(s.mode, []).append(truth - target)
    if not states:
        return {}
    per_mode = {
        mode: {"rmse_n": float(np.sqrt(np.mean(np.square(e)))), "samples": len(e)}
        for mode, e in errors.items()
    }
    return {"prosthesis": {"states": states, "force_tracking": per_mode, "flags": sorted(faults),
                           "note": "true finger force vs per-finger target, fingers in contact (track phase)"}}  # fmt: skip
