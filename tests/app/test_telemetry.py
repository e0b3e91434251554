"""Rerun recordings: written from a session's series, read back with Rerun's own reader."""

import json
import subprocess
import sys

from rerun.chunk import RrdReader


def _rows(path):
    rows, texts = {}, []
    for ch in RrdReader(str(path)).stream().to_chunks():
        batch = ch.to_record_batch()
        rows[ch.entity_path] = rows.get(ch.entity_path, 0) + batch.num_rows
        if ch.entity_path == "/automaton":
            texts += [t[0] if isinstance(t, list) else t for t in batch.column("TextLog:text").to_pylist()]
    return rows, texts


def check_recording(path, summary):
    rows, texts = _rows(path)
    for entity in ("/map/walls", "/map/goal", "/map/robot", "/map/trail", "/force/F_s", "/force/F_m",
                   "/robot/speed", "/automaton"):
        assert entity in rows, entity
    # one point per packet: the sent events logged are the coder's sent counts
    assert rows["/events/s2m_wave_sent"] == summary["streams"]["s2m_wave"]["sent"]
    assert rows["/events/m2s_wave_sent"] == summary["streams"]["m2s_wave"]["sent"]
    assert texts[0] == "no obstacle" and "close to goal" in texts      # state changes as text
    return rows


def test_sim_recording(tmp_path):
    rrd, out = tmp_path / "s.rrd", tmp_path / "s.json"
    r = subprocess.run([sys.executable, "-m", "telehaptic", "sim", "--map", "map2", "--delay-ms", "200",
                        "--deadband", "relative:0.2", "--rrd", str(rrd), "--json", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    summary = json.loads(out.read_text())
    rows = check_recording(rrd, summary)
    assert rows["/map/robot"] == round(summary["time_s"] * 20)        # a pose per tick
    assert "/map/obstacles" in rows and "at obstacle" in _rows(rrd)[1]
