"""The Box and Block count: a block counts once, when it comes to rest past the partition."""

from __future__ import annotations

import numpy as np

from services.trials.bbt import carries, score

DT = 0.01
FLOOR_Z = 0.7125


def far_side(pos: np.ndarray) -> bool:
    return bool(pos[1] < 0.0 and pos[2] < 0.78)


def carry_path(
    t: np.ndarray, lift_s: float, to_y: float, from_y: float = 0.1, move_s: float = 1.0
) -> np.ndarray:
    """A block lifted 10 cm at lift_s, carried from from_y to to_y over move_s, set down, left."""
    r = np.clip((t - lift_s) / move_s, 0.0, 1.0)
    z = FLOOR_Z + 0.1 * np.sin(np.pi * r)
    return np.stack([np.full_like(t, 0.6), from_y + (to_y - from_y) * r, z], axis=1)


def pinch_from(t: np.ndarray, onsets_s: list[float], hold_s: float = 1.5) -> list[str]:
    return ["pinch" if any(o <= x < o + hold_s for o in onsets_s) else "open" for x in t]


def test_a_block_set_down_past_the_partition_counts_with_its_grasp_and_transport_times():
    t = np.arange(0.0, 6.0, DT)
    rows = carries(t, {"cube": carry_path(t, 2.0, -0.1)}, pinch_from(t, [1.6]), far_side)
    assert len(rows) == 1 and rows[0].counted and not rows[0].dropped
    assert abs(rows[0].grasp_s - 0.4) < 0.05  # pinch onset 1.6 s → off the floor just after 2.0 s
    assert 0.9 < rows[0].transport_s < 1.3  # the 1 s carry, and 0.2 s to be seen at rest
    assert score(rows, start_s=0.0)["blocks"] == 1


def test_a_block_put_back_on_the_start_side_is_a_drop_and_a_second_crossing_counts_no_more():
    t = np.arange(0.0, 12.0, DT)
    back = carry_path(t, 1.0, 0.05)  # lifted, set down again on its own side
    twice = np.where((t < 6.0)[:, None], carry_path(t, 1.0, -0.1), carry_path(t, 6.0, -0.15, from_y=-0.1))
    rows = carries(t, {"b1": back, "b2": twice}, pinch_from(t, [0.8, 5.8]), far_side)
    s = score(rows, start_s=0.0)
    assert s["blocks"] == 1 and s["drops"] == 1 and s["lifts"] == 3
    assert [r["counted"] for r in s["rows"] if r["block"] == "b2"] == [True, False]


def test_only_blocks_landed_within_the_minute_count():
    t = np.arange(0.0, 70.0, 0.02)
    paths = {f"b{k}": carry_path(t, 5.0 + 20.0 * k, -0.1) for k in range(4)}  # lands at ~6, 26, 46, 66 s
    rows = carries(t, paths, ["open"] * len(t), far_side)
    s = score(rows, start_s=2.0)
    assert s["blocks"] == 3 and s["grasp_s_mean"] is None  # no pinch seen: no grasp time


def test_blocks_seen_on_robot_state_become_a_count_with_the_fitted_box():
    """The trials service's path: robot/state messages → arrays → carries → the count."""
    from common.messages import Header, RobotState
    from common.world.blocks import box_for_scale
    from services.trials.bbt import BlocksSeen

    box = box_for_scale(3.0)
    start = np.array([*box.start_centre, box.table_top_m + box.cube_half_m])
    far = np.array([box.centre[0], box.centre[1] + 0.2, box.table_top_m + box.cube_half_m])
    seen = BlocksSeen()
    for k in range(400):  # 4 s at 100 Hz: rest, pinch, lifted and carried, landed on the far side
        t = k / 100
        if t < 1.0:
            p, g = start, "open"
        elif t < 2.0:
            p, g = start + np.array([0, 0, 0.2 * (t - 1.0)]), "pinch"
        else:
            p, g = far, "open"
        state = RobotState(header=Header(stamp_ns=k), joint_rad=[0.0] * 7, joint_vel_rad_s=[0.0] * 7,
                           torque_nm=[0.0] * 7, finger_rad=[], fingertip_force_n={}, grasp_force_n=0.0,
                           desired_force_n=0.0, gesture=g, object_pos_m={"cube": p.tolist()},
                           arm_mode="tracking", hand_mode="tracking")  # fmt: skip
        seen.add(t, state)
    t, pos, gestures = seen.arrays()
    result = score(carries(t, pos, gestures, box.far_side), 0.0, 60.0)
    assert result["blocks"] == 1 and result["drops"] == 0
    assert result["rows"][0]["grasp_s"] is not None and result["rows"][0]["transport_s"] > 0
