"""Real-recording evaluation (`eval arm --data`): the elbow–forearm calibrations recover known angles
from a synthetic arm with random sensor mounts, and the shared arm-imu-s2s set imports and scores."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from common.arm_dataset import ArmEvent, ArmRecording, load_arm_recording, save_arm_recording
from common.rotations import matrix_to_quat, random_rotation, rx, ry, rz
from services.arm_tracker.evaluate_recordings import evaluate_recording

FS = 100.0
SHARED = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "arm-imu-s2s"


def synthetic_arm(seed: int = 0) -> ArmRecording:
    """Neutral 0–2 s, elbow 90° 2–4 s, flexion–extension 4–10 s, pronation–supination 10–16 s.

    Link frames: x along the forearm's long axis, pointing up (proximal) when the arm hangs,
    y the hinge; sensors mounted at random rotations; the shoulder sways throughout."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, 16, 1 / FS)
    flex = np.where(t < 2, 0.0, np.pi / 2)
    fe = (t >= 4) & (t < 10)
    flex[fe] = 1.1 - 1.1 * np.cos(2 * np.pi * (t[fe] - 4) / 2.0)
    pron = np.zeros_like(t)
    ps = t >= 10
    pron[ps] = 1.0 * np.sin(2 * np.pi * (t[ps] - 10) / 2.0)
    pron[fe] = 0.05 * np.sin(2 * np.pi * t[fe])  # a little crosstalk, as real people do
    A_u, A_f = random_rotation(rng), random_rotation(rng)
    quat_u, quat_f = [], []
    for k, tk in enumerate(t):
        L_u = rz(0.2 * np.sin(0.7 * tk)) @ ry(0.15 * np.sin(0.4 * tk)) if tk > 2 else np.eye(3)
        L_f = L_u @ ry(flex[k]) @ rx(pron[k])
        quat_u.append(matrix_to_quat(L_u @ A_u))
        quat_f.append(matrix_to_quat(L_f @ A_f))
    events = [
        ArmEvent("N_self", "posture", 0.5, 1.5, {"elbow": 0.0, "forearm_pronation": 0.0}),
        ArmEvent("Alt_self", "posture", 2.5, 3.5, {"elbow": np.pi / 2, "forearm_pronation": 0.0}),
        ArmEvent("FE", "movement", 4.0, 10.0, joints=["elbow"]),
        ArmEvent("PS", "movement", 10.0, 16.0, joints=["forearm_pronation"]),
    ]
    return ArmRecording(
        name="synthetic",
        fs=FS,
        quat={"upper_arm": np.array(quat_u), "forearm": np.array(quat_f)},
        reference_rad={"elbow": flex, "forearm_pronation": pron},
        events=events,
        world_up=np.array([1.0, 0.0, 0.0]),
    )


def test_format_round_trips(tmp_path):
    rec = synthetic_arm()
    back = load_arm_recording(save_arm_recording(tmp_path / "a.npz", rec))
    assert back.fs == FS and back.n_samples == rec.n_samples
    assert np.allclose(back.quat["forearm"], rec.quat["forearm"])
    assert [e.name for e in back.events] == ["N_self", "Alt_self", "FE", "PS"]
    assert back.event("Alt_self").joints_rad["elbow"] == pytest.approx(np.pi / 2)
    assert np.allclose(back.world_up, [1, 0, 0])


def test_each_calibration_recovers_elbow_and_pronation_of_a_synthetic_arm():
    result, _ = evaluate_recording(synthetic_arm())
    methods = result["sources"]["imu"]
    for method in ("posture", "functional", "combined"):
        assert methods[method]["available"], method
        for joint, s in methods[method]["joints"].items():
            assert s["rmse_deg"] < 1.0, (method, joint, s["rmse_deg"])
            assert s["r"] > 0.999 and abs(s["lag_ms"]) < 5.0, (method, joint)


def test_axxb_needs_three_postures_and_says_so():
    m = evaluate_recording(synthetic_arm())[0]["sources"]["imu"]["axxb"]
    assert not m["available"] and "three postures" in m["reason"]


def test_a_trial_without_movement_windows_reports_which_methods_it_cannot_run():
    rec = synthetic_arm()
    rec.events = rec.events[:2]
    methods = evaluate_recording(rec)[0]["sources"]["imu"]
    assert methods["posture"]["available"]
    assert not methods["functional"]["available"] and "twist_window" in methods["functional"]["reason"]


@pytest.mark.skipif(
    not SHARED.is_dir(), reason=f"shared data not present ({SHARED}): real-recording checks skipped"
)
def test_the_shared_set_imports_and_the_cluster_control_tracks_the_elbow(tmp_path):
    from services.acquisition.importers import import_dataset

    files = import_dataset(SHARED, tmp_path, "arm-imu-s2s")
    assert {f.stem for f in files} >= {"P001_JA_Slow", "P001_CP"}
    rec = load_arm_recording(tmp_path / "P001_JA_Slow.npz")
    assert set(rec.quat) == {"torso", "upper_arm", "forearm"} and set(rec.cluster_quat) == set(rec.quat)
    assert np.isfinite(rec.quat["forearm"]).all()  # the reports' NaN last row is held
    n = rec.samples(rec.event("N_self"))
    assert abs(np.rad2deg(np.mean(rec.reference_rad["elbow"][n]))) < 0.5  # zeroed at neutral, not ~20°
    result = evaluate_recording(rec)[0]
    elbow = result["sources"]["cluster"]["combined"]["joints"]["elbow"]
    assert elbow["r"] > 0.98  # a sanity bound, far from the figures reported in docs/arm_recordings.md


def test_a_participant_without_reference_is_imported_unscored(tmp_path):
    from services.acquisition.importers import import_dataset

    src = tmp_path / "renamed"
    (src / "raw").mkdir(parents=True)
    rows = "\n".join("\t".join([str(k)] + ["1.0\t0.0\t0.0\t0.0"] * 3) + "\t" for k in range(300))
    header = "h\nh\nh\n100.000\n3\n\n\nSample #\t" + "\t".join(
        f"IMU{i}_Q{j}" for i in (1, 2, 3) for j in range(4)
    )
    (src / "raw" / "P007_Free_Report2.txt").write_text(header + "\t\n" + rows + "\n")
    (src / "P007_event_dict.txt").write_text("{'Free': {'N_self': 1, 'Alt_self': 2}}")
    files = import_dataset(src, tmp_path / "out", "arm-imu-s2s")
    rec = load_arm_recording(files[0])
    assert rec.group == "P007" and rec.trial == "Free" and not rec.reference_rad
    result = evaluate_recording(rec)[0]
    assert result["scored"] == []
    # a subject who never bent the elbow: refused with the reason, not a NaN calibration
    assert "not flexed" in result["sources"]["imu"]["posture"]["reason"]


def test_axxb_recovers_the_angles_when_a_third_posture_pronates():
    from services.arm_tracker.forearm import calibrate_forearm_axxb, relative

    rng = np.random.default_rng(4)
    A_u, A_f = random_rotation(rng), random_rotation(rng)
    known = [(0.0, 0.0), (np.pi / 2, 0.0), (np.pi / 2, 1.0)]
    L_u = [np.eye(3), rz(0.3), rz(-0.2) @ ry(0.4)]  # the shoulder need not hold still between postures
    S_u = [L @ A_u for L in L_u]
    S_f = [L @ ry(f) @ rx(p) @ A_f for L, (f, p) in zip(L_u, known, strict=True)]
    cal = calibrate_forearm_axxb(S_u, S_f, known)
    truth = np.array([(0.3, 0.2), (1.2, -0.6), (2.0, 0.9)])
    M = relative(np.array([A_u] * 3), np.array([ry(f) @ rx(p) @ A_f for f, p in truth]))
    assert np.allclose(cal.angles(M), truth, atol=1e-6)


def test_the_robot_mapping_costs_nothing_on_perpendicular_axes_and_the_carrying_angle_otherwise():
    from services.arm_tracker.calibration import ForearmCalibration
    from services.arm_tracker.robot_mapping import mapping_error

    angles = np.column_stack([np.linspace(0.1, 2.0, 50), np.linspace(-1.0, 1.0, 50)])
    square = ForearmCalibration("posture", np.eye(3), np.array([0.0, 1, 0]), np.array([1.0, 0, 0]))
    m = mapping_error(square, angles)
    assert m["unclamped"]["orientation_max_deg"] < 1e-6 and m["clamped_share"]["elbow"] == 0
    assert max(m["clamped"]["readback_rmse_deg"].values()) < 1e-6
    tilt = np.deg2rad(10)  # a 10° carrying angle: the twist 80° from the hinge
    carried = ForearmCalibration(
        "posture", np.eye(3), np.array([0.0, 1, 0]), np.array([np.cos(tilt), np.sin(tilt), 0])
    )
    m = mapping_error(carried, angles)
    assert m["axes_angle_deg"] == pytest.approx(80.0)
    # R(j₂, b)ᵀ R(j₂⊥, b): the quaternion product's scalar is cos²(b/2) + sin²(b/2)·cos 10°, at b = 1 rad
    expect = 2 * np.arccos(np.cos(0.5) ** 2 + np.sin(0.5) ** 2 * np.cos(tilt))
    assert m["unclamped"]["orientation_max_deg"] == pytest.approx(np.rad2deg(expect), rel=1e-6)
    hyper = angles.copy()
    hyper[:10, 0] = -0.1  # 10 of 50 samples past straight: the K-Arm's elbow stops at 0
    m = mapping_error(square, hyper)
    assert m["clamped_share"]["elbow"] == pytest.approx(0.2)
    assert m["clamped"]["readback_rmse_deg"]["elbow"] == pytest.approx(
        np.rad2deg(0.1) * np.sqrt(0.2), rel=1e-6
    )


def test_heading_drift_against_the_cluster_is_turned_back_about_the_vertical():
    from services.arm_tracker.evaluate_recordings import remove_heading_drift

    rng = np.random.default_rng(7)
    up = np.array([0.0, 1.0, 0.0])  # The MotionMonitor's world: y up
    cluster = np.array([random_rotation(rng) for _ in range(200)])
    drift = np.linspace(0.0, 0.5, 200)  # 29° of heading over the trial
    offset = rx(0.2)  # the IMU's world differs from the cluster's by a fixed rotation too
    imu = np.array([exp @ offset @ C for exp, C in zip([ry(d) for d in drift], cluster, strict=True)])
    fixed = remove_heading_drift(imu, cluster, up, slice(0, 10))
    # what is left is a constant: the IMU against its cluster no longer turns over the trial
    D = np.einsum("nij,nkj->nik", fixed, cluster)
    assert (
        np.abs(D - D[0]).max() < 0.03 and np.abs(np.einsum("nij,nkj->nik", imu, cluster) - D[0]).max() > 0.3
    )


def test_a_gain_fitted_on_one_trial_corrects_another_of_the_same_participant_only():
    from services.arm_tracker.evaluate_recordings import held_out_affine

    trials = []
    for k, group in enumerate(["P001", "P001", "P002"]):
        rec = synthetic_arm(seed=k)
        rec.name, rec.group = f"t{k}", group
        ref = np.column_stack([rec.reference_rad[j] for j in ("elbow", "forearm_pronation")])
        est = 1.1 * ref + 0.02  # every trial over-reads by 10 %, 1.1° off
        joints = {j: {} for j in ("elbow", "forearm_pronation")}
        trials.append((rec, {"sources": {"imu": {"posture": {"joints": joints}}}}, {("imu", "posture"): est}))
    held_out_affine(trials)
    fixed = trials[0][1]["sources"]["imu"]["posture"]["joints"]["elbow"]["affine_held_out"]
    assert fixed["from"] == "t1" and fixed["gain"] == pytest.approx(1.1) and fixed["rmse_deg"] < 1e-9
    assert "affine_held_out" not in trials[2][1]["sources"]["imu"]["posture"]["joints"]["elbow"]
