"""One config loader: a TOML file, then environment, then command-line overrides.

A system file holds `rig`, `[bus]`, `[up]` and one section per service, and may start from
another (`include = "../embedded.toml"`: a host's file names only what differs); `myolink run X` takes
`rig`, `bus` and section `[X]`. A name `myolink:NAME` is a file shipped in the package
(`myolink:embedded.toml`, the built-in default that `up` and `run` read without --config).
Overrides use dotted paths: `--set acquisition.block_size=5`,
or `MYOLINK__ACQUISITION__BLOCK_SIZE=5` in the environment. Values are TOML (`[1, 2]`, `true`,
`"text"`); anything that is not valid TOML is taken as a string.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

import msgspec

from common.errors import UserError

T = TypeVar("T")
ENV_PREFIX = "MYOLINK__"
SHIPPED_PREFIX = "myolink:"
DEFAULT_SYSTEM_CONFIG = SHIPPED_PREFIX + "embedded.toml"
DEFAULT_RUN_DIR = "runs/{time}"  # {time} = the start time, {rig} = the rig


class ConfigError(UserError, ValueError):
    pass


def parse_value(text: str) -> Any:
    try:
        return msgspec.toml.decode(f"v = {text}".encode())["v"]
    except msgspec.DecodeError:
        return text


def set_path(tree: dict, dotted: str, value: Any) -> None:
    parts = [p for p in dotted.split(".") if p]
    if not parts:
        raise ConfigError(f"empty override path in {dotted!r}")
    node = tree
    for p in parts[:-1]:
        child = node.setdefault(p, {})
        if not isinstance(child, dict):
            raise ConfigError(f"cannot set {dotted}: {p} is a value, not a section")
        node = child
    node[parts[-1]] = value


def parse_override(item: str) -> tuple[str, Any]:
    if "=" not in item:
        raise ConfigError(f"override {item!r} must look like path.to.key=value")
    path, _, text = item.partition("=")
    return path.strip(), parse_value(text.strip())


def merge(base: dict, top: Mapping) -> dict:
    """`top` over `base`, section by section (a host file changes only what it names)."""
    out = dict(base)
    for k, v in top.items():
        out[k] = merge(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), dict) else v
    return out


def config_path(name: str | Path, relative_to: Path | None = None) -> Path:
    """A config file's path: `myolink:NAME` is shipped in the package, else a path (relative to
    the including file's folder when given)."""
    text = str(name)
    if text.startswith(SHIPPED_PREFIX):
        return Path(str(resources.files("common") / text[len(SHIPPED_PREFIX) :]))
    return relative_to / text if relative_to is not None else Path(text)


def read_file(p: Path, _seen: tuple[Path, ...] = ()) -> dict:
    """A TOML file; `include = "other.toml"` (relative to it) is read first and overlaid."""
    if p.resolve() in _seen:
        raise ConfigError(f"config include loop through {p}")
    try:
        tree = msgspec.toml.decode(p.read_bytes())
    except FileNotFoundError:
        raise ConfigError(f"config file {p} does not exist") from None
    except msgspec.DecodeError as e:
        raise ConfigError(f"config file {p} is not valid TOML: {e}") from None
    include = tree.pop("include", None)
    if include:
        tree = merge(read_file(config_path(include, p.parent), (*_seen, p.resolve())), tree)
    return tree


def load_tree(
    path: str | Path | None,
    overrides: Sequence[str] = (),
    environ: Mapping[str, str] | None = None,
) -> dict:
    """The merged config tree as plain dicts (file < environment < overrides)."""
    tree = read_file(config_path(path)) if path else {}
    env = os.environ if environ is None else environ
    for name, text in sorted(env.items()):
        if name.startswith(ENV_PREFIX):
            dotted = name[len(ENV_PREFIX) :].lower().replace("__", ".")
            set_path(tree, dotted, parse_value(text))
    for item in overrides:
        set_path(tree, *parse_override(item))
    return tree


def fill_run_dir(tree: dict, start_s: float | None = None) -> dict:
    """Settle the run's folder and write it into every `{run_dir}` of the tree's strings.

    `run_dir` (top level; `myolink up` gives its children the one it made) defaults to
    DEFAULT_RUN_DIR; its `{time}` and `{rig}` are filled here, once, so every file of a run lands
    in one folder."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(start_s))
    run_dir = str(tree.get("run_dir") or DEFAULT_RUN_DIR).format(time=stamp, rig=tree.get("rig", "default"))

    def fill(node: object) -> object:
        if isinstance(node, str):
            return node.replace("{run_dir}", run_dir)
        if isinstance(node, dict):
            return {k: fill(v) for k, v in node.items()}
        if isinstance(node, list):
            return [fill(v) for v in node]
        return node

    return {**fill(tree), "run_dir": run_dir}


def section(tree: dict, name: str, struct: type[T], source: str = "config") -> T:
    """Convert `tree[name]` (missing = all defaults) into `struct`, with a readable error."""
    raw = tree.get(name, {})
    try:
        return msgspec.convert(raw, struct)
    except msgspec.ValidationError as e:
        where = str(e).replace("$", f"[{name}]", 1) if "$" in str(e) else f"{e} (in [{name}])"
        raise ConfigError(f"{source}: {where}") from None
