"""One package per myolink service; a service never imports another service's code.

SERVICES maps each name to its class, imported only when that service runs, so the CLI starts
fast and a service's heavy dependencies (mujoco, torch) load only where they are used.
"""

from __future__ import annotations

import importlib

SERVICES: dict[str, str] = {
    "acquisition": "services.acquisition.service:AcquisitionService",
    "arm_tracker": "services.arm_tracker.service:ArmTrackerService",
    "hand_tracker": "services.hand_tracker.service:HandTrackerService",
    "robot": "services.robot.service:RobotService",
    "prosthesis": "services.prosthesis.service:ProsthesisService",
    "loadgen": "services.loadgen.service:LoadgenService",
    "recorder": "services.recorder.service:RecorderService",
    "replay": "services.replay.service:ReplayService",
    "view": "services.view.service:ViewService",
}


def load(name: str) -> type:
    try:
        target = SERVICES[name]
    except KeyError:
        known = ", ".join(sorted(SERVICES))
        raise SystemExit(f"unknown service {name!r}; known services: {known}") from None
    module, _, cls = target.partition(":")
    return getattr(importlib.import_module(module), cls)
