"""The figures of README.md, BENCHMARKS.md and docs/ (bench/regen.py): a block whose wire
protocol or profile hash is not what the code computes now is stale and fails here, and the
smoke table is made again and compared with the committed one."""

from pathlib import Path

from bench.regen import ROOT, doc_files, header, read_blocks, stale_blocks
from bench.tables import FIGURES, smoke
from telehaptic.common.wire import VERSION
from telehaptic.configfile import profile_hash


def test_every_figure_shown_is_current():
    files = doc_files()
    assert {ROOT / "README.md", ROOT / "BENCHMARKS.md"} <= set(files)
    shown = {b.name for f in files for b in read_blocks(f)}
    assert {"smoke", "compression", "noise", "wire", "headline", "thesis"} <= shown
    assert stale_blocks(files, FIGURES) == []


def test_a_block_from_another_protocol_or_profile_is_stale(tmp_path):
    """The checker recomputes the protocol and each profile's hash: a header that says
    otherwise (an old table left in place) is reported, whatever else it says."""
    fig = next(f for f in FIGURES if f.name == "smoke")
    current = f"<!-- figure smoke -->\n{header(fig, 'abc1234')}\n| x |\n<!-- end figure smoke -->\n"
    now = profile_hash("default")
    cases = {
        "current": (current, None),
        "protocol": (current.replace(f"wire protocol {VERSION}", f"wire protocol {VERSION - 1}"), "wire protocol"),
        "profile": (current.replace(f"(config {now})", "(config 0badc0de)"), "0badc0de"),
        "figure": (current.replace("figure smoke -->", "figure no-such-figure -->"), "no such figure"),
        "header": (current.replace(header(fig, "abc1234"), ""), "no header line"),
        "empty": ("<!-- figure smoke -->\n<!-- end figure smoke -->\n", "empty"),
    }
    for what, (text, words) in cases.items():
        path = tmp_path / f"{what}.md"
        path.write_text(f"before\n{text}after\n")
        wrong = stale_blocks([path], FIGURES)
        assert (wrong == []) if words is None else (len(wrong) == 1 and words in wrong[0]), (what, wrong)


def test_the_smoke_table_is_what_the_program_makes_now():
    """Its runs are deterministic for their seeds: the committed table, made again."""
    (block,) = [b for b in read_blocks(ROOT / "BENCHMARKS.md") if b.name == "smoke"]
    committed = block.body.split("\n", 2)[2]  # below the header line and the blank one
    assert committed == smoke(jobs=1).rstrip("\n") + "\n"


def test_regen_writes_a_block_into_every_file_that_holds_it(tmp_path):
    """A figure shown in two files is one figure: both blocks get the same table."""
    from bench.regen import write_figure

    fig = next(f for f in FIGURES if f.name == "smoke")
    a, b = tmp_path / "a.md", tmp_path / "b.md"
    for p in (a, b):
        p.write_text("before\n<!-- figure smoke -->\nold\n<!-- end figure smoke -->\nafter\n")
    assert write_figure(fig, "| x |\n", [a, b, tmp_path / "a.md"]) == []
    for p in (a, b):
        body = read_blocks(p)[0].body
        assert body.endswith("\n| x |\n") and f"profile default (config {profile_hash('default')})" in body
        assert p.read_text().startswith("before\n") and p.read_text().endswith("after\n")
    assert write_figure(fig, {"smoke.part": "y"}, [a]) == ["smoke.part"]  # no file holds that block


def test_docs_name_no_figure_that_does_not_exist():
    names = {f.name for f in FIGURES}
    for path in doc_files():
        for b in read_blocks(path):
            assert b.name.split(".")[0] in names, (Path(path).name, b.name)
