"""A session's credentials in one file (docs/security.md): `telehaptic pair FILE` makes it,
the other host gets a copy, and both roles take it with `--pair FILE`.

The file is TOML, mode 0600: a private CA made for this pairing alone (its key is thrown
away once it has signed), and for each role a certificate (common name `slave` or
`master`) and its key. Both roles speak Zenoh over mutual TLS with it (TLS over TCP, QUIC
over UDP: telehaptic.link.security), and each side's access control lets only the other
role's certificate publish in its direction. Whoever holds the file can join the session:
it is the secret, like an SSH private key. `fingerprint` (16 hex digits of the CA's
SHA-256) is printed by both roles, so that two hosts can see they hold the same file.

Roles on loopback without `--pair` share the user's own pairing (made on first use, in
the user's state folder, 0600): another user of the machine cannot read it, so cannot
join; `telehaptic run` makes a fresh one per run, in its run folder."""

from __future__ import annotations

import hashlib
import os
import tempfile
import tomllib
from dataclasses import dataclass
from pathlib import Path

from telehaptic.common.errors import ConfigError
from telehaptic.link.certs import make_ca_and_roles

ROLES = ("slave", "master")
FIELDS = ("ca_cert", "slave_cert", "slave_key", "master_cert", "master_key")
HEADER = (
    "# telehaptic pairing: the credentials of a slave and a master (`telehaptic pair`).\n"
    "# Whoever holds this file can drive the robot: keep it mode 0600; copy it only to the\n"
    "# other role's host (scp -p keeps the mode); give both roles --pair FILE.\n"
)


@dataclass(frozen=True)
class Pairing:
    """The PEM texts of one pairing."""

    ca_cert: str
    slave_cert: str
    slave_key: str
    master_cert: str
    master_key: str
    source: str  # the file it was read from

    def cert(self, role: str) -> str:
        return self.slave_cert if role == "slave" else self.master_cert

    def key(self, role: str) -> str:
        return self.slave_key if role == "slave" else self.master_key

    @property
    def fingerprint(self) -> str:
        return hashlib.sha256(self.ca_cert.encode()).hexdigest()[:16]


def _toml_text(pems: dict[str, str]) -> str:
    body = "".join(f'{name} = """\n{pems[name].strip()}\n"""\n' for name in FIELDS)
    return HEADER + "[pairing]\n" + body


def _link_new(path: Path, text: str) -> bool:
    """Write `text` to `path`, mode 0600, whole or not at all; False when `path` exists."""
    fd, tmp = tempfile.mkstemp(prefix=".pair-", dir=path.parent)  # mkstemp: mode 0600
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        try:
            os.link(tmp, path)  # atomic, and never over an existing file
        except FileExistsError:
            return False
        return True
    finally:
        os.unlink(tmp)


def make_pairing(path: Path) -> Pairing:
    """A new pairing written to `path` (which must not exist); its folder is made if missing."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.exists():
        raise ConfigError(f"pair: {path} exists; a pairing is never overwritten (choose another name)")
    with tempfile.TemporaryDirectory(prefix="telehaptic-pair-") as work:
        folder = Path(work)
        make_ca_and_roles(folder, [])
        pems = {"ca_cert": (folder / "ca.pem").read_text()}
        for role in ROLES:
            pems[f"{role}_cert"] = (folder / f"{role}.pem").read_text()
            pems[f"{role}_key"] = (folder / f"{role}.key").read_text()
    if not _link_new(path, _toml_text(pems)):
        raise ConfigError(f"pair: {path} exists; a pairing is never overwritten (choose another name)")
    return read_pairing(path)


def read_pairing(path: Path) -> Pairing:
    """The pairing in `path`, or one line saying what is wrong with the file."""
    try:
        mode = path.stat().st_mode
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"--pair {path}: no such file (`telehaptic pair {path}` makes one)") from None
    except OSError as exc:
        raise ConfigError(f"--pair {path}: {exc.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError):
        raise ConfigError(f"--pair {path}: not a pairing file (`telehaptic pair` makes them)") from None
    if mode & 0o077:
        raise ConfigError(f"--pair {path}: readable by others (mode {mode & 0o777:04o}); chmod 600 {path}")
    section = data.get("pairing")
    if not isinstance(section, dict) or not all(isinstance(section.get(n), str) for n in FIELDS):
        raise ConfigError(f"--pair {path}: not a pairing file (needs [pairing] with {', '.join(FIELDS)})")
    pems = {n: section[n].strip() + "\n" for n in FIELDS}
    for name, text in pems.items():
        kind = "PRIVATE KEY" if name.endswith("_key") else "CERTIFICATE"
        if not text.startswith("-----BEGIN ") or f"{kind}-----" not in text:
            raise ConfigError(f"--pair {path}: {name} is not a PEM {kind.lower()}")
    return Pairing(**pems, source=str(path))


def user_pairing_path() -> Path:
    """The user's own pairing for roles on loopback: $XDG_STATE_HOME/telehaptic/loopback.pair."""
    state = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(state) / "telehaptic" / "loopback.pair"


def user_pairing() -> Pairing:
    """The user's own pairing, made on first use (two roles starting at once make one: the
    second to finish reads the first's)."""
    path = user_pairing_path()
    if not path.exists():
        try:
            path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
            make_pairing(path)
        except ConfigError:
            pass  # another role made it first
        except OSError as exc:
            raise ConfigError(
                f"cannot keep this user's loopback pairing in {path.parent} ({exc.strerror}): "
                "give both roles --pair FILE (`telehaptic pair FILE`), or --insecure"
            ) from None
    return read_pairing(path)


DASK_FILES = ("ca.pem", "cluster.pem", "client.pem")


def write_dask_files(pairing: Pairing, folder: Path) -> None:
    """A Dask cluster's TLS files from the pairing (docs/sweeps.md): the CA, `cluster.pem`
    (the slave's certificate and key: the scheduler and its workers) and `client.pem` (the
    master's: `experiment --cluster tls://`, which reads them from the pairing itself). Mode
    0600, each whole or not at all; existing ones are replaced (they are the pairing's)."""
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    texts = (pairing.ca_cert, pairing.slave_cert + pairing.slave_key, pairing.master_cert + pairing.master_key)
    for name, text in zip(DASK_FILES, texts, strict=True):
        fd, tmp = tempfile.mkstemp(prefix=f".{name}-", dir=folder)  # mkstemp: mode 0600
        try:
            with os.fdopen(fd, "w") as f:
                f.write(text)
            os.replace(tmp, folder / name)
        except BaseException:
            os.unlink(tmp)
            raise
