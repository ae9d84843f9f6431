"""The hand's posture reference and grasp force loop, alone (pure functions, no MuJoCo)."""

from __future__ import annotations

import numpy as np
import pytest

from services.robot.control import FINGER_RATE_RAD_S, POSTURES, GraspForceLoop, step_posture

DT = 0.001


def test_a_gesture_change_moves_the_posture_reference_at_the_finger_rate_every_joint_arriving_together():
    ref, target = POSTURES["open"].copy(), POSTURES["power"]
    trail = [ref]
    while not np.array_equal(ref, target):
        ref = step_posture(ref, target, FINGER_RATE_RAD_S * DT)
        trail.append(ref)
    steps = np.abs(np.diff(np.array(trail), axis=0))
    assert steps.max() <= FINGER_RATE_RAD_S * DT + 1e-12, "no jump: at most one step's worth per tick"
    assert len(trail) - 1 == pytest.approx(
        np.abs(target - POSTURES["open"]).max() / (FINGER_RATE_RAD_S * DT), abs=1
    )
    # a straight line in joint space: halfway in time, every joint is halfway
    mid = trail[len(trail) // 2]
    assert np.allclose(mid, (POSTURES["open"] + target) / 2, atol=2 * FINGER_RATE_RAD_S * DT)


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
