from __future__ import annotations

from common.service import ServiceConfig


class ProsthesisConfig(ServiceConfig):
    rate_hz: float = 100.0  # force control period 10 ms (Wu & Wu)
    mode: str = "mpc"  # mpc | admittance | pid; switch at run time with ctl/prosthesis/mode
    object: str = "sponge"  # sponge | cotton_doll | silica_gel_column | empty_bottle
    max_intent_age_ms: float = 150.0  # older intent: hold the current grip
    k_p: float = 1.0  # grasp force = k_p · intent force, shared by the grasp's fingers
    hand_limit_n: float = 10.0  # per finger, whatever the object
    target_rate_n_s: float = 10.0  # how fast a finger's target may change: a jump in intent must not crush
    seed: int = 0
