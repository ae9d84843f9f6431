"""The router's checked-in ACL is the role table's, and the role table says what DESIGN §6 asks."""

from __future__ import annotations

from pathlib import Path

from common import keys
from common.security import ROLES, acl_config, router_json5

REPO = Path(__file__).resolve().parent.parent


def test_checked_in_router_config_is_generated_from_the_role_table():
    assert (REPO / "deploy/zenoh/router.json5").read_text() == router_json5(), (
        "run: myolink security acl --write deploy/zenoh/router.json5"
    )


def test_only_the_owners_may_put_actuator_commands():
    acl = acl_config()
    puts = {}
    for r in acl["rules"]:
        if "put" in r["messages"] and r["flows"] == ["ingress"]:
            puts.setdefault(r["id"].split(":")[0], []).extend(r["key_exprs"])
    owners = {k: [u for u, exprs in puts.items() if f"myolink/*/{k}" in exprs]
              for k in (keys.HAND_INTENT, keys.JOINT_TARGET, keys.ROBOT_STATE, keys.PROSTHESIS_STATE)}  # fmt: skip
    assert owners == {keys.HAND_INTENT: ["hand_tracker"], keys.JOINT_TARGET: ["arm_tracker"],
                      keys.ROBOT_STATE: ["robot"], keys.PROSTHESIS_STATE: ["prosthesis"]}  # fmt: skip
    assert acl["default_permission"] == "deny"
    assert {s["id"] for s in acl["subjects"]} == set(ROLES)
