"""Accuracy figures the issue asks for, on synthetic and on the shared real recordings."""

from __future__ import annotations

import numpy as np
import pytest

from services.hand_tracker.evaluate_synthetic import evaluate_synthetic
from tests.procs import SHARED_DATA


@pytest.fixture(scope="module")
def synthetic():
    return evaluate_synthetic()


def test_gesture_accuracy_and_decision_delay_on_the_synthetic_operator(synthetic):
    assert synthetic["accuracy"] >= 0.97
    assert synthetic["decision_delay_ms"]["p50"] <= 45.0


def test_fatigue_compensation_keeps_steady_error_within_9_percent(synthetic):
    e = synthetic["steady_error_pct"]
    assert e["log_compensated"] <= 9.0
    assert e["log_compensated"] < 0.7 * e["log"]


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    from services.acquisition.importers import import_dataset

    out = tmp_path_factory.mktemp("data")
    grip, gest = SHARED_DATA / "grip-force-myo-fsr", SHARED_DATA / "gestures-3dc"
    if not grip.exists() or not gest.exists():
        pytest.skip(f"shared datasets not found under {SHARED_DATA}")
    import_dataset(grip, out / "grip")
    import_dataset(gest, out / "3dc")
    return out


def test_best_force_estimator_beats_the_readme_references(imported):
    from services.hand_tracker.evaluate import evaluate_force

    result, _ = evaluate_force(imported / "grip", with_tcn=False)
    best = result["models"][result["best"]]["r2_mean"]
    assert best > max(0.79, 0.85, 0.79, 0.84)  # linear, quadratic, log, ridge-MAV references


def test_gesture_classifier_beats_the_lda_baseline_with_its_window(imported):
    from services.hand_tracker.evaluate import evaluate_gesture

    result = evaluate_gesture(imported / "3dc", window_s=0.2)
    assert result["per_group"]["P2"]["balanced_accuracy"] > 0.84
    assert result["per_group"]["P3"]["balanced_accuracy"] > 0.78


def test_tcn_numpy_path_matches_torch_and_learns(imported):
    pytest.importorskip("torch")
    import torch

    from common.dataset import list_recordings, load_recording
    from services.hand_tracker import tcn

    recs = [load_recording(p) for p in list_recordings(imported / "grip")][:6]
    inputs = [tcn.tcn_inputs(r) for r in recs]
    model = tcn.train(inputs[:5], epochs=4)
    x, f = inputs[5]
    with torch.no_grad():
        ref = model(torch.from_numpy(x.T[None].copy()))[0].numpy()
    got = tcn.NumpyTCN(tcn.export(model)).sequence(x)
    assert np.abs(ref - got).max() < 1e-4
    assert np.corrcoef(got[tcn.RECEPTIVE_FIELD :], f[tcn.RECEPTIVE_FIELD :])[0, 1] > 0.5
