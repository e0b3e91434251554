"""`telehaptic experiment`: the grid runner, its files, resuming, and refusing bad files."""

import json
import re
import signal
import subprocess
import sys
import time

import pytest

from telehaptic.configfile import data_path
from telehaptic.experiments.executors import LocalRunner
from telehaptic.experiments.experiment_file import load_experiment
from telehaptic.experiments.grid import read_done, run_experiment
from telehaptic.results.cells import aggregate, find
from telehaptic.results.report import fmt

# one worker runs them all: they share the module's sessions (made once)
pytestmark = pytest.mark.xdist_group("experiment")

SMOKE = data_path("experiments", "smoke.toml")


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "telehaptic", *args], capture_output=True, text=True, **kw)


@pytest.fixture(scope="module")
def smoke_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke")
    r = _cli("experiment", str(SMOKE), "--jobs", "2", "--out", str(out))
    assert r.returncode == 0, r.stderr
    return out


def test_smoke_writes_every_file(smoke_out):
    exp = load_experiment(SMOKE)
    summaries = json.loads((smoke_out / "results.json").read_text())
    assert len(summaries) == len(exp.tasks) == 54
    assert {s["set"] for s in summaries} == {"set1", "set2", "set3", "set4"}
    assert all(s["reached_goal"] or s["collided"] or s["timed_out"] for s in summaries)
    csv_lines = (smoke_out / "results.csv").read_text().splitlines()
    assert len(csv_lines) == 1 + len(summaries) and csv_lines[0].startswith("set,map,algorithm,seed")
    for name in ("force_prf_vs_vfh.png", "deadband_sent_vs_felt.png", "trajectories.png", "noise.png"):
        data = (smoke_out / "figures" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def _table_rows(md: str, table: str) -> dict[str, list[str]]:
    block = md.split(f"### Table {table} ")[1].split("###")[0]
    rows = {}
    for line in block.splitlines():
        if line.startswith("| ") and not line.startswith("| Variable") and not line.startswith("| Uncertainty"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            rows[cells[0]] = cells[1:]
    return rows


def test_tables_hold_the_numbers_of_results_json(smoke_out):
    md = (smoke_out / "tables.md").read_text()
    cells = aggregate(json.loads((smoke_out / "results.json").read_text()))
    # Table 5-8: map 2, set 3, relative deadband; ours first, the thesis's second
    rows = _table_rows(md, "5-8")
    for alg, col in (("prf", 0), ("vfh", 1)):
        c = find(cells, "set3", "map2", alg, "relative:0.2")
        assert rows["Bandwidth (b/s)"][col].split(" / ")[0] == fmt(c.bandwidth, 1)
        assert rows["Time (s)"][col].split(" / ")[0] == fmt(c.time, 2)
        assert rows["Reduction (%)"][col].split(" / ")[0] == fmt(c.reduction, 1)
        assert rows["Collisions (%)"][col].split(" / ")[0] == fmt(c.collisions, 0)
    assert rows["Reduction (%)"][0].split(" / ")[1] == "96.25" and rows["Reduction (%)"][1].split(" / ")[1] == "53.79"
    # Table 5-14 (map 2 block first): the noise rows
    rows = _table_rows(md, "5-14")
    c = find(cells, "set4", "map2", "prf", "constant:0.1", 0.25)
    assert rows["0.25 m"][3] == f"{fmt(c.reduction, 1)} / 79.82"
    # every reduction figure of the summary lines comes from some cell
    assert re.search(r"PRF reduction with relative:0\.2 \(%\): ours [\d.–]+ vs thesis 95\.3–97\.1", md)
    # every cell's rates carry their 95 % interval, and its time half of one
    every = md.split("## Every cell\n", 1)[1].split("\n## ", 1)[0]
    head, *rows = [[c.strip() for c in line.strip("|").split("|")] for line in every.splitlines() if line[:2] == "| "]
    assert len(rows) == len(cells)
    for row in rows:
        got = dict(zip(head, row, strict=True))
        key = (got["set"], got["map"], got["algorithm"], got["deadband"], float(got["noise m"]), float(got["delay ms"]))
        (c,) = [c for k, c in cells.items() if k[:6] == key]
        assert got["goal %"] == f"{c.goals:.0f} ({c.goals_ci[0]:.0f}–{c.goals_ci[1]:.0f})"
        assert got["collisions %"] == f"{c.collisions:.0f} ({c.collisions_ci[0]:.0f}–{c.collisions_ci[1]:.0f})"
        assert got["time s"] == fmt(c.time) + ("" if c.time_half is None else f" ± {c.time_half:.2f}")


def test_kill_and_resume_gives_the_same_results(tmp_path):
    exp_file = tmp_path / "e.toml"
    exp_file.write_text(
        'name = "kr"\n[[sets]]\nname = "a"\nruns = 6\nmaps = ["map1", "map2"]\n'
        'algorithms = ["prf"]\ndelays_ms = [200.0]\ndeadbands = ["relative:0.2"]\ntime_limit_s = 60.0\n'
    )
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    assert _cli("experiment", str(exp_file), "--out", str(whole), "--no-figures").returncode == 0
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "telehaptic",
            "experiment",
            str(exp_file),
            "--jobs",
            "2",
            "--out",
            str(cut),
            "--no-figures",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(read_done(cut / "results.jsonl")) < 3:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    done = read_done(cut / "results.jsonl")
    assert proc.returncode == 130 and "--resume" in err.decode()
    assert 3 <= len(done) < 12 and not (cut / "results.json").exists()
    with open(cut / "results.jsonl", "a") as fh:  # a run torn mid-write is redone, not trusted
        fh.write('{"key": "torn')
    refused = _cli("experiment", str(exp_file), "--out", str(cut), "--no-figures")
    assert refused.returncode == 2 and "--resume" in refused.stderr
    assert _cli("experiment", str(exp_file), "--out", str(cut), "--resume", "--no-figures").returncode == 0
    assert (cut / "results.json").read_text() == (whole / "results.json").read_text()
    assert (cut / "results.csv").read_text() == (whole / "results.csv").read_text()
    # in grid order once whole, however the runs were split, ordered and resumed
    assert (cut / "results.jsonl").read_bytes() == (whole / "results.jsonl").read_bytes()


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_failing_run_is_recorded_and_the_grid_goes_on(tmp_path, monkeypatch, jobs):
    """In this process, and on worker processes (forked after the patch: they run it too)."""
    import telehaptic.experiments.runs as E

    exp_file = tmp_path / "e.toml"
    exp_file.write_text('name = "f"\n[[sets]]\nname = "a"\nruns = 3\nmaps = ["map1"]\ntime_limit_s = 5.0\n')
    exp = load_experiment(exp_file)
    real = E.run_task

    def flaky(task):
        if dict(task.options)["seed"] == 1:
            raise RuntimeError("boom")
        return real(task)

    monkeypatch.setattr(E, "run_task", flaky)
    records = run_experiment(exp, tmp_path / "out", lambda: LocalRunner(jobs) if jobs > 1 else None, resume=False)
    assert [("error" in r) for r in records] == [False, True, False]
    assert records[1]["error"] == "RuntimeError: boom"
    assert len(read_done(tmp_path / "out" / "results.jsonl")) == 3


def test_a_batch_that_comes_back_twice_is_recorded_once(tmp_path, capfd):
    """As when a cluster reruns a lost worker's batch that had finished: each row once by key,
    in the file and in the progress count."""

    class Twice(LocalRunner):
        def rows(self, handle):
            return super().rows(handle) * 2

    exp_file = tmp_path / "e.toml"
    exp_file.write_text('name = "t"\n[[sets]]\nname = "a"\nruns = 6\nmaps = ["map1"]\ntime_limit_s = 2.0\n')
    records = run_experiment(load_experiment(exp_file), tmp_path / "out", lambda: Twice(2), resume=False)
    lines = (tmp_path / "out" / "results.jsonl").read_text().splitlines()
    assert len(records) == len(lines) == 6
    counts = [int(m) for m in re.findall(r"\] (\d+)/6 runs", capfd.readouterr().err)]
    assert counts and max(counts) == 6, counts


def test_resume_after_the_file_changed_moves_the_rows_it_no_longer_names(tmp_path):
    exp_file, out = tmp_path / "e.toml", tmp_path / "out"
    exp_file.write_text('name = "c"\n[[sets]]\nname = "a"\nruns = 3\nmaps = ["map1"]\ntime_limit_s = 2.0\n')
    assert _cli("experiment", str(exp_file), "--out", str(out), "--no-figures").returncode == 0
    exp_file.write_text(exp_file.read_text().replace("runs = 3", "runs = 2"))
    r = _cli("experiment", str(exp_file), "--out", str(out), "--no-figures", "--resume")
    assert r.returncode == 0 and "moved to" in r.stderr, r.stderr
    assert (
        len((out / "results.jsonl").read_text().splitlines())
        == 2
        == len(json.loads((out / "results.json").read_text()))
    )
    assert len((out / "results.dropped.jsonl").read_text().splitlines()) == 1


@pytest.mark.parametrize(
    "text, message",
    [
        (
            '[[sets]]\nname = "a"\nruns = 2\nmaps = ["map1"]\nnoise = [0.1]\n',
            "unknown key 'sets[0].noise' (did you mean 'noises_m'?)",
        ),
        ('[[sets]]\nname = "a"\nruns = 2\nmaps = ["map1"]\ndelays_ms = []\n', "sets[0].delays_ms is an empty sweep"),
        ('[[sets]]\nname = "a"\nruns = 2\nmaps = ["map1", "map9"]\n', "map9: not a shipped map"),
        ('[[sets]]\nname = "a"\nruns = 0\nmaps = ["map1"]\n', "runs must be an integer >= 1"),
        ('[[sets]]\nname = "a"\nruns = 1\nmaps = ["map1"]\ndeadbands = ["relative"]\n', "expected none, constant:D"),
        ('[[sets]]\nname = "a"\nruns = 1\nmaps = ["map1"]\nset = ["prf.a_max=-1"]\n', "prf.a_max = -1"),
        ('name = "x"\n', "no [[sets]]"),
        (
            '[[sets]]\nname = "a"\nruns = 1\nmaps = ["map1"]\n[[sets]]\nname = "a"\nruns = 1\nmaps = ["map1"]\n',
            "two sets are named 'a'",
        ),
    ],
)
def test_bad_experiment_file_is_refused_before_any_run(tmp_path, text, message):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    out = tmp_path / "out"
    r = _cli("experiment", str(f), "--out", str(out))
    assert r.returncode == 2 and message in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert not out.exists()


def test_a_sets_overrides_add_to_the_defaults_and_win(tmp_path):
    f = tmp_path / "abl.toml"
    f.write_text(
        '[defaults]\nmaps = ["map1"]\nruns = 1\nset = ["deadband.signal=force", "sonar.median_window=3"]\n'
        '[[sets]]\nname = "base"\n'
        '[[sets]]\nname = "one"\nset = ["sonar.median_window=5"]\n'
    )
    exp = load_experiment(f)
    by_set = {t.set_name: t.overrides for t in exp.tasks}
    assert by_set["base"] == ("deadband.signal=force", "sonar.median_window=3")
    assert by_set["one"] == ("deadband.signal=force", "sonar.median_window=3", "sonar.median_window=5")
    from telehaptic.configfile import load_config

    cfg = load_config(overrides=by_set["one"])
    assert cfg.sonar.median_window == 5 and cfg.deadband.signal == "force"


@pytest.mark.parametrize("name", ["thesis", "ours", "ablation", "corridor"])
def test_the_shipped_experiments_run_on_their_profiles_and_differ_where_they_say(name):
    """Each set runs on the profile it names, changed in exactly the keys its `set` names (an
    ablation row switches one choice: every key it names differs from its profile's)."""
    from telehaptic.common.config_dict import config_to_dict
    from telehaptic.configfile import load_config

    def flat(cfg):
        return {f"{s}.{k}": v for s, body in config_to_dict(cfg).items() for k, v in body.items()}

    exp = load_experiment(data_path("experiments", f"{name}.toml"))
    for task in {t.set_name: t for t in exp.tasks}.values():
        profile = dict(task.options)["profile"]
        base, cfg = flat(load_config(profile=profile)), flat(load_config(overrides=task.overrides, profile=profile))
        named = {o.partition("=")[0] for o in task.overrides}
        assert {k for k in cfg if cfg[k] != base[k]} == named, task.set_name
        if name == "thesis" or task.set_name.startswith("thesis"):
            assert profile == "thesis"
        if name == "ours" or task.set_name.startswith("ours"):
            assert profile in ("default", "dense")
    if name == "ablation":
        assert {t.set_name for t in exp.tasks} >= {"thesis", "ours", "thesis+unsafe", "ours-unsafe", "ours-coded"}


# --- a full disk and torn files -------------------------------------------------------------

TINY = """name = "tiny"
[defaults]
maps = ["map1"]
algorithms = ["prf", "vfh"]
runs = 6
time_limit_s = 1.0
[[sets]]
name = "a"
delays_ms = [0.0, 200.0]
deadbands = ["none"]
"""


@pytest.fixture
def small_disk(tmp_path):
    """A 1 MB tmpfs at tmp_path/disk (as root, as CI runs; otherwise skipped)."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(disk)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    yield disk
    subprocess.run(["umount", "-l", str(disk)], check=False)


def _fill(disk):
    """Write zeros until the disk is full (another program filling it)."""
    with open(disk / "filler", "wb") as fh:
        try:
            while True:
                fh.write(b"\0" * 65536)
                fh.flush()
        except OSError:
            pass


def _lines(path):
    data = path.read_bytes()
    assert data.endswith(b"\n")  # whole lines only
    return [json.loads(line) for line in data.splitlines()]


def test_a_disk_that_fills_mid_experiment_keeps_whole_lines_and_resume_finishes(tmp_path, small_disk):
    """A full disk is one line, exit 2, and the file ends with a whole record (not "internal
    error: OSError" and a torn last line that --resume would glue the next record onto)."""
    exp_file = tmp_path / "tiny.toml"
    exp_file.write_text(TINY.replace("runs = 6", "runs = 15").replace("time_limit_s = 1.0", "time_limit_s = 4.0"))
    out = small_disk / "out"
    exp = load_experiment(exp_file)
    proc = subprocess.Popen(
        [sys.executable, "-m", "telehaptic", "experiment", str(exp_file), "--out", str(out), "--no-figures"],
        stderr=subprocess.PIPE,
        text=True,
    )
    jsonl = out / "results.jsonl"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not jsonl.exists() or jsonl.read_bytes().count(b"\n") < 2):
        time.sleep(0.05)
    _fill(small_disk)  # the disk fills while the experiment runs
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2 and "No space left on device" in err and "--resume" in err, err
    assert "Traceback" not in err and "internal error" not in err
    kept = _lines(jsonl)
    assert 2 <= len(kept) < len(exp.tasks)
    assert not list(out.glob(".*.tmp"))  # no temporaries left behind
    (small_disk / "filler").unlink()
    r = _cli("experiment", str(exp_file), "--out", str(out), "--resume", "--no-figures")
    assert r.returncode == 0, r.stderr
    done = _lines(jsonl)
    assert sorted(d["key"] for d in done) == sorted(t.key for t in exp.tasks)  # each run once, none lost


def test_resume_drops_a_torn_last_line_instead_of_gluing_onto_it(tmp_path):
    """--resume drops a torn last line: appending the next record to it would lose a finished
    run."""
    exp_file = tmp_path / "tiny.toml"
    exp_file.write_text(TINY.replace("runs = 6", "runs = 2"))
    out = tmp_path / "out"
    assert _cli("experiment", str(exp_file), "--out", str(out), "--no-figures").returncode == 0
    jsonl = out / "results.jsonl"
    lines = jsonl.read_bytes().splitlines(keepends=True)
    jsonl.write_bytes(b"".join(lines[:-1]) + lines[-1][: len(lines[-1]) // 2])  # the last one torn
    r = _cli("experiment", str(exp_file), "--out", str(out), "--resume", "--no-figures")
    assert r.returncode == 0 and "dropped a torn last line" in r.stderr, r.stderr
    assert sorted(d["key"] for d in _lines(jsonl)) == sorted(t.key for t in load_experiment(exp_file).tasks)


def test_run_refuses_a_disk_too_full_for_its_recording(tmp_path, small_disk):
    started = time.monotonic()
    r = _cli("run", "--map", "map1", "--runs-dir", str(small_disk / "runs"))
    assert r.returncode == 2 and time.monotonic() - started < 20
    assert "MB free; a session of this time limit needs about 50 MB" in r.stderr and "--no-recording" in r.stderr
    assert r.stderr.count("\n") == 1 and not (small_disk / "runs").exists()  # one line, nothing started


def test_a_shipped_experiment_is_named_as_a_shipped_map_is(tmp_path, monkeypatch):
    """An image has no checkout: `experiment smoke` is config/experiments/smoke.toml; a file
    of that name in the working folder wins, and an unknown name is one line."""
    from telehaptic.experiments.experiment_file import experiment_path

    monkeypatch.chdir(tmp_path)
    assert experiment_path("smoke") == SMOKE
    (tmp_path / "smoke").write_text("")
    assert experiment_path("smoke").resolve() == (tmp_path / "smoke").resolve()
    r = _cli("experiment", "no_such_grid", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    assert "no_such_grid: not a shipped experiment (" in r.stderr and "smoke" in r.stderr
    assert not (tmp_path / "o").exists()
