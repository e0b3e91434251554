"""The project as a user installs it: its wheel built and installed non-editable into a
fresh virtual environment (its dependencies the test venv's, added as a plain path so that
the editable install of this checkout is not seen), then run from outside the checkout. A
wing, a profile or a map missing from the package fails here, not at a user's."""

import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

# real processes; one worker builds the venv once and runs them all, among the first
pytestmark = [pytest.mark.system, pytest.mark.xdist_group("wheel")]
ROOT = Path(__file__).resolve().parents[2]
# the editable install's compiled perception is left behind too: the wheel builds its own
LOCAL = (".git", ".venv", "build", "runs", "*.egg-info", "__pycache__", ".*_cache", ".hypothesis", "*.so", "*.c")


def _site(venv: Path) -> Path:
    return venv / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages"


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A fresh venv with the wheel of this checkout installed; its bin folder."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"  # a copy: setuptools would reuse the checkout's build/ (a stale wing passes)
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(*LOCAL))
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--no-input"]
    subprocess.run(
        [*pip, "wheel", "--quiet", "--no-deps", "--no-build-isolation", "--no-index", "-w", str(tmp), str(src)],
        check=True,
        capture_output=True,
    )
    (wheel,) = tmp.glob("telehaptic-*.whl")
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    (_site(venv) / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run(
        [*pip, "--python", str(venv / "bin" / "python"), "install", "--quiet", "--no-deps", "--no-index", str(wheel)],
        check=True,
        capture_output=True,
    )
    return venv


def _in(venv: Path, *cmd: str, timeout: float = 120) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "RUST_LOG")}
    return subprocess.run(
        [str(venv / "bin" / cmd[0]), *cmd[1:]], cwd=venv, capture_output=True, text=True, timeout=timeout, env=env
    )


def test_every_package_of_the_checkout_is_in_the_wheel(installed):
    where = _in(installed, "python", "-c", "import telehaptic; print(telehaptic.__file__)")
    package = Path(where.stdout.strip()).parent
    assert package.is_relative_to(_site(installed)), where  # the installed copy, not this checkout
    wings = {p.parent.name for p in (ROOT / "telehaptic").glob("*/__init__.py")}
    sides = {"common", "master", "slave", "netem", "config"}
    assert {p.parent.name for p in package.glob("*/__init__.py")} >= wings | sides - {"config"}
    for folder in ("profiles", "maps", "experiments"):  # data folders: their files, every one
        shipped = {p.name for p in (ROOT / "config" / folder).glob("*.toml")}
        assert shipped and shipped <= {p.name for p in (package / "config" / folder).glob("*.toml")}, folder


def test_the_wheel_has_the_compiled_perception_where_there_is_a_c_compiler(installed):
    if shutil.which("cc") is None:
        pytest.skip("no C compiler: the wheel has no extension, and perception runs on the reference")
    code = "from telehaptic.slave import fast; print(fast.KERNELS.__file__ if fast.KERNELS else fast.WHY_REFERENCE)"
    where = _in(installed, "python", "-c", code)
    assert where.stdout.strip().startswith(str(_site(installed))) and where.stdout.strip().endswith(".so"), where


@pytest.mark.parametrize("profile", ["default", "thesis", "dense"])
def test_an_installed_sim_reaches_the_goal_on_each_profile(installed, profile):
    r = _in(installed, "telehaptic", "sim", "--map", "map1", "--profile", profile, "--json", "-")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["reached_goal"] and json.loads(r.stdout)["profile"] == profile


def test_every_module_of_the_checkout_imports_from_the_installed_copy(installed):
    """Each module of every wing, as installed: a module left out of a package, or importing
    one that is, fails here (`run`'s and the roles' modules included, which `sim` never loads)."""
    modules = sorted(
        ".".join(("telehaptic", *p.relative_to(ROOT / "telehaptic").with_suffix("").parts))
        for p in (ROOT / "telehaptic").rglob("*.py")
        if p.name not in ("__init__.py", "__main__.py")
    )
    code = "import importlib, sys\nfor m in sys.argv[1:]:\n    importlib.import_module(m)\nprint(len(sys.argv) - 1)"
    r = _in(installed, "python", "-c", code, *modules)
    assert r.returncode == 0 and r.stdout.strip() == str(len(modules)), r.stderr
