"""High-density sEMG (64 and 256 channels, as grids stream them): the hand tracker trains and
decodes it, and the bus carries and checks its blocks (the interchange format allows any C)."""

from __future__ import annotations

import numpy as np
import pytest

from common.messages import EmgBlock, NDArray, encode, unframe
from services.hand_tracker.decoder import IntentDecoder
from services.hand_tracker.training import (
    cued_protocol,
    fit_force,
    fit_gesture,
    protocol_scenario,
    synthetic_session,
)


def session(seed: int, channels: int, reps: int):
    """A short cued session (each grasp held 2 s, 2 s of rest between): a grid's data is large."""
    cues = cued_protocol(hold_s=2.0, rest_s=2.0, reps=reps, seed=seed)
    return synthetic_session(seed=seed, n_channels=channels, scenario=protocol_scenario(cues, rest_s=2.0))


@pytest.mark.parametrize("channels", [64, 256])
def test_a_grid_stream_is_decoded_and_carried(channels):
    import msgspec

    train, test = session(0, channels, reps=2), session(1, channels, reps=1)
    decoder = IntentDecoder(fit_gesture(train), fit_force(train))
    decided, truth = [], []
    for k in range(0, len(test.emg) - 5, 5):  # 5-sample blocks, as acquisition sends them
        intent = decoder(test.emg[k : k + 5])
        if test.settled[k + 4]:
            decided.append(intent.gesture)
            truth.append(test.labels[k + 4])
    accuracy = np.mean(np.array(decided) == np.array(truth))
    assert accuracy > 0.95, f"{channels} channels: {accuracy:.3f} of settled decisions right"
    block = EmgBlock(rate_hz=1000.0, samples=NDArray.from_numpy(test.emg[:50].astype(np.float32)))
    block.check()  # a grid's block passes the bus's content check
    back = msgspec.msgpack.Decoder(EmgBlock).decode(unframe(encode(block)))
    assert np.array_equal(back.array(), block.array())
