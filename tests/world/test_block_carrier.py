"""The closed-loop operator's Box and Block mode (pure): it plans a carry of the block it sees,
steps through it only as it sees the robot get there, and looks where the block went."""

from __future__ import annotations

import numpy as np

from common.world.block_carrier import BbtOperatorConfig, BlockCarrier
from common.world.blocks import box_for_scale, next_block
from services.robot.scene import box_and_blocks_objects

SETTLE = 0.15


def _carrier(scale: float = 3.0) -> tuple[BlockCarrier, dict[str, np.ndarray]]:
    box = box_for_scale(scale)
    carrier = BlockCarrier(BbtOperatorConfig(bbt_scale=scale), box, np.random.default_rng(0))
    return carrier, {o.name: o.centre.copy() for o in box_and_blocks_objects(box)}


def test_it_carries_the_block_the_order_names_and_waits_for_the_robot_at_each_waypoint():
    carrier, objects = _carrier()
    q = carrier.q_pinch.copy()
    step, first = carrier.next_goal(0.0, q, np.zeros(7), objects, SETTLE)
    assert first and carrier.block == next_block(objects, carrier.box, set())
    assert step.posture.name == "approach"
    # the robot is not there yet: the step stays
    assert carrier.next_goal(0.5, q, np.zeros(7), objects, SETTLE) is None
    names = [step.posture.name]
    t = 1.0
    while True:  # the robot seen at each goal, at rest: the next step follows
        nxt = carrier.next_goal(t, carrier.steps[carrier.k].joint_rad, np.zeros(7), objects, SETTLE)
        t += 1.0
        if nxt is None:
            break
        names.append(nxt[0].posture.name)
        assert not nxt[1]
    assert names == ["approach", "above", "down", "grip", "lift", "over", "lower", "release"]


def test_a_waypoint_it_cannot_reach_is_left_after_the_wait_and_a_missed_block_is_tried_again():
    carrier, objects = _carrier()
    q = carrier.q_pinch.copy()
    carrier.next_goal(0.0, q, np.zeros(7), objects, SETTLE)
    first_block = carrier.block
    t, steps = 0.0, 0
    while carrier.k < len(carrier.steps) and steps < 50:  # the robot never moves: each step times out
        t += carrier.cfg.waypoint_max_s
        carrier.next_goal(t, q, np.zeros(7), objects, SETTLE)
        steps += 1
    assert carrier.k == len(carrier.steps) and steps < 50
    # after the look, the block is still in the start compartment: the same block again
    _, first = carrier.next_goal(t + carrier.cfg.look_s + 0.01, q, np.zeros(7), objects, SETTLE)
    assert first and carrier.block == first_block and carrier.tries[first_block] == 2
    assert first_block in carrier.given_up  # the last attempt: never picked a third time
