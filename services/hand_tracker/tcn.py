"""The causal TCN force estimator (Wu & Wu 2025, docs/algorithms.md): torch for training, numpy to run.

4 residual blocks (two dilated causal convolutions + batch norm + ReLU each, a 1×1 convolution
on the skip where widths differ), kernel 3, dilations 1, 2, 4, 8, 16 channels, linear head.
Input: per-channel log-MAV (50 ms) at 100 Hz, normalised per person by a calibration part at the
recording's start (calibration.log_calibration: causal, what a live session knows after its
calibration); target: force normalised per recording (rest 0, peak 1). Training augments each
piece with a random per-channel gain (electrode contact and placement differ between people).
For inference the batch norms are folded into the convolutions and the weights exported to
numpy, so the live service runs the model on its last 61 feature rows without importing torch.
"""

from __future__ import annotations

import os
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from common.dataset import Recording
from services.hand_tracker.calibration import log_calibration, normalised_force
from services.hand_tracker.features import features_of
from services.hand_tracker.metrics import prmse, r2_score, summarise

KERNEL, DILATIONS, WIDTH = 3, (1, 2, 4, 8), 16
FEATURE_RATE_HZ = 100.0


def receptive_field(dilations: tuple[int, ...] | None = None) -> int:
    """Frames one output sees: two convolutions of kernel K per block, dilated d."""
    return 1 + sum(2 * (KERNEL - 1) * d for d in (dilations or DILATIONS))


RECEPTIVE_FIELD = receptive_field()  # 61 frames = 0.61 s at 100 Hz


EPOCHS = 12
BATCH = 32
AUGMENT_GAIN_STD = 0.3  # per-channel log-gain std (calibration-normalised units) per piece: LOGO r² 0.79 at 0, 0.835 at 0.15, 0.845 at 0.3
CALIBRATION_FRACTION = 0.6  # offline: the calibration part is the first 60 % (the within-protocol fit part)


def frame_hop(rate_hz: float) -> int:
    """Samples per TCN frame (FEATURE_RATE_HZ frames a second)."""
    return max(1, round(rate_hz / FEATURE_RATE_HZ))


def normalise_frames(log_mav: np.ndarray, k: int) -> np.ndarray:
    mid, spread = log_calibration(log_mav, k)
    return (log_mav - mid) / spread


def log_mav(mav: np.ndarray) -> np.ndarray:
    # a floor relative to the signal, since units differ (Myo counts, counts/128, volts)
    return np.log(np.maximum(mav, 1e-4 * float(np.median(mav)) + 1e-12))


def tcn_inputs(rec: Recording, calibration_samples: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(steps, C) calibration-normalised log-MAV frames at 100 Hz and the normalised force.

    calibration_samples: the recording's first samples whose EMG sets the per-person scale
    (default: the first 60 %); later samples never enter it.
    """
    mav = features_of(rec.emg.astype(np.float64), rec.fs).mav
    hop = frame_hop(rec.fs)
    k = round(CALIBRATION_FRACTION * len(mav)) if calibration_samples is None else calibration_samples
    x = normalise_frames(log_mav(mav[::hop]), -(-k // hop))
    f = normalised_force(rec.force.astype(np.float64))[::hop]
    return x.astype(np.float32), f.astype(np.float32)


def build(n_inputs: int, dilations: tuple[int, ...] | None = None):
    import torch
    from torch import nn

    dilations = dilations or DILATIONS

    class CausalConv(nn.Module):
        def __init__(self, cin: int, cout: int, dilation: int) -> None:
            super().__init__()
            self.conv = nn.Conv1d(cin, cout, KERNEL, dilation=dilation)
            self.left = (KERNEL - 1) * dilation

        def forward(self, x):
            return self.conv(nn.functional.pad(x, (self.left, 0)))

    class Block(nn.Module):
        def __init__(self, cin: int, cout: int, dilation: int) -> None:
            super().__init__()
            self.c1, self.b1 = CausalConv(cin, cout, dilation), nn.BatchNorm1d(cout)
            self.c2, self.b2 = CausalConv(cout, cout, dilation), nn.BatchNorm1d(cout)
            self.skip = nn.Conv1d(cin, cout, 1) if cin != cout else None

        def forward(self, x):
            y = torch.relu(self.b1(self.c1(x)))
            y = torch.relu(self.b2(self.c2(y)))
            return y + (self.skip(x) if self.skip is not None else x)

    class TCN(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            widths = [n_inputs, *[WIDTH] * len(dilations)]
            self.blocks = nn.ModuleList(Block(widths[i], widths[i + 1], d) for i, d in enumerate(dilations))
            self.head = nn.Conv1d(WIDTH, 1, 1)

        def forward(self, x):  # (batch, C, T) -> (batch, T)
            for b in self.blocks:
                x = b(x)
            return self.head(x)[:, 0]

    return TCN()


def train(inputs: list[tuple[np.ndarray, np.ndarray]], epochs: int | None = None, seed: int = 0, chunk: int = 256,
          progress: bool = False, augment: float | None = None, min_steps: int = 120):  # fmt: skip
    """Adam on MSE over overlapping chunks; `min_steps` lengthens training on small sets (one
    recording's first part, a handful of recordings) that `epochs` alone would leave at a few
    dozen updates; leave-one-group-out folds on the shared set get ~200–250 and are unaffected."""
    import torch

    augment = AUGMENT_GAIN_STD if augment is None else augment
    torch.manual_seed(seed)
    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "2")))  # the caller may share the CPU
    model = build(inputs[0][0].shape[1])
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    rng = np.random.default_rng(seed)
    chunk = min(chunk, min(len(x) for x, _ in inputs) - 1)
    pieces = [
        (x[i : i + chunk], f[i : i + chunk])
        for x, f in inputs
        for i in range(0, len(x) - chunk, max(1, chunk // 2))
    ]
    n_batches = max(1, len(pieces) // BATCH)
    epochs = max(epochs or EPOCHS, -(-min_steps // n_batches))
    it = range(epochs)
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc="train TCN", unit="epoch")
    skip = min(receptive_field(), chunk // 4)
    for _ in it:
        model.train()
        for b in np.array_split(rng.permutation(len(pieces)), n_batches):
            xb = np.stack([pieces[i][0] for i in b])
            if augment > 0:
                xb = xb + rng.normal(0.0, augment, (len(b), 1, xb.shape[2])).astype(np.float32)
            xb = torch.from_numpy(xb).transpose(1, 2)
            fb = torch.from_numpy(np.stack([pieces[i][1] for i in b]))
            loss = torch.mean((model(xb)[:, skip:] - fb[:, skip:]) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
    model.eval()
    return model


def export(model) -> dict[str, np.ndarray]:
    """Weights with batch norm folded in: w' = w·γ/σ, b' = (b − μ)·γ/σ + β."""
    out: dict[str, np.ndarray] = {}
    for i, blk in enumerate(model.blocks):
        for j, (conv, bn) in enumerate(((blk.c1, blk.b1), (blk.c2, blk.b2))):
            scale = (bn.weight / (bn.running_var + bn.eps).sqrt()).detach().numpy()
            out[f"b{i}c{j}.w"] = conv.conv.weight.detach().numpy() * scale[:, None, None]
            out[f"b{i}c{j}.b"] = (
                conv.conv.bias.detach().numpy() - bn.running_mean.numpy()
            ) * scale + bn.bias.detach().numpy()
        if blk.skip is not None:
            out[f"b{i}skip.w"] = blk.skip.weight.detach().numpy()[:, :, 0]
            out[f"b{i}skip.b"] = blk.skip.bias.detach().numpy()
    out["head.w"] = model.head.weight.detach().numpy()[0, :, 0]
    out["head.b"] = model.head.bias.detach().numpy()
    return out


class NumpyTCN:
    """The exported TCN evaluated on the last RECEPTIVE_FIELD feature rows: the newest output."""

    def __init__(self, weights: dict[str, np.ndarray]) -> None:
        self.w = {k: np.asarray(v, dtype=np.float64) for k, v in weights.items()}
        # block i has dilation 2**i (the paper's 1, 2, 4, 8; more blocks where validation chose them)
        self.dilations = tuple(2**i for i in range(sum(1 for k in self.w if k.endswith("c0.w"))))
        self.receptive_field = receptive_field(self.dilations)

    @staticmethod
    def _conv(x: np.ndarray, w: np.ndarray, b: np.ndarray, d: int) -> np.ndarray:
        # x (T, Cin), causal: y[t] = Σ_k w[:, :, k] · x[t − (K−1−k)·d]
        pad = (KERNEL - 1) * d
        xp = np.concatenate([np.zeros((pad, x.shape[1])), x])
        T = x.shape[0]
        y = np.broadcast_to(b, (T, len(b))).copy()
        for k in range(KERNEL):
            y += xp[k * d : k * d + T] @ w[:, :, k].T
        return y

    def sequence(self, x: np.ndarray) -> np.ndarray:
        h = np.asarray(x, dtype=np.float64)
        for i, d in enumerate(self.dilations):
            y = np.maximum(self._conv(h, self.w[f"b{i}c0.w"], self.w[f"b{i}c0.b"], d), 0)
            y = np.maximum(self._conv(y, self.w[f"b{i}c1.w"], self.w[f"b{i}c1.b"], d), 0)
            skip = h @ self.w[f"b{i}skip.w"].T + self.w[f"b{i}skip.b"] if f"b{i}skip.w" in self.w else h
            h = y + skip
        return h @ self.w["head.w"] + self.w["head.b"][0]

    def newest(self, window: np.ndarray) -> float:
        return float(self.sequence(window[-self.receptive_field :])[-1])


class TcnForce:
    """The TCN as a live force estimator: MAV rows decimated to 100 Hz, log, normalised by the
    statistics of the first `calibration_s` of the stream (the calibration rest/grips at the
    session's start, as training normalised by each recording's first part); 0 until then.
    The newest output is scaled from "fraction of the strongest grip" to newtons."""

    name = "tcn"

    def __init__(
        self, weights: dict[str, np.ndarray], rate_hz: float, scale_n: float, calibration_s: float = 10.0
    ) -> None:
        self.net = NumpyTCN(weights)
        self.hop = frame_hop(rate_hz)
        self.scale_n = scale_n
        self._calibration_rows = max(2, round(calibration_s * FEATURE_RATE_HZ))
        self._calibration: list[np.ndarray] = []
        self._mid: np.ndarray | None = None
        self._spread: np.ndarray | None = None
        self._floor = 1e-12
        self._rows: list[np.ndarray] = []
        self._phase = 0
        self._last = 0.0

    def reset(self) -> None:
        pass  # the window and the calibration carry on across gestures

    def estimate_from(self, features) -> np.ndarray:
        for row in features.mav[(self.hop - self._phase) % self.hop :: self.hop]:
            if self._mid is None:
                self._calibration.append(row.copy())
                if len(self._calibration) < self._calibration_rows:
                    continue
                cal = np.array(self._calibration)
                self._floor = 1e-4 * float(np.median(cal)) + 1e-12
                self._mid, self._spread = log_calibration(np.log(np.maximum(cal, self._floor)), len(cal))
            z = (np.log(np.maximum(row, self._floor)) - self._mid) / self._spread
            self._rows.append(z)
            del self._rows[: -self.net.receptive_field]
            self._last = max(0.0, self.net.newest(np.array(self._rows))) * self.scale_n
        self._phase = (self._phase + len(features.mav)) % self.hop
        return np.array([self._last])


def load_tcn(path: str | Path) -> tuple[dict[str, np.ndarray], int]:
    with np.load(path, allow_pickle=False) as z:
        if str(z.get("kind", "")) != "tcn":
            raise ValueError(f"{path} is not a TCN model")
        weights = {k: z[k] for k in z.files if "." in k}
        return weights, int(z["n_channels"])


def held(frames: np.ndarray, hop: int, n: int) -> np.ndarray:
    """Frame outputs back at the sample rate, each held until the next frame (causal)."""
    return frames[np.minimum(np.arange(n) // hop, len(frames) - 1)]


def folds(recs: list[Recording], ks: list[int], protocol: str, epochs: int | None = None):
    """(recording, prediction, normalised force) after sample k of each recording, as
    evaluate.force_folds: within (train on the first k samples) or logo (train on the other
    groups). The prediction runs over the whole recording (the model is causal), scored after k."""
    epochs = epochs or EPOCHS
    inputs = [tcn_inputs(r, k) for r, k in zip(recs, ks, strict=True)]
    hops = [frame_hop(r.fs) for r in recs]
    if protocol == "within":
        for r, (x, f), k, hop in zip(recs, inputs, ks, hops, strict=True):
            kf = -(-k // hop)
            net = NumpyTCN(export(train([(x[:kf], f[:kf])], epochs=epochs, min_steps=300)))
            yield r, held(net.sequence(x), hop, len(r.force))[k:], normalised_force(r.force)[k:]
        return
    by_group: dict[str, list[int]] = defaultdict(list)
    for i, r in enumerate(recs):
        by_group[r.group or r.name].append(i)
    from tqdm import tqdm

    for g in tqdm(sorted(by_group), desc="TCN leave-one-group-out", unit="group", leave=False):
        train_set = [inputs[j] for h, js in by_group.items() if h != g for j in js]
        net = NumpyTCN(export(train(train_set, epochs=epochs)))
        for i in by_group[g]:
            r, k = recs[i], ks[i]
            yield (
                r,
                held(net.sequence(inputs[i][0]), hops[i], len(r.force))[k:],
                normalised_force(r.force)[k:],
            )


def leave_one_group_out(recs: list[Recording], epochs: int | None = None) -> dict:
    """The TCN leave-one-group-out, scored on each held-out recording's last 40 %."""
    ks = [round(CALIBRATION_FRACTION * len(r.force)) for r in recs]
    scores = [(r2_score(y, p), prmse(y, p)) for _, p, y in folds(recs, ks, "logo", epochs)]
    out = summarise([a for a, _ in scores], [b for _, b in scores])
    out["protocol"] = f"leave-one-group-out, {epochs or EPOCHS} epochs, force normalised per recording"
    return out


def time_inference(weights: dict[str, np.ndarray], model=None, n: int = 500) -> dict[str, float]:
    """p50 µs per intent update (one new output from the last 61 rows) for each inference path."""
    import torch

    rng = np.random.default_rng(0)
    net = NumpyTCN(weights)
    window = rng.standard_normal((net.receptive_field, weights["b0c0.w"].shape[1])).astype(np.float32)
    results = {}
    paths = {"numpy": lambda: net.newest(window)}
    if model is not None:
        xt = torch.from_numpy(window.T[None].copy())
        scripted = torch.jit.script(model)
        paths["torch_eager"] = lambda: model(xt)[0, -1].item()
        paths["torchscript"] = lambda: scripted(xt)[0, -1].item()
    with torch.inference_mode():
        for name, fn in paths.items():
            for _ in range(20):
                fn()
            ts = []
            for _ in range(n):
                t0 = time.perf_counter_ns()
                fn()
                ts.append((time.perf_counter_ns() - t0) / 1e3)
            results[f"{name}_p50_us"] = float(np.median(ts))
    return results


def save_model(path: str | Path, weights: dict[str, np.ndarray], n_channels: int) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    np.savez(p, kind=np.str_("tcn"), version=np.int64(1), n_channels=np.int64(n_channels), **weights)
    return p
