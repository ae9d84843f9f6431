"""The header every message starts with, and the numpy array carrier.

A header carries the provenance needed to measure latency end to end (docs/architecture.md, "Messages"):
`stamp_ns` is when the data was measured at its source, `origin` lists the source stamps of the
sensor data a message was computed from, and `hops` is the trace of services it went through, each
with the time it received its input and the time it sent its output.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import msgspec

if TYPE_CHECKING:
    import numpy as np

OPEN_HOP = -1  # send_ns of a hop whose service has received but not yet sent


class Hop(msgspec.Struct, array_like=True):
    """[service, recv_ns, send_ns]: an array, not a map, to keep the hot path short."""

    service: str
    recv_ns: int
    send_ns: int = OPEN_HOP


class Origin(msgspec.Struct, array_like=True):
    """[stream, seq, stamp_ns]: source stamp of one upstream sensor message (stream relative to the rig)."""

    stream: str
    seq: int
    stamp_ns: int


class Header(msgspec.Struct, omit_defaults=True):
    seq: int = 0
    stamp_ns: int = 0
    origin: list[Origin] = []
    hops: list[Hop] = []

    @classmethod
    def derived_from(cls, *inputs: Header, stamp_ns: int | None = None) -> Header:
        """Header of a message computed from `inputs`.

        Origins are merged (newest stamp per stream); the hop trace continues the newest input's
        trace, whose last hop is this service's open hop (added by the bus on receipt).
        """
        if len(inputs) == 1:  # the common case, kept short: it runs on the 1 kHz path
            h = inputs[0]
            hops = h.hops[:-1]
            if h.hops:
                last = h.hops[-1]
                hops.append(Hop(last.service, last.recv_ns, last.send_ns))
            return cls(
                stamp_ns=h.stamp_ns if stamp_ns is None else stamp_ns, origin=list(h.origin), hops=hops
            )
        if not inputs:
            raise ValueError("derived_from needs at least one input header")
        newest = max(inputs, key=lambda h: h.stamp_ns)
        by_stream: dict[str, Origin] = {}
        for h in inputs:
            for o in h.origin:
                kept = by_stream.get(o.stream)
                if kept is None or o.stamp_ns > kept.stamp_ns:
                    by_stream[o.stream] = o
        return cls(
            stamp_ns=newest.stamp_ns if stamp_ns is None else stamp_ns,
            origin=list(by_stream.values()),
            hops=[Hop(h.service, h.recv_ns, h.send_ns) for h in newest.hops],
        )


class NDArray(msgspec.Struct):
    """A numpy array as raw bytes + dtype + shape: ~10x faster than a list of floats (docs/architecture.md, "Messages")."""

    data: bytes
    dtype: str
    shape: list[int]

    @classmethod
    def from_numpy(cls, array: np.ndarray) -> NDArray:
        import numpy as np

        a = np.ascontiguousarray(array)
        return cls(data=a.tobytes(), dtype=a.dtype.str, shape=list(a.shape))

    def to_numpy(self) -> np.ndarray:
        import numpy as np

        dtype = np.dtype(self.dtype)
        expected = dtype.itemsize * _prod(self.shape)
        if len(self.data) != expected:
            raise ValueError(
                f"array of shape {self.shape} and dtype {self.dtype} needs {expected} bytes, got {len(self.data)}"
            )
        return np.frombuffer(self.data, dtype=dtype).reshape(self.shape)


def _prod(shape: list[int]) -> int:
    n = 1
    for s in shape:
        if s < 0:
            raise ValueError(f"negative dimension in shape {shape}")
        n *= s
    return n
