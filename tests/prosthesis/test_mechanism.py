"""Finger mechanism: four-bar against a hand-computed configuration, the cylinder→MCP map."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.prosthesis.mechanism import (
    FINGERS,
    FOUR_BAR_MM,
    four_bar_output,
    joint_angles,
    mcp_angle,
    pip_angle,
)


def test_four_bar_matches_a_hand_computed_configuration():
    # crank at 100°: A = 6.73·(cos 100°, sin 100°) = (−1.1687, 6.6278); A→O4 = (40.1687, −6.6278),
    # |A→O4| = 40.7118; angle at O4: acos((9² + 40.7118² − 36.42²)/(2·9·40.7118)) = 55.79°;
    # direction O4→A = 180° − atan(6.6278/40.1687) = 170.63°; rocker = 170.63° + 55.79° = 226.42°
    assert math.degrees(four_bar_output(math.radians(100.0))) % 360 == pytest.approx(226.42, abs=0.05)


def test_four_bar_closes_its_loop_over_the_finger_range():
    a, b, c, d = FOUR_BAR_MM
    for crank_deg in np.linspace(100.0, 0.0, 21):
        t = math.radians(crank_deg)
        psi = four_bar_output(t)
        pin = np.array([a * math.cos(t), a * math.sin(t)])
        rocker_tip = np.array([d + c * math.cos(psi), c * math.sin(psi)])
        assert np.linalg.norm(rocker_tip - pin) == pytest.approx(b, abs=1e-9)


def test_mcp_is_zero_through_the_free_travel_then_monotone_to_full_flexion():
    for g in FINGERS:
        xs = np.linspace(0.0, g.stroke_mm, 400)
        angle = mcp_angle(g, xs)
        assert np.all(angle[xs <= g.free_travel_mm] == 0.0)
        assert np.all(np.diff(angle[xs > g.free_travel_mm]) > 0)
        assert 60.0 < math.degrees(angle[-1]) < 100.0


def test_pip_follows_the_mcp_with_the_paper_correction_and_the_dip_is_coupled():
    mcps = np.radians(np.linspace(0.0, 90.0, 30))
    pips = np.array([pip_angle(m) for m in mcps])
    assert pips[0] == 0.0 and np.all(np.diff(pips) > 0)
    index = FINGERS[1]
    _mcp, pip, dip = joint_angles(index, 10.0)
    assert dip == pytest.approx(index.dip_coupling * pip, abs=1e-12)
    assert len(joint_angles(FINGERS[0], 5.0)) == 2  # the thumb has no DIP
