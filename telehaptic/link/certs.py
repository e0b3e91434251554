"""`telehaptic certs DIR`: the files a secured session needs, made with openssl.

    DIR/ca.pem, ca.key                 a private CA (keep ca.key off the robots)
    DIR/slave.pem, slave.key           the slave's certificate (CN slave)
    DIR/master.pem, master.key         the master's (CN master)
    DIR/users.txt                      user:password lines for both roles (random passwords)
    DIR/security.toml                  [security] with TLS, user/password and access control on

Certificates carry subjectAltName localhost, 127.0.0.1 and every --host given
(the slave's address as the master dials it: TLS checks the name). Keys are
written 0600. Use with `--config DIR/security.toml`.
"""

from __future__ import annotations

import ipaddress
import os
import secrets
import subprocess
from pathlib import Path

from telehaptic.common.errors import ConfigError

DAYS = 825


def _openssl(*args: str, cwd: Path) -> None:
    try:
        r = subprocess.run(["openssl", *args], cwd=cwd, capture_output=True, text=True, timeout=60)
    except FileNotFoundError:
        raise ConfigError("certs: openssl is not installed (apt-get install openssl)") from None
    if r.returncode != 0:
        raise ConfigError(f"certs: openssl {args[0]} failed: {r.stderr.strip().splitlines()[-1] if r.stderr else '?'}")


def _san(hosts: list[str]) -> str:
    names = ["DNS:localhost", "IP:127.0.0.1"]
    for h in hosts:
        try:
            ipaddress.ip_address(h)
            names.append(f"IP:{h}")
        except ValueError:
            names.append(f"DNS:{h}")
    return ",".join(dict.fromkeys(names))


def make_certs(out: Path, hosts: list[str]) -> Path:
    """Write the files above into `out` (made if missing; existing files are not overwritten)."""
    out.mkdir(parents=True, exist_ok=True)
    existing = [n for n in ("ca.pem", "slave.pem", "master.pem", "users.txt", "security.toml") if (out / n).exists()]
    if existing:
        raise ConfigError(f"certs: {out} already holds {', '.join(existing)}; choose an empty folder")
    make_ca_and_roles(out, hosts)
    users = out / "users.txt"
    users.write_text("".join(f"{role}:{secrets.token_urlsafe(18)}\n" for role in ("slave", "master")))
    os.chmod(users, 0o600)
    return _write_security_toml(out)


def make_ca_and_roles(out: Path, hosts: list[str]) -> None:
    """ca.pem and ca.key, and for each role ROLE.pem signed by it and ROLE.key, in `out`
    (keys 0600): P-256 keys, the certificates' names as the module says."""
    new_key = "-newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes".split()
    ca = ["-keyout", "ca.key", "-out", "ca.pem", "-days", str(DAYS), "-subj", "/CN=telehaptic CA"]
    _openssl("req", "-x509", *new_key, *ca, cwd=out)
    ext = out / "ext.cnf"
    ext.write_text(
        f"subjectAltName={_san(hosts)}\nbasicConstraints=CA:FALSE\n"
        "keyUsage=digitalSignature,keyEncipherment\nextendedKeyUsage=serverAuth,clientAuth\n"
    )
    for role in ("slave", "master"):  # each role's key and certificate, signed by the CA
        _openssl("req", *new_key, "-keyout", f"{role}.key", "-out", f"{role}.csr", "-subj", f"/CN={role}", cwd=out)
        sign = ["-in", f"{role}.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial", "-out", f"{role}.pem"]
        _openssl("x509", "-req", *sign, "-days", str(DAYS), "-extfile", "ext.cnf", cwd=out)
        (out / f"{role}.csr").unlink()
    ext.unlink()
    for name in ("ca.key", "slave.key", "master.key"):
        os.chmod(out / name, 0o600)


def _write_security_toml(out: Path) -> Path:
    """The [security] section naming the files just made (absolute paths: any folder can use it)."""
    d = out.resolve()
    cfg = out / "security.toml"
    cfg.write_text(
        "# made by `telehaptic certs`; use with --config\n[security]\ntls = true\n"
        f'ca_cert = "{d / "ca.pem"}"\n'
        f'slave_cert = "{d / "slave.pem"}"\nslave_key = "{d / "slave.key"}"\n'
        f'master_cert = "{d / "master.pem"}"\nmaster_key = "{d / "master.key"}"\n'
        f'auth = true\nusers_file = "{d / "users.txt"}"\nacl = true\n'
    )
    return cfg
