"""Issue 17 finding 1: `telehaptic slave` and `telehaptic master` printed nothing. Started
by hand, as the README's two-machine commands (here on loopback), they now say what they
do and end by themselves; -v adds a line a second, -q leaves warnings only."""

import json
import socket
import subprocess
import sys


def _port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_roles_say_what_they_do_and_end_by_themselves(tmp_path):
    port, exe = _port(), [sys.executable, "-m", "telehaptic"]
    common = ["--map", "map1", "--session", f"talk-{port}", "--time-limit", "6"]
    slave = subprocess.Popen(
        [*exe, "slave", *common, "-v", "--listen", f"tcp/127.0.0.1:{port}", "--report", str(tmp_path / "s.json")],
        stderr=subprocess.PIPE,
        text=True,
    )
    master = subprocess.Popen(
        [*exe, "master", *common, "--connect", f"tcp/127.0.0.1:{port}", "--report", str(tmp_path / "m.json")],
        stderr=subprocess.PIPE,
        text=True,
    )
    quiet = subprocess.run(  # a second master, quiet: no slave for it (its own session)
        [*exe, "master", "-q", "--map", "map1", "--session", "nobody", "--set", "transport.peer_timeout_s=1"]
        + ["--connect", f"tcp/127.0.0.1:{_port()}"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    s_err, m_err = slave.communicate(timeout=90)[1], master.communicate(timeout=90)[1]
    assert slave.returncode == 0 and master.returncode == 0, (s_err, m_err)
    for line in (
        f"telehaptic slave: listening on tcp/127.0.0.1:{port}: session 'talk-{port}', map1",
        "telehaptic slave: the master is here and agrees",
        "telehaptic slave: the master's frames arrive; the session runs (round trip",
        "telehaptic slave: t 3 s: ",
        "telehaptic slave: session ended: time limit after 6.0 s",
    ):
        assert line in s_err, (line, s_err)
    for line in (
        f"telehaptic master: dialling tcp/127.0.0.1:{port}",
        "telehaptic master: the slave's frames arrive",
        "telehaptic master: session ended: slave ended (time limit)",
    ):
        assert line in m_err, (line, m_err)
    assert " t 3 s: " not in m_err  # a line a second only with -v
    # -q: only what went wrong, in one line
    said = quiet.stderr.strip().splitlines()
    assert quiet.returncode == 1 and len(said) == 1, quiet.stderr
    assert said[0].startswith("telehaptic master: no slave appeared within 1 s on session 'nobody': "), said
    assert "nothing of this pairing answers at tls/127.0.0.1:" in said[0], said  # and why

    # the two reports joined as `run` joins them: its table, and the summary JSON
    joined = subprocess.run(
        [*exe, "report", str(tmp_path / "s.json"), str(tmp_path / "m.json"), "--map", "map1", "--time-limit", "6"]
        + ["--json", str(tmp_path / "summary.json")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert joined.returncode == 0 and "map1 prf seed 0: timed out after 6.00 s" in joined.stdout, joined
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["time_s"] == 6.0 and summary["streams"]["m2s_wave"]["samples"] > 0
    assert summary["transparency_rmse_n"] is not None  # the master's side is in it
    from tests.app.test_contract_keys import documented_keys, summary_keys

    # docs/contract.md "Every key", exactly: no relay report, so no `wire`; nothing of run's own
    want = {k for k in documented_keys("run", run_only=False) if not k.startswith("wire.")}
    assert summary_keys(summary) == want, sorted(summary_keys(summary) ^ want)
    # the reports name their session: without options the same summary, with another one refused
    bare = subprocess.run(
        [*exe, "report", str(tmp_path / "s.json"), str(tmp_path / "m.json"), "--json", "-"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bare.returncode == 0 and json.loads(bare.stdout) == summary, bare.stderr
    assert (summary["deadband"], summary["profile"], summary["transport"]) == ("none", "default", "tcp")
    mislabel = subprocess.run(
        [*exe, "report", str(tmp_path / "s.json"), "--deadband", "relative:0.2"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert mislabel.returncode == 2 and mislabel.stderr.count("\n") == 1, mislabel.stderr
    assert "--deadband relative:0.2 sets deadband.kind = 'relative', but the reports' session ran 'none'" in (
        mislabel.stderr
    )
    for wrong in (["--seed", "0", "--map", "map2"], ["--profile", "thesis"], ["--set", "prf.a_max=2.5"]):
        r = subprocess.run(
            [*exe, "report", str(tmp_path / "s.json"), *wrong], capture_output=True, text=True, timeout=60
        )
        assert r.returncode == 2 and "but the reports' session ran" in r.stderr, (wrong, r.stderr)
    # the files in the wrong order: one line, exit 2
    wrong = subprocess.run([*exe, "report", str(tmp_path / "m.json")], capture_output=True, text=True, timeout=60)
    assert wrong.returncode == 2 and wrong.stderr.count("\n") == 1 and "not a slave's report" in wrong.stderr
