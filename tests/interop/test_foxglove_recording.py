"""A recording written by our recorder's writer, read as Foxglove reads it: the robot's 3D scene
from a real MuJoCo run, its transforms within 1 mm of MuJoCo's own body positions."""

from __future__ import annotations

import msgspec
import numpy as np

from common import viewer
from common.clock import now_ns
from common.mcap_io import McapWriter
from common.messages import EmgBlock, Header, LogRecord, NDArray, ProsthesisState
from common.messages.robot import RobotScene
from services.prosthesis.mechanism import FINGERS, joint_angles, phalanx_segments
from services.robot import viewer_scene
from services.robot.sim import RobotSim
from tests.interop.recording import read_as_foxglove, transform_errors_mm


def prosthesis_state(closed: float) -> ProsthesisState:
    """The five fingers a share `closed` of their stroke in, through the real mechanism."""
    xs = [closed * g.stroke_mm for g in FINGERS]
    joints = []
    for g, x in zip(FINGERS, xs, strict=True):
        segments = phalanx_segments(g, joint_angles(g, x))
        joints.append([float(v) for pt in [segments[0][0], *(e for _, e in segments)] for v in pt])
    n = len(FINGERS)
    return ProsthesisState(fingers=[g.name for g in FINGERS], cylinder_mm=xs, command_mm=xs, force_n=[closed * 3] * n,
                           target_n=[2.0] * n, phases=["track"] * n, mode="mpc", gesture="power", object="sponge",
                           hand_mode="tracking", joints_mm=joints)  # fmt: skip


def test_the_recorded_3d_scene_is_foxglove_s_and_matches_mujoco(tmp_path):
    sim = RobotSim()
    names, shapes = viewer_scene.body_names(sim.model), viewer_scene.shapes(sim.model)
    path = tmp_path / "scene.mcap"
    w = McapWriter(path)
    rng = np.random.default_rng(0)
    q = sim.q.copy()
    for k in range(60):  # the arm moves, the fingers close: 60 frames of real physics
        q += rng.normal(0, 0.01, 7)
        for _ in range(10):
            sim.advance(q, np.zeros(7), "power", 5.0)
        t = now_ns()
        msgs = [("myolink/r/robot/scene", RobotScene(header=Header(stamp_ns=t), bodies=viewer_scene.body_poses(sim.model, sim.data, names),
                                                  shapes=shapes if k % 20 == 0 else [], fingertip_force_n=sim.fingertip_forces(),
                                                  fingertip_pos_m={f: sim.data.site_xpos[i].tolist() for f, i in sim.tip_site.items()},
                                                  joint_rad=sim.q.tolist(), finger_rad=sim.finger_q.tolist())),
                ("myolink/r/sensors/emg", EmgBlock(header=Header(stamp_ns=t), rate_hz=1e3, samples=NDArray.from_numpy(rng.normal(size=(5, 8)).astype(np.float32)))),
                ("myolink/r/log/robot", LogRecord(service="robot", level="INFO", message=f"frame {k}")),
                ("myolink/r/prosthesis/state", prosthesis_state(k / 60))]  # fmt: skip
        for key, msg in msgs:
            w.write(key, type(msg).__name__, msgspec.json.encode(msg), t, t, k)
            for topic, schema, data in viewer.derived(key, msg, t + w.wall_offset_ns):
                w.write_derived(topic, schema, data, t)
    w.close()
    seen = read_as_foxglove(path)
    topics = seen["topics"]
    assert {t: v for t, v in topics.items() if not v["parsed"] or v["invalid"]} == {}
    assert (
        topics["myolink/r/view/tf"]["schema"] == "foxglove.FrameTransforms"
        and topics["myolink/r/view/tf"]["messages"] == 60
    )
    assert topics["myolink/r/view/scene"]["schema"] == "foxglove.SceneUpdate"
    assert topics["myolink/r/view/log"]["schema"] == "foxglove.Log"
    assert topics["myolink/r/view/prosthesis"]["schema"] == "foxglove.SceneUpdate"
    assert topics["myolink/r/view/prosthesis"]["messages"] == 60
    errors = transform_errors_mm(path, seen["tf"])
    assert len(errors) >= 6 * 26 and errors.max() < 1.0, errors.max()
