from __future__ import annotations

from typing import Literal

from common.service import ServiceConfig
from services.robot.assistant import AssistantRules


class RobotConfig(ServiceConfig):
    # the world on the table: the main job's ("default") or the Box and Block Test's box with its
    # blocks ("box_and_blocks", `myolink eval bbt`; put lab_assistant off there)
    scene: Literal["default", "box_and_blocks"] = "default"
    # with scene "box_and_blocks": 1.0 the standard box; any other the box's footprint × this, the
    # variant fitted to this hand (common/world/blocks.py `box_for_scale`; `myolink eval bbt`
    # sets the operator's and the trials' to the same)
    bbt_scale: float = 1.0
    rate_hz: float = 1000.0  # physics and the joint servos (in MuJoCo), 1 ms per step
    # physics steps per wake-up of the loop (Python's share: inputs, setpoints, the grasp force
    # loop): 2 → the loop steps at 500 Hz; 1 is the old 1 kHz Python loop
    steps_per_wake: int = 2
    # a new joint target or hand intent is taken at the next 1 ms step instead of waiting for
    # the batch to fill: the loop then wakes every 1 ms, and a wake-up with nothing new and fewer
    # than steps_per_wake steps owed returns at once (it costs a clock read, not a tick's work)
    express_inputs: bool = True
    state_rate_hz: float = 100.0
    scene_rate_hz: float = 20.0  # robot/scene: body poses for viewers (Foxglove's 3D panel)
    max_target_age_ms: float = 100.0  # older joint targets: hold position and damp
    max_intent_age_ms: float = 150.0  # older intent while holding: keep at least f_min_n
    f_min_n: float = 2.0  # minimum holding force (docs/algorithms.md)
    k_h: float = 1.0  # desired grasp force = k_h · intent force
    force_rate_n_s: float = 40.0  # how fast the applied grasp force may change (smooth recovery)
    recovery_s: float = 0.5  # after stale intent while holding: a release must persist this long
    # the lab assistant (assistant.py) puts displaced objects back on their marks between
    # trials, once the hand has left them; false leaves the world as the robot left it
    lab_assistant: bool = True
    assistant_round_s: float = 1.0  # how often it looks
    assistant_clear_m: float = 0.25  # the palm at least this far from the object

    def assistant_rules(self) -> AssistantRules:
        return AssistantRules(clear_m=self.assistant_clear_m)
