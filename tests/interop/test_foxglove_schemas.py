"""Every message type's schema, as recordings and the live view carry it, is accepted by Foxglove's
own JSON-schema parser and stays exact for ajv."""

from __future__ import annotations

import msgspec
import numpy as np

from common.messages import EmgBlock, HandIntent, Header, Hop, NDArray, Origin, RobotState, json_schema
from common.streams import ALL_TYPES
from tests.interop.node import check_schemas


def test_foxglove_parses_every_message_type_and_ajv_keeps_them_exact(tmp_path):
    h = Header(seq=3, stamp_ns=10, origin=[Origin("sensors/emg", 3, 10)], hops=[Hop("acquisition", 10, 11)])
    samples = {
        "EmgBlock": [EmgBlock(header=h, rate_hz=1e3, samples=NDArray.from_numpy(np.ones((5, 8), np.float32)))],
        "HandIntent": [HandIntent(header=h, gesture="power", force_n=3.0, probabilities={"power": 0.9}, x_star=0.2),
                       HandIntent(gesture="rest", force_n=0.0)],  # an optional field present, then absent
    }  # fmt: skip
    channels = {t.__name__: {"name": t.__name__, "schema": json_schema(t),
                             "messages": [msgspec.to_builtins(m) for m in samples.get(t.__name__, [])]}
                for t in ALL_TYPES}  # fmt: skip
    # and what must be refused: a broken hop, a wrong tag
    channels["bad"] = {"name": "HandIntent", "schema": json_schema(HandIntent),
                       "messages": [{"type": "RobotState", "gesture": "power", "force_n": 1.0}]}  # fmt: skip
    results = {r["topic"]: r for r in check_schemas(channels, tmp_path)}
    refused = {t: r.get("error") for t, r in results.items() if not r["parsed"]}
    assert refused == {}
    assert results["bad"]["invalid"] == 1, "the schemas still refuse a wrong message"
    assert all(r["invalid"] == 0 for t, r in results.items() if t != "bad"), results
    assert results["EmgBlock"]["messages"] == 1 and results["HandIntent"]["messages"] == 2
    assert RobotState.__name__ in results
