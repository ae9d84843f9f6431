"""The K-Arm's kinematics in common/ and the Box and Block carry plan (pure; MuJoCo only as the
reference the kinematics must agree with)."""

from __future__ import annotations

import numpy as np
import pytest

from common.kinematics import PINCH_CENTRE_M, site_pose, solve_site
from common.world.blocks import (
    BoxAndBlocks,
    CarryConfig,
    box_for_scale,
    carry_config,
    carry_postures,
    carry_waypoints,
    next_block,
)
from services.robot.mjcf import site_pose as mujoco_site_pose
from services.robot.scene import box_and_blocks_objects, reach_posture


def test_forward_kinematics_agree_with_the_robot_model():
    rng = np.random.default_rng(3)
    for q in rng.uniform(-1.2, 1.2, (5, 7)):
        p, r = site_pose(q, PINCH_CENTRE_M)
        p_ref, r_ref = mujoco_site_pose(q, "pinch_centre")
        assert np.abs(p - p_ref).max() < 1e-9 and np.abs(r - r_ref).max() < 1e-9


def test_inverse_kinematics_puts_the_pinch_over_every_block_with_the_pinch_reach_palm():
    q_pinch = reach_posture("pinch_reach")
    _, palm = site_pose(q_pinch)
    box, cfg = BoxAndBlocks(), CarryConfig()
    for block in box_and_blocks_objects(box):
        plan = carry_postures(carry_waypoints(block.centre, box, cfg), palm, q_pinch)
        for step in plan:
            if step.joint_rad is None:
                continue
            assert step.position_error_m < 1e-3 and step.orientation_error_rad < 1e-2, (block.name, step)
            assert np.all(np.abs(step.joint_rad) <= 2.6)


def test_a_pose_out_of_reach_reports_its_error_instead_of_pretending():
    q_pinch = reach_posture("pinch_reach")
    _, palm = site_pose(q_pinch)
    _, pos_err, _ = solve_site(np.array([2.0, 0.0, 0.9]), palm, q_pinch)  # 2 m away: past the arm's reach
    assert pos_err > 0.5


def test_the_carry_clears_the_partition_and_releases_over_the_far_compartment():
    box, cfg = BoxAndBlocks(), CarryConfig()
    block = box_and_blocks_objects(box)[0].centre
    steps = {wp.name: wp for wp in carry_waypoints(block, box, cfg)}
    partition_top = box.table_top_m + box.partition_height_m
    # the block hangs with its centre at the pinch centre: its bottom over the partition's top
    assert steps["over"].pinch_m[2] - box.cube_half_m > partition_top
    assert steps["lift"].pinch_m[:2] == pytest.approx(block[:2]) and box.far_side(
        np.r_[steps["lower"].pinch_m[:2], box.table_top_m + box.cube_half_m]
    )
    assert [wp.gesture for wp in carry_waypoints(block, box, cfg)] == [
        "open", "open", "open", "pinch", "pinch", "pinch", "pinch", "open"
    ]  # fmt: skip


def test_the_next_block_is_the_nearest_the_partition_and_given_up_blocks_are_skipped():
    box = BoxAndBlocks()
    seen = {o.name: o.centre for o in box_and_blocks_objects(box)}
    first = next_block(seen, box, set())
    assert seen[first][1] == min(p[1] for p in seen.values())
    assert next_block(seen, box, {first}) != first
    carried = {n: np.array([box.centre_xy[0], box.centre_xy[1] - 0.1, 0.7125]) for n in seen}
    assert next_block(carried, box, set()) is None  # all on the far side: nothing left to carry


def test_the_standard_box_is_unchanged_by_the_scale_and_the_scaled_one_grows_around_its_blocks():
    standard = BoxAndBlocks()
    assert box_for_scale(1.0) == standard and standard.centre == standard.centre_xy
    assert standard.start_centre == (0.62, 0.22 + 0.537 / 4)
    fitted = box_for_scale(2.5)
    assert fitted.outer_length_m == pytest.approx(2.5 * 0.537) and fitted.outer_width_m == pytest.approx(
        2.5 * 0.254
    )
    assert fitted.wall_height_m == standard.wall_height_m
    # larger blocks, as dense as the standard's: the pinch closes on their upper half over the table
    assert fitted.cube_half_m > standard.cube_half_m
    density = lambda b: b.cube_mass_kg / (2 * b.cube_half_m) ** 3  # noqa: E731
    assert density(fitted) == pytest.approx(density(standard))
    # the far compartment is past the partition on +y there, and every block starts on the start side
    blocks = box_and_blocks_objects(fitted)
    assert all(fitted.start_side(b.centre) and not fitted.far_side(b.centre) for b in blocks)
    drop = carry_waypoints(blocks[0].centre, fitted, carry_config(fitted))[-2].pinch_m
    assert drop[1] > fitted.centre[1] and fitted.far_side(np.r_[drop[:2], 0.7125])
    with pytest.raises(ValueError, match="standard box"):
        box_for_scale(0.5)
