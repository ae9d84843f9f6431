"""Gain / electrode-shift augmentation of the gesture training rows, and its record in model files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from common.errors import UserError
from services.hand_tracker.augment import NO_AUGMENTATION, Augmentation, augmented, rotated
from services.hand_tracker.models import GestureModel
from tests.hand_tracker.test_evaluation import write_trials


def test_a_whole_spacing_rotation_is_a_roll_of_each_feature_block_and_none_is_identity():
    rng = np.random.default_rng(0)
    rows = np.log(rng.uniform(1.0, 5.0, (6, 8)))  # two blocks (MAV, WL) of 4 channels
    ones = np.ones(6)
    assert np.allclose(rotated(rows, 4, 0 * ones), rows)
    expected = np.column_stack([np.roll(rows[:, :4], -1, axis=1), np.roll(rows[:, 4:], -1, axis=1)])
    assert np.allclose(rotated(rows, 4, ones), expected)
    assert np.allclose(rotated(rows, 4, -ones), np.column_stack([np.roll(rows[:, :4], 1, axis=1),
                                                                np.roll(rows[:, 4:], 1, axis=1)]))  # fmt: skip
    # half way: each channel's amplitude is the mean of its own and its neighbour's
    half = np.exp(rotated(rows, 4, 0.5 * ones))
    assert np.allclose(half[:, 0], (np.exp(rows[:, 0]) + np.exp(rows[:, 1])) / 2)


def test_gain_copies_shift_every_column_of_a_row_by_one_log_gain():
    rows = np.log(np.random.default_rng(1).uniform(1.0, 5.0, (50, 8)))
    labels = np.array(["a", "b"] * 25)
    X, y = augmented(rows, labels, 4, Augmentation(copies=2, gain_sd=0.4, shift=0.0, seed=3))
    assert X.shape == (150, 8) and list(y) == list(labels) * 3
    assert np.array_equal(X[:50], rows)
    gains = X[50:] - np.tile(rows, (2, 1))
    assert np.allclose(gains, gains[:, :1])  # one common gain per row
    assert 0.25 < gains[:, 0].std() < 0.55
    same = augmented(rows, labels, 4, Augmentation(copies=2, gain_sd=0.4, shift=0.0, seed=3))[0]
    assert np.array_equal(X, same)  # seeded
    assert len(augmented(rows, labels, 4, NO_AUGMENTATION)[0]) == 50


def test_gesture_model_files_record_their_augmentation_and_older_files_read_as_none(tmp_path):
    from services.hand_tracker.training import Session, fit_gesture

    amplitude = np.repeat([[0.05] * 4, [1.0, 0.5, 0.3, 0.3]], 2000, axis=0)  # 2 s rest, 2 s power
    emg = np.random.default_rng(0).standard_normal(amplitude.shape) * amplitude
    labels = np.repeat(["rest", "power"], 2000)
    g = fit_gesture(Session(emg, 1000.0, labels, np.full(4000, np.nan), np.ones(4000, bool)))
    g.save(tmp_path / "g.json")
    back = GestureModel.load(tmp_path / "g.json")
    assert back.augmentation == g.augmentation == Augmentation()
    assert back.elm.ridge == g.elm.ridge
    d = json.loads((tmp_path / "g.json").read_text())
    del d["augmentation"], d["elm"]["ridge"]  # a file written before either was stored
    (tmp_path / "old.json").write_text(json.dumps(d))
    old = GestureModel.load(tmp_path / "old.json")
    assert old.augmentation == NO_AUGMENTATION and old.elm.ridge == 1e-3


def test_eval_gesture_scores_only_the_classes_asked_for_and_names_a_missing_one(tmp_path):
    from services.hand_tracker.evaluate import evaluate_gesture

    write_trials(tmp_path, reps=2, groups=("A",))
    result = evaluate_gesture(tmp_path, train_fraction=0.5, classes=["rest", "open"])
    assert result["classes"] == ["open", "rest"]
    assert set(result["confusion"]) == {"open", "rest"}
    with pytest.raises(UserError, match="tripod"):
        evaluate_gesture(tmp_path, train_fraction=0.5, classes=["rest", "tripod"])
