from __future__ import annotations

from common.service import ServiceConfig


class HandTrackerConfig(ServiceConfig):
    rate_hz: float = 20.0  # watchdog loop; intents are computed per sEMG block as it arrives
    gesture_model: str = "runs/models/gesture.json"
    force_model: str = "runs/models/force.json"  # .json: compensated log per grasp; .npz: the TCN
    # neither model file there at start: train both on a synthetic cued session (~6 s) and save
    # them, as `myolink train` would (false: a missing model is an error, exit 2)
    train_if_missing: bool = True
    n_channels: int = 8  # the models must be trained for this many channels
    # majority vote over this many decisions (5 ms apart at 5-sample blocks; ties go to the newest).
    # Chosen with the window on 3DC validation + the synthetic session (docs/hand_tracker.md,
    # "Faster decisions, 3"): 4 with the 50 ms window is more accurate than 5 with 30 ms and as fast;
    # 3 decides another 0-5 ms sooner for less accuracy, 5 is 5 ms slower a change
    vote: int = 4
    # read the half-length MAV window while the sEMG pattern changes (onset.py): decisions 8-15 ms
    # sooner after a change on the synthetic operator for -0.002 validation accuracy; false: the
    # model's window only (the decoder before 2026-12-18)
    adaptive_window: bool = True
    max_input_age_ms: float = 100.0  # older sEMG: publish nothing, mark degraded
    warmup_s: float = 0.3  # no intents until the feature windows are full
    # send-on-delta (common/send_on_delta.py): an intent leaves when the gesture or the estimator's
    # state changes, when the force moves by more than this since the last one sent, or after the
    # heartbeat; at rest and in steady holds most blocks repeat the last intent (0: every block)
    intent_deadband_n: float = 0.05
    intent_heartbeat_ms: float = 40.0  # well under the receivers' max_intent_age_ms (150)
