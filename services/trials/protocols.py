"""The online tests' trials and their metrics (pure: a test feeds them times and joint angles).

- **Fitts' law** (Scheme & Englehart 2013, on a myoelectric cursor): ID = log2(D/W + 1) bits for
  a target W wide whose centre is D from the previous one; movement time MT = the last entry into
  the target before the dwell completes, from the cue; throughput = mean of ID/MT over the
  completed trials (bits/s); also completion rate, overshoots (exits from the target before the
  selection) and path efficiency (straight distance / path travelled).
- **TAC** (Simon et al. 2011): the same per-joint tolerance and dwell over several joints.
- **Motion Test** (Kuiken et al. 2009): selection time = the first correct decision after the
  cue, completion time = the `correct_needed`-th; completion rate within the timeout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from common.arm_model import JOINT_LIMITS_RAD, N_JOINTS
from services.trials.config import TrialsConfig


@dataclass
class TrialSpec:
    index: int
    joint_rad: list[float]  # full posture; joints with tolerance 0 are not part of the target
    tolerance_rad: list[float]
    dwell_s: float
    timeout_s: float
    gesture: str = "rest"
    force_n: float = 0.0
    label: str = ""
    distance_rad: float = 0.0  # Fitts: nominal D from the previous target's centre
    width_rad: float = 0.0  # Fitts: W (= 2 × tolerance)

    @property
    def id_bits(self) -> float:
        return math.log2(self.distance_rad / self.width_rad + 1) if self.width_rad > 0 else 0.0


def fitts_trials(cfg: TrialsConfig, n: int, rng: np.random.Generator) -> list[TrialSpec]:
    """Reciprocal targets about home: each (D, W) pair in a shuffled order, direction alternating."""
    f = cfg.fitts
    pairs = [(d, w) for d in f.distances_deg for w in f.widths_deg]
    home = np.asarray(cfg.home_posture_rad, dtype=float)
    lo, hi = JOINT_LIMITS_RAD[f.joint]
    out, prev, sign = [], float(home[f.joint]), 1.0
    block = pairs
    for i in range(n):
        if i % len(pairs) == 0:  # every (D, W) once per block, in a new order
            block = [pairs[k] for k in rng.permutation(len(pairs))]
        d_deg, w_deg = block[i % len(pairs)]
        centre = float(np.clip(home[f.joint] + sign * math.radians(d_deg) / 2, lo, hi))
        q = home.copy()
        q[f.joint] = centre
        tol = np.zeros(N_JOINTS)
        tol[f.joint] = math.radians(w_deg) / 2
        dist = abs(centre - prev)
        spec = TrialSpec(i, q.tolist(), tol.tolist(), f.dwell_s, f.timeout_s, distance_rad=dist,
                         width_rad=math.radians(w_deg))  # fmt: skip
        spec.label = f"D={math.degrees(dist):.0f}° W={w_deg:g}° ID={spec.id_bits:.2f} bits"
        out.append(spec)
        prev, sign = centre, -sign
    return out


def tac_trials(cfg: TrialsConfig, n: int, rng: np.random.Generator) -> list[TrialSpec]:
    """Targets `distance_deg` off home on every TAC joint, each sign drawn at random, each target
    another than the one before (else a trial is done before it starts)."""
    t = cfg.tac
    home = np.asarray(cfg.home_posture_rad, dtype=float)
    out: list[TrialSpec] = []
    signs = np.zeros(len(t.joints))
    for i in range(n):
        previous = signs
        while np.array_equal(signs, previous):  # never the target it is already at
            signs = rng.choice([-1.0, 1.0], size=len(t.joints))
        q, tol = home.copy(), np.zeros(N_JOINTS)
        for j, sign in zip(t.joints, signs, strict=True):
            lo, hi = JOINT_LIMITS_RAD[j]
            q[j] = float(np.clip(home[j] + sign * math.radians(t.distance_deg), lo, hi))
            tol[j] = math.radians(t.tolerance_deg)
        label = " ".join(f"q{j}={math.degrees(q[j]):.0f}°" for j in t.joints)
        out.append(TrialSpec(i, q.tolist(), tol.tolist(), t.dwell_s, t.timeout_s, label=label))
    return out


def motion_trials(cfg: TrialsConfig, n: int, rng: np.random.Generator) -> list[TrialSpec]:
    """Each gesture once per round, in a shuffled order."""
    m = cfg.motion
    out: list[TrialSpec] = []
    while len(out) < n:
        for g in rng.permutation(m.gestures):
            if len(out) < n:
                force = m.force_n if g in ("power", "pinch") else 0.0
                out.append(
                    TrialSpec(len(out), [], [], 0.0, m.timeout_s, gesture=str(g), force_n=force, label=str(g))
                )
    return out


def bbt_trials(cfg: TrialsConfig, n: int, rng: np.random.Generator) -> list[TrialSpec]:
    """One trial: the test's cue, shown for its whole duration (the operator carries while it
    shows; the count is the blocks', services/trials/bbt.py)."""
    home = list(cfg.home_posture_rad)
    return [TrialSpec(0, home, [0.0] * N_JOINTS, 0.0, cfg.bbt.duration_s, gesture="open",
                      label=f"box and blocks: carry blocks over the partition for {cfg.bbt.duration_s:g} s")]  # fmt: skip


TRIALS = {"fitts": fitts_trials, "tac": tac_trials, "motion": motion_trials, "bbt": bbt_trials}


@dataclass
class PostureTrial:
    """Scores one Fitts or TAC trial from the cursor's samples (times in s from the cue)."""

    spec: TrialSpec
    mask: np.ndarray = field(init=False)
    target: np.ndarray = field(init=False)
    tol: np.ndarray = field(init=False)
    start_q: np.ndarray | None = None
    prev_q: np.ndarray | None = None
    path_rad: float = 0.0
    inside_since: float | None = None
    entered: int = 0
    exits: int = 0
    done_s: float | None = None  # when the dwell completed
    entry_s: float | None = None  # the last entry before that
    path_at_entry: float = 0.0
    q_at_entry: np.ndarray | None = None
    start_inside: bool | None = None

    def __post_init__(self) -> None:
        self.tol = np.asarray(self.spec.tolerance_rad, dtype=float)
        self.mask = self.tol > 0
        self.target = np.asarray(self.spec.joint_rad, dtype=float)

    def feed(self, t_s: float, q: np.ndarray) -> bool:
        """One cursor sample; True once the dwell is complete."""
        if self.done_s is not None:
            return True
        qm = q[self.mask]
        if self.start_q is None:
            self.start_q = qm.copy()
        first = self.prev_q is None
        if not first:
            self.path_rad += float(np.linalg.norm(qm - self.prev_q))
        self.prev_q = qm.copy()
        inside = bool(np.all(np.abs(qm - self.target[self.mask]) <= self.tol[self.mask]))
        if first:  # after a timed-out trial the cursor may already be on the next target
            self.start_inside = inside
        if inside and self.inside_since is None:
            self.inside_since = t_s
            self.entered += 1
            self.path_at_entry, self.q_at_entry = self.path_rad, qm.copy()
        elif not inside and self.inside_since is not None:
            self.inside_since = None
            self.exits += 1
        if self.inside_since is not None and t_s - self.inside_since >= self.spec.dwell_s:
            self.done_s, self.entry_s = t_s, self.inside_since
            return True
        return False

    def row(self) -> dict[str, Any]:
        s = self.spec
        ok = self.done_s is not None
        straight = (float(np.linalg.norm(self.q_at_entry - self.start_q))
                    if ok and self.start_q is not None and self.q_at_entry is not None else None)  # fmt: skip
        eff = straight / self.path_at_entry if straight is not None and self.path_at_entry > 1e-9 else None
        mt = self.entry_s if ok else None
        row: dict[str, Any] = {"trial": s.index, "label": s.label, "completed": ok,
                               "movement_time_s": mt, "completion_time_s": self.done_s,
                               "overshoots": self.exits, "path_efficiency": eff,
                               "started_inside": bool(self.start_inside)}  # fmt: skip
        if s.width_rad > 0:
            row |= {"distance_deg": math.degrees(s.distance_rad), "width_deg": math.degrees(s.width_rad),
                    "id_bits": s.id_bits, "throughput_bps": s.id_bits / mt if mt and mt > 0 else None}  # fmt: skip
        return row


@dataclass
class MotionTrial:
    """Scores one Motion Test trial from the decoder's decisions (times in s from the cue)."""

    spec: TrialSpec
    correct_needed: int
    correct: int = 0
    decisions: int = 0
    selection_s: float | None = None
    done_s: float | None = None

    def feed(self, t_s: float, gesture: str) -> bool:
        if self.done_s is not None:
            return True
        if t_s < 0:
            return False
        self.decisions += 1
        if gesture == self.spec.gesture:
            self.correct += 1
            if self.selection_s is None:
                self.selection_s = t_s
            if self.correct >= self.correct_needed:
                self.done_s = t_s
                return True
        return False

    def row(self) -> dict[str, Any]:
        return {"trial": self.spec.index, "label": self.spec.label, "completed": self.done_s is not None,
                "selection_time_s": self.selection_s, "completion_time_s": self.done_s,
                "correct": self.correct, "decisions": self.decisions}  # fmt: skip


def _mean(values: list) -> float | None:
    xs = [v for v in values if v is not None]
    return round(float(np.mean(xs)), 4) if xs else None


def summarise(task: str, rows: list[dict]) -> dict[str, Any]:
    """The task's metrics over its trials. Not counted: a trial cut off by the end of the run, and
    one whose cursor was on the target at the cue (after a timeout: no movement to time)."""
    rows = [r for r in rows if not r.get("unfinished") and not r.get("started_inside")]
    done = [r for r in rows if r["completed"]]
    out: dict[str, Any] = {"trials": len(rows), "completed": len(done),
                           "completion_rate": round(len(done) / len(rows), 4) if rows else None,
                           "completion_time_s": _mean([r["completion_time_s"] for r in done])}  # fmt: skip
    if task in ("fitts", "tac"):
        out |= {"movement_time_s": _mean([r["movement_time_s"] for r in done]),
                "path_efficiency": _mean([r["path_efficiency"] for r in done]),
                "overshoots_per_trial": _mean([r["overshoots"] for r in rows])}  # fmt: skip
    if task == "fitts":
        out["throughput_bps"] = _mean([r["throughput_bps"] for r in done])
        ids = np.array([r["id_bits"] for r in done])
        mts = np.array([r["movement_time_s"] for r in done])
        if len(done) >= 3 and np.ptp(ids) > 0:  # MT = a + b·ID, the Fitts regression
            b, a = np.polyfit(ids, mts, 1)
            r = float(np.corrcoef(ids, mts)[0, 1])
            out["regression"] = {
                "a_s": round(float(a), 4),
                "b_s_per_bit": round(float(b), 4),
                "r": round(r, 3),
            }
    if task == "motion":
        out["selection_time_s"] = _mean([r["selection_time_s"] for r in rows])
    return out
