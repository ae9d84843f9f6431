"""Sensor-to-link calibration from three postures of known joint angles (docs/algorithms.md), pure numpy.

For a joint between a parent sensor P and a child sensor C, the link orientations are P·X and
C·Y, so the joint rotation is Z = (P X)ᵀ (C Y). Two postures k, l eliminate Y:
A X = X B with A = P_lᵀ C_l C_kᵀ P_k and B = Z_l Z_kᵀ. X follows from two such pairs by the
log-map least squares of Park & Martin (1994): X = Ã B̃⁻¹ with Ã = [α₁ α₂ α₁×α₂], α = log A
(B̃ likewise), projected onto SO(3); then Y = Cₖᵀ Pₖ X Zₖ, averaged over postures.
Shoulder and elbow are solved together (the elbow's single axis cannot pin X on its own: it
reuses the upper-arm Y of the shoulder solve), the wrist apart.

`ForearmCalibration` is the other form an elbow calibration takes: two hinges in series (the
methods that find its axes are in forearm.py); `Calibration.elbow` holds one when configured.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from common.arm_model import CALIBRATION_POSTURES_RAD, SEGMENTS, elbow, shoulder, wrist
from common.errors import UserError
from common.rotations import angle_between, exp_so3, log_so3, matrix_to_quat, quat_to_matrix

MAX_CONDITION = 25.0  # above this, the postures are too alike to solve reliably
MAX_RESIDUAL_DEG = 5.0  # a posture further than this from its known angles was not held as cued


class CalibrationError(UserError):
    pass


def project_so3(M: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(M)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


def mean_rotation(Rs: list[np.ndarray]) -> np.ndarray:
    """Chordal L2 mean."""
    return project_so3(np.sum(Rs, axis=0))


def park_martin(A: list[np.ndarray], B: list[np.ndarray]) -> tuple[np.ndarray, float]:
    """Solve A_i X = X B_i from two pairs; return X and the worse condition number of Ã and B̃.

    B̃ comes from the known postures; Ã from what the sensors saw: a subject who did not really
    move between two postures makes Ã ill-conditioned even though B̃ is fine."""
    a1, a2 = log_so3(A[0]), log_so3(A[1])
    b1, b2 = log_so3(B[0]), log_so3(B[1])
    At = np.column_stack([a1, a2, np.cross(a1, a2)])
    Bt = np.column_stack([b1, b2, np.cross(b1, b2)])
    cond = float(max(np.linalg.cond(At), np.linalg.cond(Bt)))
    if not np.isfinite(cond) or cond > 1e12:
        raise CalibrationError("calibration postures give parallel or zero rotations: cannot solve AX = XB")
    return project_so3(At @ np.linalg.inv(Bt)), cond


@dataclass
class JointSolution:
    X: np.ndarray  # parent sensor-to-link
    Y: np.ndarray  # child sensor-to-link
    condition: float
    residual_deg: list[float]  # per posture: angle between predicted and known joint rotation


def solve_joint(parent: list[np.ndarray], child: list[np.ndarray], Z: list[np.ndarray]) -> JointSolution:
    """Three postures (parent sensor, child sensor, known joint rotation) → X, Y."""
    pairs = [(0, 1), (0, 2)]
    A = [parent[l].T @ child[l] @ child[k].T @ parent[k] for k, l in pairs]
    B = [Z[l] @ Z[k].T for k, l in pairs]
    X, cond = park_martin(A, B)
    Y = mean_rotation([child[k].T @ parent[k] @ X @ Z[k] for k in range(len(Z))])
    residual = [np.rad2deg(angle_between((parent[k] @ X).T @ (child[k] @ Y), Z[k])) for k in range(len(Z))]
    return JointSolution(X, Y, cond, residual)


def _signed_angle(a: np.ndarray, b: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Angle about `axis` from a to b (rows), both projected onto the plane normal to the axis."""
    a = a - np.outer(a @ axis, axis) if a.ndim == 2 else a - (a @ axis) * axis
    b = b - np.outer(b @ axis, axis)
    return np.arctan2(np.cross(a, b) @ axis, np.sum(np.broadcast_to(a, b.shape) * b, axis=1))


@dataclass
class ForearmCalibration:
    """The elbow–forearm pair as two hinges in series (forearm.py finds the axes)."""

    method: str
    M0: np.ndarray  # relative sensor rotation at the neutral posture
    hinge_upper: np.ndarray  # j₁ in the upper-arm sensor frame (unit)
    twist_fore: np.ndarray  # j₂ in the forearm sensor frame (unit, proximal)
    quality: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> dict:
        return {
            "method": self.method,
            "M0_quat_wxyz": matrix_to_quat(self.M0).tolist(),
            "hinge_upper": self.hinge_upper.tolist(),
            "twist_fore": self.twist_fore.tolist(),
            "quality": self.quality,
        }

    @classmethod
    def from_json(cls, d: dict) -> ForearmCalibration:
        try:
            return cls(
                d["method"],
                quat_to_matrix(np.array(d["M0_quat_wxyz"], dtype=float)),
                np.array(d["hinge_upper"], dtype=float),
                np.array(d["twist_fore"], dtype=float),
                dict(d.get("quality", {})),
            )
        except (KeyError, TypeError, ValueError) as e:
            raise CalibrationError(f"elbow calibration is malformed ({type(e).__name__}: {e})") from None

    def angles(self, M: np.ndarray) -> np.ndarray:
        """(N, 3, 3) relative rotations → (N, 2) [elbow flexion, pronation] in radians."""
        j1 = self.hinge_upper
        j2 = self.M0 @ self.twist_fore
        N = np.einsum("nij,kj->nik", M, self.M0)
        flex = _signed_angle(j2, np.einsum("nij,j->ni", N, j2), j1)
        v = np.cross(j2, j1)
        v /= np.linalg.norm(v)
        Q = np.einsum("nji,njk->nik", np.array([exp_so3(j1 * a) for a in flex]), N)
        pron = _signed_angle(v, np.einsum("nij,j->ni", Q, v), j2)
        return np.column_stack([np.unwrap(flex), np.unwrap(pron)])


@dataclass
class Calibration:
    """Sensor-to-link rotations per segment; the forearm has one per joint (elbow and wrist).

    `elbow`, when set, replaces the elbow's AX = XB link frame by a two-hinge elbow–forearm
    calibration (forearm.py: `posture`, `functional`, `combined`): flexion from its hinge, and the
    pronation between the upper-arm and forearm sensors added to the forearm roll q5."""

    X: dict[str, np.ndarray]  # torso, upper_arm, forearm (elbow side), hand
    forearm_wrist: np.ndarray  # forearm sensor-to-link from the wrist solve
    condition: dict[str, float] = field(default_factory=dict)
    residual_deg: dict[str, list[float]] = field(default_factory=dict)
    elbow: ForearmCalibration | None = None

    @property
    def method(self) -> str:
        return "axxb" if self.elbow is None else self.elbow.method

    def to_json(self) -> dict:
        out = {
            "version": 2,
            "method": self.method,
            "X_quat_wxyz": {s: matrix_to_quat(R).tolist() for s, R in self.X.items()},
            "forearm_wrist_quat_wxyz": matrix_to_quat(self.forearm_wrist).tolist(),
            "condition": self.condition,
            "residual_deg": self.residual_deg,
        }
        if self.elbow is not None:
            out["elbow"] = self.elbow.to_json()
        return out

    @classmethod
    def from_json(cls, d: dict) -> Calibration:
        try:
            X = {s: quat_to_matrix(np.array(q)) for s, q in d["X_quat_wxyz"].items()}
            fw = quat_to_matrix(np.array(d["forearm_wrist_quat_wxyz"]))
        except (KeyError, TypeError, ValueError) as e:
            raise CalibrationError(f"calibration file is malformed ({type(e).__name__}: {e})") from None
        if set(X) != set(SEGMENTS):
            raise CalibrationError(f"calibration file must hold all of {SEGMENTS}, has {sorted(X)}")
        elbow = ForearmCalibration.from_json(d["elbow"]) if d.get("elbow") is not None else None
        return cls(
            X=X,
            forearm_wrist=fw,
            condition=d.get("condition", {}),
            residual_deg=d.get("residual_deg", {}),
            elbow=elbow,
        )

    @classmethod
    def identity(cls) -> Calibration:
        return cls(X={s: np.eye(3) for s in SEGMENTS}, forearm_wrist=np.eye(3))


def calibrate(
    postures: list[dict[str, np.ndarray]],
    max_condition: float = MAX_CONDITION,
    max_residual_deg: float = MAX_RESIDUAL_DEG,
) -> Calibration:
    """`postures[k][segment]` = sensor orientation held in CALIBRATION_POSTURES_RAD[k]."""
    if len(postures) != len(CALIBRATION_POSTURES_RAD):
        raise CalibrationError(f"need {len(CALIBRATION_POSTURES_RAD)} postures, got {len(postures)}")
    q = CALIBRATION_POSTURES_RAD
    S = {s: [p[s] for p in postures] for s in SEGMENTS}
    sh = solve_joint(S["torso"], S["upper_arm"], [shoulder(qk) for qk in q])
    # elbow: the upper arm's link frame is known from the shoulder solve
    Z_el = [elbow(qk) for qk in q]
    X_fore = mean_rotation([S["forearm"][k].T @ S["upper_arm"][k] @ sh.Y @ Z_el[k] for k in range(3)])
    el_res = [
        np.rad2deg(angle_between((S["upper_arm"][k] @ sh.Y).T @ (S["forearm"][k] @ X_fore), Z_el[k]))
        for k in range(3)
    ]
    wr = solve_joint(S["forearm"], S["hand"], [wrist(qk) for qk in q])
    cal = Calibration(
        X={"torso": sh.X, "upper_arm": sh.Y, "forearm": X_fore, "hand": wr.Y},
        forearm_wrist=wr.X,
        condition={"shoulder": sh.condition, "wrist": wr.condition},
        residual_deg={"shoulder": sh.residual_deg, "elbow": el_res, "wrist": wr.residual_deg},
    )
    for joint, cond in cal.condition.items():
        if cond > max_condition:
            raise CalibrationError(
                f"{joint} calibration is ill-conditioned (condition number {cond:.1f} > {max_condition}): "
                "the postures are too close to each other; hold them more distinctly and calibrate again"
            )
    for joint, res in cal.residual_deg.items():
        if max(res) > max_residual_deg:
            raise CalibrationError(
                f"{joint} calibration residual {max(res):.1f}° > {max_residual_deg}°: a posture was not held "
                "as cued (or a sensor slipped); calibrate again"
            )
    return cal
