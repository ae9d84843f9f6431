"""`myolink bench synthetic`: the synthetic operator's CPU per simulated second, and a digest of
what it emits (two code versions that print the same digest emit the same bytes).

It drives the source with a simulated clock (one `due` per block, as the service's loop does), so
the figure is this process's CPU time for the work itself, without the bus or the sleeps. Only
APIs that older versions have too are used, so the file can be run against another checkout:
`PYTHONPATH=<checkout> python services/acquisition/bench.py --json`.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import statistics
import time

import msgspec


def _digest(messages: list) -> str:
    h = hashlib.sha256()
    enc = msgspec.msgpack.Encoder()
    for stream, msg in messages:
        h.update(stream.name.encode())
        h.update(enc.encode(msg))
    return h.hexdigest()[:16]


def run_synthetic_bench(seconds: float = 30.0, repeats: int = 3) -> dict:
    """CPU ms per simulated second: the operator alone (`advance`), the whole source (`due`)."""
    from services.acquisition.config import AcquisitionConfig
    from services.acquisition.sources import SyntheticSource

    advance_ms, due_ms, digests, counts = [], [], set(), set()
    for _ in range(repeats):
        src = SyntheticSource(AcquisitionConfig())
        src.start(0)
        op = SyntheticSource(AcquisitionConfig()).op  # a twin: the same seed, its own state
        n_blocks = int(seconds * src.fs / src.cfg.block_size)
        step_ns = round(src.cfg.block_size / src.fs * 1e9)
        t0 = time.process_time()
        for _ in range(int(seconds * src.fs / src._chunk)):
            op.advance(src._chunk)
        advance_ms.append((time.process_time() - t0) * 1e3 / seconds)
        messages: list = []
        t0 = time.process_time()
        for b in range(1, n_blocks + 1):
            messages.extend(src.due(b * step_ns - 1))
        due_ms.append((time.process_time() - t0) * 1e3 / seconds)
        digests.add(_digest(messages))
        counts.add(len(messages))
    return {
        "simulated_s": seconds,
        "repeats": repeats,
        "advance_cpu_ms_per_s": round(statistics.median(advance_ms), 2),
        "due_cpu_ms_per_s": round(statistics.median(due_ms), 2),
        "due_cpu_ms_per_s_all": [round(x, 2) for x in due_ms],
        "messages": sorted(counts),
        "digest": sorted(digests),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=30.0)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    result = run_synthetic_bench(args.seconds, args.repeats)
    print(json.dumps(result) if args.json else "\n".join(f"{k}: {v}" for k, v in result.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
