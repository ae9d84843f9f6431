"""`myolink bench bbt-reach`: can the robot's hand carry a Box and Block Test block at all?

For every block of the BBT scene, the carry's waypoints (common/world/blocks.py) become arm
postures by inverse kinematics (common/kinematics.py) with the palm turned as in the main job's
pinch (optionally turned about the vertical by `yaw_deg`); the model is posed there with the hand
in the waypoint's gesture preset and the other blocks where they lie, and every contact of the
robot with the table, the box or another block that goes deeper than `depth_m` is listed. A block
whose carry lists none, with every waypoint reached (IK within 2 mm and 2°), could be carried;
one that lists some cannot without the hand pushing through the box. Also: the physics step's CPU cost in both scenes (alternated, process time), to
judge whether the robot keeps real time with the blocks.
"""

from __future__ import annotations

import time
from typing import Any

import mujoco
import numpy as np

from common.kinematics import site_pose
from common.world.blocks import (
    BoxAndBlocks,
    box_for_scale,
    carry_config,
    carry_postures,
    carry_waypoints,
    next_block,
)
from services.robot.control import POSTURES
from services.robot.mjcf import FINGERS
from services.robot.scene import build_scene, reach_posture
from services.robot.sim import RobotSim


def _yawed(rotation: np.ndarray, yaw_rad: float) -> np.ndarray:
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ rotation


def clearance(yaw_deg: float = 0.0, depth_m: float = 1e-3, box: BoxAndBlocks | None = None) -> dict[str, Any]:
    """Per block, per waypoint: the IK's errors and the robot's contacts deeper than depth_m, in
    `box` (default: the standard box)."""
    box = box or BoxAndBlocks()
    cfg = carry_config(box)
    model, objects = build_scene("box_and_blocks", box)
    data = mujoco.MjData(model)
    q_pinch = reach_posture("pinch_reach")
    palm = _yawed(site_pose(q_pinch)[1], np.radians(yaw_deg))
    name = lambda kind, i: mujoco.mj_id2name(model, kind, i) or ""  # noqa: E731
    base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "base")
    robot = {g for g in range(model.ngeom) if model.body_rootid[model.geom_bodyid[g]] == base}
    hand_q = [int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{f}_j{k}")])
              for f in FINGERS for k in range(4)]  # fmt: skip
    free_q = {o.name: int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{o.name}_free")])
              for o in objects}  # fmt: skip
    by_name = {o.name: o for o in objects}
    seen = {o.name: o.centre for o in objects}
    order: list[str] = []
    while (n := next_block(seen, box, set(order))) is not None:  # the order the operator carries them in
        order.append(n)
    blocks = []
    for k, block in enumerate(by_name[n] for n in order):
        for done in order[:k]:  # carried already: lying where they were released
            drop = carry_waypoints(by_name[done].centre, box, cfg)[-2].pinch_m
            data.qpos[free_q[done] : free_q[done] + 3] = (drop[0], drop[1], box.table_top_m + box.cube_half_m)
        steps, gesture, q_arm = [], "open", q_pinch
        for posture in carry_postures(carry_waypoints(block.centre, box, cfg), palm, q_pinch):
            gesture = posture.gesture
            if posture.joint_rad is not None:
                q_arm = posture.joint_rad
            data.qpos[:7], data.qpos[hand_q] = q_arm, POSTURES[gesture]
            mujoco.mj_forward(model, data)
            hits = set()
            for i in range(data.ncon):
                c = data.contact[i]
                if c.dist < -depth_m and (c.geom1 in robot) != (c.geom2 in robot):
                    ours, other = (c.geom1, c.geom2) if c.geom1 in robot else (c.geom2, c.geom1)
                    if name(mujoco.mjtObj.mjOBJ_GEOM, other) == block.name:
                        continue  # the block being carried: touching it is the point
                    part = name(mujoco.mjtObj.mjOBJ_BODY, int(model.geom_bodyid[ours]))
                    hits.add(f"{part}→{name(mujoco.mjtObj.mjOBJ_GEOM, other)}")
            steps.append({"waypoint": posture.name, "gesture": gesture, "contacts": sorted(hits),
                          "ik_position_error_mm": round(posture.position_error_m * 1e3, 2),
                          "ik_orientation_error_deg": round(float(np.degrees(posture.orientation_error_rad)), 2)})  # fmt: skip
        reached = all(s["ik_position_error_mm"] < 2.0 and s["ik_orientation_error_deg"] < 2.0 for s in steps)
        on_box = any(c.split("→")[1] not in by_name for s in steps for c in s["contacts"])
        blocks.append({"block": block.name, "reached": reached, "steps": steps,
                       "clear": reached and not any(s["contacts"] for s in steps),
                       "clear_of_box": reached and not on_box})  # fmt: skip
    worst = lambda key: max(s[key] for b in blocks for s in b["steps"])  # noqa: E731
    return {"scale": box.scale, "yaw_deg": yaw_deg, "depth_mm": depth_m * 1e3,
            "clear_blocks": sum(b["clear"] for b in blocks),
            "clear_of_box_blocks": sum(b["clear_of_box"] for b in blocks), "reached_blocks": sum(b["reached"] for b in blocks),
            "ik_position_error_mm_max": worst("ik_position_error_mm"),
            "ik_orientation_error_deg_max": worst("ik_orientation_error_deg"), "blocks": blocks}  # fmt: skip


def find_scale(scales: list[float], yaw_deg: float = 0.0) -> dict[str, Any]:
    """`clearance` of the fitted box at each scale (ascending), and the smallest at which every
    carry is clear of the box and the table with every waypoint reached (None: none is)."""
    rows = []
    for scale in scales:
        r = clearance(yaw_deg, box=box_for_scale(scale))
        rows.append({k: v for k, v in r.items() if k != "blocks"} | {"blocks": len(r["blocks"])})
    smallest = next((r["scale"] for r in rows if r["clear_of_box_blocks"] == r["blocks"]), None)
    return {"yaw_deg": yaw_deg, "smallest_clear_scale": smallest, "scales": rows}


def step_cost(box: BoxAndBlocks | None = None, steps: int = 1000, rounds: int = 2) -> dict[str, float]:
    """CPU µs per 1 ms physics step (`advance`, 2 steps a wake-up, the arm holding, after 1 s
    for the blocks to settle), the two scenes alternated `rounds` times; the best round each."""
    best: dict[str, float] = {}
    for _ in range(rounds):
        for scene in ("default", "box_and_blocks"):
            sim = RobotSim(scene, box if scene == "box_and_blocks" else None)
            q = sim.q
            for _ in range(500):
                sim.advance(q, np.zeros(7), "open", 0.0, nstep=2)
            t0 = time.process_time()
            for _ in range(steps // 2):
                sim.advance(q, np.zeros(7), "open", 0.0, nstep=2)
            us = (time.process_time() - t0) / steps * 1e6
            best[scene] = round(min(best.get(scene, np.inf), us), 1)
    return best
