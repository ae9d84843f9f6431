"""Acquisition as a real process: rates, loss, dataset replay round trip, live LSL input."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections import defaultdict

import numpy as np
import pytest

from common import streams
from common.mcap_io import McapReader, verify
from common.messages import EmgBlock
from tests.procs import REPO, SHARED_DATA, alive_set, stop, wait_until

pytestmark = pytest.mark.integration
GRIP = SHARED_DATA / "grip-force-myo-fsr"


@pytest.mark.slow
def test_up_with_the_synthetic_operator_for_30s_keeps_rate_and_loses_nothing(tmp_path):
    argv = [
        sys.executable,
        "-m",
        "common.cli",
        "up",
        "--duration",
        "30",
        "--json",
        "--no-progress",
        "--no-floor",  # the robot loop's floor: no robot here
        "--services",
        "recorder,acquisition",
        "--set",
        f'up.run_dir="{tmp_path}"',
        "--rig",
        "rate",
    ]
    r = subprocess.run(argv, cwd=REPO, capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr[-3000:]
    summary = json.loads(r.stdout)
    rep = verify(summary["recording"])
    assert rep.complete and rep.lost == 0, {k: v.lost for k, v in rep.channels.items()}
    reader = McapReader(summary["recording"])
    emg_t, emg_n = [], []
    imu_t = defaultdict(list)
    for m in reader.messages():
        if m.key.endswith(streams.EMG.name):
            emg_t.append(m.log_time_ns)
            emg_n.append(m.decode().samples.shape[0])
        elif m.key.endswith(streams.IMU_FRAME.name):  # every segment of one instant, one message
            for r in m.decode().readings:
                imu_t[r.segment].append(m.log_time_ns)
    emg_rate = (sum(emg_n) - emg_n[0]) / ((emg_t[-1] - emg_t[0]) / 1e9)
    imu_rates = {s: (len(t) - 1) / ((t[-1] - t[0]) / 1e9) for s, t in imu_t.items()}
    print(f"\nachieved over {(emg_t[-1] - emg_t[0]) / 1e9:.1f} s: sEMG {emg_rate:.2f} Hz, IMU {imu_rates}")
    assert emg_rate == pytest.approx(1000.0, rel=0.005)
    assert len(imu_rates) == 4
    assert all(rate == pytest.approx(100.0, rel=0.01) for rate in imu_rates.values())
    acq = summary["services"]["acquisition"]
    assert acq["gauges"]["emg_rate_hz"] == pytest.approx(1000.0, rel=0.005)


@pytest.mark.skipif(not GRIP.exists(), reason=f"shared dataset not found at {GRIP}")
def test_grip_force_recordings_go_through_zenoh_into_mcap_bit_identical(hub, tmp_path):
    data = tmp_path / "grip"
    subprocess.run(
        [sys.executable, "-m", "common.cli", "data", "import", str(GRIP), str(data)],
        cwd=REPO,
        check=True,
        timeout=120,
    )
    alive = alive_set(hub)
    out = tmp_path / "grip.mcap"
    rec = hub.spawn("recorder", f'recorder.out="{out}"')
    wait_until(lambda: "recorder" in alive, 20, "recorder alive")
    acq = hub.spawn(
        "acquisition",
        'acquisition.source="dataset"',
        f'acquisition.dataset="{data}"',
        "acquisition.emg_rate_hz=0",
        "acquisition.speed=50",
        "acquisition.block_size=20",
        "acquisition.loop=false",
        log=tmp_path / "acq.log",
    )
    assert acq.wait(120) == 0, (tmp_path / "acq.log").read_text()[-2000:]
    time.sleep(0.5)
    stop(rec)
    blocks: dict[str, list[np.ndarray]] = defaultdict(list)
    for m in McapReader(out).messages():
        if m.key.endswith(streams.EMG.name):
            msg = m.decode()
            assert isinstance(msg, EmgBlock)
            blocks[msg.source].append(msg.array())
    originals = sorted((GRIP / "npz").glob("*.npz"))
    assert sorted(blocks) == sorted(f.stem for f in originals)
    for f in originals:
        with np.load(f) as z:
            original = z["emg"]
        got = np.concatenate(blocks[f.stem])
        assert got.dtype == original.dtype and got.shape == original.shape, f.stem
        assert got.tobytes() == original.tobytes(), f"{f.stem} differs after the round trip"


def test_live_lsl_samples_are_published_and_nan_is_zeroed_and_flagged(hub, tmp_path, monkeypatch):
    from services.acquisition.lsl import configure_lsl

    monkeypatch.delenv("LSLAPICFG", raising=False)
    configure_lsl("machine")  # this process's outlet stays on this host too
    import pylsl

    name = f"myolink-test-emg-{time.monotonic_ns()}"
    outlet = pylsl.StreamOutlet(pylsl.StreamInfo(name, "EMG", 4, 1000, "float32", name))
    got: list[EmgBlock] = []
    hub.bus.subscribe(streams.EMG, got.append)
    alive = alive_set(hub)
    hub.spawn(
        "acquisition",
        'acquisition.source="lsl"',
        f'acquisition.lsl.emg_stream="{name}"',
        "acquisition.n_channels=4",
        "acquisition.wait_for_subscriber_s=0",
        log=tmp_path / "acq.log",
    )
    wait_until(lambda: "acquisition" in alive, 30, "acquisition alive (LSL inlet open)")
    time.sleep(0.5)
    # paced on an absolute 1 kHz schedule, as an amplifier's own clock would be: LSL's dejitter
    # fits stamps to the nominal rate, so a slower push rate would bend the stamps, not our mapping
    pushed_at = []
    t_start = time.monotonic()
    for i in range(2000):
        row = [float(i), 1.0, -1.0, float("nan") if i % 100 == 7 else 0.5]
        outlet.push_sample(row)
        pushed_at.append(time.monotonic_ns())
        if i % 10 == 9:
            time.sleep(max(0.0, t_start + (i + 1) * 1e-3 - time.monotonic()))
    wait_until(lambda: sum(b.samples.shape[0] for b in got) >= 1900, 20, "samples through zenoh")
    x = np.concatenate([b.array() for b in got])
    assert np.isfinite(x).all(), "a NaN was published as a number"
    flagged = [b for b in got if "nan_samples_zeroed" in b.flags]
    assert flagged and all((b.array()[:, 3] == 0).any() for b in flagged)
    # counters in column 0 are consecutive: nothing dropped between LSL and zenoh
    counter = x[:, 0]
    assert np.all(np.diff(counter) == 1)
    # LSL time stamps mapped onto our clock: a block's stamp is close to when it was pushed
    last = got[-1]
    idx = int(last.array()[-1, 0])
    assert abs(last.header.stamp_ns - pushed_at[idx]) < 50e6
