"""What a command that simulates nothing imports (docs/design.md "Start-up"): `--help`,
`--version` and `config` no numpy, no msgpack, no importlib.metadata; `report` no simulator
(pymunk, the nodes). Each in its own interpreter, as a user's shell starts it."""

import json
import subprocess
import sys

import pytest

SIMULATOR = ("pymunk", "zenoh", "rerun", "telehaptic.slave.node", "telehaptic.master.node")
HEAVY = ("numpy", "msgpack", "importlib.metadata", *SIMULATOR)


def _imported_by(argv: list[str]) -> tuple[set[str], str]:
    code = (
        "import json, sys\n"
        "from telehaptic.cli.main import main\n"
        "try:\n"
        f"    main({argv!r})\n"
        "except SystemExit:\n"
        "    pass\n"
        "print(json.dumps(sorted(sys.modules)), file=sys.stderr)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    return set(json.loads(r.stderr.strip().splitlines()[-1])), r.stdout


@pytest.mark.parametrize("argv", [["--help"], ["config"], ["sim", "--help"], ["report", "--help"]])
def test_a_command_that_simulates_nothing_imports_no_numpy(argv):
    modules, out = _imported_by(argv)
    assert out  # it said what it says
    assert not modules & set(HEAVY), sorted(modules & set(HEAVY))


def test_version_says_the_package_and_the_wire_protocol():
    from telehaptic.common.wire import VERSION

    r = subprocess.run([sys.executable, "-m", "telehaptic", "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.startswith("telehaptic ")
    assert r.stdout.strip().endswith(f"(wire protocol {VERSION})"), r.stdout


def test_report_merges_without_a_simulator(tmp_path):
    slave = tmp_path / "slave.json"
    slave.write_text("{}\n")
    modules, _ = _imported_by(["report", str(slave)])
    assert "telehaptic.results.merge" in modules  # it got as far as reading the report
    assert not modules & set(SIMULATOR), sorted(modules & set(SIMULATOR))
