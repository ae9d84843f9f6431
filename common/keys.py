"""Key expressions: `myolink/<rig>/<name>`. Built here, nowhere else.

Data streams are named in the stream table (common/streams.py); this module only builds keys and
the system's own names: liveliness tokens (`alive/<service>`) and control endpoints
(`ctl/<service>/<verb>`).
"""

from __future__ import annotations

import re

ROOT = "myolink"

_CHUNK = re.compile(r"^[A-Za-z0-9_.\-]+$")


def check_chunk(name: str, what: str = "rig") -> str:
    """A rig or service name must be one plain key chunk (no '/', '*', '$', '?', '#')."""
    if not _CHUNK.match(name):
        raise ValueError(f"{what} name {name!r} must be letters, digits, '_', '-' or '.' only")
    return name


def key(rig: str, name: str) -> str:
    return f"{ROOT}/{check_chunk(rig)}/{name}"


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
