"""The lab assistant: its rules, and a real MuJoCo scene whose cylinder stands off its mark."""

from __future__ import annotations

import numpy as np

from services.robot.assistant import AssistantRules, needs_reset, tilt_deg
from services.robot.sim import RobotSim

RULES = AssistantRules()
HOME = np.array([0.6, 0.0, 0.8]), np.array([1.0, 0.0, 0.0, 0.0])


def test_an_object_off_its_mark_is_put_back_only_when_at_rest_untouched_and_the_hand_is_clear():
    pos, quat = HOME[0] + [0.04, 0.0, 0.0], HOME[1]
    assert needs_reset(RULES, pos, quat, *HOME, speed_m_s=0.0, palm_m=0.5, touched=False)
    assert not needs_reset(RULES, pos, quat, *HOME, speed_m_s=0.0, palm_m=0.5, touched=True)
    assert not needs_reset(RULES, pos, quat, *HOME, speed_m_s=0.0, palm_m=0.1, touched=False)
    assert not needs_reset(RULES, pos, quat, *HOME, speed_m_s=0.2, palm_m=0.5, touched=False)
    assert not needs_reset(
        RULES, HOME[0] + [0.002, 0, 0], quat, *HOME, speed_m_s=0.0, palm_m=0.5, touched=False
    )
    tipped = np.array([np.cos(np.radians(5)), np.sin(np.radians(5)), 0.0, 0.0])  # 10° about x
    assert abs(tilt_deg(tipped, HOME[1]) - 10.0) < 1e-9
    assert needs_reset(RULES, HOME[0], tipped, *HOME, speed_m_s=0.0, palm_m=0.5, touched=False)


def test_the_sim_puts_a_displaced_cylinder_back_on_its_mark_at_rest():
    sim = RobotSim()
    home_pos = sim.home["cylinder"][0].copy()
    qadr, _ = sim._free_adr["cylinder"]
    sim.data.qpos[qadr] += 0.04  # 4 cm off its mark, as a power grasp leaves it
    for _ in range(300):  # let it settle on its pedestal, the arm at home (far away)
        sim.step("open", 0.0)
    assert np.linalg.norm(sim.object_pos("cylinder") - home_pos) > 0.02
    assert sim.put_back_displaced(RULES) == ["cylinder"]
    assert np.allclose(sim.object_pos("cylinder"), home_pos) and sim.put_back_displaced(RULES) == []
    for _ in range(300):  # and it stays there
        sim.step("open", 0.0)
    assert np.linalg.norm(sim.object_pos("cylinder") - home_pos) < 0.002
