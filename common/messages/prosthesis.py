"""State of the simulated prosthetic hand and its force controller."""

from __future__ import annotations

from common.messages.base import Message


class ProsthesisState(Message):
    """Published at the control rate (100 Hz). `header` continues the hand intent's trace, so the
    latency to the prosthesis is measured where the command is applied (`applied_ns`).
    Per-finger lists follow `fingers`; `true_force_n` is the simulator's truth, for scoring only."""

    fingers: list[str]
    cylinder_mm: list[float]  # position sensor
    command_mm: list[float]
    force_n: list[float]  # what the pressure sensors read (proximal + middle + distal)
    target_n: list[float]
    phases: list[str]  # open | approach | track | fault
    mode: str  # mpc | admittance | pid
    gesture: str
    object: str
    hand_mode: str  # "tracking" | "hold" (stale intent: keep the current grip)
    true_force_n: list[float] = []
    flags: list[str] = []
    applied_ns: int = 0
    solve_us: float = 0.0  # slowest MPC solve of this tick
    # for viewers, with every 5th state: per finger its joints' points (x0, y0, x1, y1, ...) in the
    # finger's flexion plane, mm, from the MCP (flexion turns towards −y, the palm side)
    joints_mm: list[list[float]] = []
