"""The pinch preset's geometry: the tips meet the cube square and on its middle (real MuJoCo model)."""

from __future__ import annotations

import mujoco
import numpy as np

from services.robot.control import POSTURES
from services.robot.scene import reach_posture
from services.robot.sim import RobotSim


def test_on_the_way_from_open_to_the_pinch_the_tips_meet_the_cube_on_its_middle_and_square_to_its_faces():
    """At the arm's pinch reach, closing on the straight joint path from "open" (as step_posture
    does), the index and thumb tips reach the cube's width where the cube is set (the pinch
    site): within 4 mm of its middle, the line between them within 7° of its face normal."""
    sim = RobotSim()
    m, d = sim.model, sim.data
    d.qpos[sim.arm_q] = reach_posture("pinch_reach")
    qadr = sim._free_adr["cube"][0]
    half = float(m.geom_size[next(g for g, n in sim.object_geom.items() if n == "cube")][0])
    d.qpos[qadr : qadr + 3] = [5.0, 5.0, 5.0]  # out of the fingers' way: the free path alone
    tip = {f: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{f}_tip") for f in ("index", "thumb")}
    contact_gap = 2 * half + m.geom_size[tip["index"]][0] + m.geom_size[tip["thumb"]][0]
    site = sim.centre_site["pinch"]
    for s in np.linspace(0.5, 1.0, 501):
        d.qpos[sim.hand_q] = POSTURES["open"] + s * (POSTURES["pinch"] - POSTURES["open"])
        mujoco.mj_forward(m, d)
        a, b = d.geom_xpos[tip["index"]], d.geom_xpos[tip["thumb"]]
        if np.linalg.norm(a - b) <= contact_gap:
            break
    else:
        raise AssertionError("the tips never close to the cube's width: the preset would not squeeze it")
    rot = d.site_xmat[site].reshape(3, 3)
    off = rot.T @ ((a + b) / 2 - d.site_xpos[site])
    line = rot.T @ ((a - b) / np.linalg.norm(a - b))
    assert np.linalg.norm(off) < 0.004, f"the tips meet {off.round(4)} m off the cube's middle"
    assert np.degrees(np.arccos(abs(line[2]))) < 7.0, f"the pinch line {line.round(3)} is tilted"
