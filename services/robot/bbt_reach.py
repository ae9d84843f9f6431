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
    carry_palm,
    carry_postures,
    carry_waypoints,
    next_block,
)
from common.world.closed_loop import HOME_POSTURE_RAD
from common.world.scenario import min_jerk
from services.robot.control import POSTURES
from services.robot.mjcf import FINGERS
from services.robot.scene import build_scene, reach_posture
from services.robot.sim import RobotSim

PATH_FRACTIONS = (0.25, 0.5, 0.75, 1.0)  # of each joint-space move, checked for contacts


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
    palm = _yawed(carry_palm(site_pose(q_pinch)[1], cfg), np.radians(yaw_deg))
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

    def robot_contacts(carried: str) -> set[str]:
        hits = set()
        for i in range(data.ncon):
            c = data.contact[i]
            if c.dist < -depth_m and (c.geom1 in robot) != (c.geom2 in robot):
                ours, other = (c.geom1, c.geom2) if c.geom1 in robot else (c.geom2, c.geom1)
                if name(mujoco.mjtObj.mjOBJ_GEOM, other) == carried:
                    continue  # the block being carried: touching it is the point
                part = name(mujoco.mjtObj.mjOBJ_BODY, int(model.geom_bodyid[ours]))
                hits.add(f"{part}→{name(mujoco.mjtObj.mjOBJ_GEOM, other)}")
        return hits

    blocks, q_from = [], np.asarray(HOME_POSTURE_RAD)
    for k, block in enumerate(by_name[n] for n in order):
        for done in order[:k]:  # carried already: lying where they were released
            drop = carry_waypoints(by_name[done].centre, box, cfg)[-2].pinch_m
            data.qpos[free_q[done] : free_q[done] + 3] = (drop[0], drop[1], box.table_top_m + box.cube_half_m)
        steps, gesture, q_prev = [], "open", q_from
        for posture in carry_postures(carry_waypoints(block.centre, box, cfg), palm, q_pinch):
            gesture = posture.gesture
            q_arm = posture.joint_rad if posture.joint_rad is not None else q_prev
            hits = set()
            # the waypoint and the joint-space path to it (a sub-movement runs near that line)
            for frac in PATH_FRACTIONS:
                data.qpos[:7], data.qpos[hand_q] = q_prev + frac * (q_arm - q_prev), POSTURES[gesture]
                mujoco.mj_forward(model, data)
                hits |= robot_contacts(block.name)
            q_prev = q_arm
            steps.append({"waypoint": posture.name, "gesture": gesture, "contacts": sorted(hits),
                          "ik_position_error_mm": round(posture.position_error_m * 1e3, 2),
                          "ik_orientation_error_deg": round(float(np.degrees(posture.orientation_error_rad)), 2)})  # fmt: skip
        q_from = q_prev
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


def drive_carries(box: BoxAndBlocks, force_n: float = 5.0, move_s: float = 1.0) -> dict[str, Any]:
    """The simulator driven by reference through every carry (no operator, no trackers):
    minimum-jerk moves of `move_s` between the carry's postures, each held 0.2 s, the gestures
    held 0.8 s, from the closed-loop operator's home posture; the blocks in the operator's order.
    Per block: whether it landed in the far compartment, how high it was lifted, the highest
    touch force, and the arm's largest lag behind the reference (an arm held up by the box)."""
    cfg = carry_config(box)
    sim = RobotSim("box_and_blocks", box)
    palm = carry_palm(site_pose(reach_posture("pinch_reach"))[1], cfg)

    def move(q0: np.ndarray, q1: np.ndarray, duration_s: float, gesture: str, force: float) -> float:
        n = max(1, round(duration_s * 500))
        for k in range(n):
            sim.advance(q0 + (q1 - q0) * float(min_jerk(np.array([(k + 1) / n]))[0]), np.zeros(7), gesture,
                        force, nstep=2)  # fmt: skip
        return float(np.abs(sim.q - q1).max())  # how far the arm lags its goal at the end

    q = np.asarray(HOME_POSTURE_RAD)
    move(sim.q, q, 2.0, "open", 0.0)
    rows, tried = [], set()
    while (name := next_block({n: sim.object_pos(n) for n in sim.object_body}, box, tried)) is not None:
        tried.add(name)
        start = sim.object_pos(name)
        lifted, peak, lag = 0.0, 0.0, 0.0
        for p in carry_postures(carry_waypoints(start, box, cfg), palm, q):
            force = force_n if p.gesture == "pinch" else 0.0
            if p.joint_rad is None:
                move(q, q, 0.8, p.gesture, force)
            else:
                lag = max(lag, move(q, p.joint_rad, move_s, p.gesture, force))
                move(p.joint_rad, p.joint_rad, 0.2, p.gesture, force)
                q = p.joint_rad
            lifted = max(lifted, float(sim.object_pos(name)[2] - start[2]))
            peak = max(peak, sum(sim.fingertip_forces().values()))
        move(q, q, 1.0, "open", 0.0)
        rows.append({"block": name, "landed_far": box.far_side(sim.object_pos(name)), "lifted_m": round(lifted, 3),
                     "peak_touch_n": round(peak, 1), "arm_lag_rad": round(lag, 3)})  # fmt: skip
    return {"scale": box.scale, "landed_far": sum(r["landed_far"] for r in rows), "blocks": rows}
