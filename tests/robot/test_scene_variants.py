"""Scene variants: the Box and Block Test's box beside the main job's table (real MuJoCo)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from services.robot.scene import BoxAndBlocks, build_scene


def _names(m: mujoco.MjModel, kind: mujoco.mjtObj, n: int) -> list[str]:
    return [mujoco.mj_id2name(m, kind, i) for i in range(n)]


def test_the_box_and_blocks_scene_keeps_the_robot_and_its_blocks_rest_in_the_start_compartment():
    default, _ = build_scene()
    m, blocks = build_scene("box_and_blocks")
    # the same robot: joints, actuators and their gains, sensors, in the same order
    actuators = mujoco.mjtObj.mjOBJ_ACTUATOR
    assert _names(m, actuators, m.nu) == _names(default, actuators, default.nu)
    assert np.array_equal(m.actuator_gainprm, default.actuator_gainprm) and m.nsensor == default.nsensor
    assert "cube" in [b.name for b in blocks] and "cylinder" not in [b.name for b in blocks]
    d = mujoco.MjData(m)
    for _ in range(300):
        mujoco.mj_step(m, d)
    box = BoxAndBlocks()
    at = [d.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b.name)] for b in blocks]
    assert all(box.start_side(p) and not box.far_side(p) for p in at)
    sunk_m = max(abs(p[2] - b.centre[2]) for p, b in zip(at, blocks, strict=True))
    assert sunk_m < 2e-3  # resting on the table, not sinking into it or bouncing
    assert box.far_side(np.array([box.centre_xy[0], box.centre_xy[1] - 0.1, 0.7125]))


def test_an_unknown_scene_is_refused_by_name():
    with pytest.raises(ValueError, match="box_and_blocks"):
        build_scene("bbt")


def test_the_robot_steps_the_box_and_blocks_scene_through_every_gesture():
    """The simulator's payload feed-forward looks up the held object by gesture; the BBT scene has
    no cylinder, so a power grasp there must not look for it."""
    from services.robot.sim import RobotSim

    sim = RobotSim("box_and_blocks")
    q = sim.q
    for gesture in ("open", "power", "pinch", "rest"):
        sim.advance(q, np.zeros(7), gesture, 3.0 if gesture in ("power", "pinch") else 0.0, nstep=10)
    assert sim.scene == "box_and_blocks" and np.isfinite(sim.q).all() and "cube" in sim.object_body
