"""Finger kinematics of the rigid–flexible prosthetic hand (Wu & Wu 2025, docs/algorithms.md).

Each finger's MCP is turned by a micro electric cylinder; the PIP follows through a four-bar
(link lengths 6.73, 36.42, 9, 39 mm, measured angle ≈ 1.15 × the ideal one); the DIP is passive.
The paper's displacement→MCP polynomial is not recoverable, so the map is derived from a
slider–crank: the rod first travels a free slot (≈ 2.9 mm, no rotation), then pushes a crank pin
on the proximal phalanx, which gives a smooth, monotone angle up to full flexion.

Coordinates are the finger's flexion plane in mm: MCP at the origin, the extended finger along +x,
the palm side (where objects are) along −y. Flexion angles are positive towards the palm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

FOUR_BAR_MM = (6.73, 36.42, 9.0, 39.0)  # crank (palm), coupler, rocker (middle phalanx), ground
PIP_CORRECTION = 1.15  # measured PIP angle / ideal four-bar angle (paper)
CRANK_REST_RAD = math.radians(100.0)  # crank angle to the proximal phalanx with the finger straight


@dataclass(frozen=True)
class FingerGeometry:
    """One finger's dimensions; the thumb has no middle phalanx and no passive DIP."""

    name: str
    stroke_mm: float = 16.0
    free_travel_mm: float = 2.9  # rod travel before the crank pin is engaged
    crank_mm: float = 9.0  # crank pin radius about the MCP
    rod_base_mm: tuple[float, float] = (-24.0, -4.0)  # cylinder pivot in the palm
    phalanges_mm: tuple[float, ...] = (39.0, 30.0, 22.0)  # proximal, middle, distal
    thickness_mm: float = 16.0  # palmar surface at half of this from the phalanx axis
    dip_coupling: float = 0.6  # free DIP angle as a share of the PIP angle
    max_force_n: float = 70.0

    @property
    def has_dip(self) -> bool:
        return len(self.phalanges_mm) == 3


FINGERS: tuple[FingerGeometry, ...] = (
    FingerGeometry("thumb", stroke_mm=10.0, crank_mm=6.0, phalanges_mm=(35.0, 28.0), max_force_n=105.0),
    FingerGeometry("index"),
    FingerGeometry("middle", phalanges_mm=(42.0, 32.0, 23.0)),
    FingerGeometry("ring", phalanges_mm=(39.0, 30.0, 22.0)),
    FingerGeometry("little", phalanges_mm=(33.0, 25.0, 19.0)),
)
FINGER_NAMES = tuple(f.name for f in FINGERS)


def _crank_pin_angle(g: FingerGeometry, rod_mm: float) -> float:
    """Angle of the crank pin (about the MCP, from +x) for a rod length |base→pin| = rod_mm."""
    bx, by = g.rod_base_mm
    base = math.hypot(bx, by)
    cos_gamma = (base * base + g.crank_mm**2 - rod_mm * rod_mm) / (2 * base * g.crank_mm)
    gamma = math.acos(max(-1.0, min(1.0, cos_gamma)))  # angle base–MCP–pin
    return math.atan2(by, bx) + gamma  # the pin sits on the upper branch, moving towards the palm


@lru_cache(maxsize=32)
def _rest_rod_mm(g: FingerGeometry) -> float:
    """Rod length with the finger straight: the pin at its rest position (−90° + 30° from +x)."""
    pin = g.crank_mm * np.array([math.cos(math.radians(60.0)), math.sin(math.radians(60.0))])
    return float(np.hypot(*(pin - np.array(g.rod_base_mm))))


def mcp_angle(g: FingerGeometry, x_mm: float | np.ndarray) -> np.ndarray:
    """MCP flexion (rad) for cylinder displacement x: zero through the free travel, then monotone."""
    x = np.asarray(x_mm, dtype=float)
    return np.array([_mcp_angle_one(g, v) for v in x.ravel().tolist()]).reshape(x.shape)


def _mcp_angle_one(g: FingerGeometry, x_mm: float) -> float:
    """mcp_angle for one displacement, in plain floats (the plant tabulates 1600 of them per finger)."""
    x = min(max(x_mm, 0.0), g.stroke_mm)  # np.clip's order: max, then min
    engaged = max(x - g.free_travel_mm, 0.0)
    rest = _rest_rod_mm(g)
    # the rod lengthens as it extends; the pin turns about the MCP, so the finger flexes
    return _crank_pin_angle(g, rest) - _crank_pin_angle(g, rest - engaged)


def four_bar_output(theta_crank: float, links: tuple[float, float, float, float] = FOUR_BAR_MM) -> float:
    """Rocker angle (rad, from the ground link) for a crank angle, by loop closure.

    Ground O2→O4 along +x with length d; crank a at O2, coupler b, rocker c at O4; the open branch.
    """
    a, b, c, d = links
    ax, ay = a * math.cos(theta_crank), a * math.sin(theta_crank)
    dx, dy = d - ax, -ay  # from the crank pin A to O4
    s = math.hypot(dx, dy)
    if not abs(b - c) <= s <= b + c:
        raise ValueError(f"four-bar cannot close at crank angle {math.degrees(theta_crank):.1f}°")
    # angle at O4 between O4→A and the rocker, by the law of cosines
    phi = math.acos((c * c + s * s - b * b) / (2 * c * s))
    to_a = math.atan2(-dy, -dx)
    return to_a + phi


def pip_angle(mcp_rad: float) -> float:
    """PIP flexion (rad) driven by the MCP through the four-bar, with the paper's 1.15 correction.

    The crank is fixed to the palm, so relative to the proximal phalanx it turns by −MCP.
    """
    rest = four_bar_output(CRANK_REST_RAD)
    return PIP_CORRECTION * (four_bar_output(CRANK_REST_RAD - mcp_rad) - rest)


def joint_angles(g: FingerGeometry, x_mm: float) -> tuple[float, ...]:
    """Free (unloaded) joint angles for a cylinder displacement: (MCP, PIP[, DIP])."""
    mcp = _mcp_angle_one(g, float(x_mm))
    pip = pip_angle(mcp)
    if g.has_dip:
        return mcp, pip, g.dip_coupling * pip
    return mcp, pip


def phalanx_segments(g: FingerGeometry, angles: tuple[float, ...]) -> list[tuple[np.ndarray, np.ndarray]]:
    """(start, end) of each phalanx axis in the flexion plane for the given joint angles."""
    p = np.zeros(2)
    heading = 0.0
    out = []
    for length, angle in zip(g.phalanges_mm, angles, strict=True):
        heading -= angle  # flexion turns towards −y (the palm side)
        end = p + length * np.array([math.cos(heading), math.sin(heading)])
        out.append((p, end))
        p = end
    return out
