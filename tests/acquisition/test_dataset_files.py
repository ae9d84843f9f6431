"""Bad recordings are refused with the file's name and what is wrong, before anything is sent."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from common.dataset import DatasetError, load_recording, save_recording
from services.acquisition.importers import fsr_counts_to_newton
from tests.procs import REPO


def good(tmp_path, name="ok.npz", channels=8, n=400):
    return save_recording(tmp_path / name, np.ones((n, channels), np.float32), 200.0, force=np.zeros(n))


def test_a_good_file_loads(tmp_path):
    rec = load_recording(good(tmp_path))
    assert rec.n_channels == 8 and rec.fs == 200.0 and rec.duration_s == 2.0


def test_truncated_file_names_the_file(tmp_path):
    p = good(tmp_path, "cut.npz")
    p.write_bytes(p.read_bytes()[:300])
    with pytest.raises(DatasetError, match=r"cut\.npz: not a readable \.npz"):
        load_recording(p)


def test_garbage_file_names_the_file(tmp_path):
    p = tmp_path / "junk.npz"
    p.write_bytes(b"this is not a zip archive at all")
    with pytest.raises(DatasetError, match=r"junk\.npz: not a readable"):
        load_recording(p)


def test_wrong_channel_count(tmp_path):
    with pytest.raises(DatasetError, match=r"ok\.npz: has 8 channels, the config expects 4"):
        load_recording(good(tmp_path), expect_channels=4)


def test_nan_samples_are_located(tmp_path):
    emg = np.ones((100, 4), np.float32)
    emg[37, 2] = np.nan
    p = save_recording(tmp_path / "nan.npz", emg, 1000.0, label=np.str_("power"))
    with pytest.raises(
        DatasetError, match=r"nan\.npz: 1 NaN/Inf samples in emg \(first at row 37, channel 2\)"
    ):
        load_recording(p)
    assert load_recording(p, allow_nan=True).emg.shape == (100, 4)


def test_missing_keys_and_mismatched_force(tmp_path):
    np.savez(tmp_path / "noemg.npz", fs=1000.0)
    with pytest.raises(DatasetError, match="no 'emg' array"):
        load_recording(tmp_path / "noemg.npz")
    np.savez(tmp_path / "short.npz", emg=np.ones((10, 2)), fs=1000.0, force=np.ones(9))
    with pytest.raises(DatasetError, match="one value per emg sample"):
        load_recording(tmp_path / "short.npz")


def test_fsr_calibration_matches_the_dataset_readme():
    # V = 1023 counts -> 5 V -> 0.9719·125 + 2.0156·25 + 12.813·5 = 235.9 N (full scale)
    assert fsr_counts_to_newton(np.array([0, 1023])) == pytest.approx(
        [0.0, 0.9719 * 125 + 2.0156 * 25 + 12.813 * 5]
    )


@pytest.mark.parametrize(
    ("content", "expected"),
    [(b"PK\x03\x04 truncated", "not a readable .npz"), (None, "has 8 channels, the config expects 4")],
)
def test_the_service_refuses_a_bad_file_with_one_clear_line(tmp_path, content, expected):
    p = good(tmp_path, "bad.npz")
    if content is not None:
        p.write_bytes(content)
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "common.cli",
            "run",
            "acquisition",
            "--set",
            'acquisition.source="dataset"',
            "--set",
            f'acquisition.dataset="{p}"',
            "--set",
            "acquisition.n_channels=4",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2
    assert "bad.npz" in r.stderr and expected in r.stderr
    assert "Traceback" not in r.stderr
