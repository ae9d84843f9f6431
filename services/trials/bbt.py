"""The Box and Block Test's count, from the blocks' positions (pure: a test feeds it arrays).

Mathiowetz et al. (1985): blocks carried one at a time over the partition in 60 s. A block counts
once, when it comes to rest in the far compartment after being lifted; a lifted block that comes
to rest anywhere else is a drop. Per block: when it landed, its grasp time (the pinch's onset →
lift-off) and its transport time (lift-off → landing).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

LIFT_M = 0.01  # a block this far above where it rested is off the floor: lifted
REST_SPEED_M_S = 0.02  # slower than this for REST_S: at rest
REST_S = 0.2


@dataclass
class Carry:
    """One lift of one block, from lift-off until it came to rest."""

    block: str
    lift_s: float
    landed_s: float | None  # came to rest (None: still moving, or held, at the end)
    counted: bool  # landed in the far compartment, the first time for this block
    dropped: bool  # came to rest, but not in the far compartment
    grasp_s: float | None  # the grasp's onset (the hand's last change to `grasp_gesture`) → lift-off
    transport_s: float | None  # lift-off → landing


def _at_rest(t: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """Per sample: the block has moved slower than REST_SPEED_M_S over the last REST_S."""
    speed = np.r_[np.inf, np.linalg.norm(np.diff(pos, axis=0), axis=1) / np.maximum(np.diff(t), 1e-6)]
    slow = speed < REST_SPEED_M_S
    rest = np.zeros(len(t), bool)
    since = None
    for i in range(len(t)):
        if not slow[i]:
            since = None
        elif since is None:
            since = t[i]
        rest[i] = since is not None and t[i] - since >= REST_S
    return rest


def carries(
    t: np.ndarray,
    positions: dict[str, np.ndarray],
    gestures: list[str],
    far_side: Callable[[np.ndarray], bool],
    grasp_gesture: str = "pinch",
) -> list[Carry]:
    """Every lift of every block over the run. `positions[name]` is (n, 3) at times t (s);
    `gestures` the hand's gesture at each time; `far_side(pos)` whether a point is in the far
    compartment."""
    onsets = [
        t[i]
        for i in range(len(t))
        if gestures[i] == grasp_gesture and (i == 0 or gestures[i - 1] != grasp_gesture)
    ]
    out: list[Carry] = []
    for name, pos in positions.items():
        pos = np.asarray(pos, dtype=float)
        rest = _at_rest(t, pos)
        floor_z = float(pos[0, 2])
        counted_once = False
        i = 0
        while i < len(t):
            if pos[i, 2] < floor_z + LIFT_M:
                i += 1
                continue
            lift = i  # lifted: follow it until it rests again
            j = next((k for k in range(lift, len(t)) if rest[k]), None)
            before = [s for s in onsets if s <= t[lift]]
            grasp = float(t[lift] - before[-1]) if before else None
            if j is None:
                out.append(Carry(name, float(t[lift]), None, False, False, grasp, None))
                break
            on_far = far_side(pos[j])
            counted = on_far and not counted_once
            counted_once |= on_far
            out.append(
                Carry(name, float(t[lift]), float(t[j]), counted, not on_far, grasp, float(t[j] - t[lift]))
            )
            floor_z = min(floor_z, float(pos[j, 2]))  # where it lies now is its floor
            i = j + 1
            while i < len(t) and pos[i, 2] >= floor_z + LIFT_M:  # still resting high (on another block)
                floor_z = float(pos[i, 2])
                i += 1
    return sorted(out, key=lambda c: c.lift_s)


def score(rows: list[Carry], start_s: float, duration_s: float = 60.0) -> dict[str, Any]:
    """The test's count over [start_s, start_s + duration_s] and the per-carry times."""
    inside = [c for c in rows if start_s <= c.lift_s and (c.landed_s or np.inf) <= start_s + duration_s]
    counted = [c for c in inside if c.counted]
    mean = lambda xs: float(np.mean(xs)) if xs else None  # noqa: E731
    return {
        "blocks": len(counted),
        "blocks_per_min": len(counted) * 60.0 / duration_s,
        "lifts": len(inside),
        "drops": sum(c.dropped for c in inside),
        "grasp_s_mean": mean([c.grasp_s for c in counted if c.grasp_s is not None]),
        "transport_s_mean": mean([c.transport_s for c in counted if c.transport_s is not None]),
        "rows": [asdict(c) for c in rows],
    }


class BlocksSeen:
    """The blocks' positions and the hand's gesture from robot/state over a test (times in s from
    the cue, by the robot's own send stamps), as the arrays `carries` takes."""

    def __init__(self) -> None:
        self._t: list[float] = []
        self._pos: dict[str, list[list[float]]] = {}
        self._gestures: list[str] = []

    @property
    def count(self) -> int:
        return len(self._t)

    def add(self, t_s: float, state) -> None:
        """One robot/state (a RobotState): kept from the cue on, if it names every block seen so far."""
        if t_s < 0 or not state.object_pos_m:
            return
        if self._pos and set(state.object_pos_m) != set(self._pos):
            return
        self._t.append(t_s)
        self._gestures.append(state.gesture)
        for name, p in state.object_pos_m.items():
            self._pos.setdefault(name, []).append(list(p))

    def arrays(self) -> tuple[np.ndarray, dict[str, np.ndarray], list[str]]:
        t = np.asarray(self._t, dtype=float)
        order = np.argsort(t, kind="stable")  # states may arrive out of order by a little
        pos = {n: np.asarray(p, dtype=float)[order] for n, p in self._pos.items()}
        return t[order], pos, [self._gestures[i] for i in order]
