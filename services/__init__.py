"""One package per myolink service; a service never imports another service's code.

The registry of services and their commands is in pyproject.toml's entry points (read by
common/registry.py), so `common/` never imports a service and the CLI starts fast: a service's
heavy dependencies (mujoco, torch) load only where it runs.
"""
