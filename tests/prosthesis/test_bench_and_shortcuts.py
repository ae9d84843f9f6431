"""`bench prosthesis`, and the plant's plain-float shortcuts: each gives numpy's values to the bit."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from common.errors import UserError
from services.prosthesis.bench import PARTS, bench_scenario
from services.prosthesis.cli import cmd_bench_prosthesis
from services.prosthesis.config import FilmSensorConfig
from services.prosthesis.mechanism import FINGERS, mcp_angle
from services.prosthesis.plant import _segment_distance
from services.prosthesis.sensors import FilmSensors, play


def test_the_bench_times_each_part_of_a_grasping_step_within_the_whole_step():
    r = bench_scenario("grasp", seconds=0.3)
    assert r["steps"] == 30
    assert all(r[p] > 0 for p in PARTS), r
    assert sum(r[p] for p in PARTS) <= r["step"] * 1.05 + 5.0, r


def test_the_bench_refuses_a_run_of_no_time_as_a_user_error():
    with pytest.raises(UserError, match="--seconds"):
        cmd_bench_prosthesis(argparse.Namespace(seconds=0.0, seed=0, json=True))


def test_segment_distance_in_floats_is_numpys_dot_clip_norm_to_the_bit():
    rng = np.random.default_rng(1)
    for p, a, b in rng.normal(0.0, 30.0, (2000, 3, 2)):
        ab = b - a
        t = np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0)
        expected = float(np.linalg.norm(p - (a + t * ab)))
        assert _segment_distance(p.tolist(), a.tolist(), b.tolist()) == expected


def test_mcp_angle_of_one_value_is_the_array_law_on_it():
    xs = np.linspace(-1.0, 17.0, 50)
    for g in FINGERS:
        many = mcp_angle(g, xs)
        assert many.shape == xs.shape and float(mcp_angle(g, 3.3)) == float(mcp_angle(g, np.array([3.3]))[0])
        assert np.all(np.diff(many) >= 0) and many[0] == 0.0


def test_an_unpressed_sample_reads_zero_moves_the_play_and_keeps_the_seeded_noise_stream():
    spec = FilmSensorConfig()
    shortcut, reference = np.random.default_rng(5), np.random.default_rng(5)
    sensors = FilmSensors((5, 3), spec, shortcut)
    reference.uniform(-1.0, 1.0, (5, 3))  # the gains' draw
    sensors.sense(np.full((5, 3), 3.0))  # load the films: the play holds a state
    reference.normal(0.0, 1.0, (5, 3))
    held = sensors._hyst.copy()
    assert held.any()
    reading = sensors.sense(np.zeros((5, 3)))
    reference.normal(0.0, 1.0, (5, 3))
    assert not reading.any()
    assert np.array_equal(sensors._hyst, play(held, np.zeros((5, 3)), np.full((5, 3), spec.hysteresis_n)))
    assert shortcut.normal() == reference.normal(), "the next draw is the one the full model would see"
