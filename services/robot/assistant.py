"""The lab assistant: puts an object back where the scenario expects it, once the hand has left it.

A scenario repeats (`loop = true`), and a cycle leaves its objects where the robot set them
down: the power grasp draws the cylinder ~4 cm in against the palm, so it stands off its mark,
and a later cycle's reach, made for the mark, knocked it over (a 10-minute run lost both objects).
In a lab a person resets the scene between trials; this does the same in the simulated world,
under rules a person would keep: only an object at rest, touched by nothing of the robot, with
the palm well away from it, and displaced from its mark by more than a tolerance. Every reset
is counted (`objects_reset`) and logged: it is part of the world, never of the controller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class AssistantRules:
    clear_m: float = 0.25  # the palm at least this far from the object
    tolerance_m: float = 0.005  # off its mark by more than this (position)
    tilt_deg: float = 5.0  # or tilted by more than this
    rest_m_s: float = 0.01  # the object at rest: slower than this


def tilt_deg(quat_wxyz: np.ndarray, home_wxyz: np.ndarray) -> float:
    """The angle between an orientation and its home, degrees."""
    dot = abs(float(np.dot(quat_wxyz, home_wxyz)))
    return float(np.degrees(2.0 * np.arccos(min(dot, 1.0))))


def needs_reset(rules: AssistantRules, pos: np.ndarray, quat: np.ndarray, home_pos: np.ndarray,
                home_quat: np.ndarray, speed_m_s: float, palm_m: float, touched: bool) -> bool:  # fmt: skip
    """Whether a person would put this object back now."""
    if touched or palm_m < rules.clear_m or speed_m_s > rules.rest_m_s:
        return False
    off = float(np.linalg.norm(pos - home_pos)) > rules.tolerance_m
    return off or tilt_deg(quat, home_quat) > rules.tilt_deg
