"""Extreme Learning Machine gesture classifier (docs/algorithms.md), pure numpy.

Hidden layer: RBF units centred on training samples chosen at random (10 per class), one width
from the median centre distance; output weights by pseudo-inverse of the hidden activations
against one-hot targets. Seeded: the same data and seed give the same model.
"""

from __future__ import annotations

import numpy as np


class ExtremeLearningMachine:
    def __init__(self, hidden_per_class: int = 10, seed: int = 0, ridge: float = 1e-3) -> None:
        self.hidden_per_class = hidden_per_class
        self.seed = seed
        self.ridge = ridge
        self.classes: list[str] = []

    def _hidden(self, X: np.ndarray) -> np.ndarray:
        d = X[:, None, :] - self.centres[None, :, :]
        d *= d
        # in place and unwrapped (the decoder calls this per 5-sample block): the same values as
        # exp(-sum(d**2) / (2 w²)), dividing by −2w² being exactly negating the quotient
        h = np.add.reduce(d, axis=2)
        h /= -(2 * self.width**2)
        return np.exp(h, out=h)

    def fit(self, X: np.ndarray, labels: list[str] | np.ndarray) -> ExtremeLearningMachine:
        rng = np.random.default_rng(self.seed)
        labels = np.asarray(labels)
        self.classes = sorted(set(labels.tolist()))
        self.mean = X.mean(axis=0)
        self.scale = X.std(axis=0) + 1e-12
        Z = (X - self.mean) / self.scale
        centres = []
        for c in self.classes:
            idx = np.flatnonzero(labels == c)
            centres.append(Z[rng.choice(idx, size=min(self.hidden_per_class, len(idx)), replace=False)])
        self.centres = np.concatenate(centres)
        d = np.sqrt(((self.centres[:, None] - self.centres[None]) ** 2).sum(axis=2))
        self.width = float(np.median(d[d > 0])) if np.any(d > 0) else 1.0
        H = self._hidden(Z)
        T = (labels[:, None] == np.array(self.classes)[None, :]).astype(float)
        # pseudo-inverse with a small ridge: stable when hidden units are nearly collinear
        self.beta = np.linalg.solve(H.T @ H + self.ridge * np.eye(H.shape[1]), H.T @ T)
        return self

    def scores(self, X: np.ndarray) -> np.ndarray:
        return self._hidden((np.atleast_2d(X) - self.mean) / self.scale) @ self.beta

    def probabilities(self, X: np.ndarray) -> np.ndarray:
        s = self.scores(X)
        s -= np.maximum.reduce(s, axis=1, keepdims=True)
        s *= 4.0
        e = np.exp(s, out=s)
        e /= np.add.reduce(e, axis=1, keepdims=True)
        return e

    def predict(self, X: np.ndarray) -> np.ndarray:
        return np.array(self.classes)[np.argmax(self.scores(X), axis=1)]

    def to_dict(self) -> dict:
        return {
            "classes": self.classes,
            "hidden_per_class": self.hidden_per_class,
            "seed": self.seed,
            "ridge": self.ridge,
            "mean": self.mean.tolist(),
            "scale": self.scale.tolist(),
            "centres": self.centres.tolist(),
            "width": self.width,
            "beta": self.beta.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict) -> ExtremeLearningMachine:
        m = cls(d["hidden_per_class"], d["seed"], d.get("ridge", 1e-3))  # files before "ridge": 1e-3
        m.classes = list(d["classes"])
        m.mean, m.scale = np.array(d["mean"]), np.array(d["scale"])
        m.centres, m.width, m.beta = np.array(d["centres"]), float(d["width"]), np.array(d["beta"])
        return m
