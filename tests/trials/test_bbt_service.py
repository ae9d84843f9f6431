"""The trials service running the Box and Block Test, in process on the fake bus: it cues the test,
keeps the blocks it sees on robot/state, ends the trial with a rest cue after its duration, and
writes the count with a row per lift."""

from __future__ import annotations

import json

import numpy as np

from common import streams
from common.messages import Header, RobotState
from common.testing import FakeBus, run_steps
from common.world.blocks import box_for_scale
from services.trials.config import BbtConfig, TrialsConfig
from services.trials.service import TrialsService


def _state(block_m: np.ndarray, gesture: str) -> RobotState:
    return RobotState(header=Header(stamp_ns=1), joint_rad=[0.0] * 7, joint_vel_rad_s=[0.0] * 7, torque_nm=[0.0] * 7,
                      finger_rad=[], fingertip_force_n={}, grasp_force_n=0.0, desired_force_n=0.0, gesture=gesture,
                      object_pos_m={"cube": block_m.tolist(), "block1": [0.4, 0.0, 0.72]}, arm_mode="tracking",
                      hand_mode="tracking")  # fmt: skip


def test_it_cues_the_test_counts_a_carried_block_and_ends_with_a_rest(tmp_path):
    box = box_for_scale(3.0)
    out = tmp_path / "trials.json"
    cfg = TrialsConfig(task="bbt", warmup_s=0.1, out=str(out), bbt=BbtConfig(duration_s=4.0, scale=3.0))
    svc = TrialsService(cfg, FakeBus(service="trials"))
    svc.start()
    start = np.array([*box.start_centre, box.table_top_m + box.cube_half_m])
    far = np.array([box.centre[0], box.centre[1] + 0.2, box.table_top_m + box.cube_half_m])
    up = np.array([0.0, 0.0, 0.2])
    for k in range(
        600
    ):  # 6 s at 100 Hz: the block rests, is pinched, carried over, then lies on the far side
        t = k / 100
        if t < 1.5:
            block, gesture = start, "open"
        elif t < 2.5:  # in the hand, moving from over the start to over the far compartment
            block, gesture = start + up + (far - start) * (t - 1.5), "pinch"
        else:
            block, gesture = far, "open"
        svc.bus.inject(streams.ROBOT_STATE, _state(block, gesture))
        run_steps(svc, 0.01)
    targets = svc.bus.published(streams.TARGET)
    assert targets[0].task == "bbt" and targets[0].trial == 0 and targets[-1].trial == -1
    svc.stop()
    result = json.loads(out.read_text())
    m = result["metrics"]
    assert result["task"] == "bbt" and m["blocks"] == 1 and m["drops"] == 0 and m["box_scale"] == 3.0
    assert [r["block"] for r in result["rows"]] == ["cube"] and result["rows"][0]["counted"]
