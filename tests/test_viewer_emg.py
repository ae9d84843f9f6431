"""The sEMG viewer channel: each block's per-channel RMS, as numpy's mean would give it."""

from __future__ import annotations

import msgspec
import numpy as np

from common import viewer
from common.messages import EmgBlock, Header, NDArray


def test_emg_view_is_the_per_channel_rms_of_the_block_to_the_bit():
    rng = np.random.default_rng(0)
    for shape in [(5, 8), (50, 64), (1, 256), (20, 3)]:
        samples = rng.normal(0, 0.05, shape).astype(np.float32)
        block = EmgBlock(header=Header(stamp_ns=7), rate_hz=1000.0, samples=NDArray.from_numpy(samples))
        [(topic, schema, data)] = viewer.derived("myolink/rig0/sensors/emg", block, 0)
        view = msgspec.json.decode(data, type=viewer.EmgRms)
        expected = np.sqrt((samples.astype(np.float64) ** 2).mean(axis=0)).round(6).tolist()
        assert topic == "myolink/rig0/view/emg" and schema.name == "myolink.EmgRms"
        assert view.stamp_ns == 7 and view.rms == expected
