"""The stream table: every stream of a rig, its message type, who writes it, who reads it.

This table is the one contract of the system (docs/architecture.md, "The stream table"). The
typed bus takes a `Stream` (a publisher refuses a message of another type; a subscriber decodes
the table's type), the message registry that decodes recordings, the express set, the access
control rules the router enforces (common/security.py) and `myolink validate` all derive from
it. Adding a stream is one entry here plus its Struct in common/messages/.

Names are the key below `myolink/<rig>/`. A name ending in `/*` is a family of streams (one IMU
per segment, one health stream per service); `stream.at(part)` is one member.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Generic, TypeVar, Union

import msgspec

from common.keys import check_chunk, key
from common.messages.base import Message
from common.messages.intent import HandIntent, JointTarget
from common.messages.prosthesis import ProsthesisState
from common.messages.protocol import CalibrationCue, TrialTarget
from common.messages.robot import RobotScene, RobotState
from common.messages.sensors import EmgBlock, ImuFrame, ImuSample
from common.messages.system import ClockOffsets, Health, LogRecord, Probe
from common.messages.truth import ArmTruth, HandTruth

M = TypeVar("M", bound=Message)

EACH_SERVICE = "*"  # writer of a per-service family: every service writes its own member


@dataclass(frozen=True)
class Stream(Generic[M]):
    name: str  # key below myolink/<rig>/, e.g. "sensors/emg"; "sensors/imu/*" for a family
    type: type[M]  # the one message type it carries (Message: any, for replay)
    writer: str  # the role (service name) allowed to publish it; EACH_SERVICE: its own member
    readers: tuple[str, ...] = ()  # roles allowed to subscribe (the recorder reads everything)
    # express: sent at once (zenoh "express"); else batched with what leaves at the same moment.
    # The sEMG → hand → actuator path is express; four IMUs and two truths every 10 ms batched
    # cost one write instead of six (publisher CPU 11 % → 4 % at 1400 msg/s; a lone batched
    # message arrives ~0.1 ms later).
    express: bool = False
    doc: str = ""
    # readers that run without it (the scripted operator needs no targets and no robot to
    # watch): `myolink validate` notes a missing writer for them instead of failing the deployment
    optional_for: tuple[str, ...] = ()

    @property
    def is_family(self) -> bool:
        return self.name.endswith("/*")

    def at(self, part: str) -> Stream[M]:
        """One member of a family: IMU.at("forearm") is sensors/imu/forearm."""
        if not self.is_family:
            raise ValueError(f"{self.name} is one stream, not a family")
        return dataclasses.replace(self, name=self.name[:-1] + check_chunk(part, "stream part"))

    def matches(self, name: str) -> bool:
        """Whether a concrete stream name is this stream (or a member of this family)."""
        if self.is_family:
            head, _, part = name.rpartition("/")
            return head == self.name[:-2] and bool(part)
        return name == self.name


# -- the table -----------------------------------------------------------------------------------
EMG = Stream("sensors/emg", EmgBlock, "acquisition", ("hand_tracker",), express=True,
             doc="sEMG blocks (channels × samples), the start of the hand path")  # fmt: skip
IMU = Stream("sensors/imu/*", ImuSample, "acquisition", ("arm_tracker",),
             doc="one IMU per arm segment: orientation, gyro, accel (IMUs that are separate devices)")  # fmt: skip
# not under sensors/imu/: that family's wildcard subscribers would take a frame for a segment
IMU_FRAME = Stream("sensors/imus", ImuFrame, "acquisition", ("arm_tracker",),
                   doc="every segment's IMU sampled at one instant, one message (acquisition.imu_frames)")  # fmt: skip
TRUTH_ARM = Stream("truth/arm", ArmTruth, "acquisition",
                   doc="the synthetic operator's true joint angles (scoring only)")  # fmt: skip
TRUTH_HAND = Stream("truth/hand", HandTruth, "acquisition",
                    doc="the synthetic operator's true gesture and force (scoring only)")  # fmt: skip
CUE = Stream("protocol/cue", CalibrationCue, "acquisition", ("arm_tracker",), express=True,
             doc="calibration posture cues")  # fmt: skip
TARGET = Stream("protocol/target", TrialTarget, "trials", ("acquisition",), express=True, optional_for=("acquisition",),
                doc="an online test's current target, for the operator (or a person's display)")  # fmt: skip
JOINT_TARGET = Stream("arm/joint_target", JointTarget, "arm_tracker", ("robot", "actuator_stub"), express=True,
                      doc="7 joint targets for the robot arm")  # fmt: skip
HAND_INTENT = Stream("hand/intent", HandIntent, "hand_tracker", ("robot", "prosthesis", "trials", "actuator_stub"), express=True,
                     doc="gesture + grasp force for the robot hand and the prosthesis")  # fmt: skip
ROBOT_STATE = Stream("robot/state", RobotState, "robot", ("acquisition", "trials"), optional_for=("acquisition",),
                     doc="the simulated arm and hand, 100 Hz (the closed-loop operator watches it)")  # fmt: skip
ROBOT_SCENE = Stream(
    "robot/scene", RobotScene, "robot", doc="every simulated body's pose, for viewers, 20 Hz"
)
PROSTHESIS_STATE = Stream("prosthesis/state", ProsthesisState, "prosthesis",
                          doc="the prosthetic hand's cylinders and forces, 100 Hz")  # fmt: skip
CLOCK_OFFSETS = Stream("clock/offsets", ClockOffsets, "recorder",
                       doc="NTP-style clock offsets of every live service, for offline latency")  # fmt: skip
HEALTH = Stream("health/*", Health, EACH_SERVICE, ("supervisor",), doc="each service's counters, 2 Hz")
LOG = Stream("log/*", LogRecord, EACH_SERVICE, doc="each service's log lines, INFO and above")
PROBE = Stream("test/*", Probe, "loadgen", doc="synthetic load and transport probes")

TABLE: tuple[Stream, ...] = (EMG, IMU, IMU_FRAME, TRUTH_ARM, TRUTH_HAND, CUE, TARGET, JOINT_TARGET, HAND_INTENT,
                             ROBOT_STATE, ROBOT_SCENE, PROSTHESIS_STATE, CLOCK_OFFSETS, HEALTH, LOG, PROBE)  # fmt: skip


def lookup(name: str) -> Stream:
    """The table's stream for a concrete name (a family's member comes back bound to it)."""
    for s in TABLE:
        if s.matches(name):
            return s.at(name.rpartition("/")[2]) if s.is_family else s
    known = ", ".join(s.name for s in TABLE)
    raise KeyError(f"{name!r} is not a stream of the table (common/streams.py): {known}")


def every_key_expr(rig: str) -> list[str]:
    """One key expression per stream of the table on `rig`, for a role that reads everything (the
    recorder, the live view): on a secured router a declaration wider than the rules' keys, such
    as myolink/**, matches none of them."""
    return [key(rig, s.name) for s in TABLE]


def written_by(role: str) -> list[Stream]:
    return [s for s in TABLE if s.writer == role]


def read_by(role: str) -> list[Stream]:
    return [s for s in TABLE if role in s.readers]


# -- the message registry: every type a stream carries, so one decoder reads any recording ------
ALL_TYPES: tuple[type[Message], ...] = tuple(dict.fromkeys(s.type for s in TABLE))
TYPES_BY_NAME: dict[str, type[Message]] = {t.__name__: t for t in ALL_TYPES}
AnyMessage = Union[ALL_TYPES]  # noqa: UP007  (a runtime union of a tuple needs the old spelling)
any_decoder = msgspec.msgpack.Decoder(AnyMessage)
