"""Key expressions: `myolink/<rig>/<stream>` (DESIGN §3). Build keys here, nowhere else."""

from __future__ import annotations

import re

ROOT = "myolink"
EMG = "sensors/emg"
IMU_PREFIX = "sensors/imu"
TRUTH_ARM = "truth/arm"
TRUTH_HAND = "truth/hand"
JOINT_TARGET = "arm/joint_target"
HAND_INTENT = "hand/intent"
ROBOT_STATE = "robot/state"
PROSTHESIS_STATE = "prosthesis/state"
CUE = "protocol/cue"
CLOCK_OFFSETS = "clock/offsets"

# Streams on the sEMG → hand → actuator path leave at once (zenoh "express"); the rest (IMU,
# truth, states, health) are batched with what is sent at the same moment: four IMU samples and
# two truths every 10 ms then cost one write instead of six (publisher CPU 11 % → 4 %, each
# subscriber's 7 % → 3 % for 1400 msg/s; a lone batched message arrives ~0.1 ms later).
EXPRESS_STREAMS = frozenset({EMG, HAND_INTENT, JOINT_TARGET, CUE})

_CHUNK = re.compile(r"^[A-Za-z0-9_.\-]+$")


def check_chunk(name: str, what: str = "rig") -> str:
    """A rig or service name must be one plain key chunk (no '/', '*', '$', '?', '#')."""
    if not _CHUNK.match(name):
        raise ValueError(f"{what} name {name!r} must be letters, digits, '_', '-' or '.' only")
    return name


def key(rig: str, stream: str) -> str:
    return f"{ROOT}/{check_chunk(rig)}/{stream}"


def imu(segment: str) -> str:
    return f"{IMU_PREFIX}/{check_chunk(segment, 'segment')}"


HEALTH_ALL = "health/*"


def health(service: str) -> str:
    return f"health/{check_chunk(service, 'service')}"


def alive(service: str) -> str:
    return f"alive/{check_chunk(service, 'service')}"


def ctl(service: str, verb: str) -> str:
    return f"ctl/{check_chunk(service, 'service')}/{verb}"


def stream_of(full_key: str) -> tuple[str, str]:
    """Split `myolink/<rig>/<stream>` into (rig, stream)."""
    parts = full_key.split("/", 2)
    if len(parts) < 3 or parts[0] != ROOT:
        raise ValueError(f"{full_key!r} is not a myolink key (myolink/<rig>/<stream>)")
    return parts[1], parts[2]
