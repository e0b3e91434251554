"""A session's Zenoh security (docs/security.md): by default a pairing (telehaptic.link.pairing)
gives both roles mutual TLS and access control by the peer's certificate name; the
[security] section's own files (`telehaptic certs`) do the same with user and password
too; `--insecure` turns it off and says so. A setting that cannot work is refused in one
line before anything starts."""

from __future__ import annotations

import base64
import json
from dataclasses import dataclass
from pathlib import Path

import zenoh

from telehaptic.common.config import SecurityConfig
from telehaptic.common.errors import ConfigError
from telehaptic.common.roles import PEER_OF
from telehaptic.link.endpoints import bare_endpoint, host_is_loopback, parse_endpoint
from telehaptic.link.pairing import Pairing, read_pairing, user_pairing

PAIRED = "paired"  # the default: a pairing file, or the user's own on loopback
CERTS = "certs"  # the [security] section's files (security.tls)
INSECURE = "insecure"  # --insecure: nothing encrypted, anyone who reaches a port joins
# QUIC carries Zenoh's reliable messages (declarations, the announcement, the end) on its
# streams and best-effort ones (the frames) as datagrams: UDP's way with frames, and a
# start that loss and reordering cannot break (docs/security.md)
QUIC_MIXED = "mixed_rel=1"


@dataclass(frozen=True)
class LinkSecurity:
    """How one role's Zenoh session is secured: `kind` (PAIRED, CERTS or INSECURE) and, when
    paired, the pairing."""

    kind: str
    pairing: Pairing | None = None


def link_security(
    role: str, endpoints: list[str], sec: SecurityConfig, pair_file: str | None, insecure: bool
) -> LinkSecurity:
    """The role's security, from its options and the [security] section: --insecure, the
    section's own files, --pair FILE, or on loopback the user's own pairing. Anything off
    this machine without credentials is refused in one line naming the pairing command."""
    if sec.tls and (insecure or pair_file):
        raise ConfigError(f"{'--insecure' if insecure else '--pair'}: not with security.tls (the section's files)")
    if insecure:
        return LinkSecurity(INSECURE)
    if sec.tls:
        return LinkSecurity(CERTS)
    if pair_file:
        return LinkSecurity(PAIRED, read_pairing(Path(pair_file)))
    away = [ep for ep in endpoints if not is_loopback(ep)]
    if away:
        raise ConfigError(
            f"{role}: {away[0]} reaches beyond this machine, and nothing secures it: make the session's "
            "credentials with `telehaptic pair FILE`, copy FILE to the other host and give both roles "
            "--pair FILE (or --insecure, and anyone who reaches the port can drive)"
        )
    return LinkSecurity(PAIRED, user_pairing())


def is_loopback(endpoint: str) -> bool:
    """Whether an endpoint's host is this machine only (127.0.0.0/8, ::1, localhost)."""
    return host_is_loopback(parse_endpoint(bare_endpoint(endpoint), ("tcp", "udp", "tls", "quic"))[1])


def secured_endpoint(endpoint: str) -> str:
    """A paired role's endpoint: `tcp/` spoken as TLS, `udp/` as QUIC, on the same port."""
    proto, _, rest = endpoint.partition("/")
    if proto == "tcp":
        return f"tls/{rest}"
    if proto == "udp":
        return f"quic/{rest}?{QUIC_MIXED}"
    return endpoint


def apply_pairing(c: zenoh.Config, pairing: Pairing, role: str) -> None:
    """Mutual TLS with the pairing's own CA, and access control by certificate name. The
    name of the dialled host is not checked: the CA is this pairing's alone and has signed
    two certificates only, so a peer that shows one is one of the two roles whatever its
    address (and a slave on any address needs no certificate made for it)."""

    def b64(text: str) -> str:
        return base64.b64encode(text.encode()).decode()

    tls = {
        "root_ca_certificate_base64": b64(pairing.ca_cert),
        "listen_certificate_base64": b64(pairing.cert(role)),
        "listen_private_key_base64": b64(pairing.key(role)),
        "connect_certificate_base64": b64(pairing.cert(role)),
        "connect_private_key_base64": b64(pairing.key(role)),
        "enable_mtls": True,
        "verify_name_on_connect": False,
    }
    c.insert_json5("transport/link/tls", json.dumps(tls))
    c.insert_json5("access_control", json.dumps(acl_rules(role)))


def _read_password(users_file: str, user: str) -> str:
    try:
        lines = Path(users_file).read_text().splitlines()
    except OSError as exc:
        raise ConfigError(f"security.users_file {users_file}: {exc.strerror}") from None
    for line in lines:
        name, sep, password = line.partition(":")
        if sep and name.strip() == user:
            return password.strip()
    raise ConfigError(f"security.users_file {users_file}: no line for user '{user}'")


def acl_rules(role: str) -> dict:
    """Access control of one role's node: the peer, known by the common name of the
    certificate it showed (mutual TLS: both ends see it; a user name is only seen by
    the end that was dialled), may publish only on its own direction's keys;
    declarations and liveliness, which both sides need, are allowed on
    telehaptic/**; anything else, and anyone else, is denied."""
    peer = PEER_OF[role]
    theirs = "m2s" if peer == "master" else "s2m"
    ours = "s2m" if theirs == "m2s" else "m2s"
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": [
            {
                "id": "peer-publishes",
                "messages": ["put"],
                "flows": ["ingress"],
                "permission": "allow",
                "key_exprs": [f"telehaptic/*/{theirs}/**"],
            },
            {
                "id": "we-publish",
                "messages": ["put"],
                "flows": ["egress"],
                "permission": "allow",
                "key_exprs": [f"telehaptic/*/{ours}/**"],
            },
            {
                "id": "declarations",
                "messages": [
                    "declare_subscriber",
                    "liveliness_token",
                    "declare_liveliness_subscriber",
                    "liveliness_query",
                    "declare_queryable",
                    "query",
                    "reply",
                ],
                "flows": ["ingress", "egress"],
                "permission": "allow",
                "key_exprs": ["telehaptic/**"],
            },
        ],
        "subjects": [{"id": "peer", "cert_common_names": [peer]}],
        "policies": [
            {"id": "peer-policy", "rules": ["peer-publishes", "we-publish", "declarations"], "subjects": ["peer"]}
        ],
    }


def check_security(sec: SecurityConfig, role: str) -> None:
    """Refuse, with one line, a security section that cannot work for this role."""
    if sec.acl and not sec.tls:
        raise ConfigError("security.acl needs security.tls: access control goes by the peer's certificate name")
    need = []
    if sec.tls:
        need += [
            ("ca_cert", sec.ca_cert),
            (f"{role}_cert", getattr(sec, f"{role}_cert")),
            (f"{role}_key", getattr(sec, f"{role}_key")),
        ]
    if sec.auth:
        need.append(("users_file", sec.users_file))
    for name, path in need:
        if not path:
            raise ConfigError(
                f"security.{name}: needed for security.{'tls' if name != 'users_file' else 'auth'}"
                " (`telehaptic certs DIR` makes the files)"
            )
        if not Path(path).is_file():
            raise ConfigError(f"security.{name} = {path!r}: no such file")
    if sec.auth:
        _read_password(sec.users_file, role)


def apply_security(c: zenoh.Config, sec: SecurityConfig | None, role: str, link: LinkSecurity | None = None) -> None:
    """A pairing's mutual TLS and access control, or TLS (mutual), user/password and access
    control as the [security] section says, or nothing (insecure, or a test's bare session)."""
    if link is not None and link.pairing is not None:
        apply_pairing(c, link.pairing, role)
        return
    if sec is None or (link is not None and link.kind == INSECURE):
        return
    check_security(sec, role)
    if sec.tls:
        cert, keyf = getattr(sec, f"{role}_cert"), getattr(sec, f"{role}_key")
        for name, value in (
            ("root_ca_certificate", sec.ca_cert),
            ("listen_certificate", cert),
            ("listen_private_key", keyf),
            ("connect_certificate", cert),
            ("connect_private_key", keyf),
        ):
            c.insert_json5(f"transport/link/tls/{name}", json.dumps(str(Path(value).resolve())))
        c.insert_json5("transport/link/tls/enable_mtls", "true")
        c.insert_json5("transport/link/tls/verify_name_on_connect", "true")
    if sec.auth:
        c.insert_json5("transport/auth/usrpwd/user", json.dumps(role))
        c.insert_json5("transport/auth/usrpwd/password", json.dumps(_read_password(sec.users_file, role)))
        c.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(str(Path(sec.users_file).resolve())))
    if sec.acl:
        c.insert_json5("access_control", json.dumps(acl_rules(role)))
