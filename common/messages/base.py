"""Base of every myolink message: a tagged msgspec Struct with a version and a Header."""

from __future__ import annotations

import math
from collections.abc import Iterable

import msgspec

from common.messages.header import Header


class BadMessage(ValueError):
    """A payload decoded but its content is unusable (NaN, wrong size, out of range)."""


class Message(msgspec.Struct, tag=True, tag_field="type", kw_only=True, omit_defaults=True):
    """Tagged by class name, so a recording can be decoded without knowing its keys.

    Schema evolution follows msgspec's rules: a new field gets a default, so last month's
    recordings still decode; `version` is bumped when the meaning of a field changes.
    """

    version: int = 1
    header: Header = msgspec.field(default_factory=Header)

    def check(self) -> None:
        """Raise BadMessage if the content is unusable; the bus calls this on receipt."""


def require_finite(name: str, values: Iterable[float]) -> None:
    for v in values:
        if not math.isfinite(v):
            raise BadMessage(f"{name} holds a non-finite value ({v})")


def require_len(name: str, values: list, n: int) -> None:
    if len(values) != n:
        raise BadMessage(f"{name} must have {n} values, got {len(values)}")
