"""A secured session's Zenoh settings (docs/security.md): mutual TLS, user and password,
and access control by the peer's certificate name; a section that cannot work is refused
in one line before anything starts."""

from __future__ import annotations

import json
from pathlib import Path

import zenoh

from telehaptic.common.config import SecurityConfig
from telehaptic.common.errors import ConfigError
from telehaptic.common.ports import PEER_OF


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


def apply_security(c: zenoh.Config, sec: SecurityConfig | None, role: str) -> None:
    """TLS (mutual), user/password and access control, as the [security] section says."""
    if sec is None:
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
