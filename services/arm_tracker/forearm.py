"""Elbow flexion and forearm pronation from upper-arm and forearm sensors (pure numpy).

The human elbow–forearm pair is two hinges in series: flexion about an axis j₁ fixed in the upper
arm, then pronation–supination about the forearm's long axis j₂ fixed in the forearm. With the
relative sensor rotation M(t) = S_uᵀ S_f and the neutral posture's M₀ (both angles 0 by the
study's definition), M(t) M₀ᵀ = R(j₁, θ₁) R(M₀ j₂, θ₂), solved one axis at a time.

Where the axes come from is the calibration:
- `posture`: j₁ = the rotation axis between the neutral and the elbow-90° postures (the one pair
  the postures give AX = XB), j₂ = the forearm's vertical in the neutral posture (arm hanging);
- `functional`: j₁, j₂ = the principal direction of the relative angular velocity during the
  flexion–extension and the pronation–supination windows (Seel et al. 2012 use the same idea);
- `combined`: j₁ from the postures, j₂ from the pronation–supination window;
- `axxb`: the paper's three-posture AX = XB (Park & Martin) on the elbow pair, where three
  postures with known, non-coplanar joint rotations exist.
The twist window's rates are those of a distal segment against the upper arm, seen in the forearm
sensor's frame: the forearm sensor itself when it sits distally and turns with pronation (the
study's), or the hand sensor when the forearm sensor sits proximal to it (the synthetic
operator's, whose pronation is the K-Arm's q5). Either way the axis is fixed in the forearm.
Signs: flexion positive as the elbow bends; j₂ points proximally at the neutral posture
(the recording's world vertical), so a positive θ₂ is pronation for a right arm (ISB).
"""

from __future__ import annotations

import numpy as np

from common.rotations import log_so3, quat_to_matrix
from services.arm_tracker.calibration import CalibrationError, ForearmCalibration, mean_rotation, solve_joint


def matrices(quat_wxyz: np.ndarray) -> np.ndarray:
    """(N, 4) w-x-y-z → (N, 3, 3)."""
    return np.array([quat_to_matrix(q) for q in quat_wxyz])


def relative(S_upper: np.ndarray, S_fore: np.ndarray) -> np.ndarray:
    """M(t) = S_uᵀ S_f, (N, 3, 3)."""
    return np.einsum("nji,njk->nik", S_upper, S_fore)


RATE_STEP_S = 0.05  # rates over 50 ms, not one sample: 0.3° of white orientation noise per sample
# (the synthetic IMUs') differentiated at 100 Hz outweighs a 76°/s flexion; a 50 ms step still
# resolves a 2 Hz movement


def _step(fs: float) -> int:
    return max(1, round(RATE_STEP_S * fs))


def relative_rates(M: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """Relative angular velocity (rad/s, over RATE_STEP_S), in the upper-arm sensor frame and in the forearm's."""
    k = _step(fs)
    dM = np.einsum("nij,nkj->nik", M[k:], M[:-k])  # M(t+k) M(t)ᵀ: spatial increment
    w_upper = np.array([log_so3(R) for R in dM]).reshape(-1, 3) * fs / k
    w_fore = np.einsum("nji,nj->ni", M[:-k], w_upper)  # Mᵀ w: the same rate in the forearm frame
    return w_upper, w_fore


def principal_axis(w: np.ndarray) -> tuple[np.ndarray, float]:
    """Dominant direction of angular velocities and the share of their energy it explains."""
    _, s, Vt = np.linalg.svd(w, full_matrices=False)
    return Vt[0], float(s[0] ** 2 / np.sum(s**2))


def _orient_hinge(cal: ForearmCalibration, M_bent: np.ndarray) -> ForearmCalibration:
    """Flip j₁ so that the bent-elbow samples read positive flexion."""
    if np.median(cal.angles(M_bent)[:, 0]) < 0:
        cal.hinge_upper = -cal.hinge_upper
    return cal


def _twist_up(S_fore_neutral: np.ndarray, world_up: np.ndarray) -> np.ndarray:
    """The forearm's long axis, proximal, in its sensor frame: vertical when the arm hangs."""
    return S_fore_neutral.T @ world_up


def _sign_to(axis: np.ndarray, like: np.ndarray) -> np.ndarray:
    return axis if axis @ like >= 0 else -axis


MIN_POSTURE_ROTATION_DEG = 20.0  # below this the two postures' axis is mostly sensor noise
MIN_WINDOW_RATE_DEG_S = 10.0  # a movement window slower than this (RMS) names no axis
# A window whose principal axis explains less of its motion than this was not one hinge's
# movement (the shared set's windows explain 0.94–0.99)
MIN_AXIS_ENERGY_SHARE = 0.8
# Hinge and twist closer than this to parallel make the two-angle split ill-posed (the shared
# set's axes are 82–90° apart; the human carrying angle keeps them off 90°)
MIN_HINGE_TWIST_DEG = 45.0


def posture_hinge(M_neutral: np.ndarray, M_bent: np.ndarray) -> tuple[np.ndarray, float]:
    """Rotation axis (upper-arm frame) and angle from the neutral to the bent posture."""
    w = log_so3(M_bent @ M_neutral.T)
    angle = float(np.linalg.norm(w))
    if np.rad2deg(angle) < MIN_POSTURE_ROTATION_DEG:
        raise CalibrationError(
            f"the bent-elbow posture differs from neutral by {np.rad2deg(angle):.1f}° "
            f"(< {MIN_POSTURE_ROTATION_DEG}°): the elbow was not flexed; hold it at 90° and calibrate again"
        )
    return w / angle, angle


def window_axis(w: np.ndarray, what: str) -> tuple[np.ndarray, float]:
    """`principal_axis` of a movement window, refused when the window barely moves or moves
    about no single axis."""
    rate = float(np.rad2deg(np.sqrt(np.mean(np.sum(w**2, axis=1))))) if len(w) else 0.0
    if rate < MIN_WINDOW_RATE_DEG_S:
        raise CalibrationError(
            f"the {what} window moves at {rate:.1f}°/s RMS (< {MIN_WINDOW_RATE_DEG_S}°/s): no axis to find"
        )
    axis, share = principal_axis(w)
    if share < MIN_AXIS_ENERGY_SHARE:
        raise CalibrationError(
            f"the {what} window's main axis explains {share:.0%} of its motion (< {MIN_AXIS_ENERGY_SHARE:.0%}): "
            "it was not one joint's movement; repeat it with the rest of the arm still"
        )
    return axis, share


def twist_rates(M: np.ndarray, M_distal: np.ndarray, fs: float) -> np.ndarray:
    """Angular velocity of the distal segment against the upper arm, in the forearm sensor frame
    (M = S_uᵀ S_f, M_distal = S_uᵀ S_distal over the same samples)."""
    w_upper, _ = relative_rates(M_distal, fs)
    return np.einsum("nji,nj->ni", M[: len(w_upper)], w_upper)


def calibrate_forearm(
    method: str,
    M: np.ndarray,
    S_fore: np.ndarray,
    fs: float,
    neutral: slice,
    world_up: np.ndarray,
    bent: slice | None = None,
    flexion_window: slice | None = None,
    twist_window: slice | None = None,
    S_distal: np.ndarray | None = None,
) -> ForearmCalibration:
    """One of `posture`, `functional`, `combined` (module docstring); raises CalibrationError with
    what is missing when the trial lacks the events the method needs, or when its quality is bad.
    `world_up` is the forearm's proximal direction (world) in the neutral posture; `S_distal` the
    segment the twist window turns (default: the forearm sensor)."""
    M0 = mean_rotation(list(M[neutral]))
    up = _twist_up(mean_rotation(list(S_fore[neutral])), world_up)
    quality: dict[str, float] = {}
    need = {
        "posture": ("bent",),
        "functional": ("flexion_window", "twist_window"),
        "combined": ("bent", "twist_window"),
    }
    given = {"bent": bent, "flexion_window": flexion_window, "twist_window": twist_window}
    missing = [k for k in need[method] if given[k] is None]
    if missing:
        raise CalibrationError(f"{method} calibration needs {', '.join(missing)}: this trial has none")
    if method in ("posture", "combined"):
        hinge, bent_rad = posture_hinge(M0, mean_rotation(list(M[bent])))
        quality["posture_angle_deg"] = float(np.rad2deg(bent_rad))
    if method == "functional":
        w_u, _ = relative_rates(M[flexion_window], fs)
        hinge, share = window_axis(w_u, "flexion–extension")
        quality["hinge_energy_share"] = share
    if method == "posture":
        twist = up
    else:
        if S_distal is None:
            _, w_f = relative_rates(M[twist_window], fs)
        else:
            S_u = np.einsum("nij,nkj->nik", S_fore[twist_window], M[twist_window])  # S_f Mᵀ = S_u
            w_f = twist_rates(M[twist_window], relative(S_u, S_distal[twist_window]), fs)
        twist, share = window_axis(w_f, "pronation–supination")
        twist = _sign_to(twist, up)
        quality["twist_energy_share"] = share
        quality["twist_vs_vertical_deg"] = float(np.rad2deg(np.arccos(np.clip(twist @ up, -1, 1))))
    j2_upper = M0 @ twist
    quality["hinge_twist_angle_deg"] = float(np.rad2deg(np.arccos(np.clip(abs(hinge @ j2_upper), 0, 1))))
    if quality["hinge_twist_angle_deg"] < MIN_HINGE_TWIST_DEG:
        raise CalibrationError(
            f"{method} calibration: hinge and twist axes {quality['hinge_twist_angle_deg']:.0f}° apart "
            f"(< {MIN_HINGE_TWIST_DEG:.0f}°): the flexion and pronation movements were not told apart"
        )
    cal = ForearmCalibration(method, M0, hinge, twist, quality)
    bent_samples = M[bent] if bent is not None else M[flexion_window]
    if method == "functional":  # no bent posture: the window's flexed half decides the sign
        flex = cal.angles(bent_samples)[:, 0]
        if np.mean(flex) < 0:
            cal.hinge_upper = -cal.hinge_upper
        return cal
    return _orient_hinge(cal, bent_samples)


def calibrate_forearm_axxb(
    S_upper: list[np.ndarray], S_fore: list[np.ndarray], known_rad: list[tuple[float, float]]
) -> ForearmCalibration:
    """The paper's AX = XB on the elbow pair: postures (upper, forearm, (flexion, pronation)).

    The link frames: x along the twist, y along the hinge (our Ry elbow convention); the joint
    rotation Z = Ry(flexion) · Rx(pronation). Needs three postures whose joint rotations span two
    axes (solve_joint raises CalibrationError otherwise)."""
    from common.rotations import rx, ry

    if len(known_rad) < 3:
        raise CalibrationError(
            f"axxb calibration needs three postures with known angles; this trial has {len(known_rad)}"
        )
    Z = [ry(f) @ rx(p) for f, p in known_rad[:3]]
    B = [Z[l] @ Z[k].T for k, l in [(0, 1), (0, 2)]]
    b1, b2 = log_so3(B[0]), log_so3(B[1])
    if np.linalg.norm(np.cross(b1, b2)) < 1e-6 * max(1.0, np.linalg.norm(b1) * np.linalg.norm(b2)):
        raise CalibrationError(
            "axxb calibration: the postures' known elbow rotations are about one axis (all differ only "
            "in flexion), so AX = XB cannot pin the twist axis"
        )
    sol = solve_joint(S_upper[:3], S_fore[:3], Z)
    M0 = S_upper[0].T @ S_fore[0]
    hinge = sol.X @ np.array([0.0, 1.0, 0.0])
    twist = sol.Y @ np.array([1.0, 0.0, 0.0])
    return ForearmCalibration(
        "axxb", M0, hinge, twist, {"condition": sol.condition, "residual_deg_max": max(sol.residual_deg)}
    )
