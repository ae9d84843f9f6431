"""The router's checked-in ACL is generated from the stream and role tables, and says what
docs/architecture.md ("Access control") asks."""

from __future__ import annotations

from pathlib import Path

from common import streams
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
    names = [
        s.name
        for s in (streams.HAND_INTENT, streams.JOINT_TARGET, streams.ROBOT_STATE, streams.PROSTHESIS_STATE)
    ]
    owners = {k: [u for u, exprs in puts.items() if f"myolink/default/{k}" in exprs] for k in names}
    assert owners == {"hand/intent": ["hand_tracker"], "arm/joint_target": ["arm_tracker"],
                      "robot/state": ["robot"], "prosthesis/state": ["prosthesis"]}  # fmt: skip
    assert acl["default_permission"] == "deny"
    assert {s["id"] for s in acl["subjects"]} == set(ROLES)


def test_the_recorder_may_ask_only_for_clocks():
    acl = acl_config()
    asks = [r["key_exprs"] for r in acl["rules"] if r["id"] == "recorder:ask_ctl"]
    assert asks == [["myolink/default/ctl/*/clock"]]


def test_every_rule_names_its_rig_and_a_token_only_its_own_name():
    acl = acl_config("lab1")
    assert all(k.startswith("myolink/lab1/") for r in acl["rules"] for k in r["key_exprs"])
    tokens = {r["id"].split(":")[0]: r["key_exprs"] for r in acl["rules"]
              if r["flows"] == ["ingress"] and r["messages"] == ["liveliness_token"]}  # fmt: skip
    assert tokens["robot"] == ["myolink/lab1/alive/robot"] and tokens["prosthesis"] == [
        "myolink/lab1/alive/prosthesis"
    ]


def test_the_rules_bind_each_user_to_its_certificate_unless_mutual_tls_is_off(tmp_path):
    import json

    from common.router import router_config
    from common.security import init_credentials

    init_credentials(tmp_path, ["localhost"], users=["robot"], days=1)
    for mtls in (True, False):
        conf = router_config("deploy/zenoh/router.json5", ["tls/127.0.0.1:0"], str(tmp_path), mtls=mtls)
        subjects = json.loads(conf.get_json("access_control"))["subjects"]
        robot = next(s for s in subjects if s["id"] == "robot")
        assert robot["usernames"] == ["robot"]
        assert robot.get("cert_common_names") == (["robot"] if mtls else None), (mtls, robot)


def test_for_several_rigs_each_user_is_a_service_on_one_rig_with_rights_there_only():
    from common.security import rig_user

    acl = acl_config(rigs=["lab1", "lab2"])
    subjects = {s["id"]: s for s in acl["subjects"]}
    assert set(subjects) == {rig_user(u, r) for r in ("lab1", "lab2") for u in ROLES}
    assert (
        subjects["robot@lab2"]["usernames"] == ["robot@lab2"] == subjects["robot@lab2"]["cert_common_names"]
    )
    rules = {r["id"]: r for r in acl["rules"]}
    assert len(rules) == len(acl["rules"]), "rule ids are unique across rigs"
    for policy in acl["policies"]:
        rig = policy["id"].split("@")[1]
        assert all(
            k.startswith(f"myolink/{rig}/") for rid in policy["rules"] for k in rules[rid]["key_exprs"]
        )
    # the roles' rights are the single-rig ones, rig by rig
    one = {r["id"]: r["key_exprs"] for r in acl_config("lab2")["rules"]}
    assert {rid.replace("@lab2", ""): r["key_exprs"] for rid, r in rules.items() if "@lab2:" in rid} == one
