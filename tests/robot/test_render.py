from __future__ import annotations

import msgspec
import numpy as np
import pytest

from common import keys, streams
from common.mcap_io import McapWriter
from common.messages import Header, RobotState


def test_render_writes_frames_of_recorded_states(tmp_path):
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    from services.robot.render import render_recording
    from services.robot.sim import RobotSim

    sim = RobotSim()
    try:
        mujoco.Renderer(sim.model, 48, 64).close()
    except Exception as e:  # no EGL/OSMesa on this machine
        pytest.skip(f"headless rendering unavailable: {e}")
    w = McapWriter(tmp_path / "r.mcap")
    for i in range(3):
        st = RobotState(
            header=Header(seq=i, stamp_ns=i * 1_000_000_000 + 1), joint_rad=[0.1 * i] * 7, joint_vel_rad_s=[0.0] * 7,
            torque_nm=[0.0] * 7, finger_rad=[0.0] * 16, fingertip_force_n={}, grasp_force_n=0.0, desired_force_n=0.0,
            gesture="open", object_pos_m={o.name: o.centre.tolist() for o in sim.objects}, arm_mode="hold",
            hand_mode="hold",
        )  # fmt: skip
        w.write(
            keys.key("r", streams.ROBOT_STATE.name),
            "RobotState",
            msgspec.json.encode(st),
            i * 10**9 + 2,
            st.header.stamp_ns,
            i,
        )
    w.close()
    frames = render_recording(tmp_path / "r.mcap", tmp_path / "frames", every_s=0.5, width=160, height=120)
    assert len(frames) == 3
    from PIL import Image

    a, b = (np.asarray(Image.open(f)) for f in (frames[0], frames[2]))
    assert a.std() > 0 and np.abs(a.astype(int) - b.astype(int)).sum() > 0, "the arm moved between frames"
