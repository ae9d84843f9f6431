"""`myolink bench hand-service`: the hand tracker's CPU per sEMG block through the service as it runs
live, and a digest of every intent it decides.

A synthetic cued session (seed 2; the models are trained on seed 1, as a first `up` trains them)
is cut into 5-sample EmgBlocks, encoded once, then delivered to a HandTrackerService on a FakeBus,
which runs the real codec and checks; only the deliveries are timed (process_time). Two code
versions that print the same digest decided the same intents to the bit. Only APIs older versions
have too are used, so the file can be run against another checkout:
`PYTHONPATH=<checkout> python services/hand_tracker/bench_service.py --json`.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

BLOCK = 5
RATE_HZ = 1000.0


def run_service_bench(blocks: int = 6000, repeats: int = 3) -> dict:
    """CPU µs per block delivered to the service (median of repeats), and the intents' digest."""
    from common import streams
    from common.messages import EmgBlock, Header, encode
    from common.messages.header import NDArray
    from common.testing import FakeBus
    from services.hand_tracker.config import HandTrackerConfig
    from services.hand_tracker.service import HandTrackerService
    from services.hand_tracker.training import fit_force, fit_gesture, synthetic_session

    emg = synthetic_session(seed=2).emg.astype(np.float64)
    n = min(blocks, len(emg) // BLOCK)
    t0 = 10**12
    payloads = [
        (stamp, encode(EmgBlock(header=Header(stamp_ns=stamp), rate_hz=RATE_HZ, first_index=i * BLOCK,
                                samples=NDArray.from_numpy(emg[i * BLOCK : (i + 1) * BLOCK]))))
        for i in range(n)
        for stamp in [t0 + round((i + 1) * BLOCK * 1e9 / RATE_HZ)]
    ]  # fmt: skip
    per_block_us, digests, decided = [], set(), 0
    with tempfile.TemporaryDirectory() as tmp:
        session = synthetic_session(seed=1)
        gesture, force = Path(tmp) / "gesture.json", Path(tmp) / "force.json"
        fit_gesture(session).save(gesture)
        fit_force(session).save(force)
        for _ in range(repeats):
            bus = FakeBus(service="hand_tracker")
            cfg = HandTrackerConfig(
                gesture_model=str(gesture), force_model=str(force), train_if_missing=False
            )
            svc = HandTrackerService(cfg, bus)
            svc.start()
            cpu, h, decided = 0.0, hashlib.sha256(), 0
            for stamp, payload in payloads:
                bus.clock.ns = stamp
                t = time.process_time()
                bus.inject(streams.EMG, payload)
                cpu += time.process_time() - t
                it = svc.last_intent
                if it is not None:  # every decision, sent or held back by send-on-delta
                    decided += 1
                    values = [it.force_n, np.nan if it.x_star is None else it.x_star]
                    values += [it.probabilities[c] for c in sorted(it.probabilities)]
                    h.update(f"{it.gesture}|{it.estimator_state}|".encode() + np.array(values).tobytes())
            per_block_us.append(cpu * 1e6 / n)
            digests.add(h.hexdigest()[:16])
            sent = len(bus.published(streams.HAND_INTENT))
    return {
        "blocks": n,
        "block_size": BLOCK,
        "decisions": decided,
        "intents_sent": sent,
        "repeats": repeats,
        "cpu_us_per_block": round(statistics.median(per_block_us), 1),
        "cpu_us_per_block_all": [round(x, 1) for x in per_block_us],
        "digest": sorted(digests),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--blocks", type=int, default=6000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    result = run_service_bench(args.blocks, args.repeats)
    print(json.dumps(result) if args.json else "\n".join(f"{k}: {v}" for k, v in result.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
