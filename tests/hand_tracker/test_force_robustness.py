"""Force estimators on what real rigs give: an untared offset, other units, 200 Hz to 2 kHz."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from common.dataset import Recording, list_recordings, load_recording
from services.hand_tracker.evaluate import FORCE_MODELS, force_folds, perturbed
from services.hand_tracker.features import BandPass
from services.hand_tracker.force import CompensatedLog
from services.hand_tracker.metrics import r2_score
from tests.procs import SHARED_DATA

OFFSET = 400.0  # an untared load cell's rest reading, in its own counts


def resampled(rec: Recording, up: int, down: int) -> Recording:
    return perturbed(rec, rate_hz=rec.fs * up / down)


def mean_r2(recs: list[Recording], name: str) -> float:
    return float(np.mean([r2_score(y, p) for _, p, y, _ in force_folds(recs, name, "within")]))


def assert_unchanged(recs: list[Recording], variant: list[Recording]) -> None:
    for name in FORCE_MODELS:
        a, b = mean_r2(recs, name), mean_r2(variant, name)
        assert abs(a - b) <= 0.02, (name, a, b)


@pytest.fixture(scope="module")
def myo_fsr(tmp_path_factory) -> list[Recording]:
    src = SHARED_DATA / "grip-force-myo-fsr"
    if not src.exists():
        pytest.skip(f"shared Myo + FSR set not found under {SHARED_DATA}")
    from services.acquisition.importers import import_dataset

    out = tmp_path_factory.mktemp("grip")
    import_dataset(src, out)
    return [load_recording(p) for p in list_recordings(out)]


@pytest.fixture(scope="module")
def synthetic_1khz() -> list[Recording]:
    from services.hand_tracker.training import synthetic_session

    s = synthetic_session(seed=3)
    return [Recording("synthetic", Path("synthetic"), s.emg, s.rate_hz, force=s.force, group="synthetic")]


def test_an_untared_offset_leaves_every_estimators_r2_on_the_myo_set(myo_fsr):
    assert_unchanged(myo_fsr, [perturbed(r, force_offset=OFFSET) for r in myo_fsr])


def test_the_myo_set_at_1_and_2_khz_scores_as_at_its_own_200_hz(myo_fsr):
    half = myo_fsr[::2]  # every other recording: 5 and 10 times the samples cost the suite ~70 s in full
    assert_unchanged(half, [resampled(r, 5, 1) for r in half])
    assert_unchanged(half, [resampled(r, 10, 1) for r in half])


def test_a_1_khz_recording_resampled_to_200_hz_or_offset_scores_the_same(synthetic_1khz):
    assert_unchanged(synthetic_1khz, [resampled(r, 1, 5) for r in synthetic_1khz])
    assert_unchanged(synthetic_1khz, [perturbed(r, force_offset=OFFSET) for r in synthetic_1khz])


def test_the_compensated_log_rests_at_the_measured_rest_force_not_at_zero():
    rng = np.random.default_rng(0)
    env = np.concatenate(
        [np.full(400, 0.05), np.linspace(0.05, 1.0, 300), np.full(600, 1.0), np.full(400, 0.05)]
    )
    env = env * (1 + 0.01 * rng.standard_normal(len(env)))
    force = OFFSET + 30.0 * np.log(env / 0.05)  # counts: 400 at rest, ~490 at the peak
    m = CompensatedLog(window=20).fit(env, force)
    out = m.estimate(env)
    assert m.f_rest == pytest.approx(OFFSET, abs=1.0)
    assert np.all(np.abs(out[:350] - OFFSET) < 2.0)  # rest, before any grip
    assert np.all(np.abs(out[-300:] - OFFSET) < 2.0)  # rest again after the release
    assert np.median(out[800:1300]) > OFFSET + 0.5 * (force.max() - OFFSET)  # the hold reads as a grip


def test_a_release_follows_the_log_curve_not_the_hold_tangent():
    """Falling fast is a transient: the tangent at x* (above the concave curve) would lag."""
    m = CompensatedLog(window=20).fit(
        np.linspace(0.05, 1.0, 500), 10.0 * np.log(np.linspace(0.05, 1.0, 500)) + 30
    )
    hold, release = np.full(300, 1.0), np.linspace(1.0, 0.2, 100)
    out = m.estimate(np.concatenate([hold, release]))
    assert m.state.state == "transient"
    assert out[-1] == pytest.approx(m.curve(np.array([0.2]))[0], abs=0.05)


@pytest.mark.parametrize("rate_hz", [200.0, 1000.0, 2000.0])
def test_the_band_pass_stays_below_nyquist_and_passes_its_band(rate_hz):
    bp = BandPass(rate_hz, 1)
    low, high = bp.band_hz
    assert low == 15.0 and high <= min(500.0, 0.9 * rate_hz / 2)
    t = np.arange(int(4 * rate_hz)) / rate_hz
    for f_hz, passes in ((np.sqrt(low * high), True), (3.0, False)):
        y = BandPass(rate_hz, 1)(np.sin(2 * np.pi * f_hz * t)[:, None])[len(t) // 2 :, 0]
        gain = np.sqrt(2) * y.std()
        assert (gain > 0.9) if passes else (gain < 0.05), (f_hz, gain)


def test_a_rate_with_no_band_above_15_hz_keeps_only_the_high_pass():
    assert BandPass(50.0, 2).band_hz == (15.0, 25.0)


def test_the_tcn_per_person_normalisation_uses_only_the_calibration_part():
    """Causal and available live: what comes after the calibration part never changes a frame."""
    from services.hand_tracker import tcn

    rng = np.random.default_rng(0)
    emg = rng.standard_normal((4000, 4)) * np.linspace(1, 3, 4000)[:, None]
    force = np.maximum(0, np.sin(np.arange(4000) / 300)) * 20 + OFFSET  # grips between rests
    rec = Recording("r", Path("r"), emg, 200.0, force=force)
    louder = replace(rec, emg=np.concatenate([emg[:2400], 10 * emg[2400:]]))
    a, fa = tcn.tcn_inputs(rec, calibration_samples=2400)
    b, _ = tcn.tcn_inputs(louder, calibration_samples=2400)
    assert np.allclose(a[:1200], b[:1200], atol=1e-5)  # 2400 samples = 1200 frames at 100 Hz
    assert not np.allclose(a[1300:], b[1300:])
    cal = a[:1200]
    assert np.allclose(cal.mean(axis=0), 0, atol=1e-4) and np.allclose(cal.std(axis=0), 1, atol=1e-3)
    assert fa.min() == pytest.approx(0.0) and fa.max() == pytest.approx(1.0)  # offset gone: rest 0, peak 1
