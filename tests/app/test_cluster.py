"""`telehaptic experiment --cluster`: a real Dask scheduler and workers on loopback, a worker
killed mid-sweep, and the results byte for byte the local run's; what a client is told when
the scheduler is not there, when its workers run another version, or when it asks for
--jobs too."""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from telehaptic.experiments.experiment_file import load_experiment
from telehaptic.experiments.grid import read_done

pytestmark = pytest.mark.xdist_group("cluster")  # its scheduler and workers, one test at a time

DASK = str(Path(sys.executable).with_name("dask"))
GRID = (
    'name = "cluster"\n[[sets]]\nname = "a"\nruns = 6\nmaps = ["map1", "map2"]\nalgorithms = ["prf", "vfh"]\n'
    'delays_ms = [200.0]\ndeadbands = ["relative:0.2"]\ntime_limit_s = 20.0\n'
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cli(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "telehaptic", *args], capture_output=True, text=True, **kw)


class Cluster:
    """A `dask scheduler` and `dask worker`s on loopback, each its own process (no nanny: a
    killed worker stays dead)."""

    def __init__(self, tmp: Path, workers: int, preload: Path | None = None, tls: Path | None = None) -> None:
        """`tls`: the folder of `telehaptic pair FILE --dask DIR`'s files (else plain TCP)."""
        self.tls = tls
        self.address = f"{'tls' if tls else 'tcp'}://127.0.0.1:{_free_port()}"
        self.logs = tmp
        port = self.address.rsplit(":", 1)[1]
        self.scheduler = self._start("scheduler", "--host", "127.0.0.1", "--port", port)
        self.workers = [
            self._start(f"worker{i}", self.address, "--no-nanny", "--nthreads", "1", "--name", f"w{i}", preload=preload)
            for i in range(workers)
        ]

    def _start(self, name: str, *args: str, preload: Path | None = None) -> subprocess.Popen:
        cmd = [DASK, "scheduler" if name == "scheduler" else "worker", *args, "--no-dashboard"]
        if preload is not None:
            cmd += ["--preload", str(preload)]
        if self.tls is not None:
            cmd += ["--tls-ca-file", str(self.tls / "ca.pem"), "--tls-cert", str(self.tls / "cluster.pem")]
            cmd += ["--protocol", "tls"] if name == "scheduler" else []
        with open(self.logs / f"{name}.log", "w") as log:  # the process keeps its own copy
            return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)

    def wait_ready(self, workers: int, timeout_s: float = 60.0) -> None:
        from distributed import Client
        from distributed.security import Security

        security = None
        if self.tls is not None:
            ca, client_pem = str(self.tls / "ca.pem"), str(self.tls / "client.pem")
            security = Security(tls_ca_file=ca, tls_client_cert=client_pem, require_encryption=True)
        deadline = time.monotonic() + timeout_s
        with Client(self.address, timeout=timeout_s, security=security, set_as_default=False) as client:
            client.wait_for_workers(workers, timeout=max(1.0, deadline - time.monotonic()))

    def stop(self) -> None:
        for proc in [*self.workers, self.scheduler]:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)

    def log(self) -> str:
        return "\n".join(f"--- {p.name}\n{p.read_text()[-2000:]}" for p in sorted(self.logs.glob("*.log")))


@pytest.fixture
def cluster(tmp_path):
    logs = tmp_path / "logs"
    logs.mkdir()
    c = Cluster(logs, workers=2)
    try:
        c.wait_ready(2)
        yield c
    finally:
        c.stop()


def test_a_sweep_on_the_cluster_survives_a_killed_worker_and_client_and_is_the_local_runs_byte_for_byte(
    tmp_path, cluster
):
    grid = tmp_path / "g.toml"
    grid.write_text(GRID)
    tasks = load_experiment(grid).tasks
    local = _cli("experiment", str(grid), "--jobs", "2", "--out", str(tmp_path / "local"), "--no-figures")
    assert local.returncode == 0, local.stderr
    out = tmp_path / "cluster"
    cmd = [sys.executable, "-m", "telehaptic", "experiment", str(grid), "--cluster", cluster.address]
    proc = subprocess.Popen([*cmd, "--out", str(out), "--no-figures"], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(read_done(out / "results.jsonl")) < 4:
        time.sleep(0.05)
    assert len(read_done(out / "results.jsonl")) < len(tasks), "the sweep ended before a worker could be killed"
    cluster.workers[0].send_signal(signal.SIGKILL)  # mid-batch: its runs go to the other worker
    while time.monotonic() < deadline and len(read_done(out / "results.jsonl")) < 12:
        time.sleep(0.05)
    assert len(read_done(out / "results.jsonl")) < len(tasks), "the sweep ended before Ctrl-C"
    proc.send_signal(signal.SIGINT)  # the client stops: it submits nothing more, waits for nothing
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and "--resume" in err, err + cluster.log()
    assert cluster.workers[0].wait(timeout=10) == -signal.SIGKILL and cluster.workers[1].poll() is None
    resumed = subprocess.run([*cmd, "--out", str(out), "--no-figures", "--resume"], capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr + cluster.log()
    err += resumed.stderr
    lines = (out / "results.jsonl").read_text().splitlines()
    assert len(lines) == len(tasks) == len({json.loads(line)["key"] for line in lines})  # none lost, none twice
    assert (out / "results.jsonl").read_bytes() == (tmp_path / "local" / "results.jsonl").read_bytes()
    for name in ("results.json", "results.csv"):
        assert (out / name).read_bytes() == (tmp_path / "local" / name).read_bytes()
    tables, local_tables = ((d / "tables.md").read_text().splitlines() for d in (out, tmp_path / "local"))
    assert [line for line in tables if "s of wall time" not in line] == [
        line for line in local_tables if "s of wall time" not in line
    ]
    assert f"on the cluster at {cluster.address}" in err


def test_a_cluster_over_tls_takes_the_pairings_client_and_refuses_another_pairings(tmp_path):
    pair, other = tmp_path / "lab.pair", tmp_path / "other.pair"
    made = _cli("pair", str(pair), "--dask", str(tmp_path / "dask"))
    assert made.returncode == 0 and _cli("pair", str(other)).returncode == 0, made.stderr
    assert {p.name: p.stat().st_mode & 0o777 for p in (tmp_path / "dask").iterdir()} == {
        "ca.pem": 0o600,
        "cluster.pem": 0o600,
        "client.pem": 0o600,
    }
    logs = tmp_path / "logs"
    logs.mkdir()
    c = Cluster(logs, workers=1, tls=tmp_path / "dask")
    grid = tmp_path / "g.toml"
    grid.write_text(GRID.replace("runs = 6", "runs = 1"))
    args = ("experiment", str(grid), "--cluster", c.address, "--no-figures", "--pair")
    try:
        c.wait_ready(1)
        ours = _cli(*args, str(pair), "--out", str(tmp_path / "a"))
        theirs = _cli(*args, str(other), "--out", str(tmp_path / "b"))
    finally:
        c.stop()
    assert ours.returncode == 0, ours.stderr + c.log()
    assert len(read_done(tmp_path / "a" / "results.jsonl")) == 4 and "plain TCP" not in ours.stderr
    assert theirs.returncode == 2 and "no Dask scheduler answers there" in theirs.stderr, theirs.stderr
    assert "Traceback" not in theirs.stderr and read_done(tmp_path / "b" / "results.jsonl") == {}
    assert "certificate" in c.log() or "SSL" in c.log(), c.log()  # refused by the handshake, not lost


def test_workers_of_another_version_are_refused_by_their_rows(tmp_path):
    preload = tmp_path / "other_version.py"  # as a worker with another telehaptic installed
    preload.write_text("import telehaptic.experiments.executors as e\ne.__version__ = '0.0.9'\n")
    logs = tmp_path / "logs"
    logs.mkdir()
    c = Cluster(logs, workers=1, preload=preload)
    try:
        c.wait_ready(1)
        grid = tmp_path / "g.toml"
        grid.write_text(GRID)
        r = _cli("experiment", str(grid), "--cluster", c.address, "--out", str(tmp_path / "o"), "--no-figures")
    finally:
        c.stop()
    assert r.returncode == 2, r.stderr + c.log()
    said = r.stderr.strip().splitlines()[-1]
    assert "runs telehaptic 0.0.9" in said and "this client 0.1.0" in said and "Traceback" not in r.stderr
    assert read_done(tmp_path / "o" / "results.jsonl") == {}


def test_an_unreachable_scheduler_is_one_line_within_seconds(tmp_path):
    grid = tmp_path / "g.toml"
    grid.write_text(GRID)
    t0 = time.monotonic()
    r = _cli("experiment", str(grid), "--cluster", f"tcp://127.0.0.1:{_free_port()}", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and time.monotonic() - t0 < 20
    said = r.stderr.strip().splitlines()
    assert "no Dask scheduler answers there" in said[-1] and "Traceback" not in r.stderr, r.stderr
    assert [line for line in said if line.startswith("telehaptic:")] == said[-1:]  # the one error line


@pytest.mark.parametrize(
    "args, said",
    [
        (["--cluster", "tcp://127.0.0.1:8786", "--jobs", "2"], "not allowed with argument"),
        (["--cluster", "127.0.0.1:8786"], "give a Dask scheduler as tcp://HOST:PORT or tls://HOST:PORT"),
        (["--pair", "x.pair"], "--pair is for --cluster tls://"),
        (["--cluster", "tcp://127.0.0.1:abc"], "give a Dask scheduler as tcp://HOST:PORT or tls://HOST:PORT"),
        (["--cluster", "tls://127.0.0.1:8786"], "tls:// needs --pair FILE"),
        (["--cluster", "tcp://127.0.0.1:8786", "--pair", "x.pair"], "--pair is for tls://"),
    ],
)
def test_cluster_options_that_cannot_work_are_one_line(tmp_path, args, said):
    grid = tmp_path / "g.toml"
    grid.write_text(GRID)
    r = _cli("experiment", str(grid), *args, "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and said in r.stderr and "Traceback" not in r.stderr, r.stderr


def _own_address() -> str | None:
    """One of this machine's own addresses off loopback: a dial there stays on the machine."""
    out = subprocess.run(["ip", "-4", "-o", "addr", "show", "scope", "global"], capture_output=True, text=True)
    words = out.stdout.split()
    return words[words.index("inet") + 1].split("/")[0] if "inet" in words else None


def test_plain_tcp_off_loopback_is_warned_on_every_start(tmp_path):
    own = _own_address()
    if own is None:
        pytest.skip("this machine has no address off loopback")
    grid = tmp_path / "g.toml"
    grid.write_text(GRID)
    r = _cli("experiment", str(grid), "--cluster", f"tcp://{own}:{_free_port()}", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "plain TCP off loopback" in r.stderr, r.stderr
    assert "no Dask scheduler answers there" in r.stderr.strip().splitlines()[-1]
