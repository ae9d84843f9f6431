"""The prosthesis part of the main job's report: force tracking while the grasp was tracked.

Two comparisons: each finger's true force against its target (the force law's error), and the
hand's true grasp force against the operator's true grasp force at the source time of the sEMG it
was computed from (the whole chain: sEMG → force estimate → target → LIA + MPC → object; with the
default k_p = 1 the two should match).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from common import keys, streams
from common.mcap_io import McapReader
from common.messages import HandTruth, ProsthesisState


def prosthesis_report(recording: str | Path) -> dict:
    """RMSE of the true finger forces against their targets on fingers in `track`, per mode, and of
    the true grasp force against the operator's while every finger of the grasp tracks."""
    errors: dict[str, list[float]] = {}
    states = 0
    faults: set[str] = set()
    truth_t: list[int] = []
    truth_f: list[float] = []
    grasps: list[tuple[int, float]] = []  # (source stamp, true grasp force)
    for m in McapReader(recording).messages():
        stream = keys.stream_of(m.key)[1]
        if stream == streams.TRUTH_HAND.name:
            h: HandTruth = m.decode()
            truth_t.append(h.header.stamp_ns)
            truth_f.append(h.force_n)
            continue
        if stream != streams.PROSTHESIS_STATE.name:
            continue
        s: ProsthesisState = m.decode()
        states += 1
        faults.update(f for f in s.flags if f.startswith("sensor"))
        gripping = [t > 0 for t in s.target_n]
        for phase, target, truth in zip(s.phases, s.target_n, s.true_force_n, strict=False):
            if phase == "track" and target > 0:
                errors.setdefault(s.mode, []).append(truth - target)
        tracking = any(gripping) and all(p == "track" for p, g in zip(s.phases, gripping, strict=False) if g)
        if tracking and s.hand_mode == "tracking" and s.header.origin:
            grasps.append((min(o.stamp_ns for o in s.header.origin), float(sum(s.true_force_n))))
    if not states:
        return {}
    per_mode = {
        mode: {"rmse_n": float(np.sqrt(np.mean(np.square(e)))), "samples": len(e)}
        for mode, e in errors.items()
    }
    out = {"states": states, "force_tracking": per_mode, "flags": sorted(faults),
           "note": "true finger force vs per-finger target, fingers in contact (track phase)"}  # fmt: skip
    operator = operator_tracking(np.array(truth_t), np.array(truth_f), grasps)
    if operator:
        out["operator_tracking"] = operator
    return {"prosthesis": out}


def operator_tracking(truth_t: np.ndarray, truth_f: np.ndarray, grasps: list[tuple[int, float]]) -> dict:
    """The hand's true grasp force against the operator's at each state's sEMG source time."""
    if not len(truth_t) or not grasps:
        return {}
    src = np.array([g[0] for g in grasps])
    hand = np.array([g[1] for g in grasps])
    idx = np.clip(np.searchsorted(truth_t, src, side="right") - 1, 0, len(truth_t) - 1)
    operator = truth_f[idx]
    e = hand - operator
    return {"rmse_n": float(np.sqrt(np.mean(e**2))), "mean_error_n": float(e.mean()),
            "mean_operator_n": float(operator.mean()), "samples": len(e),
            "note": "hand's true grasp force vs the operator's true force at the sEMG's source time (k_p = 1)"}  # fmt: skip
