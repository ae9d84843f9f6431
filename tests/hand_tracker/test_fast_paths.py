"""The decoder's per-block shortcuts give the numbers of the plain numpy forms, to the bit."""

from __future__ import annotations

from collections import Counter

import numpy as np

from services.hand_tracker.elm import ExtremeLearningMachine
from services.hand_tracker.features import FeatureStream, MovingAverage, gesture_vector
from services.hand_tracker.onset import change_distance
from services.hand_tracker.voting import MajorityVote


def test_moving_average_equals_a_cumsum_down_the_columns_bit_for_bit():
    rng = np.random.default_rng(0)
    x = np.abs(rng.standard_normal((400, 5)))
    ma, tail, i = MovingAverage(30, 5), np.zeros((30, 5)), 0
    for n in rng.integers(1, 40, size=30):
        block = x[i : i + n]
        i += n
        buf = np.concatenate([tail, block])
        c = np.cumsum(buf, axis=0)
        assert np.array_equal(ma(block), (c[30:] - c[:-30]) / 30)
        tail = buf[-30:]


def test_the_newest_gesture_vector_is_gesture_vector_of_the_newest_row():
    x = np.random.default_rng(1).normal(0, 0.05, (200, 4))
    stream = FeatureStream(1000.0, 4, mav_s=0.03, fast_mav_s=0.015, with_wl=True)
    plain = FeatureStream(1000.0, 4, mav_s=0.03)
    for i in range(0, 200, 5):
        f, g = stream(x[i : i + 5]), plain(x[i : i + 5])
        assert np.array_equal(stream.newest_gesture_vector(), gesture_vector(f.mav[-1], f.wl[-1])[0])
        fast = gesture_vector(f.mav_fast[-1], f.wl_fast[-1])[0]
        assert np.array_equal(stream.newest_gesture_vector(fast=True), fast)
        assert np.array_equal(plain.newest_gesture_vector(), gesture_vector(g.mav[-1])[0])


def test_elm_and_change_distance_equal_their_plain_formulas():
    rng = np.random.default_rng(2)
    X = np.concatenate([rng.normal(c, 0.3, (100, 6)) for c in (0.0, 1.0, 2.0)])
    elm = ExtremeLearningMachine(10, seed=0).fit(X, ["a"] * 100 + ["b"] * 100 + ["c"] * 100)
    Z = (X[:7] - elm.mean) / elm.scale
    H = np.exp(-((Z[:, None, :] - elm.centres[None]) ** 2).sum(axis=2) / (2 * elm.width**2))
    s = H @ elm.beta
    e = np.exp(4.0 * (s - s.max(axis=1, keepdims=True)))
    assert np.array_equal(elm.probabilities(X[:7]), e / e.sum(axis=1, keepdims=True))
    for row in X[:7]:
        assert np.array_equal(elm.probabilities(row), elm.probabilities(row[None])[:1])
    long, fast = X[:20], X[20:40]
    plain = np.sqrt(np.mean(((fast - long) / elm.scale) ** 2, axis=1))
    assert np.array_equal(change_distance(long, fast, elm.scale), plain)
    assert all(change_distance(a, b, elm.scale) == d for a, b, d in zip(long, fast, plain, strict=True))


def test_majority_vote_equals_counting_the_last_n_each_time():
    decisions = np.random.default_rng(3).choice(list("abcd"), 500, p=[0.5, 0.3, 0.15, 0.05]).tolist()
    for n in (1, 3, 5):
        vote, last = MajorityVote(n), []
        for d in decisions:
            last = [*last, d][-n:]
            counts = Counter(last)
            top = max(counts.values())
            assert vote(d) == next(x for x in reversed(last) if counts[x] == top)
