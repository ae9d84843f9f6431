"""myolink's message types, and the codec shared by bus, recorder and replay.

Messages are tagged Structs (`"type": "<ClassName>"`), so one decoder reads any of them (the
registry of every type is derived from the stream table: common/streams.py); a stream declares
the one type it carries, and the bus rejects anything else.
"""

from __future__ import annotations

import zlib

import msgspec

from common.messages.base import BadMessage, Message
from common.messages.header import OPEN_HOP, Header, Hop, NDArray, Origin
from common.messages.intent import GESTURES, HandIntent, JointTarget
from common.messages.prosthesis import ProsthesisState
from common.messages.protocol import CalibrationCue, TrialTarget
from common.messages.robot import RobotState
from common.messages.schema import json_schema
from common.messages.sensors import SEGMENTS, EmgBlock, ImuFrame, ImuReading, ImuSample
from common.messages.system import ClockOffsets, Health, LogRecord, Probe
from common.messages.truth import ArmTruth, HandTruth

_encode = msgspec.msgpack.Encoder().encode
_crc32 = zlib.crc32


class CorruptFrame(ValueError):
    """A payload whose CRC does not match: damaged on the way, never decoded."""


def frame(body: bytes) -> bytes:
    """msgpack body + CRC-32 (4 bytes, little endian): a flipped byte is caught, not decoded into
    a plausible but wrong command (TCP's checksum does not cover what happens above it)."""
    return body + _crc32(body).to_bytes(4, "little")


# CRC-32 over a body followed by its own CRC (little endian) always gives this residue, and only
# the right CRC gives it: checking the whole payload at once skips slicing out and converting the
# stored CRC (1.3 against 2.1 µs for a 1.7 KB payload)
_CRC32_RESIDUE = 0x2144DF1C


def unframe(payload: bytes) -> bytes:
    if len(payload) < 5 or _crc32(payload) != _CRC32_RESIDUE:
        raise CorruptFrame(f"CRC mismatch on a {len(payload)}-byte payload")
    return payload[:-4]


def encode(msg: Message) -> bytes:
    """`frame(msgpack(msg))`, written out: every publish runs it, and a call less is ~1 µs cold."""
    body = _encode(msg)
    return body + _crc32(body).to_bytes(4, "little")


__all__ = [
    "GESTURES",
    "OPEN_HOP",
    "SEGMENTS",
    "ArmTruth",
    "BadMessage",
    "CalibrationCue",
    "ClockOffsets",
    "CorruptFrame",
    "EmgBlock",
    "HandIntent",
    "HandTruth",
    "Header",
    "Health",
    "Hop",
    "ImuFrame",
    "ImuReading",
    "ImuSample",
    "JointTarget",
    "LogRecord",
    "Message",
    "NDArray",
    "Origin",
    "Probe",
    "ProsthesisState",
    "RobotState",
    "TrialTarget",
    "encode",
    "frame",
    "json_schema",
    "unframe",
]
