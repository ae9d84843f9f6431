"""`myolink eval force` and `myolink eval gesture`: the estimators on real recordings.

Force, per recording: fit on the first 60 %, test on the last 40 % (chronological), r² and
%RMSE (RMSE / force range of the test part); the TCN instead leave-one-group-out. Gesture:
train on the `train` repetitions, test on the `test` ones; balanced accuracy, confusion, and
decision delay (trial onset → first correct decision that stays for `stable` decisions).
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from common.dataset import Recording, list_recordings, load_recording
from common.errors import UserError
from services.hand_tracker.elm import ExtremeLearningMachine
from services.hand_tracker.features import features_of
from services.hand_tracker.force import make_estimator
from services.hand_tracker.metrics import prmse, r2_score, summarise
from services.hand_tracker.voting import MajorityVote

FORCE_MODELS = ("linear", "quadratic", "log", "log_compensated", "ridge_mav")


def force_split_fit(rec: Recording, name: str, train_fraction: float = 0.6):
    feats = features_of(rec.emg.astype(np.float64), rec.fs)
    X = feats.mav_force if name == "ridge_mav" else feats.envelope
    k = int(train_fraction * len(X))
    model = make_estimator(name, rec.fs).fit(X[:k], rec.force[:k])
    model.reset()
    model.estimate(X[:k])  # run through the training part so a stateful model enters the test warm
    return model.estimate(X[k:]), rec.force[k:]


def evaluate_force(folder: str | Path, with_tcn: bool = True, tcn_epochs: int = 30) -> tuple[dict, dict]:
    from tqdm import tqdm

    recs = [load_recording(p) for p in list_recordings(folder)]
    recs = [r for r in recs if r.force is not None]
    scores: dict[str, tuple[list, list]] = {m: ([], []) for m in FORCE_MODELS}
    sample: dict = {}
    for rec in tqdm(recs, desc="force models", unit="rec", leave=False):
        for name in FORCE_MODELS:
            p, y = force_split_fit(rec, name)
            scores[name][0].append(r2_score(y, p))
            scores[name][1].append(prmse(y, p))
            if rec is recs[0]:
                sample[name] = p
                sample["measured"], sample["fs"], sample["name"] = y, rec.fs, rec.name
    models = {n: summarise(*scores[n]) for n in FORCE_MODELS}
    if with_tcn:
        from services.hand_tracker.tcn import leave_one_group_out

        models["tcn"] = leave_one_group_out(recs, epochs=tcn_epochs)
    best = max(models, key=lambda m: models[m]["r2_mean"])
    return {"data": str(folder), "recordings": len(recs), "models": models, "best": best}, sample


def plot_force(sample: dict, path: str | Path) -> Path:
    from common.plots import figure, save

    fig, axes = figure(1, 1, size=(10, 4))
    ax = axes[0, 0]
    t = np.arange(len(sample["measured"])) / sample["fs"]
    ax.plot(t, sample["measured"], "k", lw=1.5, label="measured (FSR)")
    for name in ("linear", "log", "log_compensated", "ridge_mav"):
        ax.plot(t, sample[name], lw=0.9, label=name)
    ax.set_title(f"{sample['name']}: test part (last 40 %)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("force")
    ax.legend(fontsize=8)
    return save(fig, path)


def gesture_windows(rec: Recording, window_s: float, hop_s: float) -> tuple[np.ndarray, np.ndarray]:
    """log-MAV feature rows every hop (after the first full window) and their sample indices."""
    mav = features_of(rec.emg.astype(np.float64), rec.fs, mav_s=window_s).mav
    start = round(window_s * rec.fs)
    idx = np.arange(start, len(mav), max(1, round(hop_s * rec.fs)))
    return np.log(mav[idx] + 1e-6), idx


def gesture_splits(recs: list[Recording], train_fraction: float | None = None) -> dict[str, dict[str, list[Recording]]]:  # fmt: skip
    """Train and test trials per group (subject).

    A file named `*_train_*` / `*_test_*` goes where its name says. Otherwise, with
    `train_fraction` F and a `rep` entry in the file, the first F of each (group, label)'s
    repetitions train and the rest test (at least one of each where there are two or more), so
    the test repetitions always come later in the session than the training ones. Anything that
    leaves a group without training or test trials is an error, never a NaN accuracy.
    """
    if train_fraction is not None and not 0.0 < train_fraction < 1.0:
        raise UserError(f"--train-fraction must be between 0 and 1 (exclusive), got {train_fraction}")
    labelled = [r for r in recs if r.label is not None]
    if not labelled:
        raise UserError("no labelled gesture trials (files with a `label` entry) in this folder")
    groups: dict[str, dict[str, list[Recording]]] = defaultdict(lambda: {"train": [], "test": []})
    by_rep: dict[tuple[str, str], list[Recording]] = defaultdict(list)
    unsplit = 0
    for r in labelled:
        split = "train" if "_train_" in r.name else "test" if "_test_" in r.name else None
        if split is not None:
            groups[r.group or "all"][split].append(r)
        elif train_fraction is not None and "rep" in r.extra:
            by_rep[(r.group or "all", r.label)].append(r)
        else:
            unsplit += 1
    if unsplit:
        how = "give --train-fraction F" if train_fraction is None else "store a `rep` entry in each file"
        raise UserError(
            f"{unsplit} trial(s) have neither _train_/_test_ in the file name nor a usable `rep`: {how}"
        )
    for (group, _label), trials in sorted(by_rep.items()):
        reps = sorted({_rep_number(r) for r in trials})
        n_train = min(max(1, math.floor(train_fraction * len(reps) + 0.5)), max(1, len(reps) - 1))
        for r in trials:
            groups[group]["train" if _rep_number(r) in reps[:n_train] else "test"].append(r)
    for group, sets in sorted(groups.items()):
        for split, other in (("train", "test"), ("test", "train")):
            if not sets[split]:
                raise UserError(
                    f"group {group!r} has {len(sets[other])} {other} trial(s) and no {split} trial: "
                    "check the file names or --train-fraction"
                )
    return dict(groups)


def _rep_number(r: Recording) -> float:
    try:
        return float(r.extra["rep"])
    except ValueError:
        raise UserError(f"{r.name}: `rep` must be a number, got {r.extra['rep']!r}") from None


def evaluate_gesture(folder: str | Path, window_s: float = 0.05, hop_s: float = 0.01,
                     hidden_per_class: int = 10, vote: int = 5, stable: int = 5, seed: int = 0,
                     train_fraction: float | None = None) -> dict:  # fmt: skip
    recs = [load_recording(p) for p in list_recordings(folder)]
    groups = gesture_splits(recs, train_fraction)
    per_group = {}
    all_true, all_pred, delays = [], [], []
    for group, sets in sorted(groups.items()):
        X, y = [], []
        for r in sets["train"]:
            f, _ = gesture_windows(r, window_s, hop_s)
            X.append(f)
            y += [r.label] * len(f)
        model = ExtremeLearningMachine(hidden_per_class, seed).fit(np.concatenate(X), y)
        true, pred = [], []
        for r in sets["test"]:
            f, idx = gesture_windows(r, window_s, hop_s)
            voter = MajorityVote(vote)
            decisions = [voter(p) for p in model.predict(f)]
            true += [r.label] * len(decisions)
            pred += decisions
            delays.append(decision_delay_ms(decisions, r.label, idx, r.fs, window_s, stable))
        classes = model.classes
        per_group[group] = {"balanced_accuracy": balanced_accuracy(true, pred, classes)}
        all_true += true
        all_pred += pred
    classes = sorted(set(all_true))
    d = np.array([x for x in delays if x is not None])
    return {
        "data": str(folder),
        "split": "file names"
        if train_fraction is None
        else f"file names, else first {train_fraction:g} of reps",
        "window_ms": window_s * 1e3,
        "hop_ms": hop_s * 1e3,
        "classes": classes,
        "balanced_accuracy": balanced_accuracy(all_true, all_pred, classes),
        "per_group": per_group,
        "confusion": confusion(all_true, all_pred, classes),
        "decision_delay_ms": {
            "p50": float(np.percentile(d, 50)) if len(d) else None,
            "p95": float(np.percentile(d, 95)) if len(d) else None,
            "never_correct": int(sum(x is None for x in delays)),
            "note": "trial files start at the cue; onset = first full feature window",
        },
    }


def balanced_accuracy(true: list[str], pred: list[str], classes: list[str]) -> float:
    t, p = np.array(true), np.array(pred)
    return float(np.mean([np.mean(p[t == c] == c) for c in classes if np.any(t == c)]))


def confusion(true: list[str], pred: list[str], classes: list[str]) -> dict[str, dict[str, int]]:
    out = {c: dict.fromkeys(classes, 0) for c in classes}
    for a, b in zip(true, pred, strict=True):
        if b in out[a]:
            out[a][b] += 1
    return out


def decision_delay_ms(
    decisions: list[str], label: str, idx: np.ndarray, fs: float, window_s: float, stable: int
):
    for i in range(len(decisions) - stable + 1):
        if all(d == label for d in decisions[i : i + stable]):
            return float(idx[i] / fs * 1e3 - window_s * 1e3 * 0)  # from the trial start (the cue)
    return None
