"""Where a sweep's runs go: this machine's worker processes (the default) or the workers of
a Dask scheduler (`experiment --cluster ADDRESS`). Both take the same batches of runs and
give back the same rows; telehaptic.experiments.grid submits, collects and writes them,
the one writer of the results.

Dask runs whatever its scheduler is sent, so a cluster is reached over loopback, or over
TLS with certificates of the user's pairing (docs/sweeps.md); a worker of another telehaptic
version or wire protocol is refused by the rows it returns.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from multiprocessing import get_context
from typing import TYPE_CHECKING, Any, Protocol
from urllib.parse import urlsplit

from telehaptic import __version__
from telehaptic.chatter import SAY
from telehaptic.common.wire import VERSION
from telehaptic.experiments.experiment_file import Task
from telehaptic.experiments.runs import safe_run
from telehaptic.files import UsageError
from telehaptic.lifecycle import die_with_parent
from telehaptic.link.endpoints import host_is_loopback

if TYPE_CHECKING:
    from distributed import Client

BATCH_RUNS = 4  # runs per task: a Dask task costs ~ms to schedule, a run ~0.1-1 s
CONNECT_TIMEOUT_S = 5.0
WORKERS_NOTICE_S = 5.0  # a scheduler without workers is said after this long, then waited for


@dataclass(frozen=True)
class BatchRows:
    """What a worker gives back for a batch: the rows, and who made them."""

    version: str
    protocol: int
    rows: tuple[dict[str, Any], ...]


def run_batch(tasks: tuple[Task, ...]) -> BatchRows:
    """Run a batch in this worker process (it keeps the simulator imported between batches)."""
    return BatchRows(__version__, VERSION, tuple(safe_run(task) for task in tasks))


def batches(tasks: Iterable[Task], size: int = BATCH_RUNS) -> list[tuple[Task, ...]]:
    """The tasks in grid order, `size` at a time."""
    todo = list(tasks)
    return [tuple(todo[i : i + size]) for i in range(0, len(todo), size)]


def checked_rows(got: BatchRows, where: str) -> tuple[dict[str, Any], ...]:
    """The rows, if a worker of this version and protocol made them."""
    if (got.version, got.protocol) != (__version__, VERSION):
        raise UsageError(
            f"experiment: a worker of {where} runs telehaptic {got.version} (wire protocol {got.protocol}), "
            f"this client {__version__} (wire protocol {VERSION}): its rows are refused; install the same "
            "version on every worker"
        )
    return got.rows


class Runner(Protocol):
    """Where batches run: `window` of them in flight at once."""

    where: str

    @property
    def window(self) -> int: ...

    def submit(self, batch: tuple[Task, ...]) -> Any: ...
    def first_done(self, pending: set[Any]) -> tuple[set[Any], set[Any]]: ...
    def rows(self, handle: Any) -> tuple[dict[str, Any], ...]: ...
    def stop(self, pending: set[Any]) -> None: ...
    def close(self) -> None: ...


def worker_pool(jobs: int) -> ProcessPoolExecutor:
    """`jobs` worker processes that end with this one, killed or not (telehaptic/lifecycle.py)."""
    ctx = get_context("fork") if sys.platform.startswith("linux") else get_context("spawn")
    return ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=die_with_parent, initargs=(os.getpid(),))


class LocalRunner:
    """`jobs` worker processes on this machine."""

    def __init__(self, jobs: int) -> None:
        self.pool = worker_pool(jobs)
        self.window = jobs * 2  # batches in flight: every worker has the next one waiting
        self.where = "this machine"

    def submit(self, batch: tuple[Task, ...]) -> Future:
        return self.pool.submit(run_batch, batch)

    def first_done(self, pending: set[Any]) -> tuple[set[Any], set[Any]]:
        done, rest = wait(pending, return_when=FIRST_COMPLETED)
        return set(done), set(rest)

    def rows(self, handle: Future) -> tuple[dict[str, Any], ...]:
        return checked_rows(handle.result(), self.where)

    def stop(self, pending: set[Any]) -> None:
        """Submit nothing more and wait for nothing."""
        for fut in pending:
            fut.cancel()
        # a batch under way ends with its worker: the pool has no public way to stop one, and
        # its exit handler would wait for every batch already handed to a worker
        for proc in list((self.pool._processes or {}).values()):
            proc.terminate()
        self.pool.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        self.pool.shutdown(wait=True)


class DaskRunner:
    """The workers of a Dask scheduler; the scheduler gives a lost worker's batch to another."""

    def __init__(self, client: Client, address: str) -> None:
        from distributed import as_completed

        self.client = client
        self.where = address
        self.finished = as_completed(loop=client.loop)  # this client's, not a default one
        self._window, self._asked = 2, -math.inf

    @property
    def window(self) -> int:
        """Two batches per worker thread the scheduler has now (workers may join mid-sweep:
        SLURM), asked at most once a second."""
        now = time.monotonic()
        if now - self._asked > 1.0:
            threads = sum(self._ask(self.client.nthreads).values())
            self._window, self._asked = max(2, 2 * threads), now
        return self._window

    def submit(self, batch: tuple[Task, ...]) -> Any:
        fut = self._ask(self.client.submit, run_batch, batch, pure=False)
        self.finished.add(fut)
        return fut

    def first_done(self, pending: set[Any]) -> tuple[set[Any], set[Any]]:
        done = {next(self.finished), *self.finished.next_batch(block=False)}
        return done, pending - done

    def rows(self, handle: Any) -> tuple[dict[str, Any], ...]:
        try:
            got = handle.result()
        except Exception as exc:  # noqa: BLE001 - the scheduler's word on a batch it gave up on
            raise UsageError(
                f"experiment: the cluster at {self.where} lost a batch ({type(exc).__name__}: {exc}; the scheduler "
                "gone, or its workers dying on it); the rows before it are kept: rerun with --resume"
            ) from None
        return checked_rows(got, self.where)

    def _ask(self, call: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """A call to the scheduler; its loss is one line."""
        try:
            return call(*args, **kwargs)
        except OSError as exc:
            raise UsageError(
                f"experiment: lost the scheduler at {self.where} ({exc}); the rows so far are kept: rerun with --resume"
            ) from None

    def stop(self, pending: set[Any]) -> None:
        """Cancel what is queued and let go of the scheduler; a client that is closing or
        closed already says nothing more."""
        with contextlib.suppress(Exception):
            self.client.cancel(list(pending))
        with contextlib.suppress(Exception):
            self.client.close(timeout=2)

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.client.close(timeout=5)


def check_address(address: str | None, pair: str | None) -> None:
    """One line for a --cluster address or --pair that cannot work, before anything is dialled."""
    if address is None:
        if pair:
            raise UsageError("experiment: --pair is for --cluster tls://HOST:PORT (local runs need no credentials)")
        return
    parts = urlsplit(address)
    try:
        port = parts.port
    except ValueError:
        port = None
    if parts.scheme not in ("tcp", "tls") or not parts.hostname or port is None:
        raise UsageError(f"--cluster {address}: give a Dask scheduler as tcp://HOST:PORT or tls://HOST:PORT")
    if parts.scheme == "tls" and not pair:
        raise UsageError(
            f"--cluster {address}: tls:// needs --pair FILE, the cluster's own pairing "
            "(`telehaptic pair FILE --dask DIR`: docs/sweeps.md)"
        )
    if parts.scheme == "tcp" and pair:
        raise UsageError(f"--cluster {address}: --pair is for tls:// (plain TCP has no credentials)")


def connect(address: str, pair: str | None) -> DaskRunner:
    """A client of the scheduler at `address` (tcp:// or tls://, as check_address let
    through), once it has a worker, each of this telehaptic version."""
    if urlsplit(address).scheme == "tcp" and not host_is_loopback(urlsplit(address).hostname or ""):
        SAY.warning(
            f"experiment: --cluster {address} is plain TCP off loopback: anyone who reaches the scheduler runs "
            "code on its workers and reads the results; use tls:// (docs/sweeps.md)"
        )
    from distributed import Client

    security = _security(pair) if pair else None
    try:
        client = Client(address, security=security, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise UsageError(f"--cluster {address}: no Dask scheduler answers there ({why[:160]})") from None
    runner = DaskRunner(client, address)
    try:
        _wait_for_workers(runner)
        _check_versions(runner)
    except BaseException:
        runner.stop(set())
        raise
    link = client.dashboard_link
    SAY.info(f"experiment: on the cluster at {address}" + (f", dashboard {link}" if link else ""))
    return runner


def identity() -> tuple[str, int]:
    """This process's telehaptic version and wire protocol (run on each worker)."""
    return __version__, VERSION


def _check_versions(runner: DaskRunner) -> None:
    """Every worker there now runs this version (a worker that joins later is checked by
    the rows it returns)."""
    try:
        seen = runner._ask(runner.client.run, identity)
    except UsageError:
        raise
    except Exception as exc:  # noqa: BLE001 - a worker that cannot even unpickle our function
        raise UsageError(
            f"experiment: a worker of {runner.where} cannot run this client's tasks ({type(exc).__name__}: {exc}); "
            f"is telehaptic {__version__} installed there?"
        ) from None
    for worker, (version, protocol) in sorted(seen.items()):
        checked_rows(BatchRows(version, protocol, ()), f"{runner.where} ({worker})")


def _wait_for_workers(runner: DaskRunner) -> None:
    said, t0 = False, time.monotonic()
    while not runner._ask(runner.client.nthreads):
        if not said and time.monotonic() - t0 > WORKERS_NOTICE_S:
            SAY.info(f"experiment: the scheduler at {runner.where} has no workers yet; waiting for one (Ctrl-C stops)")
            said = True
        time.sleep(0.2)


def _security(pair: str) -> Any:
    """Dask's TLS settings from the cluster's pairing: its CA, and the master's certificate
    for the client (the scheduler and workers hold its slave's: write_dask_files)."""
    from pathlib import Path

    from distributed.security import Security

    from telehaptic.link.pairing import read_pairing

    pairing = read_pairing(Path(pair))
    return Security(
        tls_ca_file=pairing.ca_cert,
        tls_client_cert=pairing.master_cert,
        tls_client_key=pairing.master_key,
        require_encryption=True,
    )
