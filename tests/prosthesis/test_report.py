"""The prosthesis report from a recording: per-finger tracking and the whole chain against the
operator's true force."""

from __future__ import annotations

import msgspec
import pytest

from common import keys, streams
from common.mcap_io import McapWriter
from common.messages import HandTruth, Header, ProsthesisState
from common.messages.header import Origin
from services.prosthesis.report import prosthesis_report

FINGERS = ["thumb", "index", "middle", "ring", "little"]


def _write(w: McapWriter, stream: str, msg, t_ns: int, seq: int) -> None:
    w.write(keys.key("r", stream), type(msg).__name__, msgspec.json.encode(msg), t_ns, t_ns, seq)


def test_the_report_compares_the_hand_with_its_targets_and_with_the_operator(tmp_path):
    w = McapWriter(tmp_path / "r.mcap")
    for i in range(100):
        t = 1_000_000_000 + i * 10_000_000
        operator = 10.0 if i < 50 else 12.0  # the operator squeezes harder halfway
        _write(w, streams.TRUTH_HAND.name, HandTruth(header=Header(seq=i, stamp_ns=t), gesture="power",
                                                     force_n=operator), t, i)  # fmt: skip
        state = ProsthesisState(
            header=Header(stamp_ns=t + 50_000_000, origin=[Origin("emg", i, t)]),
            fingers=FINGERS, cylinder_mm=[5.0] * 5, command_mm=[5.0] * 5, force_n=[2.0] * 5,
            target_n=[2.0] * 5, phases=["track"] * 5, mode="mpc", gesture="power", object="sponge",
            hand_mode="tracking", true_force_n=[2.1] * 5,
        )  # fmt: skip
        _write(w, streams.PROSTHESIS_STATE.name, state, t + 50_000_000, i)
    w.close()
    p = prosthesis_report(tmp_path / "r.mcap")["prosthesis"]
    assert p["force_tracking"]["mpc"]["rmse_n"] == pytest.approx(0.1)
    op = p["operator_tracking"]
    assert op["samples"] == 100
    # the hand holds 10.5 N throughout: 0.5 N over the operator's first half, 1.5 N under the second
    assert op["rmse_n"] == pytest.approx(((0.5**2 + 1.5**2) / 2) ** 0.5)
    assert op["mean_error_n"] == pytest.approx(-0.5)
