"""docs/contract.md "Every key" is the summary a user gets: a real summary has exactly
the keys the table documents, no more and no fewer (issue 17 finding 5). The table is
read from the document itself, so a key added to the code without its row (or a row
left behind when a key goes) fails here."""

import json
import re
import subprocess
import sys
from pathlib import Path

CONTRACT = Path(__file__).resolve().parents[2] / "docs" / "contract.md"
PLACEHOLDERS = {
    "STREAM": ("m2s_wave", "m2s_cmd", "s2m_wave", "s2m_guide"),
    "D": ("m2s", "s2m"),
    "R": ("slave", "master"),
}
LEAVES_AS_WHOLE = ("collision",)  # null or a small record: one documented key


def documented_keys(where: str, run_only: bool = True) -> set[str]:
    """The leaf keys the table gives for `where` ("sim" or "run"); `run_only` False
    drops the rows `run` alone writes (what `report` leaves out)."""
    text = CONTRACT.read_text()
    table = text.split("### Every key", 1)[1].split("\n## ", 1)[0]
    keys: set[str] = set()
    for row in table.splitlines():
        cells = [c.strip() for c in row.strip().strip("|").split("|")]
        if len(cells) != 4 or not cells[0].startswith("`"):
            continue
        if cells[2] not in ("both", where) or (not run_only and "`run` only" in cells[3]):
            continue
        names = re.findall(r"`([^`]+)`", cells[0])
        for name in names:
            full = names[0].rsplit(".", 1)[0] + name if name.startswith(".") else name
            keys |= _expand(full)
    return {k for k in keys if not any(other.startswith(k + ".") for other in keys)}  # leaves only


def _expand(key: str) -> set[str]:
    for holder, values in PLACEHOLDERS.items():
        for part in re.split(r"[._]", key):
            if part == holder:
                return set().union(
                    *(_expand(re.sub(rf"(?<![A-Za-z]){holder}(?![A-Za-z])", v, key, count=1)) for v in values)
                )
    return {key}


def summary_keys(summary: dict, prefix: str = "") -> set[str]:
    out: set[str] = set()
    for key, value in summary.items():
        if isinstance(value, dict) and value and key not in LEAVES_AS_WHOLE:
            out |= summary_keys(value, f"{prefix}{key}.")
        else:
            out.add(prefix + key)
    return out


def test_the_table_reads_back_as_keys():
    sim = documented_keys("sim")
    assert {"streams.m2s_cmd.payload_bps", "clock.s2m.rtt_s", "link.m2s_lost", "collision"} <= sim
    assert "clock.s2m" not in sim and "wire.m2s_bytes" not in sim
    run = documented_keys("run")
    assert {"wire.s2m_leg_l2_bytes_per_s", "loops.master.period_ms.p99", "recording"} <= run
    assert "recording" not in documented_keys("run", run_only=False)


def test_a_sim_summary_has_exactly_the_documented_keys(tmp_path):
    out = tmp_path / "s.json"
    r = subprocess.run(
        [sys.executable, "-m", "telehaptic", "sim", "--map", "map2", "--deadband", "relative:0.2", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    got, want = summary_keys(json.loads(out.read_text())), documented_keys("sim")
    assert got == want, f"undocumented: {sorted(got - want)}; documented but absent: {sorted(want - got)}"
