from __future__ import annotations

from typing import Literal

import msgspec

from common.service import ServiceConfig
from common.world.closed_loop import HOME_POSTURE_RAD


class FittsConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """A 1-D Fitts' law task on one robot joint (the cursor), as Scheme & Englehart 2013 ran
    theirs on a myoelectric cursor: reciprocal targets D apart, W wide, dwell to select."""

    joint: int = 3  # the elbow
    distances_deg: list[float] = msgspec.field(default_factory=lambda: [15.0, 30.0, 45.0])
    widths_deg: list[float] = msgspec.field(default_factory=lambda: [5.0, 10.0])
    dwell_s: float = 0.5
    timeout_s: float = 6.0


class TacConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Target Achievement Control (Simon et al. 2011): a target posture of several joints, each
    within a tolerance, held for the dwell."""

    joints: list[int] = msgspec.field(
        default_factory=lambda: [0, 1, 3]
    )  # shoulder yaw, shoulder pitch, elbow
    distance_deg: float = 20.0  # each joint's target offset from home, random sign
    tolerance_deg: float = 6.0
    dwell_s: float = 1.0
    timeout_s: float = 10.0


class MotionConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """The Motion Test (Kuiken et al. 2009): a cued gesture, done when the decoder has output it
    `correct_needed` times; selection time = first correct decision."""

    gestures: list[str] = msgspec.field(default_factory=lambda: ["power", "pinch", "open"])
    correct_needed: int = 10
    # the hand tracker decides once per sEMG block (5 ms at 5-sample blocks) but sends an intent
    # only when it changes: each intent stands for every decision until the next one
    decision_period_ms: float = 5.0
    max_intent_age_ms: float = 150.0  # no intent for this long: no decisions (as the actuators judge it)
    timeout_s: float = 5.0
    force_n: float = 8.0


class BbtConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """The Box and Block Test (Mathiowetz et al. 1985) in the robot's scene: blocks carried over
    the partition in `duration_s`, counted from the blocks' positions on robot/state."""

    duration_s: float = 60.0
    # the box, as the robot builds it (robot.bbt_scale; `myolink eval bbt` sets both)
    scale: float = 1.0


class TrialsConfig(ServiceConfig):
    rate_hz: float = 100.0
    task: Literal["fitts", "tac", "motion", "bbt"] = "fitts"
    seed: int = 0
    n_trials: int = 0  # 0: as many as fit before the run ends
    # the test starts once the robot's arm has tracked for this long (the operator's calibration
    # and its move home come first)
    warmup_s: float = 3.0
    rest_s: float = 1.0  # between trials: a rest cue (trial −1), nothing scored
    home_posture_rad: list[float] = msgspec.field(default_factory=lambda: list(HOME_POSTURE_RAD))
    out: str = "trials.json"  # per-trial rows and the task's metrics, written at the end (embedded: the run's folder)
    fitts: FittsConfig = msgspec.field(default_factory=FittsConfig)
    tac: TacConfig = msgspec.field(default_factory=TacConfig)
    motion: MotionConfig = msgspec.field(default_factory=MotionConfig)
    bbt: BbtConfig = msgspec.field(default_factory=BbtConfig)
