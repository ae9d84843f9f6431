"""The evaluation protocols: how recordings are split, and bad splits as clear errors."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from common.dataset import save_recording
from common.errors import UserError
from services.hand_tracker.evaluate import evaluate_gesture, gesture_splits
from tests.procs import REPO

GESTURES = ("rest", "power", "open")


def write_trials(folder, reps=4, groups=("A", "B"), named=False, with_rep=True, fs=1000.0):
    """Gesture trials whose channel amplitudes differ by class (separable), 1 s each."""
    rng = np.random.default_rng(0)
    for g in groups:
        for rep in range(reps):
            for k, label in enumerate(GESTURES):
                gain = np.ones(4)
                gain[k] = 6.0
                emg = rng.standard_normal((int(fs), 4)) * gain * 50
                split = ("_train_" if rep < reps // 2 else "_test_") if named else "_"
                fields = {"label": np.str_(label), "group": np.str_(g)}
                if with_rep:
                    fields["rep"] = np.int64(rep)
                save_recording(folder / f"{g}{split}r{rep}_{label}.npz", emg.astype(np.float32), fs, **fields)


def test_train_fraction_splits_each_group_and_label_by_repetition(tmp_path):
    write_trials(tmp_path, reps=4)
    from common.dataset import list_recordings, load_recording

    recs = [load_recording(p) for p in list_recordings(tmp_path)]
    splits = gesture_splits(recs, train_fraction=0.5)
    assert sorted(splits) == ["A", "B"]
    for sets in splits.values():
        assert sorted(int(r.extra["rep"]) for r in sets["train"]) == [0, 0, 0, 1, 1, 1]
        assert sorted(int(r.extra["rep"]) for r in sets["test"]) == [2, 2, 2, 3, 3, 3]
    result = evaluate_gesture(tmp_path, train_fraction=0.5)
    assert result["classes"] == sorted(GESTURES)
    assert result["balanced_accuracy"] > 0.9


def test_names_win_over_the_train_fraction(tmp_path):
    write_trials(tmp_path, reps=4, named=True)
    from common.dataset import list_recordings, load_recording

    recs = [load_recording(p) for p in list_recordings(tmp_path)]
    splits = gesture_splits(recs, train_fraction=0.25)  # reps would give 1 train / 3 test
    assert all(len(s["train"]) == 6 and len(s["test"]) == 6 for s in splits.values())


def test_trials_without_names_are_an_error_not_a_nan(tmp_path):
    write_trials(tmp_path, reps=4)
    with pytest.raises(UserError, match="give --train-fraction"):
        evaluate_gesture(tmp_path)


def test_trials_without_rep_or_names_say_what_is_missing(tmp_path):
    write_trials(tmp_path, reps=2, with_rep=False)
    with pytest.raises(UserError, match="rep"):
        evaluate_gesture(tmp_path, train_fraction=0.5)


def test_a_group_with_one_repetition_has_no_test_set(tmp_path):
    write_trials(tmp_path, reps=1, groups=("A",))
    with pytest.raises(UserError, match="no test trial"):
        evaluate_gesture(tmp_path, train_fraction=0.5)


@pytest.mark.parametrize("fraction", ["0", "1.5"])
def test_cli_exits_2_with_one_line_for_a_bad_split(tmp_path, fraction):
    write_trials(tmp_path, reps=2)
    args = ["eval", "gesture", "--data", str(tmp_path), "--out", str(tmp_path / "g.json")]
    for extra in ([], ["--train-fraction", fraction]):
        p = subprocess.run([sys.executable, "-m", "common.cli", *args, *extra], cwd=REPO,
                           capture_output=True, text=True, env={"PYTHONPATH": str(REPO), "PATH": ""})  # fmt: skip
        assert p.returncode == 2, p.stderr
        assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr
