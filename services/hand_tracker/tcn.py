"""The causal TCN force estimator (Wu & Wu 2025, DESIGN §8): torch for training, numpy to run.

4 residual blocks (two dilated causal convolutions + batch norm + ReLU each, a 1×1 convolution
on the skip where widths differ), kernel 3, dilations 1, 2, 4, 8, 16 channels, linear head.
Input: per-channel MAV (50 ms) at 100 Hz, z-scored per recording; target: force / recording max.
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
from services.hand_tracker.features import features_of
from services.hand_tracker.metrics import prmse, r2_score, summarise

KERNEL, DILATIONS, WIDTH = 3, (1, 2, 4, 8), 16
FEATURE_RATE_HZ = 100.0
RECEPTIVE_FIELD = 1 + sum(2 * (KERNEL - 1) * d for d in DILATIONS)  # 61 steps = 0.61 s


def tcn_inputs(rec: Recording) -> tuple[np.ndarray, np.ndarray]:
    """(steps, C) z-scored MAV features at 100 Hz and the force (normalised to its max)."""
    mav = features_of(rec.emg.astype(np.float64), rec.fs).mav
    hop = max(1, round(rec.fs / FEATURE_RATE_HZ))
    x = mav[::hop]
    x = (x - x.mean(axis=0)) / (x.std(axis=0) + 1e-9)
    f = rec.force[::hop].astype(np.float64)
    return x.astype(np.float32), (f / (np.max(f) + 1e-12)).astype(np.float32)


def build(n_inputs: int):
    import torch
    from torch import nn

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
            widths = [n_inputs, WIDTH, WIDTH, WIDTH, WIDTH]
            self.blocks = nn.ModuleList(Block(widths[i], widths[i + 1], d) for i, d in enumerate(DILATIONS))
            self.head = nn.Conv1d(WIDTH, 1, 1)

        def forward(self, x):  # (batch, C, T) -> (batch, T)
            for b in self.blocks:
                x = b(x)
            return self.head(x)[:, 0]

    return TCN()


def train(inputs: list[tuple[np.ndarray, np.ndarray]], epochs: int = 30, seed: int = 0, chunk: int = 256,
          progress: bool = False):  # fmt: skip
    import torch

    torch.manual_seed(seed)
    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "2")))  # the caller may share the CPU
    model = build(inputs[0][0].shape[1])
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    rng = np.random.default_rng(seed)
    pieces = [
        (x[i : i + chunk], f[i : i + chunk]) for x, f in inputs for i in range(0, len(x) - chunk, chunk // 2)
    ]
    it = range(epochs)
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc="train TCN", unit="epoch")
    for _ in it:
        model.train()
        for b in np.array_split(rng.permutation(len(pieces)), max(1, len(pieces) // 16)):
            xb = torch.from_numpy(np.stack([pieces[i][0] for i in b])).transpose(1, 2)
            fb = torch.from_numpy(np.stack([pieces[i][1] for i in b]))
            loss = torch.mean((model(xb)[:, RECEPTIVE_FIELD:] - fb[:, RECEPTIVE_FIELD:]) ** 2)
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
        for i, d in enumerate(DILATIONS):
            y = np.maximum(self._conv(h, self.w[f"b{i}c0.w"], self.w[f"b{i}c0.b"], d), 0)
            y = np.maximum(self._conv(y, self.w[f"b{i}c1.w"], self.w[f"b{i}c1.b"], d), 0)
            skip = h @ self.w[f"b{i}skip.w"].T + self.w[f"b{i}skip.b"] if f"b{i}skip.w" in self.w else h
            h = y + skip
        return h @ self.w["head.w"] + self.w["head.b"][0]

    def newest(self, window: np.ndarray) -> float:
        return float(self.sequence(window[-RECEPTIVE_FIELD:])[-1])


class TcnForce:
    """The TCN as a live force estimator: MAV rows decimated to 100 Hz, z-scored with running
    statistics (training z-scored per recording; a running estimate is the live equivalent),
    the newest output scaled from "fraction of the recording's maximum" to newtons."""

    name = "tcn"

    def __init__(
        self, weights: dict[str, np.ndarray], rate_hz: float, scale_n: float, norm_tau_s: float = 20.0
    ) -> None:
        self.net = NumpyTCN(weights)
        self.hop = max(1, round(rate_hz / FEATURE_RATE_HZ))
        self.scale_n = scale_n
        self._alpha = 1.0 / (norm_tau_s * FEATURE_RATE_HZ)
        self._mean: np.ndarray | None = None
        self._var: np.ndarray | None = None
        self._rows: list[np.ndarray] = []
        self._phase = 0
        self._last = 0.0

    def reset(self) -> None:
        pass  # the window and the running statistics carry on across gestures

    def estimate_from(self, features) -> np.ndarray:
        for row in features.mav[(self.hop - self._phase) % self.hop :: self.hop]:
            if self._mean is None:
                self._mean, self._var = row.copy(), np.full_like(row, float(np.var(row)) + 1e-9)
            self._mean += self._alpha * (row - self._mean)
            self._var += self._alpha * ((row - self._mean) ** 2 - self._var)
            self._rows.append((row - self._mean) / np.sqrt(self._var + 1e-12))
            del self._rows[:-RECEPTIVE_FIELD]
            self._last = max(0.0, self.net.newest(np.array(self._rows))) * self.scale_n
        self._phase = (self._phase + len(features.mav)) % self.hop
        return np.array([self._last])


def load_tcn(path: str | Path) -> tuple[dict[str, np.ndarray], int]:
    with np.load(path, allow_pickle=False) as z:
        if str(z.get("kind", "")) != "tcn":
            raise ValueError(f"{path} is not a TCN model")
        weights = {k: z[k] for k in z.files if "." in k}
        return weights, int(z["n_channels"])


def leave_one_group_out(recs: list[Recording], epochs: int = 30) -> dict:
    by_group: dict[str, list[Recording]] = defaultdict(list)
    for r in recs:
        by_group[r.group or r.name].append(r)
    r2s, prmses = [], []
    from tqdm import tqdm

    for g in tqdm(sorted(by_group), desc="TCN leave-one-group-out", unit="group", leave=False):
        train_set = [tcn_inputs(r) for h, rs in by_group.items() if h != g for r in rs]
        net = NumpyTCN(export(train(train_set, epochs=epochs)))
        for r in by_group[g]:
            x, f = tcn_inputs(r)
            p = net.sequence(x)
            r2s.append(r2_score(f[RECEPTIVE_FIELD:], p[RECEPTIVE_FIELD:]))
            prmses.append(prmse(f[RECEPTIVE_FIELD:], p[RECEPTIVE_FIELD:]))
    out = summarise(r2s, prmses)
    out["protocol"] = (
        f"leave-one-group-out over {len(by_group)} groups, {epochs} epochs, force normalised per recording"
    )
    return out


def time_inference(weights: dict[str, np.ndarray], model=None, n: int = 500) -> dict[str, float]:
    """p50 µs per intent update (one new output from the last 61 rows) for each inference path."""
    import torch

    rng = np.random.default_rng(0)
    window = rng.standard_normal((RECEPTIVE_FIELD, weights["b0c0.w"].shape[1])).astype(np.float32)
    net = NumpyTCN(weights)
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
