from __future__ import annotations

import pytest

from common.bus import BusConfig
from common.config import ConfigError, load_tree, section


def test_file_then_environment_then_overrides(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('rig = "a"\n[bus]\nmode = "client"\nconnect = ["tcp/127.0.0.1:1"]\n')
    tree = load_tree(
        f, ["bus.lease_ms=500", 'rig="c"'], environ={"MYOLINK__BUS__MODE": "peer", "MYOLINK__RIG": "b"}
    )
    bus = section(tree, "bus", BusConfig)
    assert tree["rig"] == "c"
    assert bus.mode == "peer" and bus.lease_ms == 500 and bus.connect == ["tcp/127.0.0.1:1"]


def test_unknown_field_names_the_section_and_field(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text("[bus]\nleese_ms = 3\n")
    with pytest.raises(ConfigError, match=r"leese_ms.*\[bus\]|\[bus\].*leese_ms"):
        section(load_tree(f), "bus", BusConfig, str(f))


def test_wrong_type_is_a_clear_error():
    with pytest.raises(ConfigError, match="lease_ms"):
        section(load_tree(None, ['bus.lease_ms="soon"'], environ={}), "bus", BusConfig)


def test_missing_file_and_bad_toml(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_tree(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[bus\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_tree(bad)


def test_shipped_configs_load():
    from pathlib import Path

    from common.supervisor import UpConfig

    for f in sorted((Path(__file__).parent.parent / "deploy").glob("*.toml")):
        tree = load_tree(f, environ={})
        section(tree, "bus", BusConfig, str(f))
        section(tree, "up", UpConfig, str(f))
