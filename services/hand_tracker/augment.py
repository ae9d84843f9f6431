"""Training-row augmentation for the gesture classifier (pure): gain and electrode shift.

What changes between sessions of one person is mostly the contact, not the pattern: the skin
gain (every channel louder or quieter together) and the band's rotation on the forearm (each
electrode part-way towards its neighbour). Copies of the training rows with a random common gain
and a random fractional rotation of the ring teach the ELM both, without touching the live path:
the decoder reads the same features, only the model differs. Chosen on the 3DC validation splits
(docs/hand_tracker.md, "Gesture training augmentation").
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Augmentation(NamedTuple):
    copies: int = 3  # augmented copies of each training row (0: none)
    gain_sd: float = 0.4  # s.d. of the common log-gain added to every column (natural log)
    shift: float = 0.3  # largest rotation, as a fraction of the electrode spacing
    seed: int = 0

    def to_dict(self) -> dict:
        return self._asdict()

    @classmethod
    def from_dict(cls, d: dict | None) -> Augmentation:
        """A model file's record; a file without one was trained on its rows alone."""
        return cls(**d) if d else NO_AUGMENTATION


DEFAULT_AUGMENTATION = Augmentation()
NO_AUGMENTATION = Augmentation(copies=0, gain_sd=0.0, shift=0.0)


def rotated(rows: np.ndarray, n_channels: int, fraction: np.ndarray) -> np.ndarray:
    """The log-feature rows as a band rotated by `fraction` (per row, −1..1) of an electrode
    spacing would see them: each channel mixes linearly (MAV and WL are amplitudes) with its
    neighbour on the ring, in each block of `n_channels` columns."""
    lin = np.exp(rows)
    s = np.abs(fraction)[:, None]
    for start in range(0, rows.shape[1], n_channels):
        block = lin[:, start : start + n_channels]
        neighbour = np.where(fraction[:, None] > 0, np.roll(block, -1, axis=1), np.roll(block, 1, axis=1))
        lin[:, start : start + n_channels] = (1 - s) * block + s * neighbour
    return np.log(lin)


def augmented(rows: np.ndarray, labels: np.ndarray, n_channels: int,
              aug: Augmentation) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The rows followed by `aug.copies` shifted, re-gained copies (labels repeated)."""
    rng = np.random.default_rng(aug.seed)
    out, out_labels = [rows], [labels]
    for _ in range(aug.copies):
        copy = rows
        if aug.shift:
            copy = rotated(copy, n_channels, rng.uniform(-aug.shift, aug.shift, len(rows)))
        out.append(copy + rng.normal(0.0, aug.gain_sd, (len(rows), 1)))
        out_labels.append(labels)
    return np.concatenate(out), np.concatenate(out_labels)
