"""The synthetic operator's statistics, against what the estimators downstream rely on."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy import signal

from common.arm_model import SEGMENTS, segment_orientations
from common.errors import UserError
from common.rotations import angle_between, matrix_to_quat, quat_to_matrix
from common.world.emg import EmgGenerator, EmgModelConfig
from common.world.operator import SyntheticConfig, SyntheticOperator

FS = 1000.0


def hold(
    gen: EmgGenerator, gesture: str, force_n: float, seconds: float, holding: bool = False
) -> np.ndarray:
    n = int(seconds * FS)
    out = []
    for i in range(0, n, 50):
        out.append(gen.generate(i, [gesture] * 50, np.full(50, force_n), np.full(50, holding))[0])
    return np.concatenate(out)


def test_semg_power_lies_mostly_inside_20_to_450_hz():
    gen = EmgGenerator(EmgModelConfig(), np.random.default_rng(0))
    x = hold(gen, "power", 20.0, 6.0)[1000:]
    f, p = signal.welch(x, fs=FS, axis=0, nperseg=1024)
    band = (f >= 20) & (f <= 450)
    fraction = p[band].sum(axis=0) / p.sum(axis=0)
    assert fraction.min() > 0.9, fraction


def test_rms_rises_monotonically_with_force():
    gen = EmgGenerator(EmgModelConfig(fatigue_per_s=0.0), np.random.default_rng(1))
    rms = []
    for force in [2, 5, 10, 15, 20, 25, 30]:
        x = hold(gen, "power", float(force), 2.0)[500:]
        rms.append(float(np.sqrt((x**2).mean())))
    assert all(b > a for a, b in itertools.pairwise(rms)), rms


def test_amplitude_falls_at_the_configured_fatigue_rate_while_force_is_held():
    rate = 0.02
    quiet = EmgModelConfig(fatigue_per_s=rate, baseline_noise_mv=0, mains_mv=0, rest_activation=0)
    gen = EmgGenerator(quiet, np.random.default_rng(2))  # fatigue scales the active part only
    x = hold(gen, "power", 15.0, 20.0, holding=True)
    early = np.sqrt((x[1000:3000] ** 2).mean())
    late = np.sqrt((x[17000:19000] ** 2).mean())
    assert late / early == pytest.approx(np.exp(-rate * 16.0), rel=0.05)
    # and no fatigue without the hold
    gen2 = EmgGenerator(EmgModelConfig(fatigue_per_s=rate), np.random.default_rng(2))
    hold(gen2, "power", 15.0, 20.0, holding=False)
    assert gen2.fatigue == pytest.approx(1.0)


def test_gestures_have_distinct_spatial_patterns():
    gen = EmgGenerator(EmgModelConfig(fatigue_per_s=0.0), np.random.default_rng(3))
    patterns = {}
    for g, f in (("power", 15.0), ("pinch", 8.0), ("open", 0.0)):
        x = hold(gen, g, f, 2.0)[500:]
        r = np.sqrt((x**2).mean(axis=0))
        patterns[g] = r / np.linalg.norm(r)
    for a in patterns:
        for b in patterns:
            if a < b:
                assert patterns[a] @ patterns[b] < 0.9, (a, b)


def run(op: SyntheticOperator, seconds: float):
    blocks, frames = [], []
    for _ in range(int(seconds * FS / 5)):
        b, f = op.advance(5)
        blocks.append(b)
        frames += f
    return np.concatenate(blocks), frames


def test_same_seed_same_data_and_another_seed_other_data():
    a, fa = run(SyntheticOperator(SyntheticConfig(seed=5)), 2.0)
    b, fb = run(SyntheticOperator(SyntheticConfig(seed=5)), 2.0)
    c, _ = run(SyntheticOperator(SyntheticConfig(seed=6)), 2.0)
    assert a.tobytes() == b.tobytes()
    assert all(
        np.array_equal(x.sensors["hand"][0], y.sensors["hand"][0]) for x, y in zip(fa, fb, strict=True)
    )
    assert a.tobytes() != c.tobytes()


def test_imu_orientations_are_unit_quaternions_and_agree_with_the_truth():
    op = SyntheticOperator(SyntheticConfig(seed=9))
    _, frames = run(op, 12.0)
    assert len(frames) == 1200
    worst = 0.0
    for fr in frames:
        links = segment_orientations(op.torso(fr.t_s), fr.q_true)
        for seg in SEGMENTS:
            R = fr.sensors[seg][0]
            q = matrix_to_quat(R)
            assert abs(np.linalg.norm(q) - 1) < 1e-9
            assert angle_between(quat_to_matrix(q), R) < 1e-6
            # measured = drift · link · mountᵀ · noise: within noise + 12 s of drift of the truth
            worst = max(worst, angle_between(R, links[seg] @ op.mounts[seg].T))
    assert np.rad2deg(worst) < 3.0


def test_truth_follows_the_scenario_phases():
    op = SyntheticOperator(SyntheticConfig(seed=1))
    _, frames = run(op, 30.0)
    by_phase = {}
    for fr in frames:
        by_phase.setdefault(fr.phase, []).append(fr)
    assert {"calibration_0", "calibration_1", "calibration_2", "reach", "power_grasp"} <= set(by_phase)
    assert all(f.gesture == "power" for f in by_phase["power_grasp"])
    assert by_phase["lift_varying"][-1].force_n > 5
    assert all(f.force_n == 0 for f in by_phase["calibration_0"])


def test_a_scenario_variant_inserts_its_phases_into_its_base_and_swings_whole_cycles(tmp_path):
    from common.world.scenario import Script, load_scenario

    base, variant = load_scenario("reach_grasp_lift"), load_scenario("reach_grasp_lift_functional")
    names = [p.name for p in variant.phases]
    assert names[:5] == ["calibration_0", "calibration_1", "calibration_2", "flex_extend", "pronate_supinate"]
    assert names[5:] == [p.name for p in base.phases[3:]]
    s = Script(variant, loop=False)
    i = names.index("flex_extend")
    t = s.starts[i] + np.array([1.0, 1.5, 2.0, 2.5, 4.99])
    assert np.allclose(s.evaluate(t).q[:, 3], [1.0, 1.6, 1.0, 0.4, 1.0], atol=0.02)
    bad = tmp_path / "bad.toml"
    bad.write_text(
        'name = "bad"\nbase = "reach_grasp_lift"\n[[phases]]\nname = "w"\nduration_s = 3.0\n'
        "wave_joint = 3\nwave_rad = 0.5\nwave_hz = 0.7\n"
    )
    with pytest.raises(UserError, match="whole number"):
        load_scenario(str(bad))
