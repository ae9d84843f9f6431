"""Versioned model files of the hand tracker, and the one loader that checks them.

gesture: JSON {"kind": "gesture", "version", "n_channels", "rate_hz", "window_s", "elm": {...},
"rest_threshold", "fast_window_s", "change_threshold", "features"} (fast window and threshold:
onset.py; a file without them decides on the one window, as before; "features": the feature set
of features.gesture_vector, "mav" where absent; "augmentation": augment.Augmentation's settings,
none where absent). force: JSON {"kind": "force", "version", "n_channels", "per_grasp": {grasp:
estimator params}} or a TCN `.npz` (see tcn.py). A missing, corrupt or mismatched file is a
clear error at start, naming the file and what to do.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from common.errors import UserError
from services.hand_tracker.augment import NO_AUGMENTATION, Augmentation
from services.hand_tracker.elm import ExtremeLearningMachine
from services.hand_tracker.features import GESTURE_FEATURE_SETS
from services.hand_tracker.force import CompensatedLog, ForceEstimator, Logarithmic, Polynomial, Ridge

MODEL_VERSION = 1


class ModelError(UserError):
    pass


def _read_json(path: Path, kind: str) -> dict:
    if not path.exists():
        raise ModelError(f"{kind} model {path} does not exist: train one with `myolink train {kind}`")
    try:
        d = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ModelError(
            f"{kind} model {path} is corrupt ({e}): retrain with `myolink train {kind}`"
        ) from None
    if not isinstance(d, dict) or d.get("kind") != kind:
        raise ModelError(f"{path} is not a {kind} model: retrain with `myolink train {kind}`")
    if d.get("version") != MODEL_VERSION:
        raise ModelError(
            f"{path} has model version {d.get('version')}, this myolink reads {MODEL_VERSION}: retrain"
        )
    return d


def _construct(path: Path, kind: str, build):
    """Build a model from its parsed file; a missing or mistyped field is a clear error."""
    try:
        return build()
    except (KeyError, TypeError, ValueError) as e:
        raise ModelError(
            f"{kind} model {path} is incomplete ({e!r}): retrain with `myolink train {kind}`"
        ) from None


def check_channels(path: Path, kind: str, trained: int, stream: int | None) -> None:
    if stream is not None and trained != stream:
        raise ModelError(
            f"{kind} model {path} was trained for {trained} channels, the stream has {stream}: "
            f"retrain with `myolink train {kind}`"
        )


class GestureModel:
    def __init__(self, elm: ExtremeLearningMachine, n_channels: int, rate_hz: float, window_s: float,
                 rest_threshold: float, fast_window_s: float | None = None,
                 change_threshold: float = math.inf, features: str = "mav",
                 augmentation: Augmentation = NO_AUGMENTATION) -> None:  # fmt: skip
        if features not in GESTURE_FEATURE_SETS:
            raise ValueError(f"unknown gesture feature set {features!r}")
        self.elm, self.n_channels, self.rate_hz = elm, n_channels, rate_hz
        self.features = features
        self.augmentation = augmentation  # how the training rows were augmented (a record only)
        self.window_s, self.rest_threshold = window_s, rest_threshold
        # the shorter window read while the pattern changes, and the distance that says so (onset.py)
        self.fast_window_s, self.change_threshold = fast_window_s, change_threshold

    def save(self, path: str | Path) -> Path:
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps({
            "kind": "gesture", "version": MODEL_VERSION, "n_channels": self.n_channels, "rate_hz": self.rate_hz,
            "window_s": self.window_s, "rest_threshold": self.rest_threshold, "elm": self.elm.to_dict(),
            "fast_window_s": self.fast_window_s,
            "change_threshold": None if math.isinf(self.change_threshold) else self.change_threshold,
            "features": self.features, "augmentation": self.augmentation.to_dict(),
        }))  # fmt: skip
        return p

    @classmethod
    def load(cls, path: str | Path, n_channels: int | None = None) -> GestureModel:
        p = Path(path)
        d = _read_json(p, "gesture")
        change = d.get("change_threshold")
        m = _construct(p, "gesture", lambda: cls(ExtremeLearningMachine.from_dict(d["elm"]), int(d["n_channels"]),
                       float(d["rate_hz"]), float(d["window_s"]), float(d["rest_threshold"]),
                       d.get("fast_window_s"), math.inf if change is None else float(change),
                       str(d.get("features", "mav")), Augmentation.from_dict(d.get("augmentation"))))  # fmt: skip
        check_channels(p, "gesture", m.n_channels, n_channels)
        return m


ESTIMATORS = {"linear": Polynomial, "quadratic": Polynomial, "log": Logarithmic, "log_compensated": CompensatedLog,
              "ridge_mav": Ridge}  # fmt: skip


def estimator_to_dict(est: ForceEstimator) -> dict:
    d = {"name": est.name}
    if isinstance(est, Polynomial):
        d |= {"degree": est.degree, "coef": list(est.coef)}
    elif isinstance(est, CompensatedLog):
        d |= {"window": est.window, "zcr_eps": est.zcr_eps, "dead_zone": est.dead_zone, "f_min": est.f_min,
              "f_max": est.f_max, "a": est.base.a, "c": est.base.c, "x_floor": est.base.x_floor,
              "f_rest": est.f_rest, "release_drop": est.release_drop, "compensate": est.compensate}  # fmt: skip
    elif isinstance(est, Logarithmic):
        d |= {"a": est.a, "c": est.c, "x_floor": est.x_floor}
    elif isinstance(est, Ridge):
        d |= {"alpha": est.alpha, "mean": est.mean.tolist(), "scale": est.scale.tolist(), "w": est.w.tolist()}
    return d


def estimator_from_dict(d: dict) -> ForceEstimator:
    name = d["name"]
    if name in ("linear", "quadratic"):
        return Polynomial(int(d["degree"]), list(d["coef"]))
    if name == "log":
        return Logarithmic(d["a"], d["c"], d["x_floor"])
    if name == "log_compensated":
        # files written before f_rest / release_drop: rest at 0, no release gate (their behaviour then)
        return CompensatedLog(int(d["window"]), d["zcr_eps"], d["dead_zone"], d["f_min"], d["f_max"],
                              Logarithmic(d["a"], d["c"], d["x_floor"]), d.get("f_rest", 0.0),
                              d.get("release_drop", math.inf), d.get("compensate", True))  # fmt: skip
    if name == "ridge_mav":
        r = Ridge(d["alpha"])
        r.mean, r.scale, r.w = np.array(d["mean"]), np.array(d["scale"]), np.array(d["w"])
        return r
    raise ModelError(f"unknown force estimator {name!r} in model file")


class ForceModel:
    """Per-grasp estimators (power, pinch), all of one kind."""

    def __init__(self, per_grasp: dict[str, ForceEstimator], n_channels: int, rate_hz: float) -> None:
        self.per_grasp, self.n_channels, self.rate_hz = per_grasp, n_channels, rate_hz

    @property
    def kind(self) -> str:
        return next(iter(self.per_grasp.values())).name

    def save(self, path: str | Path) -> Path:
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps({
            "kind": "force", "version": MODEL_VERSION, "n_channels": self.n_channels, "rate_hz": self.rate_hz,
            "per_grasp": {g: estimator_to_dict(e) for g, e in self.per_grasp.items()},
        }))  # fmt: skip
        return p

    @classmethod
    def load(cls, path: str | Path, n_channels: int | None = None, rate_hz: float = 1000.0) -> ForceModel:
        p = Path(path)
        if p.suffix == ".npz":  # the TCN (`myolink train force --model tcn`)
            from services.hand_tracker.tcn import TcnForce, load_tcn

            if not p.exists():
                raise ModelError(
                    f"force model {p} does not exist: train one with `myolink train force --model tcn`"
                )
            try:
                weights, channels = load_tcn(p)
            except (OSError, ValueError, KeyError) as e:
                raise ModelError(
                    f"force model {p} is corrupt ({e}): retrain with `myolink train force`"
                ) from None
            check_channels(p, "force", channels, n_channels)
            grasps = {g: TcnForce(weights, rate_hz, limit) for g, limit in (("power", 35.0), ("pinch", 15.0))}
            return cls(grasps, channels, rate_hz)
        d = _read_json(p, "force")
        m = _construct(p, "force", lambda: cls({g: estimator_from_dict(e) for g, e in d["per_grasp"].items()},
                       int(d["n_channels"]), float(d["rate_hz"])))  # fmt: skip
        check_channels(p, "force", m.n_channels, n_channels)
        return m
