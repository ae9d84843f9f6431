"""`myolink render FILE.mcap`: PNG frames of a recording's robot states (headless MuJoCo).

Uses MUJOCO_GL=egl unless the caller chose a backend (software rendering here: ~0.2 s a frame).
"""

from __future__ import annotations

import os
from pathlib import Path

from common import keys, streams
from common.errors import UserError
from common.mcap_io import McapReader


def render_recording(path: str | Path, out_dir: str | Path, every_s: float = 0.5, width: int = 640,
                     height: int = 480) -> list[Path]:  # fmt: skip
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco
    from PIL import Image
    from tqdm import tqdm

    from services.robot.sim import RobotSim

    states = [
        m.decode()
        for m in McapReader(path).messages()
        if keys.stream_of(m.key)[1] == streams.ROBOT_STATE.name
    ]
    if not states:
        raise UserError(f"{path}: no {streams.ROBOT_STATE.name} messages to render")
    picked, last = [], None
    for s in states:
        if last is None or (s.header.stamp_ns - last) / 1e9 >= every_s:
            picked.append(s)
            last = s.header.stamp_ns
    sim = RobotSim()
    renderer = mujoco.Renderer(sim.model, height, width)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = [0.6, -0.1, 0.9]
    cam.distance, cam.azimuth, cam.elevation = 1.4, 200.0, -25.0
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    frames = []
    t0 = picked[0].header.stamp_ns
    for i, s in enumerate(tqdm(picked, desc="render", unit="frame")):
        objects = {n: (p, s.object_quat_wxyz.get(n, [])) for n, p in s.object_pos_m.items()}
        sim.set_state(s.joint_rad, s.finger_rad, objects)
        renderer.update_scene(sim.data, cam)
        f = out / f"frame_{i:04d}_{(s.header.stamp_ns - t0) / 1e9:07.2f}s.png"
        Image.fromarray(renderer.render()).save(f)
        frames.append(f)
    renderer.close()
    return frames
