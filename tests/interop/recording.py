"""A myolink recording checked with Foxglove's readers, and its 3D transforms against MuJoCo."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np

from common import streams
from common.mcap_io import McapReader
from tests.interop.node import HERE, node_modules


def read_as_foxglove(path: Path) -> dict:
    node_modules()
    done = subprocess.run(["node", str(HERE / "foxglove_recording.js"), str(path)], capture_output=True,
                          text=True, timeout=600)  # fmt: skip
    if done.returncode != 0:
        raise RuntimeError(done.stderr[-3000:])
    return json.loads(done.stdout)


def transform_errors_mm(path: Path, decoded_tf: list[dict]) -> np.ndarray:
    """For each decoded FrameTransforms message, every arm and hand body's translation against
    MuJoCo's forward kinematics of the joint angles recorded with it (a model of its own)."""
    import mujoco

    from services.robot.sim import RobotSim

    sim = RobotSim()
    scenes = {m.log_time_ns: m.decode() for m in McapReader(path).messages()
              if m.key.endswith("/" + streams.ROBOT_SCENE.name)}  # fmt: skip
    names = [mujoco.mj_id2name(sim.model, mujoco.mjtObj.mjOBJ_BODY, i) for i in range(sim.model.nbody)]
    objects = {o.name for o in sim.objects}
    errors = []
    for tf in decoded_tf:
        scene = scenes[int(tf["log_time"])]
        sim.data.qpos[sim.arm_q] = scene.joint_rad
        sim.data.qpos[sim.hand_q] = scene.finger_rad
        mujoco.mj_kinematics(sim.model, sim.data)
        for child, x, y, z in tf["transforms"]:
            if child in objects:  # free bodies: their pose is the physics', not the joints'
                continue
            errors.append(np.linalg.norm(np.array([x, y, z]) - sim.data.xpos[names.index(child)]) * 1e3)
    return np.array(errors)
