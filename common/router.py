"""`myolink router`: a zenoh router from the eclipse-zenoh package (no separate binary ships).

Starts from a zenoh json5 file (deploy/zenoh/router.json5 is the secure default: TLS endpoint,
user/password authentication, the ACL of common/security.py), then applies what the command
line says: listen endpoints, the credentials folder, mTLS. Multicast scouting stays off; the
admin space is on (read-only), but the ACL's default deny covers it too: an authenticated user
sees nothing under `@/**` unless a rule names it (none does).
"""

from __future__ import annotations

import json
import logging
import signal
import threading
from pathlib import Path

import zenoh

from common.errors import UserError
from common.security import DEFAULT_RIG, acl_config, has_rig_users, parse_rigs, router_settings

log = logging.getLogger("myolink.router")


def router_config(config_file: str | None, listen: list[str], credentials: str | None, mtls: bool = True,
                  acl: bool = True, rig: str | None = None) -> zenoh.Config:  # fmt: skip
    """`rig`: the rules are made for this rig from the tables now (default: the file's own, or
    the default rig's); `a,b,c`: for each of these rigs, with per-rig users (`security init --rigs`;
    credentials with such users get per-rig rules for one rig too)."""
    if config_file and not Path(config_file).exists():
        raise UserError(f"router config {config_file} not found")
    conf = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    conf.insert_json5("mode", '"router"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5(
        "adminspace", json.dumps({"enabled": True, "permissions": {"read": True, "write": False}})
    )
    if listen:
        conf.insert_json5("listen/endpoints", json.dumps(listen))
    if credentials:
        for path, value in router_settings(Path(credentials), mtls).items():
            conf.insert_json5(path, json.dumps(value))
        # without mutual TLS no certificate names its user: the rules are made anew, bound to
        # passwords only (the file's bind each user to its certificate too)
        if acl and (
            rig is not None or not mtls or not json.loads(conf.get_json("access_control")).get("enabled")
        ):
            rigs = parse_rigs(rig) if rig else None
            if rigs and not has_rig_users(Path(credentials)):
                if len(rigs) > 1:
                    raise UserError(
                        f"--rig {rig}: several rigs need per-rig users (security init --rigs {rig})"
                    )
                rigs = None  # one rig, its users the services' names
            acl = acl_config(rig or DEFAULT_RIG, bind_certificates=mtls, rigs=rigs)
            conf.insert_json5("access_control", json.dumps(acl))
        elif not acl:
            conf.insert_json5("access_control", json.dumps({"enabled": False}))
    elif any(e.startswith(("tls/", "quic/")) for e in json.loads(conf.get_json("listen/endpoints")) or []):
        raise UserError("a TLS endpoint needs --credentials DIR (myolink security init makes one)")
    return conf


def run_router(conf: zenoh.Config, stop: threading.Event | None = None, audit_period_s: float = 0.0) -> None:
    """Until SIGTERM/SIGINT (or `stop`). `audit_period_s` > 0: log denials and failed logins
    (common/router_audit.py), each kind's count every that many seconds."""
    stop = stop or threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    audit = None
    if audit_period_s > 0:
        from common.router_audit import RouterAudit

        audit = RouterAudit(audit_period_s)
        audit.start()
    try:
        session = zenoh.open(conf)
    except zenoh.ZError as e:
        raise UserError(f"router cannot start: {e}") from None
    try:
        log.info("router %s listening on %s%s", session.zid(), json.loads(conf.get_json("listen/endpoints")),
                 " (audit: denials and failed logins logged)" if audit else "")  # fmt: skip
        stop.wait()
    finally:
        session.close()
        if audit is not None:
            audit.stop()
