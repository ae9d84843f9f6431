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
        own = ArmTruth(header=self.header, joint_rad=self.joint_rad, phase=self.phase)
        return [ArmTruth(header=Header(stamp_ns=s.stamp_ns), joint_rad=s.joint_rad, phase=s.phase)
                for s in self.earlier] + [own]  # fmt: skip

    def sample(self) -> ArmTruthSample:
        return ArmTruthSample(stamp_ns=self.header.stamp_ns, joint_rad=self.joint_rad, phase=self.phase)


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
        own = HandTruth(header=self.header, gesture=self.gesture, force_n=self.force_n,
                        activation=self.activation, onset_ns=self.onset_ns, phase=self.phase)  # fmt: skip
        return [HandTruth(header=Header(stamp_ns=s.stamp_ns), gesture=s.gesture, force_n=s.force_n,
                          activation=s.activation, onset_ns=s.onset_ns, phase=s.phase)
                for s in self.earlier] + [own]  # fmt: skip

    def sample(self) -> HandTruthSample:
        return HandTruthSample(stamp_ns=self.header.stamp_ns, gesture=self.gesture, force_n=self.force_n,
                               activation=self.activation, onset_ns=self.onset_ns, phase=self.phase)  # fmt: skip
