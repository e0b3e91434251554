"""What README.md, BENCHMARKS.md, CHANGELOG.md and docs/ tell a user to type, and the files they
name: every `telehaptic …` line of a code block parses with the real parser, every
`python -m bench.regen NAME` names a figure, and every file path they name exists."""

import re
import shlex
from pathlib import Path

import pytest

from telehaptic.cli.parser import build_parser
from telehaptic.files import UsageError

ROOT = Path(__file__).resolve().parents[2]
FENCE = re.compile(r"^```[^\n]*\n(.*?)^```", re.M | re.S)
# a path inside the repository: a fixed top-level folder and a file below it, or a top-level file
TOP = r"(?:config|docs|bench|tests|common|slave|master|netem|telehaptic|\.ci)"
# (a path followed by `{`, `*` or `<` is a pattern: config/maps/map{1,2,3}.toml)
PATH = re.compile(
    rf"(?<![\w./-])({TOP}/[\w./-]*\w(?![\w./{{*<-])|(?:README|BENCHMARKS|CHANGELOG)\.md|Makefile|Dockerfile|compose\.yaml)"
)
FILE_TYPES = (".py", ".pyx", ".pyi", ".toml", ".md", ".png", ".yaml", ".txt", ".json", ".sh")
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")
INLINE = re.compile(r"`((?:\.venv/bin/)?telehaptic [^`\n]+)`")


def documents() -> list[Path]:
    return [ROOT / n for n in ("README.md", "BENCHMARKS.md", "CHANGELOG.md")] + sorted((ROOT / "docs").rglob("*.md"))


def commands(text: str) -> list[str]:
    """The command lines of the text's code blocks (continuation lines joined, comments cut),
    and the whole commands quoted inline (`telehaptic sim --map map3 --web`; not a pattern
    with placeholders such as `[--config F]`, nor a role's log line `telehaptic slave: …`)."""
    out = []
    for block in FENCE.findall(text):
        joined = re.sub(r"\\\n\s*", " ", block)
        for line in joined.splitlines():
            line = re.split(r"\s+#\s", line.strip().removeprefix("$ "), maxsplit=1)[0].strip()
            if re.search(r"(^|\s|/)telehaptic\s", line) or "bench.regen" in line:
                out.append(line)
    for span in INLINE.findall(FENCE.sub("", text)):
        words = span.split()
        placeholder = any(w.isupper() for w in words[1:] if not w.startswith("-"))  # --profile NAME
        whole = len(words) > 2 or len(words) == 2 and words[1].startswith("-")  # not a command's name alone
        if whole and not words[1].endswith(":") and not placeholder and not any(c in span for c in "[]…|<>{}"):
            out.append(span)
    return out


def command_errors(text: str) -> list[str]:
    """Each command line the real parser (or the figure registry) refuses, with why."""
    from bench.tables import FIGURES

    figures = {f.name for f in FIGURES}
    wrong = []
    for line in commands(text):
        words = shlex.split(line)
        if "bench.regen" in words:
            names = [w for w in words[words.index("bench.regen") + 1 :] if not w.startswith("-")]
            wrong += [f"{line}: no figure {n}" for n in names if n not in figures]
            continue
        at = next(i for i, w in enumerate(words) if w.endswith("telehaptic") and not w.startswith("-"))
        try:
            build_parser().parse_args(words[at + 1 :])
        except SystemExit as exc:  # --help, --version: a parser that ends at once, and well
            if exc.code:
                wrong.append(f"{line}: exit {exc.code}")
        except UsageError as exc:
            wrong.append(f"{line}: {exc}")
    return wrong


def path_errors(text: str, where: Path) -> list[str]:
    """Each path the text names that is not there: repository paths from the top, links from
    the document's own folder."""
    wrong = []
    for name in set(PATH.findall(text)):
        if any(part.split(".")[0].isupper() for part in name.split("/")[1:]):  # config/profiles/NAME.toml
            continue
        path = ROOT / name
        if "." in path.name and path.suffix not in FILE_TYPES:  # a module's member: common/ports.Link
            path = path.with_name(path.name.split(".")[0] + ".py")
        if not path.exists():
            wrong.append(name)
    for link in set(LINK.findall(text)):
        if not re.match(r"[a-z]+:", link) and not (where.parent / link).exists():
            wrong.append(link)
    return sorted(wrong)


@pytest.mark.parametrize("doc", documents(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_command_shown_parses(doc):
    assert command_errors(doc.read_text()) == []


@pytest.mark.parametrize("doc", documents(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_path_named_exists(doc):
    assert path_errors(doc.read_text(), doc) == []


def test_the_readme_shows_its_commands_and_stays_short():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    lines = commands(text)
    assert any(" sim " in f" {c} " for c in lines) and "make run" in text and "make test" in text


def test_a_stale_flag_or_path_is_found():
    """The checkers fail on what went stale: a flag the parser no longer has, an option's bad
    value, a figure that is gone, a file that was removed."""
    doc = (
        "```\ntelehaptic sim --map map2 --no-such-flag\n.venv/bin/telehaptic run --transport quic\n"
        "telehaptic experiment config/experiments/thesis.toml \\\n   --jobs 2   # fine\n"
        "python -m bench.regen nothing-of-that-name\n```\nSee config/sparse.toml and [x](nowhere.md).\n"
    )
    errors = command_errors(doc)
    assert len(errors) == 3 and "--no-such-flag" in errors[0] and "quic" in errors[1] and "nothing-of" in errors[2]
    assert path_errors(doc, ROOT / "docs" / "x.md") == ["config/sparse.toml", "nowhere.md"]
