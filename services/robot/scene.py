"""Table and objects, placed where the scenario's reach postures put the hand (docs/algorithms.md)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from common.world.blocks import BoxAndBlocks
from services.robot.mjcf import build, site_pose

SCENARIO = "reach_grasp_lift"  # whose reach postures place the objects


def reach_posture(phase: str) -> np.ndarray:
    """A reach phase's arm posture, read from the scenario file (one copy of each posture): palm
    vertical, fingers level, so a standing object slides in between fingers and thumb when the
    hand comes down."""
    from common.world.scenario import load_scenario

    ph = next(p for p in load_scenario(SCENARIO).phases if p.name == phase)
    return np.array(ph.posture_rad)


@dataclass
class GraspObject:
    name: str
    kind: str  # "cylinder" | "box"
    size: tuple[float, ...]  # cylinder (radius, half height); box half sizes
    mass_kg: float
    centre: np.ndarray  # initial centre, world
    yaw: float = 0.0  # about the world's vertical, rad
    pedestal_half_m: float = 0.02


def _facing_yaw(rotation: np.ndarray) -> float:
    """The yaw that turns a box's faces square to a site's z axis (the pinch line) in the horizontal
    plane: fingertips pressing on faces at an angle would push the cube sideways and turn it."""
    z = rotation[:, 2]
    return float(np.arctan2(z[1], z[0]))


def place_objects() -> list[GraspObject]:
    power_c, _ = site_pose(reach_posture("reach"), "grasp_centre")
    pinch_c, pinch_r = site_pose(reach_posture("pinch_reach"), "pinch_centre")
    return [
        # the power grasp draws the cylinder ~4 cm in against the palm, so it is set down that far
        # from where it stood: on a narrower pedestal it was left on the edge and toppled off
        GraspObject("cylinder", "cylinder", (0.033, 0.06), 0.4, power_c, pedestal_half_m=0.045),
        GraspObject("cube", "box", (0.012, 0.012, 0.012), 0.05, pinch_c, _facing_yaw(pinch_r)),
    ]


def objects_xml(objects: list[GraspObject]) -> str:
    parts = ['<geom name="table" type="box" pos="0.7 0 0.35" size="0.3 0.5 0.35" rgba=".55 .4 .3 1"/>']
    for o in objects:
        half_h = o.size[1] if o.kind == "cylinder" else o.size[2]
        bottom = o.centre[2] - half_h
        ped_h = (bottom - 0.70) / 2  # a pedestal from the table top (0.70 m) up to the object
        px, py = o.centre[0], o.centre[1]
        parts.append(
            f'<geom name="{o.name}_pedestal" type="box" pos="{px:.4f} {py:.4f} {0.70 + ped_h:.4f}" '
            f'euler="0 0 {o.yaw:.4f}" size="{o.pedestal_half_m} {o.pedestal_half_m} {ped_h:.4f}" rgba=".5 .5 .5 1"/>'
        )
        size = " ".join(f"{v:.4f}" for v in o.size)
        parts.append(
            f'<body name="{o.name}" pos="{px:.4f} {py:.4f} {o.centre[2]:.4f}" euler="0 0 {o.yaw:.4f}">'
            f'<freejoint name="{o.name}_free"/>'
            f'<geom name="{o.name}" type="{o.kind}" size="{size}" mass="{o.mass_kg}" rgba=".2 .5 .9 1" '
            f'friction="1.2 0.02 0.001"/></body>'
        )
    return "".join(parts)


def box_and_blocks_objects(box: BoxAndBlocks) -> list[GraspObject]:
    """The blocks in a grid in the start compartment, resting on the table. The first is named
    "cube": the simulator feeds the weight of the object called that forward in a pinch."""
    cx, y0 = box.start_centre
    offsets = (np.arange(box.rows) - (box.rows - 1) / 2) * box.spacing_m
    h = box.cube_half_m
    grid = [(dx, dy) for dx in offsets for dy in offsets]
    return [
        GraspObject("cube" if k == 0 else f"block{k}", "box", (h, h, h), box.cube_mass_kg,
                    np.array([cx + dx, y0 + dy, box.table_top_m + h]))
        for k, (dx, dy) in enumerate(grid)
    ]  # fmt: skip


TABLE_XY = ((0.4, 1.0), (-0.5, 0.5))  # the main job's table top, x and y ranges (m)


def _table_under(box: BoxAndBlocks) -> str:
    """The main job's table, or, where a scaled box would stand past its edge, one grown to
    2 cm around the box."""
    (x0, x1), (y0, y1) = TABLE_XY
    cx, cy = box.centre
    hw, hl = (box.outer_width_m + box.wall_m) / 2, (box.outer_length_m + box.wall_m) / 2
    if x0 <= cx - hw and cx + hw <= x1 and y0 <= cy - hl and cy + hl <= y1:
        return '<geom name="table" type="box" pos="0.7 0 0.35" size="0.3 0.5 0.35" rgba=".55 .4 .3 1"/>'
    hw, hl = hw + 0.02, hl + 0.02
    x0, x1, y0, y1 = min(x0, cx - hw), max(x1, cx + hw), min(y0, cy - hl), max(y1, cy + hl)
    return (f'<geom name="table" type="box" pos="{(x0 + x1) / 2:.4f} {(y0 + y1) / 2:.4f} 0.35" '
            f'size="{(x1 - x0) / 2:.4f} {(y1 - y0) / 2:.4f} 0.35" rgba=".55 .4 .3 1"/>')  # fmt: skip


def box_and_blocks_xml(box: BoxAndBlocks, objects: list[GraspObject]) -> str:
    """The table, the box's four walls and its partition (static), and the blocks (free)."""
    cx, cy = box.centre
    top, t = box.table_top_m, box.wall_m / 2
    half_l, half_w, wall_h = box.outer_length_m / 2, box.outer_width_m / 2, box.wall_height_m / 2
    walls = [  # (name, centre x, y, half sizes x, y, z)
        ("bbt_wall_px", cx + half_w, cy, t, half_l, wall_h),
        ("bbt_wall_nx", cx - half_w, cy, t, half_l, wall_h),
        ("bbt_wall_py", cx, cy + half_l, half_w, t, wall_h),
        ("bbt_wall_ny", cx, cy - half_l, half_w, t, wall_h),
        ("bbt_partition", cx, cy, half_w, t, box.partition_height_m / 2),
    ]
    parts = [_table_under(box)]
    parts += [
        f'<geom name="{n}" type="box" pos="{x:.4f} {y:.4f} {top + hz:.4f}" size="{hx:.4f} {hy:.4f} {hz:.4f}" '
        f'rgba=".6 .45 .3 1"/>'
        for n, x, y, hx, hy, hz in walls
    ]
    for o in objects:
        size = " ".join(f"{v:.4f}" for v in o.size)
        parts.append(
            f'<body name="{o.name}" pos="{o.centre[0]:.4f} {o.centre[1]:.4f} {o.centre[2]:.4f}"><freejoint name="{o.name}_free"/>'
            f'<geom name="{o.name}" type="box" size="{size}" mass="{o.mass_kg}" rgba=".2 .5 .9 1" '
            f'friction="1.2 0.02 0.001"/></body>'
        )
    return "".join(parts)


SCENES = ("default", "box_and_blocks")


def build_scene(variant: str = "default", box: BoxAndBlocks | None = None):
    """The MuJoCo model and its free objects: the main job's table ("default"), or the Box and
    Block Test's box ("box_and_blocks"; `box`: its geometry, by default the standard box)."""
    if variant == "box_and_blocks":
        box = box or BoxAndBlocks()
        objects = box_and_blocks_objects(box)
        return build(box_and_blocks_xml(box, objects)), objects
    if variant != "default":
        raise ValueError(f"scene {variant!r}: one of {', '.join(SCENES)}")
    objects = place_objects()
    return build(objects_xml(objects)), objects
