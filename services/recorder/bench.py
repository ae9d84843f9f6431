"""`myolink bench recorder`: the recorder's CPU per recorded message, and a digest of the file.

It feeds the recorder's write path (decode, JSON encode, MCAP write, the viewer channels) the
messages of an existing recording, re-framed as the bus carries them, with no bus and no clock
offsets (each message's publish time is its receive time). Two code versions that print the same
digest wrote the same messages. Only APIs older versions have too are used, so the file can be run
against another checkout: `PYTHONPATH=<checkout> python services/recorder/bench.py REC --json`.
"""

from __future__ import annotations

import argparse
import collections
import hashlib
import json
import statistics
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace


def _payloads(recording: str, limit: int) -> list[tuple[str, bytes, int]]:
    from common.mcap_io import McapReader
    from common.messages import encode

    out = []
    for m in McapReader(recording).messages():
        out.append((m.key, encode(m.decode()), m.log_time_ns))
        if len(out) == limit:
            break
    return out


def _digest(path: Path) -> tuple[str, int]:
    from common.mcap_io import McapReader

    h, n = hashlib.sha256(), 0
    reader = McapReader(path)
    for m in reader.messages(derived=True):
        h.update(f"{m.key}|{m.type_name}|{m.sequence}|{m.log_time_ns}|{m.publish_time_ns}|".encode())
        h.update(m.data)
        n += 1
    return h.hexdigest()[:16], n


def run_recorder_bench(
    recording: str, messages: int = 20_000, repeats: int = 3, zstd_level: int | None = None
) -> dict:
    """CPU µs per recorded message through RecorderService._write_pending, median of repeats, and
    the file's size (`zstd_level`: the writer's own default when None, which older checkouts need)."""
    from common import viewer
    from common.health import Counters
    from common.mcap_io import McapWriter
    from common.messages import unframe
    from common.streams import any_decoder
    from services.recorder.config import RecorderConfig
    from services.recorder.service import RecorderService

    payloads = _payloads(recording, messages)
    by_type: dict[str, list] = collections.defaultdict(list)
    for key, payload, _ in payloads:
        msg = any_decoder.decode(unframe(payload))
        by_type[type(msg).__name__].append((key, msg))
    derived_us: dict[str, list[float]] = collections.defaultdict(list)
    per_message_us, digests, written, file_bytes = [], set(), set(), set()
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(repeats):
            svc = RecorderService.__new__(RecorderService)  # its write path, without a bus
            svc.config = RecorderConfig()
            svc.bus = SimpleNamespace(counters=Counters(), clocks={}, reject=lambda *a: None)
            level = {} if zstd_level is None else {"compression_level": zstd_level}
            svc.writer = McapWriter(Path(tmp) / f"{r}.mcap", **level)
            svc.writer.wall_offset_ns = 0  # Unix times would differ run to run, and so the digest
            svc._queue = collections.deque(payloads)
            t0 = time.process_time()
            svc._write_pending()
            svc.writer.close()
            per_message_us.append((time.process_time() - t0) * 1e6 / len(payloads))
            file_bytes.add(svc.writer.path.stat().st_size)
            digest, n = _digest(svc.writer.path)
            for type_name, msgs in by_type.items():  # the viewer channels alone, per message type
                t0 = time.process_time()
                for key, msg in msgs:
                    viewer.derived(key, msg, 0)
                derived_us[type_name].append((time.process_time() - t0) * 1e6 / len(msgs))
            digests.add(digest)
            written.add(n)
    return {
        "recording": recording,
        "messages_in": len(payloads),
        "messages_written": sorted(written),
        "repeats": repeats,
        "cpu_us_per_message": round(statistics.median(per_message_us), 1),
        "cpu_us_per_message_all": [round(x, 1) for x in per_message_us],
        "derived_cpu_us_per_message": {
            t: round(statistics.median(v), 1) for t, v in sorted(derived_us.items()) if len(by_type[t]) >= 100
        },
        "file_bytes": sorted(file_bytes),
        "digest": sorted(digests),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("recording", help="an MCAP written by the recorder (runs/<time>/recording.mcap)")
    p.add_argument("--messages", type=int, default=20_000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--zstd-level", type=int, help="the chunks' zstd level (default: the writer's)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    result = run_recorder_bench(args.recording, args.messages, args.repeats, args.zstd_level)
    print(json.dumps(result) if args.json else "\n".join(f"{k}: {v}" for k, v in result.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
