"""The service registry: which services exist and which commands they ship, by entry point.

`pyproject.toml` names each service under `myolink.services` (its Service class) and, where it
has commands or a run report, its `cli` module under `myolink.commands`, the way ros2cli finds
its verbs. `common/` learns of the services only through here, so it never imports one: a
service (or a lab's own package) adds itself by declaring the entry points and reinstalling.
"""

from __future__ import annotations

from importlib.metadata import EntryPoint, entry_points
from types import ModuleType

from common.errors import UserError

SERVICE_GROUP = "myolink.services"
COMMAND_GROUP = "myolink.commands"


def _points(group: str) -> dict[str, EntryPoint]:
    return {ep.name: ep for ep in entry_points(group=group)}


def service_names() -> list[str]:
    return sorted(_points(SERVICE_GROUP))


def load_service(name: str) -> type:
    """A service's class, imported only now (mujoco, torch load only where they are used)."""
    points = _points(SERVICE_GROUP)
    if name not in points:
        known = ", ".join(sorted(points)) or "none (is myolink installed? pip install -e .)"
        raise UserError(f"unknown service {name!r}; known services: {known}")
    return points[name].load()


def command_modules() -> dict[str, ModuleType]:
    """Each service's `cli` module: `register(cli)` adds its verbs, `report(summary)` adds its
    figures to the `myolink up` summary and `summary_lines(summary)` prints them."""
    return {name: ep.load() for name, ep in _points(COMMAND_GROUP).items()}  # pyproject order
