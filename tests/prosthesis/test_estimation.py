"""LIA + MPC's predictor: the film-force estimate, the online stiffness, the stiction kick, and
that together they beat the paper's baselines on the bench plant."""

from __future__ import annotations

import numpy as np
import pytest

from services.prosthesis.config import FilmSensorConfig, PlantConfig
from services.prosthesis.control import FingerController, FingerParams
from services.prosthesis.cylinder import CylinderSpec
from services.prosthesis.estimation import FilmForceEstimate, StiffnessRls
from services.prosthesis.evaluate import errors, run_trial
from services.prosthesis.hand_control import HandController
from services.prosthesis.objects import OBJECTS
from services.prosthesis.plant import ProstheticHand
from services.prosthesis.sensors import FilmSensors


def test_the_film_estimate_undoes_the_knee_and_pairs_a_sample_with_the_position_it_was_taken_at():
    spec = FilmSensorConfig(noise_n=0.0, noise_rel=0.0, sensitivity_spread=0.0, hysteresis_n=0.0,
                            hysteresis_rel=0.0, bits=12)  # fmt: skip
    sensors = FilmSensors((3,), spec, np.random.default_rng(0))
    est = FilmForceEstimate(spec)
    truth = np.array([0.9, 0.8, 0.7])  # 2.4 N over three phalanges: the raw sum reads ~1.7 N
    xs = np.linspace(5.0, 5.5, 60)
    for k, x in enumerate(xs):
        for ms in range(10):
            sensors.update(k * 0.01 + ms * 1e-3, truth)
        est.update(sensors.read(), float(x))
    assert sensors.read().sum() < 1.9
    assert est.force_n == pytest.approx(2.4, abs=0.02)
    assert abs(est.x_mm - xs[-1 - est.lag_steps]) <= (xs[1] - xs[0]) * est.period_steps
    assert est.lag_steps == 6  # (1 sample of delay + half a period) at 25 Hz


def test_stiffness_rls_finds_the_slope_of_an_unknown_spring():
    rls = StiffnessRls(forget=0.9)
    rls.reset(4.0)
    for x in np.linspace(4.1, 4.6, 30):
        rls.observe(float(x), 7.5 * (x - 4.0) + 0.3)
    assert rls.k == pytest.approx(7.5, rel=0.03)  # from a prior of 2 N/mm


def test_a_correction_smaller_than_the_breakaway_gets_a_kick_past_it():
    plant = PlantConfig()
    ctl = FingerController(CylinderSpec(), params=FingerParams.for_plant(plant))
    ctl._x_prev = 5.0  # at rest at 5 mm
    u = ctl._kick(5.05, 5.0, force=2.0)
    breakaway = plant.drive.stiction_mm + plant.drive.stiction_mm_per_n * 2.0
    assert u - 5.0 > breakaway
    assert ctl._kick(5.5, 5.0, force=2.0) == 5.5  # a large one goes as it is
    ctl._x_prev = 4.9  # moving: no kick
    assert ctl._kick(5.05, 5.0, force=2.0) == 5.05


def test_lia_mpc_beats_both_baselines_on_the_bench_plant():
    rmse = {m: errors(run_trial(OBJECTS["silica_gel_column"], m, "varying", seconds=7.0, seed=1), 2.5)["rmse"]
            for m in ("mpc", "admittance", "pid")}  # fmt: skip
    assert rmse["mpc"] < min(rmse["admittance"], rmse["pid"]), rmse


def test_asked_for_more_than_the_object_takes_lia_mpc_keeps_its_ripple_below_the_limit():
    obj, limit = OBJECTS["sponge"], 8.0
    for seed in range(3):
        hand = ProstheticHand(obj, seed=seed)
        ctl = HandController("mpc", limit_n=limit, params=FingerParams.for_plant(hand.plant))
        r, targets, peak = hand.read(), np.zeros(5), 0.0
        for k in range(500):  # 2 N per finger, then 20 N asked for (rate-limited as the service does)
            wanted = 2.0 if k < 350 else 20.0
            targets = np.minimum(wanted, targets + 0.1) if wanted > targets[0] else np.full(5, wanted)
            r = hand.step(ctl.step(np.minimum(targets, limit), r.x_mm, r.pressure_n))
            if k >= 350:
                peak = max(peak, float(hand.truth_force_n().max()))
        assert peak < 1.1 * limit, (seed, peak)
