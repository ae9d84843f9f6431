"""`myolink bench hot-path`: what each step of the bus's send and receive paths costs, in-process.

The round trip (`bench transport`) says how much the bus adds to bare zenoh; this says where it
goes. Each step runs alone over the same message many times (median of repeated timings, µs per
call), for the payload sizes of an 8-channel armband and of high-density grids (64, 256
channels), 50 samples a block: stamping and numbering on send, msgpack encoding, CRC-32 on
each side, msgpack decoding against the stream's type, the content check, the receive hop of
the trace, and zenoh's own `payload.to_bytes()` copy.
"""

from __future__ import annotations

import time
import timeit
import zlib

import msgspec
import numpy as np

from common.messages import EmgBlock, Header, Hop, NDArray, encode, unframe

SAMPLES = 50


def _emg(channels: int) -> EmgBlock:
    block = np.random.default_rng(0).standard_normal((SAMPLES, channels)).astype(np.float32)
    header = Header(stamp_ns=time.monotonic_ns(), hops=[Hop("acquisition", 1, 2)])
    return EmgBlock(header=header, rate_hz=1000.0, samples=NDArray.from_numpy(block))


def _per_call_us(fn, number: int) -> float:
    runs = timeit.repeat(fn, number=number, repeat=7)
    return float(np.median(runs)) / number * 1e6


def _steps_us(channels: int, number: int) -> dict:
    """µs per call of each step for one payload size."""
    msg = _emg(channels)
    body = msgspec.msgpack.encode(msg)
    payload = encode(msg)
    decode = msgspec.msgpack.Decoder(EmgBlock).decode
    decoded = decode(body)
    hops = decoded.header.hops
    n = max(number * 8 // channels, 200)
    steps = {
        "encode_msgpack": _per_call_us(lambda: msgspec.msgpack.encode(msg), n),
        "crc32_send": _per_call_us(lambda: zlib.crc32(body), n),
        "crc32_check_receive": _per_call_us(lambda: unframe(payload), n),
        "decode_msgpack": _per_call_us(lambda: decode(body), n),
        "check_content": _per_call_us(decoded.check, n),
        "trace_receive_hop": _per_call_us(lambda: hops.append(Hop("robot", 3)) or hops.pop(), n),
        "bytes_copy": _per_call_us(lambda: bytes(payload), n),
    }
    steps["total_send"] = steps["encode_msgpack"] + steps["crc32_send"]
    steps["total_receive"] = sum(
        steps[k] for k in ("crc32_check_receive", "decode_msgpack", "check_content", "trace_receive_hop")
    )
    return {"payload_bytes": len(payload), **{k: round(v, 3) for k, v in steps.items()}}


def run_hot_path_bench(channels: tuple[int, ...] = (8, 64, 256), number: int = 2000) -> dict:
    return {"samples_per_block": SAMPLES, "sizes": {str(c): _steps_us(c, number) for c in channels}}
