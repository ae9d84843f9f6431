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
from common.world.blocks import BoxAndBlocks, CarryConfig, carry_postures, carry_waypoints
from services.robot.control import POSTURES
from services.robot.mjcf import FINGERS
from services.robot.scene import build_scene, reach_posture
from services.robot.sim import RobotSim


def _yawed(rotation: np.ndarray, yaw_rad: float) -> np.ndarray:
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ rotation


def clearance(yaw_deg: float = 0.0, depth_m: float = 1e-3) -> dict[str, Any]:
    """Per block, per waypoint: the IK's errors and the robot's contacts deeper than depth_m."""
    model, objects = build_scene("box_and_blocks")
    data = mujoco.MjData(model)
    box, cfg = BoxAndBlocks(), CarryConfig()
    q_pinch = reach_posture("pinch_reach")
    palm = _yawed(site_pose(q_pinch)[1], np.radians(yaw_deg))
    name = lambda kind, i: mujoco.mj_id2name(model, kind, i) or ""  # noqa: E731
    base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "base")
    robot = {g for g in range(model.ngeom) if model.body_rootid[model.geom_bodyid[g]] == base}
    hand_q = [int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{f}_j{k}")])
              for f in FINGERS for k in range(4)]  # fmt: skip
    blocks = []
    for block in objects:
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
        blocks.append({"block": block.name, "reached": reached, "steps": steps,
                       "clear": reached and not any(s["contacts"] for s in steps)})  # fmt: skip
    return {"yaw_deg": yaw_deg, "depth_mm": depth_m * 1e3,
            "clear_blocks": sum(b["clear"] for b in blocks), "blocks": blocks}  # fmt: skip


def step_cost(steps: int = 1000, rounds: int = 2) -> dict[str, float]:
    """CPU µs per 1 ms physics step (`advance`, 2 steps a wake-up, the arm holding, after 1 s
    for the blocks to settle), the two scenes alternated `rounds` times; the best round each."""
    best: dict[str, float] = {}
    for _ in range(rounds):
        for scene in ("default", "box_and_blocks"):
            sim = RobotSim(scene)
            q = sim.q
            for _ in range(500):
                sim.advance(q, np.zeros(7), "open", 0.0, nstep=2)
            t0 = time.process_time()
            for _ in range(steps // 2):
                sim.advance(q, np.zeros(7), "open", 0.0, nstep=2)
            us = (time.process_time() - t0) / steps * 1e6
            best[scene] = round(min(best.get(scene, np.inf), us), 1)
    return best
