"""The prosthesis part of the main job's report: force tracking while the grasp was tracked.

Two comparisons: each finger's true force against its target (the force law's error), and the
hand's true grasp force against the operator's true grasp force at the source time of the sEMG it
was computed from (the whole chain: sEMG → force estimate → target → LIA + MPC → object; with the
default k_p = 1 the two should match). The latter twice: while every finger of the grasp tracks
(`operator_tracking`), and over every state with a fresh intent once the first target was set
(`chain`: approaches and releases count, as an operator would feel them), with the hand's targets
against the operator beside it (k_p × the sEMG estimate, rate-limited and clamped): the estimate's
share of the error, the rest being the force control's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from common import keys, streams
from common.mcap_io import McapReader, of_streams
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
    chain: list[tuple[int, float]] = []  # the same over every state with a fresh intent
    asked: list[tuple[int, float]] = []  # (source stamp, the targets' sum) on the same states
    engaged = False
    for m in McapReader(recording).messages(
        only=of_streams(streams.TRUTH_HAND.name, streams.PROSTHESIS_STATE.name)
    ):
        stream = keys.stream_of(m.key)[1]
        if stream == streams.TRUTH_HAND.name:
            hand: HandTruth = m.decode()
            for h in hand.samples():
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
        engaged = engaged or any(gripping)
        if s.hand_mode == "tracking" and s.header.origin:
            pair = (min(o.stamp_ns for o in s.header.origin), float(sum(s.true_force_n)))
            if tracking:
                grasps.append(pair)
            if engaged:
                chain.append(pair)
                asked.append((pair[0], float(sum(s.target_n))))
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
    whole = operator_tracking(np.array(truth_t), np.array(truth_f), chain)
    if whole:
        whole["note"] = "every state with a fresh intent from the first target on, approaches included"
        whole["target"] = operator_tracking(np.array(truth_t), np.array(truth_f), asked)
        whole["target"]["note"] = "the targets' sum (k_p × intent, rate-limited, clamped) vs the operator's"
        out["chain"] = whole
    return {"prosthesis": out}


LAGS_MS = np.arange(0.0, 1000.0 + 1e-9, 10.0)  # the lags searched for the best alignment


def operator_tracking(truth_t: np.ndarray, truth_f: np.ndarray, grasps: list[tuple[int, float]]) -> dict:
    """The hand's true grasp force against the operator's at each state's sEMG source time:
    RMSE, r² (1 − SSE/SS of the operator's force) and the lag: the delay of the operator's
    force that correlates best with the hand's (0–1 s, 10 ms steps), with r² at that lag."""
    if not len(truth_t) or not grasps:
        return {}
    src = np.array([g[0] for g in grasps])
    hand = np.array([g[1] for g in grasps])

    def operator_at(t_ns: np.ndarray) -> np.ndarray:
        return truth_f[np.clip(np.searchsorted(truth_t, t_ns, side="right") - 1, 0, len(truth_t) - 1)]

    operator = operator_at(src)
    e = hand - operator
    out = {"rmse_n": float(np.sqrt(np.mean(e**2))), "mean_error_n": float(e.mean()),
           "mean_operator_n": float(operator.mean()), "samples": len(e), "r2": r2(operator, hand),
           "note": "hand's true grasp force vs the operator's true force at the sEMG's source time (k_p = 1)"}  # fmt: skip
    corr = [correlation(operator_at(src - round(lag * 1e6)), hand) for lag in LAGS_MS]
    if np.isfinite(corr).any():
        best = int(np.nanargmax(corr))
        out["lag_ms"] = float(LAGS_MS[best])
        out["r2_at_lag"] = r2(operator_at(src - round(LAGS_MS[best] * 1e6)), hand)
    return out


def r2(truth: np.ndarray, estimate: np.ndarray) -> float:
    spread = float(np.sum((truth - truth.mean()) ** 2))
    return float(1.0 - np.sum((estimate - truth) ** 2) / spread) if spread > 0 else float("nan")


def correlation(a: np.ndarray, b: np.ndarray) -> float:
    if len(a) < 2 or a.std() == 0 or b.std() == 0:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])
