"""The layout of docs/design.md, held by the code: what each folder may import, and no import
cycle among the application's modules (function-level imports included)."""

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = {
    "common": "telehaptic.common",
    "slave": "telehaptic.slave",
    "master": "telehaptic.master",
    "netem": "telehaptic.netem",
    "telehaptic": "telehaptic",
}
# folder -> the project packages and the third-party modules it may import (docs/design.md "Layout")
ALLOWED = {
    "common": ({"telehaptic.common"}, {"numpy", "msgpack"}),
    "slave": ({"telehaptic.common", "telehaptic.slave"}, {"numpy", "pymunk"}),
    "master": ({"telehaptic.common", "telehaptic.master"}, {"numpy"}),
    "netem": ({"telehaptic.common", "telehaptic.netem"}, {"numpy"}),
}


def _imports(path: Path, package: str) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                out.add(f"{base}.{node.module}" if node.module else base)
            else:
                out.add(node.module or "")
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def _project(name: str) -> str | None:
    """The project package an import belongs to (telehaptic.common, ...), None if third-party."""
    if not name.startswith("telehaptic"):
        return None
    parts = name.split(".")
    return ".".join(parts[:2]) if len(parts) > 1 and parts[1] in PACKAGES else "telehaptic"


@pytest.mark.parametrize("folder", sorted(ALLOWED))
def test_each_folder_imports_only_what_design_allows(folder):
    own, third = ALLOWED[folder]
    bad = []
    for path in sorted((ROOT / folder).glob("*.py")):
        for name in _imports(path, PACKAGES[folder]):
            top = name.split(".")[0]
            project = _project(name)
            if project is not None:
                if project not in own:
                    bad.append((path.name, name))
            elif top not in sys.stdlib_module_names and top != "__future__" and top not in third:
                bad.append((path.name, name))
    assert bad == []


def test_no_import_cycle_in_the_application():
    graph = {}
    for path in (ROOT / "telehaptic").glob("*.py"):
        mod = f"telehaptic.{path.stem}"
        graph[mod] = {n for n in _imports(path, "telehaptic") if _project(n) == "telehaptic" and n != "telehaptic"}
    seen, cycles = {}, []

    def visit(node, stack):
        seen[node] = "open"
        for nxt in sorted(graph.get(node, ())):
            if seen.get(nxt) == "open":
                cycles.append(stack[stack.index(nxt) :] + [nxt])
            elif nxt not in seen:
                visit(nxt, stack + [nxt])
        seen[node] = "done"

    for mod in sorted(graph):
        if mod not in seen:
            visit(mod, [mod])
    assert cycles == []
