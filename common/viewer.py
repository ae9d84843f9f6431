"""Channels for viewers, the same in recordings and the live view: schemas and derived channels.

Every stream goes out as itself (JSON with the Foxglove-shaped JSON Schema, common/messages/
schema.py). Beside it, what a person would rather look at, derived here once for both the
recorder and `myolink view`:

- `<rig>/view/emg`: each sEMG block's per-channel RMS (the samples travel as packed bytes);
- `<rig>/view/tf` (foxglove.FrameTransforms) and `<rig>/view/scene` (foxglove.SceneUpdate): the
  robot, its hand and the objects from `robot/scene`, each body a frame under `world` and its
  geoms as primitives, with an arrow per fingertip whose length is its contact force;
- `<rig>/view/prosthesis` (foxglove.SceneUpdate): the prosthetic hand's phalanges from
  `prosthesis/state`, each finger reddening with its measured force;
- `<rig>/view/log` (foxglove.Log): every service's log lines from `log/<service>`.

Foxglove's own message types are protobuf-encoded with foxglove-sdk's classes (its 3D and Log
panels take them by schema name); foxglove-sdk is imported only when such a channel is made.
"""

from __future__ import annotations

import base64
import functools
import itertools
import math
from dataclasses import dataclass

import msgspec
import numpy as np

from common import keys
from common.messages import EmgBlock, LogRecord, Message, json_schema
from common.messages.prosthesis import ProsthesisState
from common.messages.robot import RobotScene
from common.messages.schema import foxglove_schema

ARROW_M_PER_N = 0.005  # a fingertip's force arrow: 5 mm per newton
EMG_VIEW, TF_VIEW, SCENE_VIEW, LOG_VIEW = "view/emg", "view/tf", "view/scene", "view/log"
PROSTHESIS_VIEW = "view/prosthesis"
PROSTHESIS_ORIGIN_M = (0.0, 0.7, 1.0)  # where the prosthetic hand is drawn, beside the robot
FINGER_PITCH_M = 0.022  # fingers side by side along y
LOG_LEVELS = {"DEBUG": "Debug", "INFO": "Info", "WARNING": "Warning", "ERROR": "Error", "CRITICAL": "Fatal"}


@dataclass(frozen=True)
class ChannelSchema:
    name: str
    text: str  # JSON Schema, or a base64 FileDescriptorSet for protobuf (the live view)
    data: bytes  # the same, as MCAP's schema record holds it
    encoding: str  # message encoding: "json" | "protobuf"
    schema_encoding: str  # "jsonschema" | "protobuf"


class EmgRms(msgspec.Struct):
    """What `view/emg` carries: the RMS of each sEMG channel over one block."""

    stamp_ns: int
    rms: list[float]


@functools.cache
def schema_of(msg_type: type) -> ChannelSchema:
    """A message type's channel schema (JSON Schema in Foxglove's shape)."""
    text = msgspec.json.encode(json_schema(msg_type)).decode()
    return ChannelSchema(msg_type.__name__, text, text.encode(), "json", "jsonschema")


@functools.cache
def _emg_schema() -> ChannelSchema:
    text = msgspec.json.encode(foxglove_schema(msgspec.json.schema(EmgRms))).decode()
    return ChannelSchema("myolink.EmgRms", text, text.encode(), "json", "jsonschema")


@functools.cache
def _foxglove_schema(name: str) -> ChannelSchema:
    import foxglove.messages as fm

    s = getattr(fm, name).get_schema()
    data = bytes(s.data)
    return ChannelSchema(s.name, base64.b64encode(data).decode(), data, "protobuf", s.encoding)


def derived(key: str, msg: Message, log_time_ns: int) -> list[tuple[str, ChannelSchema, bytes]]:
    """The viewer channels made from one message: [(topic, schema, payload)]."""
    make = _DERIVED_BY_TYPE.get(type(msg))
    return make(keys.stream_of(key)[0], msg, log_time_ns) if make is not None else []


def has_views(msg_type: type) -> bool:
    """Whether messages of this type make viewer channels (most do not: the recorder asks once
    per type instead of calling `derived` for each of its ~1000 messages a second)."""
    return msg_type in _DERIVED_BY_TYPE


def _emg(rig: str, msg: EmgBlock, _t_ns: int) -> list[tuple[str, ChannelSchema, bytes]]:
    samples = msg.samples.to_numpy().astype(np.float64)
    # what .mean(axis=0) computes (a sum row after row, then one division), without its
    # Python wrapper: a third of this channel's cost on 5×8 blocks, the same bits
    mean_square = np.add.reduce(samples * samples, axis=0) / samples.shape[0]
    rms = np.sqrt(mean_square).round(6).tolist()
    return [(keys.key(rig, EMG_VIEW), _emg_schema(), msgspec.json.encode(EmgRms(msg.header.stamp_ns, rms)))]


def _timestamp(t_ns: int):
    import foxglove.messages as fm

    return fm.Timestamp(sec=t_ns // 1_000_000_000, nsec=t_ns % 1_000_000_000)


def _pose(x: float, y: float, z: float, qw: float, qx: float, qy: float, qz: float):
    import foxglove.messages as fm

    return fm.Pose(position=fm.Vector3(x=x, y=y, z=z), orientation=fm.Quaternion(x=qx, y=qy, z=qz, w=qw))


def _scene(rig: str, msg: RobotScene, t_ns: int) -> list[tuple[str, ChannelSchema, bytes]]:
    import foxglove.messages as fm

    ts = _timestamp(t_ns)
    tf = fm.FrameTransforms(transforms=[
        fm.FrameTransform(timestamp=ts, parent_frame_id="world", child_frame_id=b.name,
                          translation=fm.Vector3(x=b.x, y=b.y, z=b.z),
                          rotation=fm.Quaternion(x=b.qx, y=b.qy, z=b.qz, w=b.qw))
        for b in msg.bodies])  # fmt: skip
    entities = []
    by_body: dict[str, list] = {}
    for s in msg.shapes:
        by_body.setdefault(s.body, []).append(s)
    for body, shapes in by_body.items():
        cubes, cylinders, spheres = [], [], []
        for s in shapes:
            pose = _pose(*s.pose)
            size = fm.Vector3(x=s.size_m[0], y=s.size_m[1], z=s.size_m[2])
            color = fm.Color(r=s.rgba[0], g=s.rgba[1], b=s.rgba[2], a=s.rgba[3])
            if s.kind == "box":
                cubes.append(fm.CubePrimitive(pose=pose, size=size, color=color))
            elif s.kind == "cylinder":
                cylinders.append(
                    fm.CylinderPrimitive(pose=pose, size=size, bottom_scale=1.0, top_scale=1.0, color=color)
                )
            else:
                spheres.append(fm.SpherePrimitive(pose=pose, size=size, color=color))
        entities.append(fm.SceneEntity(timestamp=ts, frame_id=body, id=f"body/{body}", frame_locked=True,
                                       cubes=cubes, cylinders=cylinders, spheres=spheres))  # fmt: skip
    up = (0.70710678, 0.0, -0.70710678, 0.0)  # an arrow points along its pose's +x: turned to +z
    arrows = [fm.ArrowPrimitive(pose=_pose(*msg.fingertip_pos_m[f], *up), shaft_length=max(n * ARROW_M_PER_N, 1e-4),
                                shaft_diameter=0.004, head_length=0.01, head_diameter=0.01,
                                color=fm.Color(r=0.9, g=0.2, b=0.1, a=1.0))
              for f, n in msg.fingertip_force_n.items() if f in msg.fingertip_pos_m]  # fmt: skip
    entities.append(fm.SceneEntity(timestamp=ts, frame_id="world", id="fingertip_forces", arrows=arrows))
    return [
        (keys.key(rig, TF_VIEW), _foxglove_schema("FrameTransforms"), tf.encode()),
        (
            keys.key(rig, SCENE_VIEW),
            _foxglove_schema("SceneUpdate"),
            fm.SceneUpdate(entities=entities).encode(),
        ),
    ]


def _prosthesis(rig: str, msg: ProsthesisState, t_ns: int) -> list[tuple[str, ChannelSchema, bytes]]:
    """Each phalanx a box between its joints, the fingers side by side in the x-z plane."""
    import foxglove.messages as fm

    if not msg.joints_mm:
        return []
    ox, oy, oz = PROSTHESIS_ORIGIN_M
    cubes = []
    for i, points in enumerate(msg.joints_mm):
        force = msg.force_n[i] if i < len(msg.force_n) else 0.0
        shade = min(force / 5.0, 1.0)
        color = fm.Color(r=0.6 + 0.4 * shade, g=0.6 * (1 - shade), b=0.6 * (1 - shade), a=1.0)
        pts = list(zip(points[0::2], points[1::2], strict=True))
        for (x0, y0), (x1, y1) in itertools.pairwise(pts):
            length = math.hypot(x1 - x0, y1 - y0) / 1000
            pitch = -math.atan2(y1 - y0, x1 - x0)  # about world y: the finger's +x turned towards −z
            pose = _pose(ox + (x0 + x1) / 2000, oy + i * FINGER_PITCH_M, oz + (y0 + y1) / 2000,
                         math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0)  # fmt: skip
            cubes.append(
                fm.CubePrimitive(pose=pose, size=fm.Vector3(x=length, y=0.014, z=0.014), color=color)
            )
    entity = fm.SceneEntity(timestamp=_timestamp(t_ns), frame_id="world", id="prosthesis", cubes=cubes)
    return [
        (
            keys.key(rig, PROSTHESIS_VIEW),
            _foxglove_schema("SceneUpdate"),
            fm.SceneUpdate(entities=[entity]).encode(),
        )
    ]


def _log(rig: str, msg: LogRecord, t_ns: int) -> list[tuple[str, ChannelSchema, bytes]]:
    import foxglove.messages as fm

    log = fm.Log(timestamp=_timestamp(t_ns), level=getattr(fm.LogLevel, LOG_LEVELS.get(msg.level, "Unknown")), message=msg.message,
                 name=f"{msg.service}: {msg.logger}", file=msg.file, line=msg.line)  # fmt: skip
    return [(keys.key(rig, LOG_VIEW), _foxglove_schema("Log"), log.encode())]


_DERIVED_BY_TYPE = {EmgBlock: _emg, RobotScene: _scene, LogRecord: _log, ProsthesisState: _prosthesis}
