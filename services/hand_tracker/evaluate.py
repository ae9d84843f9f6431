"""`myolink eval force` and `myolink eval gesture`: the estimators on real recordings.

Force, every model under either protocol (force_folds): within-recording (fit on the first
60 %, test on the last 40 %, chronological) or leave-one-group-out (fit on the other people,
test on the same last 40 %); r² and %RMSE (RMSE / force range of the test part). Gesture: train
on the `train` repetitions, test on the `test` ones (by name, or by `rep` with a train
fraction); balanced accuracy, confusion, and decision delay (trial onset → first correct
decision that stays for `stable` decisions).
"""

from __future__ import annotations

import itertools
import math
from collections import defaultdict
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from common.dataset import Recording, list_recordings, load_recording
from common.errors import UserError
from services.hand_tracker.augment import DEFAULT_AUGMENTATION, NO_AUGMENTATION, Augmentation, augmented
from services.hand_tracker.calibration import calibration_scale, normalised_force
from services.hand_tracker.elm import ExtremeLearningMachine
from services.hand_tracker.features import GESTURE_FEATURE_SETS, features_of, gesture_rows, hudgins_td
from services.hand_tracker.force import ForceEstimator, make_estimator
from services.hand_tracker.metrics import prmse, r2_score, summarise
from services.hand_tracker.onset import FAST_FRACTION, choose_window, fit_change_threshold
from services.hand_tracker.training import DEFAULT_GESTURE_FEATURES, HIDDEN_PER_CLASS
from services.hand_tracker.voting import MajorityVote

FORCE_MODELS = ("linear", "quadratic", "log", "log_compensated", "ridge_mav")


def force_inputs(rec: Recording, name: str) -> np.ndarray:
    """The estimator's input: per-channel MAV for the ridge, the L2-norm envelope otherwise."""
    feats = features_of(rec.emg.astype(np.float64), rec.fs)
    return feats.mav_force if name == "ridge_mav" else feats.envelope


class Fold(NamedTuple):
    rec: Recording
    predicted: np.ndarray  # after the fit part
    measured: np.ndarray
    compensated: bool | None = None  # log_compensated: whether its fit switched compensation on


def fit_predict(name: str, train: list[tuple[np.ndarray, np.ndarray]], x: np.ndarray, k: int,
                fs: float) -> tuple[np.ndarray, ForceEstimator]:  # fmt: skip
    """Fit one estimator on the training traces, run it causally over the test recording's
    first k samples (so a stateful model enters the test warm), return its output after k."""
    model = make_estimator(name, fs).fit(
        np.concatenate([t[0] for t in train]), np.concatenate([t[1] for t in train])
    )
    model.reset()
    model.estimate(x[:k])
    return model.estimate(x[k:]), model


def _fold(rec: Recording, out: tuple[np.ndarray, ForceEstimator], measured: np.ndarray) -> Fold:
    return Fold(rec, out[0], measured, getattr(out[1], "compensate", None))


def force_split_fit(rec: Recording, name: str, train_fraction: float = 0.6):
    """Within-recording: fit on the first part, predict the rest; (prediction, measured)."""
    x = force_inputs(rec, name)
    k = int(train_fraction * len(x))
    return fit_predict(name, [(x[:k], rec.force[:k])], x, k, rec.fs)[0], rec.force[k:]


PROTOCOLS = ("within", "logo")


def force_folds(recs: list[Recording], name: str, protocol: str, train_fraction: float = 0.6,
                tcn_epochs: int | None = None):  # fmt: skip
    """Fold(recording, prediction, measured, …) over each recording's last 1 − train_fraction.

    within: fit on the same recording's first part, in its own units. logo (leave one group
    out): fit on every other group's recordings and test on this one, with force normalised
    per recording (normalised_force) and inputs scaled by calibration_scale from the first part
    of each recording, EMG only — the held-out person's force is never seen. The test samples
    are the same in both protocols, so the figures compare.
    """
    if protocol not in PROTOCOLS:
        raise UserError(f"unknown protocol {protocol!r}: choose one of {', '.join(PROTOCOLS)}")
    ks = [int(train_fraction * len(r.force)) for r in recs]
    if name == "tcn":
        from services.hand_tracker import tcn

        for rec, p, y in tcn.folds(recs, ks, protocol, epochs=tcn_epochs):
            yield Fold(rec, p, y)
        return
    xs = [force_inputs(r, name) for r in recs]
    if protocol == "within":
        for r, x, k in zip(recs, xs, ks, strict=True):
            yield _fold(r, fit_predict(name, [(x[:k], r.force[:k])], x, k, r.fs), r.force[k:])
        return
    groups = sorted({r.group or r.name for r in recs})
    if len(groups) < 2:
        raise UserError(f"leave-one-group-out needs recordings of two or more groups, found {len(groups)}")
    zs = [x / calibration_scale(x, k) for x, k in zip(xs, ks, strict=True)]
    ys = [normalised_force(r.force) for r in recs]
    for i, r in enumerate(recs):
        g = r.group or r.name
        train = [(zs[j], ys[j]) for j, q in enumerate(recs) if (q.group or q.name) != g]
        yield _fold(r, fit_predict(name, train, zs[i], ks[i], r.fs), ys[i][ks[i] :])


def perturbed(rec: Recording, force_offset: float = 0.0, rate_hz: float | None = None) -> Recording:
    """The recording as another rig would give it: an untared force offset (in its own units)
    and/or another sampling rate (polyphase EMG, force interpolated in time)."""
    out = replace(rec, force=rec.force + force_offset) if force_offset else rec
    if rate_hz is None or rate_hz == rec.fs:
        return out
    from fractions import Fraction

    from scipy.signal import resample_poly

    ratio = Fraction(rate_hz / rec.fs).limit_denominator(1000)
    emg = resample_poly(out.emg.astype(np.float64), ratio.numerator, ratio.denominator, axis=0)
    fs = rec.fs * ratio.numerator / ratio.denominator
    force = np.interp(np.arange(len(emg)) / fs, np.arange(len(out.force)) / rec.fs, out.force)
    return replace(out, emg=emg, fs=fs, force=force)


def evaluate_force(folder: str | Path, with_tcn: bool = True, tcn_epochs: int | None = None,
                   protocol: str = "within", force_offset: float = 0.0,
                   resample_hz: float | None = None) -> tuple[dict, dict]:  # fmt: skip
    from tqdm import tqdm

    if resample_hz is not None and resample_hz <= 0:
        raise UserError(f"--resample-hz must be a positive rate, got {resample_hz}")
    recs = [load_recording(p) for p in list_recordings(folder)]
    recs = [perturbed(r, force_offset, resample_hz) for r in recs if r.force is not None]
    if not recs:
        raise UserError(f"{folder}: no recordings with a `force` array")
    names = [*FORCE_MODELS, *(("tcn",) if with_tcn else ())]
    models: dict[str, dict] = {}
    per_recording: dict[str, dict[str, float]] = defaultdict(dict)
    switched_on: list[str] = []
    sample: dict = {}
    for name in tqdm(names, desc=f"force models ({protocol})", unit="model", leave=False):
        r2s, prmses = [], []
        for rec, p, y, compensated in force_folds(recs, name, protocol, tcn_epochs=tcn_epochs):
            if compensated:
                switched_on.append(rec.name)
            r2s.append(r2_score(y, p))
            prmses.append(prmse(y, p))
            per_recording[rec.name][name] = r2s[-1]
            if rec is recs[0]:
                sample[name] = p
                sample["measured"], sample["fs"], sample["name"] = y, rec.fs, rec.name
        models[name] = summarise(r2s, prmses)
    best = max(models, key=lambda m: models[m]["r2_mean"])
    return {
        "data": str(folder),
        "protocol": protocol,
        "force_offset": force_offset,
        "resampled_hz": resample_hz,
        "protocol_note": PROTOCOL_NOTES[protocol],
        "recordings": len(recs),
        "models": models,
        "best": best,
        "compensation_vs_log": compensation_vs_log(per_recording) | {"switched_on": sorted(switched_on)},
        "per_recording_r2": dict(per_recording),
    }, sample


PROTOCOL_NOTES = {
    "within": "per recording: fit on the first 60 %, r² / %RMSE on the last 40 %, the recording's units",
    "logo": "leave one group out: fit on the other groups; force normalised per recording (rest 0, peak 1); "
    "inputs scaled from the first 60 % of each recording's EMG; scored on its last 40 %",
}


def compensation_vs_log(per_recording: dict[str, dict[str, float]], tol: float = 0.005) -> dict:
    """On how many recordings the steady-state compensation raises / lowers r² over the plain log."""
    d = {
        n: m["log_compensated"] - m["log"]
        for n, m in per_recording.items()
        if "log" in m and "log_compensated" in m
    }
    return {
        "improves": sorted(n for n, v in d.items() if v > tol),
        "hurts": sorted(n for n, v in d.items() if v < -tol),
        "same": sorted(n for n, v in d.items() if abs(v) <= tol),
        "delta_r2_mean": float(np.mean(list(d.values()))) if d else float("nan"),
        "tolerance": tol,
    }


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


GESTURE_FEATURES = (*GESTURE_FEATURE_SETS, "td")


def gesture_windows(rec: Recording, window_s: float, hop_s: float, features: str = DEFAULT_GESTURE_FEATURES,
                    fast: bool = False) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Feature rows every hop (after the first full window) and their sample indices: the
    decoder's sets (features.gesture_vector: log-MAV, log-MAV + log-WL), over the model's window
    or the fast one (onset.py), or Hudgins' full time-domain set (log MAV, log WL, ZC, SSC)."""
    emg = rec.emg.astype(np.float64)
    start = round(window_s * rec.fs)
    idx = np.arange(start, len(emg), max(1, round(hop_s * rec.fs)))
    if features == "td":
        return hudgins_td(emg, rec.fs, FAST_FRACTION * window_s if fast else window_s)[idx], idx
    if features not in GESTURE_FEATURE_SETS:
        raise UserError(f"unknown gesture features {features!r}: choose one of {', '.join(GESTURE_FEATURES)}")
    window = FAST_FRACTION * window_s if fast else window_s
    feats = features_of(emg, rec.fs, mav_s=window, with_wl=features == "mav_wl")
    return gesture_rows(feats, features)[idx], idx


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
    unsplit: list[Recording] = []
    for r in labelled:
        split = "train" if "_train_" in r.name else "test" if "_test_" in r.name else None
        if split is not None:
            groups[r.group or "all"][split].append(r)
        elif train_fraction is not None and "rep" in r.extra:
            by_rep[(r.group or "all", r.label)].append(r)
        else:
            unsplit.append(r)
    if unsplit:
        with_rep = sum("rep" in r.extra for r in unsplit)
        if train_fraction is None and with_rep == len(unsplit):
            raise UserError(
                f"{len(unsplit)} trial(s) carry `rep` but no _train_/_test_ in their names: give --train-fraction F "
                "(0.5: the first half of each group and label's repetitions train)"
            )
        raise UserError(
            f"{len(unsplit) - with_rep} trial(s) (e.g. {next(r.name for r in unsplit if 'rep' not in r.extra)}) have "
            "neither _train_/_test_ in the file name nor a `rep` entry: rename them or store `rep`"
            if with_rep < len(unsplit)
            else f"{len(unsplit)} trial(s) have no _train_/_test_ in their names: give --train-fraction F"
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
                     hidden_per_class: int = HIDDEN_PER_CLASS, vote: int = 5, stable: int = 5, seed: int = 0,
                     train_fraction: float | None = None, features: str = DEFAULT_GESTURE_FEATURES,
                     adaptive_window: bool = True, augmentation: Augmentation = DEFAULT_AUGMENTATION,
                     classes: list[str] | None = None, decision_hop_s: float | None = None,
                     vote_changing: int | None = None) -> dict:  # fmt: skip
    """As the decoder decides: each row reads the window, or the fast one while the pattern changes
    (onset.py: the change threshold from the training trials only). The training rows get the
    decoder's gain / shift copies (augment.py; log feature sets only: Hudgins' ZC and SSC are
    counts). `classes`: only the trials of these labels (the live decoder's four, say).
    `decision_hop_s`: the test trials' decision spacing (default `hop_s`; the live decoder decides
    every 5 ms sEMG block, which the vote's lag is counted in), training rows stay every `hop_s`."""
    decide_hop_s = hop_s if decision_hop_s is None else decision_hop_s
    recs = [load_recording(p) for p in list_recordings(folder)]
    if classes is not None:
        missing = sorted(set(classes) - {r.label for r in recs})
        if missing:
            raise UserError(f"{folder}: no trials labelled {', '.join(missing)} (--classes)")
        recs = [r for r in recs if r.label in classes]
    if features == "td":
        augmentation = NO_AUGMENTATION
    groups = gesture_splits(recs, train_fraction)
    adaptive = adaptive_window
    per_group = {}
    all_true, all_pred, delays = [], [], []
    switches, test_s = 0, 0.0  # each test trial holds one gesture: every output switch is a flicker
    for group, sets in sorted(groups.items()):
        X, F, y = [], [], []
        for r in sets["train"]:
            f, idx = gesture_windows(r, window_s, hop_s, features)
            X.append(f)
            F.append(gesture_windows(r, window_s, hop_s, features, fast=True)[0] if adaptive else f)
            y += [r.label] * len(f)
        n_channels = sets["train"][0].emg.shape[1]
        model = ExtremeLearningMachine(hidden_per_class, seed).fit(
            *augmented(np.concatenate(X), np.array(y), n_channels, augmentation)
        )
        change = fit_change_threshold(np.concatenate(X), np.concatenate(F), model.scale) if adaptive else None
        true, pred = [], []
        for r in sets["test"]:
            f, idx = gesture_windows(r, window_s, decide_hop_s, features)
            changing = np.zeros(len(f), bool)
            if adaptive:
                fast = gesture_windows(r, window_s, decide_hop_s, features, fast=True)[0]
                f, changing = choose_window(f, fast, model.scale, change)
            voter = MajorityVote(vote, vote_changing)
            decisions = [voter(p, c) for p, c in zip(model.predict(f), changing.tolist(), strict=True)]
            switches += sum(a != b for a, b in itertools.pairwise(decisions))
            test_s += len(r.emg) / r.fs
            true += [r.label] * len(decisions)
            pred += decisions
            delays.append(decision_delay_ms(decisions, r.label, idx, r.fs, stable))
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
        "features": features,
        "window_ms": window_s * 1e3,
        "fast_window_ms": FAST_FRACTION * window_s * 1e3 if adaptive else None,
        "hop_ms": hop_s * 1e3,
        "decision_hop_ms": decide_hop_s * 1e3,
        "hidden_per_class": hidden_per_class,
        "augmentation": augmentation.to_dict(),
        "vote": vote,
        "vote_changing": MajorityVote(vote, vote_changing).changing_n,
        "classes": classes,
        "balanced_accuracy": balanced_accuracy(all_true, all_pred, classes),
        "per_group": per_group,
        "confusion": confusion(all_true, all_pred, classes),
        "switches_per_s": switches / test_s if test_s else None,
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
    decisions: list[str], label: str, idx: np.ndarray, fs: float, stable: int
) -> float | None:
    for i in range(len(decisions) - stable + 1):
        if all(d == label for d in decisions[i : i + stable]):
            return float(idx[i] / fs * 1e3)  # from the trial start (the cue), window fill included
    return None
