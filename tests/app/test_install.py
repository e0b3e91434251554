"""What `make` does before anything is installed (issue 17 finding 4): a `.venv` whose
making failed halfway (no pip in it) is not used, and when no venv can be made, one
line says which package is missing. Run on a copy of the Makefile in a scratch folder,
with a Python that cannot make a venv, so that nothing is installed here."""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _make(folder: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("MAKE")}  # not a sub-make of `make test`
    return subprocess.run(
        ["make", "-s", "PYTHON=false", ".venv/.installed-stamp"], cwd=folder, capture_output=True, text=True, env=env
    )


def test_no_venv_module_is_one_line_naming_the_package(tmp_path):
    for name in ("Makefile", "pyproject.toml"):
        shutil.copy(ROOT / name, tmp_path)
    (tmp_path / "config" / "lock").mkdir(parents=True)
    shutil.copy(ROOT / "config" / "lock" / "test.txt", tmp_path / "config" / "lock")
    r = _make(tmp_path)
    assert r.returncode == 2 and "apt install python3-venv" in r.stderr
    assert [x for x in r.stderr.splitlines() if not re.match(r"make(\[\d+\])?: \*\*\*", x)] == [
        r.stderr.splitlines()[0]
    ]
    assert not (tmp_path / ".venv").exists()
    # a half-made .venv (what `python3 -m venv` leaves without python3-venv: a python, no pip)
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(tmp_path / ".venv")], check=True)
    assert (tmp_path / ".venv" / "bin" / "python").exists()
    r = _make(tmp_path)
    assert r.returncode == 2 and "python3-venv" in r.stderr
    assert not (tmp_path / ".venv").exists()  # removed, so that the next `make` starts clean


def test_the_two_locks_pin_the_same_versions_with_hashes():
    """The image's lock (runtime) is the test lock without the test tools: one set of versions."""

    def pins(path: Path) -> dict[str, str]:
        out = {}
        for line in path.read_text().splitlines():
            if "==" in line and not line.startswith((" ", "#")):
                name, version = line.split(" ")[0].split("==")
                out[name] = version
        return out

    runtime, test = pins(ROOT / "config/lock/runtime.txt"), pins(ROOT / "config/lock/test.txt")
    assert {"eclipse-zenoh", "numpy", "pymunk", "rerun-sdk", "msgpack"} <= runtime.keys()
    assert {"pytest", "hypothesis", "ruff", "mypy"} <= test.keys() - runtime.keys()
    assert all(test[name] == version for name, version in runtime.items())
    for path in ("runtime.txt", "test.txt"):
        text = (ROOT / "config/lock" / path).read_text()
        assert text.count("==") <= text.count("--hash=sha256:")  # every pin hashed
