"""Ground truth of the synthetic operator: for scoring only, never an input to a controller.

Truth is batched (acquisition's `truth_batch`): a message carries its newest sample in its own
fields and header, and the samples before it in `earlier`, oldest first. Each message costs every
receiver tens of µs whatever its size (the recorder's ~170 µs a message, docs/results.md), and
nothing reads truth live, so ten samples a message cost a tenth. `samples()` gives one message per
sample, stamped with its own time, so readers never see the batching; recordings made before it
(no `earlier`) read the same way.
"""

from __future__ import annotations

import msgspec

from common.messages.base import Message, require_finite, require_len
from common.messages.header import Header

N_ARM_JOINTS = 7


class ArmTruthSample(msgspec.Struct, kw_only=True, omit_defaults=True):
    stamp_ns: int
    joint_rad: list[float]
    phase: str = ""


class ArmTruth(Message):
    """True human joint angles (shoulder 3, elbow 1, wrist 3), radians, in the K-Arm convention."""

    joint_rad: list[float]
    phase: str = ""
    earlier: list[ArmTruthSample] = []

    def check(self) -> None:
        for q in (self.joint_rad, *(s.joint_rad for s in self.earlier)):
            require_len("joint_rad", q, N_ARM_JOINTS)
            require_finite("joint_rad", q)

    def samples(self) -> list[ArmTruth]:
        """One message per sample, oldest first, each with its own stamp."""
        return _unbatch(self)

    def sample(self) -> ArmTruthSample:
        return _sample_of(self, ArmTruthSample)


class HandTruthSample(msgspec.Struct, kw_only=True, omit_defaults=True):
    stamp_ns: int
    gesture: str
    force_n: float
    activation: float = 0.0
    onset_ns: int = 0
    phase: str = ""


class HandTruth(Message):
    """True gesture, grasp force and the onset of the current gesture."""

    gesture: str
    force_n: float
    activation: float = 0.0
    onset_ns: int = 0
    phase: str = ""
    earlier: list[HandTruthSample] = []

    def check(self) -> None:
        require_finite("force_n", [self.force_n, *(s.force_n for s in self.earlier)])

    def samples(self) -> list[HandTruth]:
        """One message per sample, oldest first, each with its own stamp."""
        return _unbatch(self)

    def sample(self) -> HandTruthSample:
        return _sample_of(self, HandTruthSample)


def _sample_of(msg, sample_type):
    """The message's own sample as an `earlier` entry: its fields, stamped with its header's time."""
    fields = {f: getattr(msg, f) for f in sample_type.__struct_fields__ if f != "stamp_ns"}
    return sample_type(stamp_ns=msg.header.stamp_ns, **fields)


def _unbatch(msg):
    """A batch as one message per sample (each entry of `earlier`, then the message itself)."""
    out = []
    for s in msg.earlier:
        fields = {f: getattr(s, f) for f in s.__struct_fields__ if f != "stamp_ns"}
        out.append(type(msg)(header=Header(stamp_ns=s.stamp_ns), **fields))
    return [*out, msgspec.structs.replace(msg, earlier=[])]
