"""Training data and model fitting for the hand tracker (pure, no bus).

The cued protocol (docs/algorithms.md): the gestures in random order, each held 3 s then 3 s of rest,
three repetitions. With the synthetic operator the session runs offline in a second; against a
live or replayed stream `myolink train gesture --live` shows the same cues and records.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.hand_tracker.augment import DEFAULT_AUGMENTATION, Augmentation, augmented
from services.hand_tracker.elm import ExtremeLearningMachine
from services.hand_tracker.features import features_of, gesture_rows
from services.hand_tracker.force import CompensatedLog
from services.hand_tracker.models import ForceModel, GestureModel
from services.hand_tracker.onset import FAST_FRACTION, fit_change_threshold

GRASPS = ("power", "pinch")
SETTLE_S = 0.3  # the first 300 ms after a cue are left out of training: the muscles are still changing


@dataclass
class Cue:
    gesture: str
    start_s: float
    hold_s: float
    force_n: float = 0.0


def cued_protocol(classes=("power", "pinch", "open"), hold_s: float = 3.0, rest_s: float = 3.0, reps: int = 3,
                  seed: int = 0, force_range: dict | None = None) -> list[Cue]:  # fmt: skip
    rng = np.random.default_rng(seed)
    force_range = force_range or {"power": (6.0, 25.0), "pinch": (3.0, 11.0)}
    cues, t = [], rest_s
    for _ in range(reps):
        for g in rng.permutation(list(classes)):
            lo, hi = force_range.get(str(g), (0.0, 0.0))
            cues.append(Cue(str(g), t, hold_s, float(rng.uniform(lo, hi)) if hi else 0.0))
            t += hold_s + rest_s
    return cues


def protocol_scenario(cues: list[Cue], rest_s: float = 3.0):
    from common.world.scenario import Phase, Scenario

    phases = [Phase(name="rest_0", duration_s=cues[0].start_s, gesture="rest")]
    for i, c in enumerate(cues):
        phases.append(Phase(name=f"cue_{i}_{c.gesture}", duration_s=c.hold_s, gesture=c.gesture, force_n=c.force_n,
                            force_ramp_s=0.6))  # fmt: skip
        phases.append(Phase(name=f"rest_{i + 1}", duration_s=rest_s, gesture="rest"))
    return Scenario(name="cued_protocol", phases=phases)


@dataclass
class Session:
    emg: np.ndarray  # (N, C)
    rate_hz: float
    labels: np.ndarray  # (N,) cue label per sample
    force: np.ndarray  # (N,) true force (synthetic) or nan
    settled: np.ndarray  # (N,) bool: at least SETTLE_S after the last cue change


def synthetic_session(seed: int = 0, n_channels: int = 8, rate_hz: float = 1000.0, scenario=None,
                      **synthetic_overrides) -> Session:  # fmt: skip
    from common.world.operator import SyntheticConfig, SyntheticOperator

    cfg = SyntheticConfig(seed=seed, loop=False)
    cfg.emg.n_channels, cfg.emg.rate_hz = n_channels, rate_hz
    for k, v in synthetic_overrides.items():
        setattr(cfg.emg, k, v)
    sc = scenario or protocol_scenario(cued_protocol(seed=seed))
    op = SyntheticOperator(cfg, scenario=sc)
    n = int(op.script.total_s * rate_hz)
    emg = np.concatenate([op.advance(100)[0] for _ in range(n // 100)])
    t = np.arange(len(emg)) / rate_hz
    st = op.script.evaluate(t)
    labels = np.array([sc.phases[k].gesture for k in st.phase_index])
    since = t - op.script.starts[st.phase_index]
    return Session(emg, rate_hz, labels, st.force_n, since >= SETTLE_S)


# Chosen together on the 3DC validation split and the synthetic session (docs/hand_tracker.md,
# "Gesture features", "Faster decisions, 2" and "3"): log-MAV + log-WL gained 0.02 over log-MAV
# alone; 20 RBF units per class gained 0.002-0.006 over 10 (40: nothing more). The 50 ms window
# (25 ms while the pattern changes) with a vote of 4 decisions (hand_tracker.vote) is more accurate
# on validation than 30 ms with a vote of 5 (0.782 / 0.831 vs 0.763 / 0.796, decisions 5 ms apart)
# and decides as soon (synthetic p50 26.5-29 ms).
HIDDEN_PER_CLASS = 20
DEFAULT_GESTURE_FEATURES = "mav_wl"
DECISION_WINDOW_S = 0.05


def fit_gesture(s: Session, window_s: float = DECISION_WINDOW_S, hop_s: float = 0.01, hidden_per_class: int = HIDDEN_PER_CLASS,
                seed: int = 0, features: str = DEFAULT_GESTURE_FEATURES,
                augmentation: Augmentation = DEFAULT_AUGMENTATION) -> GestureModel:  # fmt: skip
    """The ELM on the settled rows of a cued session, with gain / shift copies (augment.py)."""
    fast_s = FAST_FRACTION * window_s
    f = features_of(s.emg.astype(np.float64), s.rate_hz, mav_s=window_s, fast_mav_s=fast_s,
                    with_wl=features == "mav_wl")  # fmt: skip
    idx = np.arange(round(window_s * s.rate_hz), len(s.emg), max(1, round(hop_s * s.rate_hz)))
    idx = idx[s.settled[idx]]
    X = gesture_rows(f, features)[idx]
    y = s.labels[idx]
    elm = ExtremeLearningMachine(hidden_per_class, seed).fit(*augmented(X, y, s.emg.shape[1], augmentation))
    change = fit_change_threshold(X, gesture_rows(f, features, fast=True)[idx], elm.scale)
    activity = f.mav[idx].sum(axis=1)
    rest, active = activity[y == "rest"], activity[y != "rest"]
    # gate between the loudest rest and the quietest activity (geometric middle of the two); a
    # session without rest (one grasp, as the Myo + FSR squeezes) never gates to rest
    if not len(active):
        threshold = np.inf
    elif not len(rest):
        threshold = 0.0
    else:
        threshold = float(np.sqrt(np.percentile(rest, 99) * np.percentile(active, 2)))
    return GestureModel(
        elm, s.emg.shape[1], s.rate_hz, window_s, threshold, fast_s, change, features, augmentation
    )


def fit_force(s: Session) -> ForceModel:
    env = features_of(s.emg.astype(np.float64), s.rate_hz).envelope
    per_grasp = {}
    for g in GRASPS:
        sel = s.labels == g
        if not sel.any():
            continue
        m = CompensatedLog(window=max(3, round(0.05 * s.rate_hz)))
        m.fit(env[sel], s.force[sel])
        m.dead_zone = float(np.percentile(env[s.labels == "rest"], 95)) if (s.labels == "rest").any() else 0.0
        m.f_max = 35.0 if g == "power" else 15.0
        per_grasp[g] = m
    return ForceModel(per_grasp, s.emg.shape[1], s.rate_hz)
