"""Joint and grasp control at 1 kHz (pure, on MuJoCo's model and data; DESIGN §8).

Arm: τ = Kp(q* − q) + Kd(q̇* − q̇) + g(q) + f(q̇*), the gravity and Coriolis terms from MuJoCo's
bias forces, friction compensated with a smoothed sign of the commanded velocity, torques
clamped to the motor limits (and flagged). Targets arriving at 100 Hz are extrapolated by one
period at most, so the 1 kHz reference is smooth without adding delay.
Hand: a PD to the gesture's preset posture (power: four fingers; pinch: thumb + index; open),
plus the grasp force λ pressing each active fingertip towards the grasp centre through its
Jacobian: τᵢ = Jᵢᵀ λᵢ Lᵢ/‖Lᵢ‖ with Lᵢ from the fingertip to the centre.
"""

from __future__ import annotations

import numpy as np

from services.robot.model import (
    FINGER_TORQUE_NM,
    FINGERS,
    JOINT_RANGE_RAD,
    TORQUE_LIMIT_NM,
    VELOCITY_LIMIT_RAD_S,
)

KP = np.array([400, 400, 200, 200, 60, 60, 30.0])
KD = np.array([40, 40, 20, 20, 5, 5, 3.0])
FRICTION_NM = 0.3  # the model's joint frictionloss
POSTURES = {  # spread, proximal, medial, distal per finger (index, middle, ring, thumb)
    "open": np.array([0.0] * 12 + [0.0, -0.2, 0.0, 0.0]),  # thumb lifted clear of the object
    "rest": np.tile([0.0, 0.3, 0.3, 0.2], 4),
    "power": np.array([0.0, 1.3, 1.3, 1.0] * 3 + [0.0, 1.2, 1.0, 0.8]),
    "pinch": np.array([0.0, 0.9, 0.8, 0.6, 0.0, 1.6, 1.6, 1.4, 0.0, 1.6, 1.6, 1.4, 0.0, 0.9, 0.8, 0.6]),
}
ACTIVE = {"power": FINGERS, "pinch": ("index", "thumb"), "open": (), "rest": ()}
HAND_KP, HAND_KD = 0.6, 0.02
GRASP_KP = (
    HAND_KP  # a softer spring (0.05) tracked force better but let the cylinder slip under the live estimate
)


class Reference:
    """Latest two 100 Hz targets → a smooth 1 kHz reference (bounded extrapolation)."""

    def __init__(self, q0: np.ndarray, period_s: float = 0.01) -> None:
        self.period_s = period_s
        self.prev = self.last = q0.copy()
        self.t_last = 0.0

    def update(self, q: np.ndarray, t: float) -> None:
        self.prev, self.last, self.t_last = self.last, q.copy(), t

    def hold(self, q: np.ndarray, t: float) -> None:
        """Stale input: stay where the arm is, no velocity."""
        self.prev = self.last = q.copy()
        self.t_last = t

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        v = (self.last - self.prev) / self.period_s
        v = np.clip(v, -np.array(VELOCITY_LIMIT_RAD_S), VELOCITY_LIMIT_RAD_S)
        s = min(max(t - self.t_last, 0.0), self.period_s)
        lo, hi = np.array(JOINT_RANGE_RAD).T
        return np.clip(self.last + v * s, lo, hi), v


def arm_torque(q: np.ndarray, qd: np.ndarray, q_ref: np.ndarray, qd_ref: np.ndarray, bias: np.ndarray,
               damp_only: bool = False) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    if damp_only:
        tau = -KD * qd + bias
    else:
        tau = KP * (q_ref - q) + KD * (qd_ref - qd) + bias + FRICTION_NM * np.tanh(qd_ref / 0.05)
    lim = np.array(TORQUE_LIMIT_NM, dtype=float)
    clamped = np.abs(tau) > lim
    return np.clip(tau, -lim, lim), clamped


def hand_torque(q: np.ndarray, qd: np.ndarray, gesture: str, force_n: float, tip_jacobians: dict[str, np.ndarray],
                tip_pos: dict[str, np.ndarray], centre: np.ndarray, bias: np.ndarray) -> np.ndarray:  # fmt: skip
    """16 finger torques; `tip_jacobians[f]` is (3, 4): that tip's position Jacobian over its joints."""
    target = POSTURES.get(gesture, POSTURES["rest"])
    active = ACTIVE.get(gesture, ())
    # while a grasp force is commanded the active fingers are force-controlled: their posture
    # spring is softened so that it shapes the hand without adding its own squeeze
    kp = np.full(16, HAND_KP)
    if force_n > 0:
        for i, f in enumerate(FINGERS):
            if f in active:
                kp[4 * i + 1 : 4 * i + 4] = GRASP_KP
    tau = kp * (target - q) - HAND_KD * qd + bias
    if force_n > 0 and active:
        per_finger = force_n / len(active)
        for i, f in enumerate(FINGERS):
            if f in active:
                L = centre - tip_pos[f]
                n = np.linalg.norm(L)
                if n > 1e-6:
                    tau[4 * i : 4 * i + 4] += tip_jacobians[f].T @ (per_finger * L / n)
    return np.clip(tau, -FINGER_TORQUE_NM, FINGER_TORQUE_NM)
