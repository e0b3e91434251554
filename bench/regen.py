"""The figures of README.md, BENCHMARKS.md and docs/, made anew by the program.

    python -m bench.regen [NAME ...] [--quick | --long | --all] [--list] [--jobs N]

A figure lives in a block of one or more of those files:

    <!-- figure compression -->
    *`python -m bench.regen compression` · 2026-12-22 · commit 1a2b3c4 · wire protocol 8 ·
    profile default (config 3f2a9c1d) · x86_64, 2 cores, Python 3.11.7*

    | map | algorithm | ...
    <!-- end figure compression -->

The header names the command that made the block, the day, the commit, the wire protocol
and the profiles it ran on, each with the hash of its merged configuration: a block whose
protocol or profile hash is not what the code computes now is stale, and
tests/bench/test_regen.py fails on it. With no NAME, the quick figures are made (sim
runs, a few minutes in all); --long the distributed sessions and grids (an hour or more);
--all both. Each block is written into every file that holds it as soon as it is made.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import subprocess
import sys
from collections.abc import Iterable
from dataclasses import dataclass
from datetime import date
from pathlib import Path

from bench.grid import ROOT, Figure

DOCS = ("README.md", "BENCHMARKS.md", "docs")  # where blocks may live (docs/: every .md below it)
BLOCK = re.compile(r"<!-- figure (?P<name>[\w.-]+) -->\n(?P<body>.*?)<!-- end figure (?P=name) -->\n", re.S)
HEADER = re.compile(r"^\*`python -m bench\.regen (?P<name>[\w-]+)` · (?P<day>\d{4}-\d\d-\d\d) · (?P<rest>.*)\*$", re.M)
PROTOCOL = re.compile(r"wire protocol (\d+)")
PROFILE = re.compile(r"([\w-]+) \(config ([0-9a-f]{8})\)")


@dataclass(frozen=True)
class Block:
    """A block as a file holds it."""

    path: Path
    name: str
    protocol: int | None
    profiles: tuple[tuple[str, str], ...]  # (name, config hash) as the header says
    body: str


def doc_files(root: Path = ROOT) -> list[Path]:
    """The Markdown files that may hold blocks."""
    out = []
    for entry in DOCS:
        p = root / entry
        out += sorted(p.rglob("*.md")) if p.is_dir() else [p] if p.exists() else []
    return out


def read_blocks(path: Path) -> list[Block]:
    """Every block of a file, with what its header claims."""
    blocks = []
    for m in BLOCK.finditer(path.read_text()):
        head = HEADER.search(m["body"])
        rest = head["rest"] if head else ""
        proto = PROTOCOL.search(rest)
        blocks.append(Block(path, m["name"], int(proto[1]) if proto else None, tuple(PROFILE.findall(rest)), m["body"]))
    return blocks


def stale_blocks(files: Iterable[Path], figures: Iterable[Figure]) -> list[str]:
    """What is wrong with each block, one line each: a block of no figure, a header missing, or
    a wire protocol or profile hash other than what the code computes now (recomputed here,
    not read from anywhere)."""
    from telehaptic.common.wire import VERSION
    from telehaptic.configfile import profile_hash

    known = {f.name: f for f in figures}
    wrong = []
    for path in files:
        for b in read_blocks(path):
            where = f"{path.name}: figure {b.name}"
            fig = known.get(b.name.split(".")[0])
            if fig is None:
                wrong.append(f"{where}: no such figure in bench/tables.py")
                continue
            if not b.body.strip():
                wrong.append(f"{where}: empty: make it with `python -m bench.regen {fig.name}`")
                continue
            if b.protocol is None:
                wrong.append(f"{where}: no header line (`python -m bench.regen {fig.name}` writes it)")
                continue
            if b.protocol != VERSION:
                wrong.append(f"{where}: made with wire protocol {b.protocol}, the code is at {VERSION}")
            named = tuple(name for name, _ in b.profiles)
            if named != fig.profiles:
                wrong.append(f"{where}: names profiles {named}, the figure runs on {fig.profiles}")
            for name, digest in b.profiles:
                now = profile_hash(name) if name in fig.profiles else None
                if now is not None and digest != now:
                    wrong.append(f"{where}: profile {name} was config {digest}, it is {now} now")
    return wrong


def header(fig: Figure, made_at: str) -> str:
    """The block's first line: command, day, commit, protocol, profiles with hashes (none for a
    figure that runs on no configuration), machine."""
    from telehaptic.common.wire import VERSION
    from telehaptic.configfile import profile_hash

    word = "profile" if len(fig.profiles) == 1 else "profiles"
    profiles = ", ".join(f"{p} (config {profile_hash(p)})" for p in fig.profiles)
    machine = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    on = f" · {word} {profiles}" if fig.profiles else ""
    return (
        f"*`python -m bench.regen {fig.name}` · {date.today().isoformat()} · commit {made_at} · "
        f"wire protocol {VERSION}{on} · {machine}*\n"
    )


def commit() -> str:
    """The short commit the figures come from; "+" when the tree had changes besides (asked once,
    before the first block is written: the blocks themselves are changes)."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True)
    except OSError:
        return "unknown"
    return head.stdout.strip() + ("+" if dirty.stdout.strip() else "") if head.returncode == 0 else "unknown"


def replace_block(text: str, name: str, body: str) -> tuple[str, int]:
    """`text` with every block `name` holding `body`; and how many there were."""
    pattern = re.compile(rf"<!-- figure {re.escape(name)} -->\n.*?<!-- end figure {re.escape(name)} -->\n", re.S)
    new = f"<!-- figure {name} -->\n{body}<!-- end figure {name} -->\n"
    return pattern.subn(lambda _: new, text)


def write_figure(fig: Figure, made: str | dict[str, str], files: Iterable[Path], made_at: str = "") -> list[str]:
    """The figure's blocks into every file that holds them (each file rewritten whole by one
    rename); the names of the blocks no file holds. `made_at`: the commit (regen's `commit()`)."""
    parts = made if isinstance(made, dict) else {fig.name: made}
    top = header(fig, made_at or commit())
    missing = []
    for name, body in parts.items():
        if not _write_block(name, top + "\n" + body.rstrip("\n") + "\n", files):
            missing.append(name)
    return missing


def _write_block(name: str, block: str, files: Iterable[Path]) -> int:
    found = 0
    for path in files:
        text, n = replace_block(path.read_text(), name, block)
        if n:
            tmp = path.with_name(f".{path.name}.tmp")
            tmp.write_text(text)
            os.replace(tmp, path)
            found += n
    return found


def main(argv: list[str] | None = None) -> int:
    from bench.tables import FIGURES

    by_name = {f.name: f for f in FIGURES}
    ap = argparse.ArgumentParser(prog="python -m bench.regen", description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", metavar="NAME", help="figures to make (default: the quick ones)")
    which = ap.add_mutually_exclusive_group()
    which.add_argument("--quick", action="store_true", help="the figures of simulated sessions (the default)")
    which.add_argument("--long", action="store_true", help="the distributed sessions and whole grids")
    which.add_argument("--all", action="store_true", help="every figure")
    ap.add_argument("--list", action="store_true", help="list the figures and where they are")
    ap.add_argument("--check", action="store_true", help="say which blocks are stale (as the test does)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes for the grids")
    args = ap.parse_args(argv)
    files = doc_files()
    if args.list:
        where: dict[str, list[str]] = {}
        for f in files:
            for b in read_blocks(f):
                where.setdefault(b.name.split(".")[0], []).append(str(f.relative_to(ROOT)))
        for fig in FIGURES:
            kind = "long " if fig.long else "quick"
            print(f"{fig.name:<22} {kind} {', '.join(fig.profiles):<24} {', '.join(where.get(fig.name, [])) or '-'}")
        return 0
    if args.check:
        wrong = stale_blocks(files, FIGURES)
        print("\n".join(wrong) or "regen: every block is current", file=sys.stderr if wrong else sys.stdout)
        return 1 if wrong else 0
    unknown = [n for n in args.names if n not in by_name]
    if unknown:
        print(f"regen: no figure {', '.join(unknown)}; known: {', '.join(by_name)}", file=sys.stderr)
        return 2
    if args.names:
        chosen = [by_name[n] for n in args.names]
    else:
        chosen = [f for f in FIGURES if args.all or f.long == args.long]
    made_at = commit()
    for fig in chosen:
        print(f"regen: {fig.name} ...", file=sys.stderr, flush=True)
        for name in write_figure(fig, fig.make(args.jobs), files, made_at):
            print(f"regen: {name}: no file holds its block (add `<!-- figure {name} -->`)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
