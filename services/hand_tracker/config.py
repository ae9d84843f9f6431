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
    vote: int = 5  # majority vote over this many decisions
    max_input_age_ms: float = 100.0  # older sEMG: publish nothing, mark degraded
    warmup_s: float = 0.3  # no intents until the feature windows are full
