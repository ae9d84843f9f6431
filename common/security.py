"""Who may do what on a networked deployment, and the credentials that prove it.

The stream table (common/streams.py) says which role writes and reads each stream; ROLES adds
per zenoh username (a service's name) which control endpoints it answers or asks. `acl_config()` turns it into the
router's zenoh access-control block (default deny, so an authenticated user outside the table
can do nothing), `deploy/zenoh/router.json5` holds that block (a test keeps the two equal), and
`init_credentials()` makes a test CA, the router's certificate and one random password per user
with openssl, so no key is ever committed.

Threat model: the network between hosts is not trusted (TLS), anyone can reach the router's port
(user/password authentication), and a compromised or misconfigured service must not be able to
drive an actuator it does not own (ACL). Out of scope: a compromised router, denial of service.
"""

from __future__ import annotations

import secrets
import subprocess
from dataclasses import dataclass
from pathlib import Path

from common import keys, streams
from common.errors import UserError

DEFAULT_RIG = "default"


@dataclass(frozen=True)
class Role:
    """What a zenoh user (a service's name) may do beyond the streams the table gives it."""

    asks: tuple[str, ...] = ()  # control endpoints below ctl/ it may query: "*/clock", "**"
    answers_ctl: bool = True  # serves ctl/<own name>/**
    system: bool = True  # health, log and liveliness token of its own
    reads_everything: bool = False  # recorder, view: every stream of the table, each declared by its name
    watches_alive: bool = False  # may see every service's liveliness token (supervisor, recorder)


# Which streams a role publishes and subscribes come from the stream table (common/streams.py).
ROLES: dict[str, Role] = {
    "acquisition": Role(),
    "arm_tracker": Role(),
    "hand_tracker": Role(),
    "robot": Role(),
    "prosthesis": Role(),
    "trials": Role(),  # the online tests: targets out, robot state and hand intent in
    "actuator_stub": Role(),  # the scale study's stand-in for the robot: commands in, nothing out
    "recorder": Role(asks=("*/clock",), reads_everything=True, watches_alive=True),  # offsets for latency
    "view": Role(reads_everything=True),  # the Foxglove live view: watches, drives nothing
    "supervisor": Role(asks=("**",), answers_ctl=False, watches_alive=True),
    "ctl": Role(asks=("**",), answers_ctl=False),  # `myolink ctl`: the experimenter
}


def publishes(user: str) -> list[str]:
    return [s.name for s in streams.written_by(user)]


def subscribes(user: str, role: Role) -> list[str]:
    return (
        [s.name for s in streams.TABLE] if role.reads_everything else [s.name for s in streams.read_by(user)]
    )


RIG_USER_SEP = "@"  # never in a rig or service name (keys.check_chunk)


def rig_user(service: str, rig: str) -> str:
    """The zenoh username of `service` on rig `rig` where one router serves several rigs: each
    rig's services are users of their own, so one rig's acquisition cannot publish into another's."""
    return f"{service}{RIG_USER_SEP}{keys.check_chunk(rig)}"


def identity(credentials: Path, service: str, rig: str) -> str:
    """Whom `service` logs in as: its user on `rig` where the credentials have one (made with
    `security init --rigs`, for a router serving several rigs), else its own name."""
    per_rig = rig_user(service, rig)
    return per_rig if password_file(credentials, per_rig).exists() else service


def has_rig_users(credentials: Path) -> bool:
    """Whether `security init --rigs` made these credentials (users like `robot@lab1`)."""
    users = credentials / USERS_FILE
    return users.exists() and any(
        RIG_USER_SEP in line.split(":", 1)[0] for line in users.read_text().splitlines()
    )


def parse_rigs(text: str) -> list[str]:
    """`a,b,c` → the rigs, each a plain key chunk, no repeats."""
    rigs = [keys.check_chunk(r.strip()) for r in text.split(",") if r.strip()]
    if not rigs or len(set(rigs)) != len(rigs):
        raise UserError(f"rigs {text!r}: give distinct names, comma-separated")
    return rigs


def _rules_for(user: str, role: Role, rig: str, rule_prefix: str) -> list[dict]:
    """Every right of `user` on rig `rig` only: a key of another rig, or a wildcard reaching every
    rig (a declaration wider than a rule's key never matches it), is refused. Rule ids start with
    `rule_prefix` (the zenoh username: the service's name, or its per-rig user)."""
    rules: list[dict] = []
    prefix = rule_prefix

    def rule(what: str, flows: list[str], messages: list[str], names: list[str]) -> None:
        if names:
            rules.append({"id": f"{prefix}:{what}", "permission": "allow", "flows": flows,
                          "messages": messages, "key_exprs": [keys.key(rig, n) for n in names]})  # fmt: skip

    publish, subscribe = publishes(user), subscribes(user, role)
    rule("publish", ["ingress"], ["put"], publish)
    own_families = [s.name for s in streams.TABLE if s.writer == streams.EACH_SERVICE] if role.system else []
    # a client publisher sends only where it knows of a subscriber, so it sees the declarations
    # on what it publishes, and only those: nobody learns who listens to what elsewhere. (The
    # recorder and the supervisor declare per stream, by the table's names: a declaration
    # wider than a rule's key would match none.)
    rule("see_subscribers", ["egress"], ["declare_subscriber"], [*publish, *own_families])
    rule("subscribe", ["ingress"], ["declare_subscriber"], subscribe)
    rule("receive", ["egress"], ["put"], subscribe)
    if role.system:
        # its own member of every per-service family (health/<user>, log/<user>)
        rule(
            "health",
            ["ingress"],
            ["put"],
            [s.at(user).name for s in streams.TABLE if s.writer == streams.EACH_SERVICE],
        )
        # a token only under its own name: no one can keep a dead service looking alive
        rule("alive", ["ingress"], ["liveliness_token"], [keys.alive(user)])
    if role.watches_alive:
        rule("watch_alive", ["ingress"], ["declare_liveliness_subscriber", "liveliness_query"], ["alive/**"])
        rule("see_alive", ["egress"], ["liveliness_token", "reply"], ["alive/**"])
    if role.answers_ctl:
        rule("serve_ctl", ["ingress"], ["declare_queryable", "reply"], [f"ctl/{user}/**"])
        rule("get_ctl_queries", ["egress"], ["query"], [f"ctl/{user}/**"])
        # its own status, so a container's healthcheck can ask with the service's credentials
        rule("ask_own_ctl", ["ingress"], ["query"], [f"ctl/{user}/**"])
        rule("get_own_ctl_replies", ["egress"], ["reply"], [f"ctl/{user}/**"])
    asks = list(role.asks)
    if subscribe and not {"**", "*/clock"} & set(asks):
        asks.append("*/clock")  # the offsets that put the stamps it receives on its own clock
    asks = [f"ctl/{a}" for a in asks]
    rule("ask_ctl", ["ingress"], ["query"], asks)
    rule("get_ctl_replies", ["egress"], ["reply"], asks)
    return rules


def acl_config(
    rig: str = DEFAULT_RIG,
    roles: dict[str, Role] | None = None,
    bind_certificates: bool = True,
    rigs: list[str] | None = None,
) -> dict:
    """The zenoh `access_control` block for one rig: default deny, one subject and one policy per
    user. `bind_certificates` (mutual TLS): a user's subject is its name *and* a client
    certificate with that name as CN, so one service's password with another's certificate
    matches no subject and may do nothing. With `rigs` (one router for several rigs) the users are
    per rig (`rig_user`), each with its role's rights on its own rig's keys only."""
    roles = ROLES if roles is None else roles
    rules, subjects, policies = [], [], []
    for one_rig in rigs or [keys.check_chunk(rig)]:
        for service, role in roles.items():
            user = rig_user(service, one_rig) if rigs else service
            mine = _rules_for(service, role, one_rig, rule_prefix=user)
            rules += mine
            subject: dict = {"id": user, "usernames": [user]}
            if bind_certificates:
                subject["cert_common_names"] = [user]
            subjects.append(subject)
            policies.append({"id": user, "rules": [r["id"] for r in mine], "subjects": [user]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}  # fmt: skip


# -- credentials ----------------------------------------------------------------------------------
CA_FILE = "ca.pem"
ROUTER_CERT = "router.pem"
ROUTER_KEY = "router.key"
USERS_FILE = "users.txt"  # the router's user:password dictionary


def password_file(credentials: Path, user: str) -> Path:
    return credentials / "users" / f"{user}.password"


def client_cert_files(credentials: Path, user: str) -> tuple[Path, Path]:
    """A user's TLS client certificate and key (mTLS: the router accepts no connection without one)."""
    return credentials / "users" / f"{user}.pem", credentials / "users" / f"{user}.key"


def _openssl(*args: str) -> None:
    try:
        subprocess.run(["openssl", *args], check=True, capture_output=True)
    except FileNotFoundError:
        raise UserError("openssl is needed to make certificates (apt-get install openssl)") from None
    except subprocess.CalledProcessError as e:
        raise UserError(f"openssl {args[0]} failed: {e.stderr.decode(errors='replace').strip()}") from None


def init_credentials(
    out: Path,
    names: list[str],
    users: list[str] | None = None,
    days: int = 365,
    rigs: list[str] | None = None,
) -> dict:
    """A private CA, the router's certificate for `names` (DNS names or IPs), and per user a
    password and a client certificate (CN = the user) for mutual TLS. With `rigs`, the users are
    each service's user on each rig (`rig_user`), for one router serving them all."""
    if rigs:
        users = [rig_user(service, rig) for rig in rigs for service in (users or list(ROLES))]
    out.mkdir(parents=True, exist_ok=True)
    ca_key, ca = out / "ca.key", out / CA_FILE
    _openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", str(ca_key), "-out", str(ca),
             "-days", str(days), "-subj", "/CN=myolink-ca")  # fmt: skip
    san = ",".join(f"IP:{n}" if n.replace(".", "").isdigit() or ":" in n else f"DNS:{n}" for n in names)
    ext = out / "router.ext"
    ext.write_text(
        f"subjectAltName={san}\nbasicConstraints=CA:FALSE\nextendedKeyUsage=serverAuth,clientAuth\n"
    )
    csr = out / "router.csr"
    _openssl("req", "-newkey", "rsa:2048", "-nodes", "-keyout", str(out / ROUTER_KEY), "-out", str(csr),
             "-subj", "/CN=myolink-router")  # fmt: skip
    _openssl("x509", "-req", "-in", str(csr), "-CA", str(ca), "-CAkey", str(ca_key), "-CAcreateserial",
             "-out", str(out / ROUTER_CERT), "-days", str(days), "-extfile", str(ext))  # fmt: skip
    csr.unlink()
    client_ext = out / "client.ext"  # a v3 certificate: rustls refuses v1 ones
    client_ext.write_text(
        "basicConstraints=CA:FALSE\nkeyUsage=digitalSignature\nextendedKeyUsage=clientAuth\n"
    )
    lines = []
    for user in users or list(ROLES):
        pw = secrets.token_urlsafe(18)
        p = password_file(out, user)
        p.parent.mkdir(exist_ok=True)
        p.write_text(pw + "\n")
        p.chmod(0o600)
        lines.append(f"{user}:{pw}")
        cert, key = client_cert_files(out, user)
        csr = cert.with_suffix(".csr")
        _openssl("req", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes", "-keyout", str(key),
                 "-out", str(csr), "-subj", f"/CN={user}")  # fmt: skip
        _openssl("x509", "-req", "-in", str(csr), "-CA", str(ca), "-CAkey", str(ca_key), "-CAcreateserial",
                 "-out", str(cert), "-days", str(days), "-extfile", str(client_ext))  # fmt: skip
        csr.unlink()
        key.chmod(0o600)
    (out / USERS_FILE).write_text("\n".join(lines) + "\n")
    for secret in (ca_key, out / ROUTER_KEY, out / USERS_FILE):
        secret.chmod(0o600)
    return {"dir": str(out), "router_names": names, "users": users or list(ROLES)}


def bundle(credentials: Path, out: Path, users: list[str] | None = None, router: bool = False) -> list[str]:
    """Copy what one host needs, and nothing else, out of the folder `init_credentials` made: a
    services host gets `ca.pem` and its own users' password, certificate and key; the router
    host (`router=True`) gets `ca.pem`, its certificate and key and the password dictionary. The
    CA's key never leaves the folder it was made in. Returns the files written."""
    import shutil

    if router:
        names = [CA_FILE, ROUTER_CERT, ROUTER_KEY, USERS_FILE]
    elif users:
        names = [CA_FILE]
        for user in users:
            if not password_file(credentials, user).exists():
                raise UserError(f"no credentials for user {user!r} in {credentials}")
            names += [
                str(f.relative_to(credentials))
                for f in (password_file(credentials, user), *client_cert_files(credentials, user))
            ]
    else:
        raise UserError("say whose bundle: --users a,b (a services host) or --router")
    out.mkdir(parents=True, exist_ok=True)
    for name in names:
        src, dst = credentials / name, out / name
        if not src.exists():
            raise UserError(f"{src} is missing (myolink security init makes it)")
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dst)
    return names


def client_settings(credentials: Path, user: str) -> dict[str, object]:
    """zenoh config paths → values for a service that authenticates as `user` (TLS if a CA is there)."""
    pw = password_file(credentials, user)
    if not pw.exists():
        raise UserError(f"no password for user {user!r} in {credentials} (myolink security init makes them)")
    out: dict[str, object] = {"transport/auth/usrpwd/user": user,
                              "transport/auth/usrpwd/password": pw.read_text().strip()}  # fmt: skip
    if (credentials / CA_FILE).exists():
        out["transport/link/tls/root_ca_certificate"] = str(credentials / CA_FILE)
    cert, key = client_cert_files(credentials, user)
    if cert.exists() and key.exists():  # mutual TLS: this host proves itself before any password
        out["transport/link/tls/connect_certificate"] = str(cert)
        out["transport/link/tls/connect_private_key"] = str(key)
        out["transport/link/tls/enable_mtls"] = True
    return out


def router_settings(credentials: Path, mtls: bool = True) -> dict[str, object]:
    """zenoh config paths → values for the router: TLS endpoint keys, the user dictionary, and
    mutual TLS (on unless asked: a client then needs a certificate of our CA and a password)."""
    for f in (CA_FILE, ROUTER_CERT, ROUTER_KEY, USERS_FILE):
        if not (credentials / f).exists():
            raise UserError(f"{credentials / f} is missing (myolink security init makes it)")
    return {
        "transport/link/tls/root_ca_certificate": str(credentials / CA_FILE),
        "transport/link/tls/listen_certificate": str(credentials / ROUTER_CERT),
        "transport/link/tls/listen_private_key": str(credentials / ROUTER_KEY),
        "transport/link/tls/enable_mtls": mtls,
        "transport/auth/usrpwd/dictionary_file": str(credentials / USERS_FILE),
    }


def router_json5(rig: str = DEFAULT_RIG) -> str:
    """deploy/zenoh/router.json5: the secure router for rig `rig` (`myolink router --rig NAME`
    makes the rules for another at start); credentials' paths come from --credentials."""
    import json

    body = {
        "mode": "router",
        "listen": {"endpoints": ["tls/0.0.0.0:7447"]},
        "scouting": {"multicast": {"enabled": False}},
        "adminspace": {"enabled": True, "permissions": {"read": True, "write": False}},
        "access_control": acl_config(rig),
    }
    header = (f"// Generated by `myolink security acl --write deploy/zenoh/router.json5` for rig {rig!r} from\n"
              "// common/streams.py and common/security.py.\n"
              "// Run: myolink router --config deploy/zenoh/router.json5 --credentials DIR [--rig NAME]\n")  # fmt: skip
    return header + json.dumps(body, indent=2) + "\n"
