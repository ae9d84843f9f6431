"""The hand's posture reference and grasp force loop, alone (pure functions, no MuJoCo)."""

from __future__ import annotations

import numpy as np
import pytest

from services.robot.control import (
    FINGER_RATE_RAD_S,
    GRASP_POSTURE_KP,
    POSTURES,
    GraspForceLoop,
    hand_servo,
    step_posture,
)

DT = 0.001


def test_a_gesture_change_moves_the_posture_reference_at_the_finger_rate_every_joint_arriving_together():
    ref, target = POSTURES["open"].copy(), POSTURES["power"]
    trail = [ref]
    while not np.array_equal(ref, target):
        ref = step_posture(ref, target, FINGER_RATE_RAD_S * DT)
        trail.append(ref)
    steps = np.abs(np.diff(np.array(trail), axis=0))
    assert steps.max() <= FINGER_RATE_RAD_S * DT + 1e-12, "no jump: at most one step's worth per tick"
    # whole steps, and one more where rounding leaves a sliver of the last (1.4 rad at 1 mrad a step)
    assert len(trail) - 1 == pytest.approx(
        round(np.abs(target - POSTURES["open"]).max() / (FINGER_RATE_RAD_S * DT)), abs=1
    )
    # a straight line in joint space: halfway in time, every joint is halfway
    mid = trail[len(trail) // 2]
    assert np.allclose(mid, (POSTURES["open"] + target) / 2, atol=2 * FINGER_RATE_RAD_S * DT)


def test_held_joints_stay_and_the_others_go_on_at_the_finger_rate():
    ref, target = POSTURES["open"].copy(), POSTURES["power"]
    held = np.repeat([False, False, False, True], 4)  # the thumb touched first: it waits
    step = FINGER_RATE_RAD_S * DT
    new = step_posture(ref, target, step, held)
    assert np.array_equal(new[held], ref[held])
    moved = np.abs(new - ref)[~held]
    assert moved.max() == pytest.approx(step) and (moved > 0).sum() > 6
    # with the thumb's joints out, the straight line is the other fingers' own: on their way
    for _ in range(2000):
        new = step_posture(new, target, step, held)
    assert np.array_equal(new[~held], target[~held]) and np.array_equal(new[held], ref[held])


def squeeze(loop: GraspForceLoop, force_n: float, seconds: float, plant: float, touching=(1, 1, 1, 1)):
    """A hand whose fingers land `plant` × their push on the object (all four touching)."""
    measured = np.zeros(4)
    for _ in range(round(seconds / DT)):
        push = loop.update("power", force_n, measured, DT)
        measured = plant * push * np.array(touching, float)
    return measured


def test_the_force_loop_brings_the_measured_grasp_force_to_the_command():
    loop = GraspForceLoop()
    measured = squeeze(loop, 15.0, 1.0, plant=0.7)  # open loop it would read 10.5 N
    assert measured.sum() == pytest.approx(15.0, rel=0.01)


def test_the_force_loop_neither_pushes_nor_integrates_before_every_active_finger_touches():
    loop = GraspForceLoop()
    thumb_only = np.array([0.0, 0.0, 0.0, 3.0])
    for _ in range(500):
        push = loop.update("power", 15.0, thumb_only, DT, arrived=False)
    assert loop.gain == 0.0 and not push.any(), "the hand is still closing: posture spring only"
    push = loop.update("power", 15.0, thumb_only, DT, arrived=True)  # closed as far as it goes
    assert 0 < push.sum() < 15.0 and loop.gain == 0.0, "the push ramps in; still no integration"


def test_letting_go_resets_the_force_loop():
    loop = GraspForceLoop()
    squeeze(loop, 15.0, 0.5, plant=0.5)
    assert loop.gain > 0
    assert not loop.update("open", 0.0, np.zeros(4), DT).any()
    assert loop.gain == 0.0 and loop.engaged == 0.0


def squeeze_with_spring(loop: GraspForceLoop, force_n: float, spring_n: float, seconds: float) -> np.ndarray:
    """A hand the object stops short of its preset: the posture spring alone presses `spring_n`
    (times the share the loop leaves in), the push lands 0.7 × itself."""
    measured = np.zeros(4)
    for _ in range(round(seconds / DT)):
        push = loop.update("power", force_n, measured, DT)
        measured = 0.7 * push + spring_n * loop.spring_share / 4
    return measured


def test_the_force_loop_takes_out_a_posture_spring_squeeze_beyond_the_command():
    # replayed, the spring alone pressed ~2× a 13 N command while the loop's push was at its floor
    loop = GraspForceLoop()
    measured = squeeze_with_spring(loop, 13.0, spring_n=26.0, seconds=1.0)
    assert measured.sum() == pytest.approx(13.0, rel=0.01)
    assert loop.spring_share < 0.5


def test_a_loop_that_pushes_harder_leaves_the_posture_spring_whole():
    loop = GraspForceLoop()
    measured = squeeze_with_spring(loop, 15.0, spring_n=2.0, seconds=1.0)
    assert measured.sum() == pytest.approx(15.0, rel=0.01)
    assert loop.gain > 0 and loop.spring_share == 1.0


def test_the_spring_share_scales_only_the_force_controlled_fingers_curl_joints():
    tip_jac, tip_pos, centre = np.zeros((4, 3, 4)), np.zeros((4, 3)), np.ones(3)
    for gesture, active in (("power", {0, 1, 2, 3}), ("pinch", {0, 3})):
        _, full = hand_servo(gesture, 10.0, tip_jac, tip_pos, centre)
        _, half = hand_servo(gesture, 10.0, tip_jac, tip_pos, centre, spring_share=0.5)
        assert np.array_equal(full, GRASP_POSTURE_KP[gesture])
        for j in range(16):
            finger, joint = divmod(j, 4)
            expected = 0.5 if finger in active and joint > 0 else 1.0
            assert half[j] == pytest.approx(expected * full[j]), (gesture, finger, joint)
    # not grasping (no force): the posture spring is the plain one whatever the share
    _, released = hand_servo("power", 0.0, tip_jac, tip_pos, centre, spring_share=0.5)
    assert np.array_equal(released, hand_servo("power", 0.0, tip_jac, tip_pos, centre)[1])
