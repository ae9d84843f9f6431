"""Deformable objects for the prosthesis: non-linear stiffness, relaxation and impact damping.

MuJoCo's soft contact gives a fixed spring–damper law, which cannot produce a sponge's
stiffening curve or a bottle's buckling, so contact is analytic: each phalanx that presses into
the object's surface gets F_el(δ) from the object's curve, a Hunt–Crossley term that makes fast
impacts harder (F·(1 + c·δ̇): the force spike and rebound of a quick contact), and a
standard-linear-solid relaxation (under a held squeeze the force sinks by `relax` over `relax_s`),
which is what makes holding a constant force on a sponge or doll an active task.

Curves are per contact, F in N for δ in mm. Stiffer objects are harder to control, as the paper
found: a 0.03 mm cylinder step is a larger force step on the silica column than on the sponge.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

DELTA_MAX_MM = 40.0
_GRID = np.linspace(0.0, DELTA_MAX_MM, 4001)


@dataclass(frozen=True)
class SoftObject:
    name: str
    radius_mm: float  # of the object's section in the finger's flexion plane
    centre_mm: tuple[float, float]  # section centre relative to each finger's MCP
    curve: Callable[[np.ndarray], np.ndarray]  # F_el(δ) per contact
    constant_target_n: float  # the paper's constant target for this object (per finger)
    limit_n: float  # per finger: pressing harder damages the object
    relax: float = 0.1
    relax_s: float = 1.0
    impact_s_per_mm: float = 0.002
    description: str = ""
    table: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "table", np.maximum.accumulate(np.maximum(self.curve(_GRID), 0.0)))

    def elastic_force(self, delta_mm: np.ndarray) -> np.ndarray:
        return np.interp(delta_mm, _GRID, self.table, left=0.0)

    def scaled(self, stiffness: float) -> SoftObject:
        """The same object, `stiffness` times as stiff (a trial's unknown object, ±30 %)."""
        if stiffness == 1.0:
            return self
        curve = self.curve
        return replace(self, curve=lambda d: stiffness * curve(d))


def hunt_crossley(elastic_n: np.ndarray, rate_mm_s: np.ndarray, damping_s_per_mm: float) -> np.ndarray:
    """Hunt & Crossley (1975): F = F_el(δ)·(1 + α·δ̇), never pulling.

    The damping scales with the elastic force, so it vanishes at first touch (no force jump on
    contact, unlike a Kelvin–Voigt damper) and makes a fast impact harder; α sets the restitution
    (α ≈ 3(1 − e)/(2·v_impact)).
    """
    return np.maximum(elastic_n * (1.0 + damping_s_per_mm * rate_mm_s), 0.0)


def _sponge(d: np.ndarray) -> np.ndarray:
    return 0.12 * d + 0.0025 * d**3


def _doll(d: np.ndarray) -> np.ndarray:
    return 0.2 * d + 0.006 * d**3


def _silica(d: np.ndarray) -> np.ndarray:
    return 1.0 * d + 0.3 * d**2


def _bottle(d: np.ndarray) -> np.ndarray:
    """Thin wall: stiff until it buckles at ~0.6 mm, a soft plateau, then the squeezed air and the
    folded wall stiffen it again."""
    wall = np.where(d < 0.6, 2.2 * d, 1.32 + 0.15 * (d - 0.6))
    return wall + 0.5 * np.maximum(d - 2.0, 0.0) ** 1.5


OBJECTS: dict[str, SoftObject] = {
    o.name: o
    for o in (
        SoftObject("sponge", 30.0, (40.0, -58.0), _sponge, 2.0, 8.0, relax=0.15, relax_s=1.5,
                   description="polyurethane sponge block: very soft, stiffens as it compresses"),
        SoftObject("cotton_doll", 28.0, (40.0, -55.0), _doll, 2.0, 8.0, relax=0.25, relax_s=0.8,
                   description="cotton-stuffed doll: soft, strong creep under a held squeeze"),
        SoftObject("silica_gel_column", 18.0, (40.0, -40.0), _silica, 3.0, 12.0, relax=0.05, relax_s=2.0,
                   description="silica-gel column: stiff, little relaxation"),
        SoftObject("empty_bottle", 22.0, (42.0, -45.0), _bottle, 3.0, 7.0, relax=0.05, relax_s=0.5,
                   impact_s_per_mm=0.004, description="empty plastic bottle: stiff wall that buckles, then air"),
    )
}  # fmt: skip
