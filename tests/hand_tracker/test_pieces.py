"""Hand-tracker building blocks against closed forms."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from services.hand_tracker.decoder import ChannelMonitor, IntentDecoder
from services.hand_tracker.elm import ExtremeLearningMachine
from services.hand_tracker.features import BandPass, MovingAverage, features_of
from services.hand_tracker.force import CompensatedLog, Logarithmic, SignChanges
from services.hand_tracker.models import ForceModel, GestureModel, ModelError
from services.hand_tracker.training import fit_force, fit_gesture, synthetic_session
from services.hand_tracker.voting import MajorityVote


@given(st.lists(st.integers(1, 40), min_size=1, max_size=12))
def test_moving_average_is_exact_across_any_block_boundaries(sizes):
    x = np.random.default_rng(len(sizes)).standard_normal((sum(sizes), 3))
    ma = MovingAverage(7, 3)
    out, i = [], 0
    for n in sizes:
        out.append(ma(x[i : i + n]))
        i += n
    padded = np.concatenate([np.zeros((7, 3)), x])
    expected = np.array([padded[k + 1 : k + 8].mean(axis=0) for k in range(len(x))])
    assert np.allclose(np.concatenate(out), expected)


def test_streaming_band_pass_equals_one_pass_and_scales_with_the_rate():
    x = np.random.default_rng(0).standard_normal((2000, 4))
    a = BandPass(1000.0, 4)
    blocks = np.concatenate([a(x[i : i + 5]) for i in range(0, 2000, 5)])
    assert np.allclose(blocks, BandPass(1000.0, 4)(x))
    # windows are in time: a 200 Hz recording gets 10-sample MAV and 50-sample envelope windows
    f = features_of(np.ones((100, 2)), 200.0)
    assert f.mav.shape == (100, 2) and f.envelope.shape == (100,)


def test_elm_separates_separable_classes_and_is_seeded():
    rng = np.random.default_rng(0)
    X = np.concatenate([rng.normal(c, 0.1, (200, 4)) for c in (0.0, 1.0, 2.0)])
    y = ["a"] * 200 + ["b"] * 200 + ["c"] * 200
    m1 = ExtremeLearningMachine(10, seed=3).fit(X, y)
    assert np.mean(m1.predict(X) == np.array(y)) > 0.99
    m2 = ExtremeLearningMachine(10, seed=3).fit(X, y)
    assert np.array_equal(m1.centres, m2.centres)
    assert m1.centres.shape == (30, 4)  # 10 hidden units per class
    back = ExtremeLearningMachine.from_dict(json.loads(json.dumps(m1.to_dict())))
    assert np.allclose(back.scores(X[:5]), m1.scores(X[:5]))


def test_majority_vote():
    v = MajorityVote(5)
    assert [v(d) for d in "aabbb"] == ["a", "a", "a", "b", "b"]  # a tie goes to the newest


def test_majority_vote_counts_only_the_newest_while_the_pattern_changes():
    full, short = MajorityVote(5), MajorityVote(5, changing_n=3)
    steady = [(d, False) for d in "aaaab"]  # a stray decision in a steady hold: both keep "a"
    assert [full(*x) for x in steady] == [short(*x) for x in steady] == ["a"] * 5
    # the onset rule reads the fast window for the two "b": 2 of the newest 3 switch the short
    # vote, while the full one (a a a b b) still says "a"
    full, short = MajorityVote(5), MajorityVote(5, changing_n=3)
    change = [*[("a", False)] * 4, ("b", True), ("b", True)]
    assert [short(*x) for x in change] == ["a"] * 5 + ["b"]
    assert [full(*x) for x in change] == ["a"] * 6


def test_compensation_keeps_the_force_from_sinking_as_the_envelope_fatigues():
    log = Logarithmic(a=10.0, c=30.0, x_floor=1e-3)
    comp = CompensatedLog(window=50, base=Logarithmic(10.0, 30.0, 1e-3), dead_zone=0.01, f_max=35.0)
    rise = np.linspace(0.05, 0.5, 300)  # transient: follows the log curve
    hold = 0.5 * np.exp(-0.02 * np.arange(2000) / 100) + 0.002 * np.random.default_rng(1).standard_normal(
        2000
    )
    out = comp.estimate(np.concatenate([rise, hold]))
    assert out[299] == pytest.approx(log.curve(np.array([0.5]))[0], rel=0.05)
    drop_log = log.curve(np.array([0.5]))[0] - log.curve(hold[-100:]).mean()
    drop_comp = out[299] - out[-100:].mean()
    assert comp.state.state == "steady" and comp.state.x_star is not None
    # steady state follows the tangent at x*: R(x*) + R'(x*)(x - x*), which lies above the log curve
    x_star = comp.state.x_star
    tangent_drop = 10.0 / x_star * (x_star - hold[-100:].mean())
    assert drop_comp == pytest.approx(tangent_drop, rel=0.05)
    assert 0 <= drop_comp < drop_log


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    s = synthetic_session(seed=1)
    d = tmp_path_factory.mktemp("models")
    return fit_gesture(s).save(d / "gesture.json"), fit_force(s).save(d / "force.json")


@settings(max_examples=60, deadline=None)
@given(st.lists(st.sampled_from([0.0, 0.5, 1.0, 1.5, 2.0]), min_size=1, max_size=200), st.integers(2, 12))
def test_the_incremental_zero_crossing_rate_equals_the_window_computed_afresh(xs, window):
    """Plateaus (Δx = 0) are where an incremental count goes wrong; a coarse grid makes many."""
    w = SignChanges(window)
    for k, x in enumerate(xs):
        w.push(x)
        h = xs[max(0, k - window) : k + 1]
        d = np.diff(h)
        signs = np.sign(d[d != 0])
        expected = float(np.mean(signs[1:] != signs[:-1])) if len(signs) > 1 else 0.0
        assert w.zcr() == pytest.approx(expected), (k, h)
        assert w.rising() == (h[-1] > h[0])


@settings(max_examples=30, deadline=None)
@given(arrays(np.float32, (5, 8), elements=st.floats(-1e6, 1e6, width=32)))
def test_force_output_is_never_nan_and_always_inside_its_limits(models, block):
    dec = IntentDecoder(GestureModel.load(models[0]), ForceModel.load(models[1]))
    for _ in range(3):
        it = dec(block)
        assert np.isfinite(it.force_n) and 0.0 <= it.force_n <= 35.0
        assert it.gesture in ("rest", "power", "pinch", "open")


def test_model_files_missing_corrupt_or_for_another_channel_count(models, tmp_path):
    with pytest.raises(ModelError, match="does not exist: train one with `myolink train gesture`"):
        GestureModel.load(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ModelError, match="corrupt"):
        ForceModel.load(bad)
    with pytest.raises(ModelError, match="trained for 8 channels, the stream has 4"):
        GestureModel.load(models[0], n_channels=4)
    with pytest.raises(ModelError, match="is not a force model"):
        ForceModel.load(models[0])


def test_flat_and_saturated_channels_are_detected():
    mon = ChannelMonitor(1000.0, 4)
    rng = np.random.default_rng(0)
    for _ in range(250):
        b = rng.standard_normal((5, 4))
        b[:, 1] = 0.0  # dead electrode
        b[:, 3] = np.clip(b[:, 3] * 50, -1, 1)  # amplifier rails
        mon(b)
    assert mon.flat == [1] and mon.saturated == [3]


def test_the_tcn_is_selectable_as_the_live_force_model(models, tmp_path):
    pytest.importorskip("torch")
    from services.hand_tracker import tcn

    net = tcn.build(8)
    net.eval()
    path = tcn.save_model(tmp_path / "tcn.npz", tcn.export(net), 8)
    force = ForceModel.load(path, n_channels=8, rate_hz=1000.0)
    assert force.kind == "tcn"
    dec = IntentDecoder(GestureModel.load(models[0]), force)
    s = synthetic_session(seed=4)
    forces = [dec(s.emg[i : i + 5]).force_n for i in range(0, 20000, 5)]
    assert all(np.isfinite(f) and 0 <= f <= 35 for f in forces)
    with pytest.raises(ModelError, match="trained for 8 channels, the stream has 6"):
        ForceModel.load(path, n_channels=6)


def test_hudgins_time_domain_features_of_a_sine_match_their_closed_forms():
    from services.hand_tracker.features import hudgins_td

    rate_hz, f_hz, amp = 1000.0, 50.0, 3.0
    t = np.arange(4000) / rate_hz
    x = np.column_stack([amp * np.sin(2 * np.pi * f_hz * t), 0.5 * amp * np.sin(2 * np.pi * f_hz * t)])
    td = hudgins_td(x, rate_hz, window_s=0.2)[-1000:]  # settled filter, full windows
    log_mav, log_wl, zc, ssc = (td[:, i * 2 : i * 2 + 2] for i in range(4))
    assert np.allclose(np.exp(log_mav[:, 0]), 2 * amp / np.pi, rtol=0.03)  # mean |A sin|
    assert np.allclose(np.exp(log_wl[:, 0]), 4 * amp * f_hz / rate_hz, rtol=0.03)  # 4A per period
    assert np.allclose(log_mav[:, 0] - log_mav[:, 1], np.log(2), atol=0.01)  # amplitude is additive in log
    assert np.allclose(zc, 2 * f_hz / rate_hz, atol=0.006) and np.allclose(
        ssc, 2 * f_hz / rate_hz, atol=0.006
    )


def test_waveform_length_streams_exactly_and_matches_its_closed_form():
    from services.hand_tracker.features import FeatureStream, gesture_rows

    rate_hz, f_hz, amp = 1000.0, 50.0, 3.0
    t = np.arange(3000) / rate_hz
    x = np.column_stack([amp * np.sin(2 * np.pi * f_hz * t), 0.5 * amp * np.sin(2 * np.pi * f_hz * t)])
    whole = features_of(x, rate_hz, mav_s=0.04, fast_mav_s=0.02, with_wl=True)
    stream = FeatureStream(rate_hz, 2, mav_s=0.04, fast_mav_s=0.02, with_wl=True)
    blocks = [stream(x[i : i + 7]) for i in range(0, 3000, 7)]  # 7: not a divisor of either window
    assert np.allclose(np.concatenate([b.wl for b in blocks]), whole.wl)
    assert np.allclose(np.concatenate([b.wl_fast for b in blocks]), whole.wl_fast)
    assert np.allclose(whole.wl[-1000:, 0], 4 * amp * f_hz / rate_hz, rtol=0.03)  # 4A per period
    rows = gesture_rows(whole, "mav_wl")[-1000:]
    assert rows.shape == (1000, 4)  # log-MAV per channel first (the rest gate reads them), then log-WL
    assert np.allclose(np.exp(rows[:, 0]), 2 * amp / np.pi, rtol=0.03)
    assert np.allclose(rows[:, 2] - rows[:, 3], np.log(2), atol=0.01)
    assert gesture_rows(whole, "mav").shape == (3000, 2)


def test_gesture_model_files_keep_their_feature_set_and_older_files_read_as_log_mav(models, tmp_path):
    g = GestureModel.load(models[0])
    assert g.features == "mav_wl" and g.elm.centres.shape[1] == 2 * g.n_channels
    d = json.loads(models[0].read_text())
    del d["features"]  # a file written before the feature set was stored: log-MAV only
    (tmp_path / "old.json").write_text(json.dumps(d))
    assert GestureModel.load(tmp_path / "old.json").features == "mav"
    d["features"] = "fft"
    (tmp_path / "bad.json").write_text(json.dumps(d))
    with pytest.raises(ModelError, match="incomplete"):
        GestureModel.load(tmp_path / "bad.json")


@given(st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=120), st.integers(1, 15))
def test_the_running_peak_equals_the_window_maximum(xs, window):
    from services.hand_tracker.force import RunningPeak

    p = RunningPeak(window)
    for k, x in enumerate(xs):
        p.push(x)
        assert p.peak() == max(xs[max(0, k - window + 1) : k + 1])
