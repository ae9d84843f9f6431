"""The Box and Block variant this hand fits: every carry clear of the box at the chosen scale, and
the standard box's collisions still reported (real MuJoCo, the robot's own model)."""

from __future__ import annotations

from common.world.blocks import box_for_scale
from services.robot.bbt_reach import clearance, find_scale

SMALLEST_CLEAR = 2.5  # the smallest scale whose carries are all clear of the box (docs/algorithms.md)
CHOSEN_SCALE = 3.0  # what `myolink eval bbt` runs: driven by reference, more blocks land there


def test_every_carry_is_reached_and_clear_of_the_box_at_the_chosen_scale():
    from services.trials.cli import BBT_SCALE

    assert BBT_SCALE == CHOSEN_SCALE
    r = clearance(box=box_for_scale(CHOSEN_SCALE))
    assert r["reached_blocks"] == len(r["blocks"]) == 9
    assert r["ik_position_error_mm_max"] < 2.0 and r["ik_orientation_error_deg_max"] < 2.0
    assert r["clear_of_box_blocks"] == 9
    # touching a neighbouring block is reported, not hidden (the pile's own contacts)
    assert r["clear_blocks"] == sum(not any(s["contacts"] for s in b["steps"]) for b in r["blocks"])


def test_the_standard_box_still_collides_and_a_smaller_scale_does_not_pass():
    standard = clearance(box=box_for_scale(1.0))
    assert standard["clear_of_box_blocks"] == 0 and standard["reached_blocks"] == 9
    hits = {c for b in standard["blocks"] for s in b["steps"] for c in s["contacts"]}
    assert any("bbt_partition" in c for c in hits) and any("bbt_wall_nx" in c for c in hits)
    found = find_scale([2.0, SMALLEST_CLEAR, CHOSEN_SCALE])
    assert found["smallest_clear_scale"] == SMALLEST_CLEAR
    assert found["scales"][0]["clear_of_box_blocks"] < 9
