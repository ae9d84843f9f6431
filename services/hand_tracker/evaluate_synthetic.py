"""The hand tracker on the synthetic operator: accuracy, decision delay, and the fatigue hold.

Models are trained on a cued-protocol session (seed A) and scored on the main scenario
(seed B), block by block through the same IntentDecoder the service runs.
"""

from __future__ import annotations

import numpy as np

from services.hand_tracker.decoder import IntentDecoder
from services.hand_tracker.training import fit_force, fit_gesture, synthetic_session


def evaluate_synthetic(train_seed: int = 1, test_seed: int = 2, block: int = 5, stable: int = 3,
                       adaptive_window: bool = True) -> dict:  # fmt: skip
    from common.world.scenario import load_scenario
    from services.hand_tracker.force import Logarithmic

    train = synthetic_session(seed=train_seed)
    gesture, force = fit_gesture(train), fit_force(train)
    test = synthetic_session(seed=test_seed, scenario=load_scenario("reach_grasp_lift"))
    dec = IntentDecoder(gesture, force, adaptive_window=adaptive_window)
    n = len(test.emg) // block
    out_g, out_f, t_idx = [], [], []
    for i in range(n):
        it = dec(test.emg[i * block : (i + 1) * block])
        out_g.append(it.gesture)
        out_f.append(it.force_n)
        t_idx.append((i + 1) * block - 1)
    t_idx = np.array(t_idx)
    truth = test.labels[t_idx]
    settled = test.settled[t_idx]
    pred = np.array(out_g)
    accuracy = float(np.mean(pred[settled] == truth[settled]))
    # decision delay: each gesture onset → first of `stable` consecutive correct decisions
    changes = np.flatnonzero(truth[1:] != truth[:-1]) + 1
    delays = []
    for c in changes:
        for j in range(c, min(c + 400, len(pred) - stable)):
            if np.all(pred[j : j + stable] == truth[c]):
                delays.append((t_idx[j] - t_idx[c]) / test.rate_hz * 1e3)
                break
    # fatigue hold: the last 10 s of the 15 s constant-force hold
    from common.world.scenario import Script

    script = Script(load_scenario("reach_grasp_lift"), loop=False)
    k = [p.name for p in script.scenario.phases].index("hold_constant")
    t = t_idx / test.rate_hz
    hold = (t > script.starts[k + 1] - 10.0) & (t < script.starts[k + 1])
    f_true = test.force[t_idx][hold]
    f_comp = np.array(out_f)[hold]
    # the uncompensated log model on the same envelope, same grasp parameters
    from services.hand_tracker.features import features_of

    env = features_of(test.emg.astype(np.float64), test.rate_hz).envelope[t_idx][hold]
    base = force.per_grasp["power"].base
    f_log = np.clip(Logarithmic(base.a, base.c, base.x_floor).curve(env), 0, 35.0)
    d = np.array(delays)
    return {
        "accuracy": accuracy,
        "accuracy_note": "decisions at least 300 ms after a cue change",
        "decision_delay_ms": {"p50": float(np.median(d)), "p95": float(np.percentile(d, 95)), "n": len(d)},
        "steady_error_pct": {
            "log_compensated": float(100 * np.mean(np.abs(f_comp - f_true)) / np.mean(f_true)),
            "log": float(100 * np.mean(np.abs(f_log - f_true)) / np.mean(f_true)),
            "held_force_n": float(np.mean(f_true)),
        },
    }
