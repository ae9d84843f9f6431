"""sEMG blocks → hand intent, causally (pure): what the service runs on every block.

Gesture: log-MAV (+ log-WL, by the model's feature set) → ELM → majority vote, gated by an
activity threshold (below it: rest); each decision reads the model's window, or its half-length
one while the pattern changes (onset.py).
Force: the envelope through the current grasp's estimator, clamped to [0, f_max]; 0 unless the
gesture is a grasp. Channel health: a flat (dead) or saturated channel is reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from services.hand_tracker.features import FeatureStream
from services.hand_tracker.models import ForceModel, GestureModel
from services.hand_tracker.onset import change_distance
from services.hand_tracker.voting import MajorityVote

GRASP_FORCE_MAX_N = {"power": 35.0, "pinch": 15.0}


@dataclass
class Intent:
    gesture: str
    probabilities: dict[str, float]
    force_n: float
    estimator_state: str
    x_star: float | None


class ChannelMonitor:
    """Flat (std ≈ 0) or saturated (stuck at the stream's extreme) channels, judged once per second.

    Checking every block cost more than the rest of the decoder together, so blocks are
    collected and the verdict refreshed when a second's worth has arrived.
    """

    def __init__(
        self, rate_hz: float, n_channels: int, flat_std: float = 1e-6, saturated_fraction: float = 0.2
    ) -> None:
        self.n = max(1, int(rate_hz))
        self._blocks: list[np.ndarray] = []
        self._count = 0
        self.flat_std, self.saturated_fraction = flat_std, saturated_fraction
        self.flat: list[int] = []
        self.saturated: list[int] = []

    def __call__(self, block: np.ndarray) -> None:
        self._blocks.append(block)
        self._count += len(block)
        if self._count < self.n:
            return
        buf = np.concatenate(self._blocks)
        self._blocks, self._count = [], 0
        self.flat = [int(c) for c in np.flatnonzero(buf.std(axis=0) < self.flat_std)]
        peak = np.abs(buf).max(axis=0)
        at_peak = (np.abs(buf) >= 0.999 * peak[None, :]) & (peak[None, :] > 0)
        self.saturated = [int(c) for c in np.flatnonzero(at_peak.mean(axis=0) > self.saturated_fraction)]


class IntentDecoder:
    def __init__(
        self, gesture: GestureModel, force: ForceModel, vote: int = 4, adaptive_window: bool = True,
        vote_changing: int | None = None,
    ) -> None:  # fmt: skip
        self.gesture_model, self.force_model = gesture, force
        # a model without a change threshold (an older file) has no fast window to switch to
        self.adaptive = (
            adaptive_window and bool(gesture.fast_window_s) and np.isfinite(gesture.change_threshold)
        )
        fast_s = gesture.fast_window_s if self.adaptive else None
        self.features = FeatureStream(gesture.rate_hz, gesture.n_channels, mav_s=gesture.window_s,
                                      fast_mav_s=fast_s, with_wl=gesture.features == "mav_wl")  # fmt: skip
        self.vote = MajorityVote(vote, vote_changing)
        self.monitor = ChannelMonitor(gesture.rate_hz, gesture.n_channels)
        self._grasp: str | None = None

    def __call__(self, block: np.ndarray) -> Intent:
        self.monitor(block)
        f = self.features(block)
        elm = self.gesture_model.elm
        # the newest row's gesture_vector (log-MAV, + log-WL where the model reads it: with_wl above)
        x = self.features.newest_gesture_vector()
        changing = False  # the onset rule read the fast window (the vote may then count fewer)
        if self.adaptive:  # onset.choose_window for this one row
            fast = self.features.newest_gesture_vector(fast=True)
            if change_distance(x, fast, elm.scale) > self.gesture_model.change_threshold:
                x, changing = fast, True
        if np.exp(x[: self.gesture_model.n_channels]).sum() < self.gesture_model.rest_threshold:
            raw, probs = "rest", {c: float(c == "rest") for c in elm.classes}
        else:
            p = elm.probabilities(x)[0]
            raw, probs = elm.classes[int(np.argmax(p))], dict(zip(elm.classes, p.tolist(), strict=True))
        gesture = self.vote(raw, changing)
        force, state, x_star = 0.0, "", None
        est = self.force_model.per_grasp.get(gesture)
        if est is not None:
            if gesture != self._grasp:
                est.reset()
            out = est.estimate_from(f)
            force = float(out[-1])
            st = getattr(est, "state", None)
            if st is not None:
                state, x_star = st.state, st.x_star
        self._grasp = gesture if est is not None else None
        if not math.isfinite(force):
            force = 0.0
        force = min(max(force, 0.0), GRASP_FORCE_MAX_N.get(gesture, 0.0))
        return Intent(gesture, probs, force, state, x_star)
