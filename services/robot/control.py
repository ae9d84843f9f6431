"""Joint and grasp control at 1 kHz (pure, on MuJoCo's model and data; docs/algorithms.md).

Arm: τ = Kp(q* − q) + Kd(q̇* − q̇) + g(q) + f(q̇*) + τ_payload, friction compensated with a
smoothed sign of the commanded velocity, the sum clamped to the motor limits (and flagged).
The PD runs in MuJoCo's C core as joint servos, every 1 ms physics step, and gravity as
MuJoCo's gravity compensation; Python sets each servo's setpoint, which also carries the
velocity and feed-forward terms (`servo_setpoint`), once per wake-up of the robot's loop.
Targets arriving at 100 Hz are extrapolated by one period at most, so the reference is smooth
without adding delay.
Hand: a PD to the gesture's preset posture (power: four fingers; pinch: thumb + index; open),
plus the grasp force λ pressing each active fingertip towards the grasp centre through its
Jacobian: τᵢ = Jᵢᵀ λᵢ Lᵢ/‖Lᵢ‖ with Lᵢ from the fingertip to the centre (`hand_servo`).
"""

from __future__ import annotations

import numpy as np

from common.arm_model import VELOCITY_LIMIT_RAD_S
from services.robot.mjcf import (
    ARM_KD,
    ARM_KP,
    FINGERS,
    HAND_KP,
    JOINT_RANGE_RAD,
    TORQUE_LIMIT_NM,
)

KP = np.array(ARM_KP)
KD = np.array(ARM_KD)
FRICTION_NM = 0.3  # the model's joint frictionloss
POSTURES = {  # spread, proximal, medial, distal per finger (index, middle, ring, thumb)
    "open": np.array([0.0] * 12 + [0.0, -0.2, 0.0, 0.0]),  # thumb lifted clear of the object
    "rest": np.tile([0.0, 0.3, 0.3, 0.2], 4),
    "power": np.array([0.0, 1.3, 1.3, 1.0] * 3 + [0.0, 1.2, 1.0, 0.8]),
    # pinch: on the straight joint path from "open", the index and thumb tips meet the cube's faces
    # on its middle and square to them (3 mm, 5° off at first contact), and press 1 mm into each
    # at the preset. The preset before (-0.092, 0.293, 0.691, 0.848 / -0.174, -0.2, 0.112, 0.401)
    # met them 7-8 mm off and 15° tilted: the cube slid and was squeezed out in one cycle of nine
    # (docs/results.md, 2026-12-22, "the cube in cycle 4").
    "pinch": np.array([-0.096, 0.244, 0.728, 0.902] + [0.0] * 8 + [-0.174, -0.2, 0.067, 0.43]),
}
ACTIVE = {"power": FINGERS, "pinch": ("index", "thumb"), "open": (), "rest": ()}
GRASP_KP = (
    HAND_KP  # a softer spring (0.05) tracked force better but let the cylinder slip under the live estimate
)

# Constants as arrays once: at 1 kHz, converting a list or calling np.clip's Python wrapper each
# tick cost more than MuJoCo's own step (measured with `myolink bench robot`).
TORQUE_LIM = np.array(TORQUE_LIMIT_NM, dtype=float)
VELOCITY_LIM = np.array(VELOCITY_LIMIT_RAD_S, dtype=float)
JOINT_LO, JOINT_HI = np.array(JOINT_RANGE_RAD, dtype=float).T.copy()
ACTIVE_MASK = {g: np.array([f in active for f in FINGERS], float) for g, active in ACTIVE.items()}
NO_FINGER = np.zeros(len(FINGERS))
ONE_PER_FINGER = np.ones(len(FINGERS))


def _posture_kp(gesture: str) -> np.ndarray:
    """While a grasp force is commanded the active fingers are force-controlled: their posture
    spring is softened so that it shapes the hand without adding its own squeeze."""
    kp = np.full(4 * len(FINGERS), HAND_KP)
    for i, f in enumerate(FINGERS):
        if f in ACTIVE.get(gesture, ()):
            kp[4 * i + 1 : 4 * i + 4] = GRASP_KP
    return kp


GRASP_POSTURE_KP = {g: _posture_kp(g) for g in ACTIVE}
POSTURE_KP = np.full(4 * len(FINGERS), HAND_KP)
# the curl joints of the force-controlled fingers: where their posture spring squeezes the object
SQUEEZE_JOINTS = {g: np.array([f in ACTIVE[g] and k > 0 for f in FINGERS for k in range(4)]) for g in ACTIVE}


def clip(x: np.ndarray, lo: np.ndarray | float, hi: np.ndarray | float) -> np.ndarray:
    """np.clip without its Python wrapper (a few µs a call, many calls a tick)."""
    return np.minimum(np.maximum(x, lo), hi)


GRASP_LIMIT_N = {"power": 35.0, "pinch": 15.0}  # commanded grasp force, clamped and flagged above
# A finger whose measured contact force passes this share of the grasp limit backs off: a hand
# that is knocked or slips can wedge a finger against the object, where the contact force no
# longer follows the commanded one (seen at ~100 N under a 14 N command).
CRUSH_SHARE = 0.5
FINGER_RATE_RAD_S = 1.5  # the finger posture reference's speed at a gesture change
FORCE_KI = 20.0  # 1/s: the grasp force loop's integral gain (time constant ~80 ms with the hand)
FORCE_GAIN_MAX = 0.9  # the loop may change the push by at most ±90 %
ENGAGE_S = 0.1  # the push ramps in over this once the hand has closed
TOUCH_N = 0.2  # a finger touches the object above this much measured force
VELOCITY_SMOOTHING = 0.3  # of each new target's finite-difference velocity (noise → PD jitter)


class CrushGuard:
    """Per finger: halve its torques every update while its contact force is past the crush
    level, recover by 0.1 an update once it is back under 80 % of it."""

    def __init__(self, n_fingers: int) -> None:
        self.scale = np.ones(n_fingers)
        self.trips = 0

    def update(self, gesture: str, tip_force_n: np.ndarray) -> bool:
        """True when some finger is over its crush level now (the caller flags it)."""
        level = CRUSH_SHARE * GRASP_LIMIT_N.get(gesture, GRASP_LIMIT_N["power"])
        over = tip_force_n > level
        self.trips += int(over.any() and (self.scale == 1.0).all())
        self.scale = np.where(over, self.scale * 0.5, np.where(tip_force_n < 0.8 * level,
                              np.minimum(self.scale + 0.1, 1.0), self.scale))  # fmt: skip
        return bool(over.any())


def step_posture(ref: np.ndarray, target: np.ndarray, max_step_rad: float,
                 held: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """The finger posture reference one step on towards the gesture's preset, on a straight line
    in joint space, its farthest joint moving `max_step_rad`: every finger arrives together (a
    thumb that arrived first pushed the cube off before the index met it). A gesture change used
    to jump the target (open → power: 1.3 rad); the posture spring then drove each finger at its
    torque limit into the object at ~3 rad/s (docs/services.md, "Robot"). `held` (per joint):
    joints that stay where their reference is (a finger that touches before the others)."""
    delta = target - ref
    if held is not None:
        delta = np.where(held, 0.0, delta)
        target = ref + delta
    far = float(np.abs(delta).max())
    return target.copy() if far <= max_step_rad else ref + delta * (max_step_rad / far)


class GraspForceLoop:
    """The grasp force, closed. Every active finger pushes with its even share of the commanded
    force times (1 + g), g the integral of the relative error (commanded − measured) / commanded,
    the measured force being the hand's touch sensors summed (every link of every finger). The
    posture spring, friction and where each link touches make the open-loop push land 20–30 %
    short (measured in the hold). One gain for the hand, not one per finger: the thumb opposes
    the fingers, so its force is their reaction and cannot be set apart from theirs.

    The posture spring squeezes too: a finger the object stops short of its preset presses with
    the spring's pull towards it (0.6 N·m/rad × up to 0.5 rad on the index's proximal joint, ~10 N
    on its proximal link, and more while the reference still closes). With the push alone in its
    hands, the loop's gain sat at its floor while that squeeze ran to 2× the command (replayed,
    docs/results.md: a hand arriving 5 mm nearer the cylinder). So a negative g also scales the
    force-controlled joints' posture spring (`spring_share`, 1 + g): the loop acts on the whole
    squeeze. A positive g leaves the spring as it is (a softer spring let the cylinder slip).

    The push engages (ramping in over ENGAGE_S) once every active finger touches, or once the
    posture reference has arrived: until then the fingers close on the posture spring alone, and
    g does not integrate. A push in free air sped the fingers into the object, and a thumb that
    touched first pushed the cube off before the index met it."""

    def __init__(self) -> None:
        self.gain = 0.0
        self.engaged = 0.0
        self.closed = False  # every active finger touches (the object is held, as far as the hand knows)

    @property
    def spring_share(self) -> float:
        """The share of the force-controlled joints' posture spring the loop leaves in (≤ 1)."""
        return min(1.0 + self.gain, 1.0)

    def update(self, gesture: str, force_n: float, measured_n: np.ndarray, dt: float,
               arrived: bool = True) -> np.ndarray:  # fmt: skip
        active = ACTIVE_MASK.get(gesture, NO_FINGER)
        if force_n <= 0 or not active.any():
            self.gain = self.engaged = 0.0
            self.closed = False
            return NO_FINGER
        self.closed = closed = bool((measured_n * active > TOUCH_N).sum() == active.sum())
        if closed or arrived:
            self.engaged = min(self.engaged + dt / ENGAGE_S, 1.0)
        if closed:
            error = (force_n - float(measured_n.sum())) / force_n
            self.gain = min(max(self.gain + FORCE_KI * dt * error, -FORCE_GAIN_MAX), FORCE_GAIN_MAX)
        return force_n * (1.0 + self.gain) * self.engaged / active.sum() * active


class Reference:
    """Latest two 100 Hz targets → a smooth 1 kHz reference (bounded extrapolation)."""

    def __init__(self, q0: np.ndarray, period_s: float = 0.01) -> None:
        self.period_s = period_s
        self.hold(q0, 0.0)

    def update(self, q: np.ndarray, t: float) -> None:
        self.prev, self.last, self.t_last = self.last, q.copy(), t
        v = clip((self.last - self.prev) / self.period_s, -VELOCITY_LIM, VELOCITY_LIM)
        self.v = self.v + VELOCITY_SMOOTHING * (v - self.v)

    def hold(self, q: np.ndarray, t: float) -> None:
        """Stale input: stay where the arm is, no velocity."""
        self.prev = self.last = q.copy()
        self.t_last = t
        self.v = np.zeros_like(self.last)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        s = min(max(t - self.t_last, 0.0), self.period_s)
        return clip(self.last + self.v * s, JOINT_LO, JOINT_HI), self.v


def servo_setpoint(q_ref: np.ndarray, qd_ref: np.ndarray, kp: np.ndarray, kd: np.ndarray | float,
                   feedforward_nm: np.ndarray | float = 0.0) -> np.ndarray:  # fmt: skip
    """The setpoint of a MuJoCo servo (force = kp·ctrl − kp·q − kd·q̇) that applies
    kp(q* − q) + kd(q̇* − q̇) + τ_ff: ctrl = q* + (kd·q̇* + τ_ff) / kp."""
    return q_ref + (kd * qd_ref + feedforward_nm) / kp


def arm_setpoint(q_ref: np.ndarray, qd_ref: np.ndarray, payload_nm: np.ndarray) -> np.ndarray:
    """The arm servos' setpoints: PD to the reference, friction and the payload fed forward."""
    return servo_setpoint(q_ref, qd_ref, KP, KD, FRICTION_NM * np.tanh(qd_ref / 0.05) + payload_nm)


def hand_servo(gesture: str, force_n: float, tip_jac: np.ndarray, tip_pos: np.ndarray, centre: np.ndarray,
               finger_scale: np.ndarray = ONE_PER_FINGER, posture: np.ndarray | None = None,
               push_n: np.ndarray | None = None, spring_share: float = 1.0) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The 16 finger servos' (setpoint, gain): a posture spring towards `posture` (the gesture's
    preset by default), softened on force-controlled fingers, both scaled per finger by
    `finger_scale` (the crush guard), plus each active fingertip's push towards the grasp centre
    through its Jacobian. `tip_jac` is (4, 3, 4): each fingertip's position Jacobian over its own
    four joints, fingers in FINGERS order; `tip_pos` is (4, 3); `push_n` (4,) each finger's push
    from the force loop, an even share of `force_n` by default; `spring_share` scales the
    force-controlled fingers' curl springs while grasping (the force loop's, `spring_share`).
    Damping (HAND_KD) and gravity are the servos' own, in MuJoCo."""
    target = POSTURES.get(gesture, POSTURES["rest"]) if posture is None else posture
    active = ACTIVE_MASK.get(gesture, NO_FINGER)
    grasping = force_n > 0 and active.any()
    gain = (GRASP_POSTURE_KP[gesture] if grasping else POSTURE_KP) * np.repeat(finger_scale, 4)
    if not grasping:
        return target, gain
    if spring_share != 1.0:
        gain = np.where(SQUEEZE_JOINTS[gesture], gain * spring_share, gain)
    L = centre - tip_pos
    n = np.sqrt((L * L).sum(axis=1))
    per_finger = force_n / active.sum() * active if push_n is None else push_n * active
    # a tip at the centre itself (n ≈ 0) gets no push rather than a division by zero
    scale = np.where(n > 1e-6, per_finger * finger_scale / np.maximum(n, 1e-6), 0.0)
    push = L * scale[:, None]  # (4, 3) force on each tip, towards the centre
    push_nm = np.matmul(tip_jac.transpose(0, 2, 1), push[:, :, None]).reshape(-1)
    return servo_setpoint(target, 0.0, gain, 0.0, push_nm), gain
