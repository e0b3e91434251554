"""The relay's control port takes commands from its owner only (issue 15 finding 11: any
local user could set the link's delay): a shared secret on TCP, the file mode on a Unix
socket."""

from __future__ import annotations

import os
import socket
import stat
import threading

import pytest

from telehaptic.common.errors import ConfigError
from telehaptic.netem.control import control, serve_control, serve_control_unix
from telehaptic.netem.model import LinkParams
from telehaptic.netem.relay import Relay
from telehaptic.run.netem_role import _control_address, load_or_make_secret
from tests.waiting import wait_until


@pytest.fixture
def relay():
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    r = Relay("udp", ("127.0.0.1", 0), sink.getsockname(), {"m2s": LinkParams(), "s2m": LinkParams()}).start()
    stop = threading.Event()
    yield r, stop
    stop.set()
    r.close()
    sink.close()


def test_a_tcp_control_port_with_a_secret_obeys_only_its_holder(relay):
    r, stop = relay
    srv = serve_control(r, "127.0.0.1", 0, stop, secret="s" * 43)
    port = srv.getsockname()[1]
    try:
        for wrong in (None, "t" * 43, "s" * 42):
            reply = control(port, {"set": "both", "delay_ms": 2500}, secret=wrong)
            assert reply["ok"] is False and "secret" in reply["error"], reply
        assert control(port, {"secret": 7, "stats": True})["ok"] is False  # not text
        assert r.stats()["m2s"]["delay_ms"] == 0.0 and r.stats()["control_refused"] == 4
        assert control(port, {"set": "both", "delay_ms": 250}, secret="s" * 43) == {"ok": True}
        assert control(port, {"stats": True}, secret="s" * 43)["m2s"]["delay_ms"] == pytest.approx(250.0)
        with socket.create_connection(("127.0.0.1", port), timeout=2) as s, s.makefile("rw") as fh:
            fh.write('{"stats": true}\n{"stats": true}\n')  # a refused command ends its connection
            fh.flush()
            assert '"ok": false' in fh.readline() and fh.readline() == ""
    finally:
        srv.close()


def test_a_unix_control_socket_is_its_owners_only(relay, tmp_path):
    r, stop = relay
    path = str(tmp_path / "relay.sock")
    (tmp_path / "relay.sock").write_text("")  # not a socket: refused, not replaced
    with pytest.raises(FileExistsError):
        serve_control_unix(r, path, stop)
    os.unlink(path)
    srv = serve_control_unix(r, path, stop)
    try:
        assert stat.S_ISSOCK(os.stat(path).st_mode) and stat.S_IMODE(os.stat(path).st_mode) == 0o600
        assert control(f"unix:{path}", {"set": "m2s", "outage": True}) == {"ok": True}
        assert r.stats()["m2s"]["outage"] is True
        # a second relay on the same path: refused while this one serves it (it took it over)
        with pytest.raises(FileExistsError, match="another relay serves it"):
            serve_control_unix(r, path, stop)
        assert control(f"unix:{path}", {"stats": True})["m2s"]["outage"] is True  # still this one's
    finally:
        srv.close()

    def gone():  # the listener ends with its accept loop's next wake-up (0.2 s)
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as probe:
            return probe.connect_ex(path) != 0

    wait_until(gone, 5.0, "the first relay's socket closed")
    again = serve_control_unix(r, path, stop)  # a stale socket file from a relay gone is replaced
    again.close()


@pytest.mark.parametrize("command", [{}, {"set": "m2s"}])
def test_a_command_that_changes_nothing_is_an_error(relay, command):
    r, stop = relay
    srv = serve_control(r, "127.0.0.1", 0, stop, secret="s" * 43)
    try:
        reply = control(srv.getsockname()[1], command, secret="s" * 43)
        assert reply["ok"] is False and "nothing to change" in reply["error"], reply
    finally:
        srv.close()


def test_a_secret_file_is_made_once_and_must_be_its_owners(tmp_path, capsys):
    path = tmp_path / "control.secret"
    made = load_or_make_secret(str(path))
    assert (
        stat.S_IMODE(path.stat().st_mode) == 0o600
        and len(made) >= 40
        and "new control secret" in capsys.readouterr().err
    )
    assert load_or_make_secret(str(path)) == made  # read, not made again
    path.chmod(0o640)
    with pytest.raises(ConfigError, match="others may read it .mode 0640.; chmod 600"):
        load_or_make_secret(str(path))
    short = tmp_path / "short"
    short.write_text("abc\n")
    short.chmod(0o600)
    with pytest.raises(ConfigError, match="at least 16 characters"):
        load_or_make_secret(str(short))
    with pytest.raises(ConfigError, match="not a regular file"):
        load_or_make_secret(str(tmp_path))
    with pytest.raises(ConfigError, match="cannot make it"):
        load_or_make_secret(str(tmp_path / "no" / "such"))


@pytest.mark.parametrize(
    "text, secret_file, message",
    [
        ("127.0.0.1:7449", None, "give --control-secret-file FILE"),
        ("0.0.0.0:7449", None, "anyone who can reach it"),
        ("unix:", None, "a socket path of 1 to 107 bytes"),
        ("unix:/" + "x" * 107, None, "a socket path of 1 to 107 bytes"),
        ("unix:/tmp/r.sock", "s.secret", "not with unix:PATH"),
        ("localhost:", "s.secret", "expected unix:PATH or HOST:PORT"),
    ],
)
def test_a_control_address_that_would_be_open_or_cannot_work_is_refused(text, secret_file, message):
    with pytest.raises(ConfigError, match=message):
        _control_address(text, secret_file)


def test_a_control_address_parses():
    assert _control_address("unix:/run/relay.sock", None) == "/run/relay.sock"
    assert _control_address(":7449", "s.secret") == ("127.0.0.1", 7449)
    assert _control_address("0.0.0.0:7449", "s.secret") == ("0.0.0.0", 7449)


def test_end_when_idle_waits_for_a_session_and_then_for_quiet():
    """--end-when-idle S: not before anything was carried, not while keep-alives flow,
    and S seconds after the last packet (what ends the compose topology)."""
    from telehaptic.run.netem_role import IdleWatch

    watch = IdleWatch(5.0)
    assert not watch.ended(0, 0.0) and not watch.ended(0, 100.0)  # nothing carried yet: waits
    assert not watch.ended(10, 101.0) and not watch.ended(10, 105.9)
    assert not watch.ended(11, 106.0)  # a keep-alive: quiet starts again
    assert not watch.ended(11, 110.9) and watch.ended(11, 111.0)
    assert not IdleWatch(None).ended(11, 1e9)  # not asked: runs until stopped
