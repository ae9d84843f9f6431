"""`myolink bench features`: the live feature path's CPU per sEMG block, and a digest of its output.

FeatureStream as the decoder builds it (30 ms MAV + WL window, the fast window, the 250 ms force
window; 8 channels at 1 kHz) over 5-sample blocks of a synthetic cued session. Two code versions
that print the same digest computed the same bits. Only APIs older versions have too are used, so
the file can be run against another checkout:
`PYTHONPATH=<checkout> python services/hand_tracker/bench_features.py --json`.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import statistics
import time

import numpy as np


def run_features_bench(blocks: int = 4000, repeats: int = 3, block_size: int = 5) -> dict:
    """CPU µs per block of FeatureStream, median of repeats."""
    from services.hand_tracker.features import FeatureStream
    from services.hand_tracker.training import synthetic_session

    emg = synthetic_session(seed=1).emg.astype(np.float64)
    n = min(blocks, len(emg) // block_size)
    per_block_us, digests = [], set()
    for _ in range(repeats):
        stream = FeatureStream(1000.0, emg.shape[1], mav_s=0.03, fast_mav_s=0.015, with_wl=True)
        out = []
        t0 = time.process_time()
        for i in range(n):
            out.append(stream(emg[i * block_size : (i + 1) * block_size]))
        per_block_us.append((time.process_time() - t0) * 1e6 / n)
        h = hashlib.sha256()
        for f in out:
            for a in f:
                h.update(b"-" if a is None else np.ascontiguousarray(a).tobytes())
        digests.add(h.hexdigest()[:16])
    return {
        "blocks": n,
        "block_size": block_size,
        "repeats": repeats,
        "cpu_us_per_block": round(statistics.median(per_block_us), 1),
        "cpu_us_per_block_all": [round(x, 1) for x in per_block_us],
        "digest": sorted(digests),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--blocks", type=int, default=4000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    result = run_features_bench(args.blocks, args.repeats)
    print(json.dumps(result) if args.json else "\n".join(f"{k}: {v}" for k, v in result.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
