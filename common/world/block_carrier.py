"""The closed-loop operator's Box and Block mode: what a person does with the box (pure, no bus).

From the blocks it sees (robot/state's object positions, seen `perception_delay_s` late with
`perception_noise_m` of noise), it picks the next block (`next_block`), plans its carry
(common/world/blocks.py: above it, down, pinch, lift over the partition, release) and turns each
waypoint into an arm posture (inverse kinematics, the palm turned as in the main job's pinch).
Each waypoint becomes a goal for the closed-loop operator, which reaches it as it reaches any
target: minimum-jerk sub-movements toward where it sees the robot must go, corrected until the
seen posture is within the waypoint's tolerance (or it gives up waiting after `waypoint_max_s`).
Only the first waypoint of a carry waits for a reaction time (the block has to be seen and
chosen); the rest are a planned sequence. After the release it looks: a block that did not land
in the far compartment is tried again, at most `attempts` times.
"""

from __future__ import annotations

from dataclasses import dataclass

import msgspec
import numpy as np

from common.kinematics import site_pose
from common.world.blocks import (
    BoxAndBlocks,
    Posture,
    carry_config,
    carry_palm,
    carry_postures,
    carry_waypoints,
    next_block,
)
from common.world.scenario import load_scenario

PINCH_REACH = ("reach_grasp_lift", "pinch_reach")  # the main job's pinch: its palm is the carry's


class BbtOperatorConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """The operator's Box and Block mode (`follow = "bbt"`)."""

    bbt_scale: float = 1.0  # the box (common/world/blocks.py `box_for_scale`): the robot's
    perception_noise_m: float = 0.003  # reading a block's position off the screen
    tolerance_rad: float = 0.025  # a waypoint is reached when every seen joint is this close ("above")
    air_tolerance_rad: float = 0.05  # ... in the air, away from the blocks (approach, lift, over, lower)
    grip_tolerance_rad: float = (
        0.007  # ... and this close for "down", where the pinch closes (0.012: 1.3 cm off live)
    )
    waypoint_max_s: float = 3.0  # then it moves on anyway (a person does not wait for ever)
    grip_s: float = 0.9  # pinch → lift: the effort's ramp and the fingers' closing
    release_s: float = 0.5  # open → the next block
    look_s: float = 0.4  # after the release: look where the block went
    force_n: float = 5.0  # the pinch's effort (the main job's pinch)
    attempts: int = 2  # a block not landed in the far compartment is tried this often
    # a block in the hand is moved no faster than this (a 17 cm lift at the operator's natural
    # pace took 0.3 s live, and the block slipped out); by reference 1 s moves carried 5 of 9
    carry_move_s: float = 1.0
    max_offset_rad: float = 0.15  # how far it aims past a waypoint to make up for what it sees


@dataclass
class Step:
    """One goal of a carry as the operator gives it to itself."""

    posture: Posture
    joint_rad: np.ndarray  # where the arm should be (a gesture step: where it already is)
    tolerance_rad: float
    move_s: float | None = None  # the move's duration (None: the operator's natural pace)


class BlockCarrier:
    """Turns what is seen of the box into the closed-loop operator's goals, one at a time."""

    def __init__(self, cfg: BbtOperatorConfig, box: BoxAndBlocks, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.box = box
        self.carry = carry_config(box)
        self._rng = rng
        phase = next(p for p in load_scenario(PINCH_REACH[0]).phases if p.name == PINCH_REACH[1])
        self.q_pinch = np.asarray(phase.posture_rad, dtype=float)
        self.palm = carry_palm(site_pose(self.q_pinch)[1], self.carry)
        self.block: str | None = None
        self.steps: list[Step] = []
        self.k = 0
        self.step_since_s = 0.0
        self.tries: dict[str, int] = {}
        self.given_up: set[str] = set()
        self._released_s: float | None = None

    def _plan(self, objects: dict[str, np.ndarray], q_seen: np.ndarray) -> bool:
        name = next_block(objects, self.box, self.given_up)
        if name is None:
            return False
        seen = objects[name] + self.cfg.perception_noise_m * self._rng.standard_normal(3)
        postures = carry_postures(carry_waypoints(seen, self.box, self.carry), self.palm, self.q_pinch)
        steps, q = [], q_seen
        for p in postures:
            q = p.joint_rad if p.joint_rad is not None else q
            tol = {"down": self.cfg.grip_tolerance_rad, "above": self.cfg.tolerance_rad}.get(
                p.name, self.cfg.air_tolerance_rad
            )
            holding = p.gesture == "pinch" and p.joint_rad is not None
            steps.append(Step(p, np.asarray(q, dtype=float), tol, self.cfg.carry_move_s if holding else None))
        self.block, self.steps, self.k = name, steps, 0
        self.tries[name] = self.tries.get(name, 0) + 1
        if self.tries[name] >= self.cfg.attempts:
            self.given_up.add(name)
        return True

    def _done(self, now_s: float, q_seen: np.ndarray, qd_seen: np.ndarray, settle: float) -> bool:
        """Whether the current step is done, from what is seen now."""
        step, cfg = self.steps[self.k], self.cfg
        waited = now_s - self.step_since_s
        if step.posture.joint_rad is None:
            return waited >= (cfg.grip_s if step.posture.gesture == "pinch" else cfg.release_s)
        if waited >= cfg.waypoint_max_s:
            return True
        close = np.abs(step.joint_rad - q_seen).max() < step.tolerance_rad
        return bool(close and np.abs(qd_seen).max() < settle)

    def next_goal(self, now_s: float, q_seen: np.ndarray, qd_seen: np.ndarray,
                  objects: dict[str, np.ndarray], settle: float) -> tuple[Step, bool] | None:  # fmt: skip
        """The step to do now, once it changes (with whether it is a new carry's first, which
        waits for a reaction time); None: carry on with the current one, or nothing left."""
        if self.steps and self.k < len(self.steps):
            if not self._done(now_s, q_seen, qd_seen, settle):
                return None
            self.k += 1
            self.step_since_s = now_s
            if self.k < len(self.steps):
                return self.steps[self.k], False
            self._released_s = now_s
            return None
        if self._released_s is not None:  # look where it went before choosing the next
            if now_s - self._released_s < self.cfg.look_s:
                return None
            if self.block is not None and self.box.far_side(objects.get(self.block, np.zeros(3))):
                self.given_up.add(self.block)
            self._released_s = None
        if not self._plan(objects, q_seen):
            return None
        self.step_since_s = now_s
        return self.steps[0], True
