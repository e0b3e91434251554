"""telehaptic.run.supervisor's handling of the roles' processes."""

import signal
import subprocess
import sys

from telehaptic.run.supervisor import end_within

DEAF = "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); print('up', flush=True); time.sleep(60)"


def test_a_role_that_does_not_end_when_told_to_is_killed_not_waited_for():
    """A role stuck where SIGTERM is not acted on is killed once the wait is over, instead of
    the wait raising out of `run` (a slave hung at a UDP start had ended it as an internal
    error); `run` then says so in its one line."""
    deaf = subprocess.Popen([sys.executable, "-c", DEAF], stdout=subprocess.PIPE, text=True)
    assert deaf.stdout.readline() == "up\n"  # its SIGTERM handler is set
    deaf.terminate()
    assert not end_within(deaf, 0.5)
    assert deaf.returncode == -signal.SIGKILL
    deaf.stdout.close()


def test_a_role_that_ends_is_waited_for_and_kept_its_status():
    proc = subprocess.Popen([sys.executable, "-c", "import sys; sys.exit(3)"])
    assert end_within(proc, 10.0) and proc.returncode == 3
