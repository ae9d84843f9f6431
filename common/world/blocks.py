"""The Box and Block Test's box, and how the closed-loop operator carries a block over it (pure).

The box (Mathiowetz et al. 1985) is one geometry for three parties: the robot builds it into its
scene (services/robot/scene.py), the operator aims over it, and the test counts what lands in its
far compartment (services/trials/bbt.py). A carry is a list of waypoints for the pinch centre (the
point between thumb and index): above the block, down to it, pinch, lift straight up to the carry
height, across the partition, release over the far compartment. The operator turns each into an
arm posture (`common/kinematics.py`, the palm turned as in the main job's pinch) and reaches it
the way it reaches any target: from what it sees, with corrective sub-movements.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from common.kinematics import solve_site
from common.rotations import exp_so3


@dataclass(frozen=True)
class BoxAndBlocks:
    """The Box and Block Test's box (Mathiowetz et al. 1985: 53.7 × 25.4 × 8.5 cm, a 15.2 cm
    partition across its middle, 2.5 cm wooden blocks), on the table where the pinch reach puts
    the hand: its long side along y, the start compartment on +y (around the pinch cube's mark),
    the far one on −y. Fewer blocks than the test's 150, one layer: each free body costs the
    1 kHz physics step, and a person rarely moves more than ~80 in the minute."""

    centre_xy: tuple[float, float] = (0.62, 0.22)
    length_m: float = 0.537  # along y, both compartments
    width_m: float = 0.254  # along x
    wall_height_m: float = 0.085
    partition_height_m: float = 0.152
    wall_m: float = 0.01  # wall and partition thickness
    cube_half_m: float = 0.0125
    cube_mass_kg: float = 0.01
    rows: int = 3  # rows × rows blocks in a grid in the start compartment
    spacing_m: float = 0.045
    # A variant for this robot's hand, never the standard test (`fitted`): the box's footprint
    # (length, width, hence both compartments) times `scale`; `far_dir` the side of the
    # partition the far compartment is on (−1: −y, the standard layout's); `grid_xy` the blocks'
    # grid's centre (None: the start compartment's centre).
    scale: float = 1.0
    far_dir: int = -1
    grid_xy: tuple[float, float] | None = None

    @classmethod
    def fitted(cls, scale: float, grid_xy: tuple[float, float] = (0.55, 0.15),
               margin_m: float = 0.14, spacing_m: float = 0.09, cube_half_m: float = 0.02,
               partition_margin_m: float | None = 0.08) -> BoxAndBlocks:  # fmt: skip
        """The variant this hand fits (docs/algorithms.md, Box and Block Test): the footprint
        scaled by `scale`, the far compartment on +y, and the box placed around the blocks' grid
        so that its outermost blocks lie `margin_m` from the partition and from the wall away
        from the robot (+x: the open fingertips reach ~14 cm past the pinch that way). The hand
        holds a block with its palm and wrist toward the robot and the start compartment's end
        wall (−x, −y: the forearm comes in from there, low), so a larger box gives it room
        where it needs it. The grid sits nearer the robot than the standard layout's (0.55,
        0.15 against 0.62, 0.35) so that the far compartment on +y stays within the arm's
        reach. Heights and blocks stay the standard's."""
        base = cls()
        half_grid = (base.rows - 1) / 2 * spacing_m + cube_half_m
        gx, gy = grid_xy
        cx = gx + half_grid + margin_m - base.width_m * scale / 2
        cy = gy + half_grid + (margin_m if partition_margin_m is None else partition_margin_m)
        mass = base.cube_mass_kg * (cube_half_m / base.cube_half_m) ** 3  # wood, as the standard's
        return cls(centre_xy=(cx, cy), scale=scale, far_dir=+1, grid_xy=grid_xy, spacing_m=spacing_m,
                   cube_half_m=cube_half_m, cube_mass_kg=mass)  # fmt: skip

    @property
    def table_top_m(self) -> float:
        return 0.70

    @property
    def start_centre(self) -> tuple[float, float]:
        """Where the blocks' grid is centred: `grid_xy`, or the start compartment's centre."""
        if self.grid_xy is not None:
            return self.grid_xy
        cx, cy = self.centre_xy
        return cx, cy - self.far_dir * self.outer_length_m / 4

    @property
    def centre(self) -> tuple[float, float]:
        """The box's centre (the partition's middle)."""
        return self.centre_xy

    @property
    def outer_length_m(self) -> float:
        return self.length_m * self.scale

    @property
    def outer_width_m(self) -> float:
        return self.width_m * self.scale

    def _compartment(self, pos: np.ndarray, sign: int) -> bool:
        """Inside the compartment on the `sign` side of the partition (+1: the far one), within
        the walls, below their top."""
        cx, cy = self.centre
        x, y, z = pos
        u = sign * self.far_dir * (y - cy)  # distance from the partition into that compartment
        return bool(abs(x - cx) < self.outer_width_m / 2 and self.wall_m / 2 < u < self.outer_length_m / 2
                    and z < self.table_top_m + self.wall_height_m)  # fmt: skip

    def far_side(self, pos: np.ndarray) -> bool:
        """Inside the far compartment (past the partition, within the walls, below their top)."""
        return self._compartment(pos, +1)

    def start_side(self, pos: np.ndarray) -> bool:
        return self._compartment(pos, -1)


@dataclass(frozen=True)
class CarryConfig:
    """Where the pinch centre goes on a carry (metres, world)."""

    approach_m: float = 0.06  # above the block's centre before coming down on it
    # the pinch centre this far above the block's centre: with the palm turned as in the main
    # job's pinch its lower edge is 2.3 cm below the pinch centre, so 1.1 cm above the block's
    # centre (0.2 cm under its top) is as low as the hand goes over the table
    grip_above_m: float = 0.011
    carry_z_m: float = 0.90  # the lift's height: the block's bottom ~4 cm over the partition
    release_z_m: float = 0.86  # over the far compartment: the block falls a few cm
    release_inset_m: float = (
        0.09  # the release point, this far from the partition into the far side (× scale)
    )
    palm_pitch_rad: float = 0.0  # the pinch's palm turned fingers-down by this (about its own z)


def box_for_scale(scale: float) -> BoxAndBlocks:
    """The box every party builds from one configured scale: 1.0 the standard box and layout,
    any other the variant fitted to this hand (`BoxAndBlocks.fitted`)."""
    if not (np.isfinite(scale) and 1.0 <= scale <= 4.0):
        raise ValueError(f"box scale {scale}: 1.0 (the standard box) to 4.0")
    return BoxAndBlocks() if scale == 1.0 else BoxAndBlocks.fitted(scale)


PINCH_CLEARANCE_M = 0.0235  # the pinch centre's lowest height over the table: the palm's edge 2.3 cm under it
FINGERTIP_DROP_M = (
    0.01  # with the palm pitched (below), the open index tip 1.6 cm lower: the pinch that much higher
)


def carry_config(box: BoxAndBlocks) -> CarryConfig:
    """The carry for `box`: the standard's, or, in a scaled box, released at the carry height
    (the wrist 30 cm behind the pinch would come down on the partition; the block falls ~18 cm
    into a compartment `scale` times the standard's length)."""
    cfg = CarryConfig()
    if box.scale == 1.0:
        return cfg
    # the pinch centre as low as the palm lets it (its lower edge 2.3 cm under it), or at a
    # larger block's centre
    grip_above = max(PINCH_CLEARANCE_M - box.cube_half_m, 0.0) + FINGERTIP_DROP_M
    # fingers ~10° down: the wrist 5.6 cm higher, so the forearm clears the near wall; the open
    # fingertips, 9 cm past the pinch, 1.6 cm lower, still over the table
    # carried 2 cm higher: the pitched index, 9 cm ahead of the pinch, otherwise grazes the partition
    return replace(cfg, carry_z_m=0.92, release_z_m=0.92, grip_above_m=grip_above, palm_pitch_rad=0.17)


def carry_palm(pinch_palm: np.ndarray, cfg: CarryConfig) -> np.ndarray:
    """The palm's rotation on a carry: the main job's pinch palm, pitched by `palm_pitch_rad`
    about its own z (the pinch line)."""
    return exp_so3(cfg.palm_pitch_rad * pinch_palm[:, 2]) @ pinch_palm


@dataclass(frozen=True)
class Waypoint:
    """One step of a carry: the pinch centre's goal (None: the hand stays), the hand's gesture."""

    name: str
    pinch_m: np.ndarray | None
    gesture: str


def carry_waypoints(block_m: np.ndarray, box: BoxAndBlocks, cfg: CarryConfig) -> list[Waypoint]:
    """The waypoints of one carry of the block seen at `block_m` (its centre)."""
    x, y, z = (float(v) for v in block_m)
    cx, cy = box.centre
    drop = np.array(  # the inset grows with the box: the same place in a larger far compartment
        [x if abs(x - cx) < box.outer_width_m / 2 - 0.03 else cx,
         cy + box.far_dir * cfg.release_inset_m * box.scale, cfg.release_z_m]
    )  # fmt: skip
    return [
        Waypoint(
            "approach", np.array([x, y, cfg.carry_z_m]), "open"
        ),  # come down on it from the carry height
        Waypoint("above", np.array([x, y, z + cfg.approach_m]), "open"),
        Waypoint("down", np.array([x, y, z + cfg.grip_above_m]), "open"),
        Waypoint("grip", None, "pinch"),
        Waypoint("lift", np.array([x, y, cfg.carry_z_m]), "pinch"),
        Waypoint("over", np.array([drop[0], drop[1], cfg.carry_z_m]), "pinch"),
        Waypoint("lower", drop, "pinch"),
        Waypoint("release", None, "open"),
    ]


def next_block(seen: dict[str, np.ndarray], box: BoxAndBlocks, skip: set[str]) -> str | None:
    """The block to carry next: of those seen resting in the start compartment (and not given up
    on), the one nearest the partition, then the lowest x (a person works from the near edge). In
    the fitted box the one farthest from it: this hand's palm and wrist hang 20–30 cm toward the
    start compartment's end wall from the block it holds, over the blocks on that side."""
    cy = box.centre[1]
    sign = 1.0 if box.scale == 1.0 else -1.0
    left = [(sign * abs(float(p[1]) - cy), float(p[0]), n) for n, p in seen.items()
            if n not in skip and box.start_side(p)]  # fmt: skip
    return min(left)[2] if left else None


@dataclass(frozen=True)
class Posture:
    """A waypoint as the arm posture that puts the pinch centre there (None: the arm stays)."""

    name: str
    joint_rad: np.ndarray | None
    gesture: str
    position_error_m: float = 0.0
    orientation_error_rad: float = 0.0


def carry_postures(waypoints: list[Waypoint], hand_rotation: np.ndarray, q_seed: np.ndarray) -> list[Posture]:
    """Each waypoint's arm posture (inverse kinematics, the palm turned as `hand_rotation`), each
    seeded with the one before: neighbouring waypoints get neighbouring postures, so a
    sub-movement between them in joint space stays near the straight line between them."""
    out, q = [], np.asarray(q_seed, dtype=float)
    for wp in waypoints:
        if wp.pinch_m is None:
            out.append(Posture(wp.name, None, wp.gesture))
            continue
        q, pos_err, rot_err = solve_site(wp.pinch_m, hand_rotation, q)
        out.append(Posture(wp.name, q, wp.gesture, pos_err, rot_err))
    return out
