"""The layout of docs/design.md, held by the code: what each folder may import, the
application's wings in the layer order docs/design.md gives (its table is read here), and no
import cycle among the application's modules (function-level imports included)."""

import ast
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = {
    "common": "telehaptic.common",
    "slave": "telehaptic.slave",
    "master": "telehaptic.master",
    "netem": "telehaptic.netem",
}
# folder -> the project packages and the third-party modules it may import (docs/design.md "Layout")
ALLOWED = {
    "common": ({"telehaptic.common"}, {"numpy", "msgpack"}),
    "slave": ({"telehaptic.common", "telehaptic.slave"}, {"numpy", "pymunk"}),
    "master": ({"telehaptic.common", "telehaptic.master"}, {"numpy"}),
    "netem": ({"telehaptic.common", "telehaptic.netem"}, {"numpy"}),
}
MOST_TOP_LEVEL_MODULES = 8  # telehaptic/*.py: the foundation, __init__ and __main__


def layer_table(design: Path = ROOT / "docs" / "design.md") -> dict[str, int]:
    """wing -> layer, from the table between `<!-- layers -->` and `<!-- end layers -->`."""
    text = design.read_text()
    body = text[text.index("<!-- layers -->") : text.index("<!-- end layers -->")]
    layers = {}
    for row in re.finditer(r"^\| (\d+) \| ([^|]+) \|", body, re.M):
        for wing in re.findall(r"`(\w+)`", row.group(2)):
            layers[wing] = int(row.group(1))
    return layers


LAYERS = layer_table()


def _package(path: Path) -> str:
    """The dotted package a source file is in, as installed."""
    rel = path.relative_to(ROOT)
    if rel.parts[0] in PACKAGES:
        return PACKAGES[rel.parts[0]]
    return ".".join(rel.parts[:-1])


def _imports(path: Path) -> set[str]:
    package = _package(path)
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


def wing_of(module: str) -> str:
    """The wing a project module is in: `telehaptic.drivers.sim` -> drivers, `telehaptic.session`
    -> telehaptic (the foundation), `telehaptic.common.wave` -> common; `__main__` is cli's."""
    parts = module.split(".")
    if parts == ["telehaptic", "__main__"]:
        return "cli"
    if len(parts) > 1 and parts[1] in LAYERS and parts[1] != "telehaptic":
        return parts[1]
    return "telehaptic"


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def application_modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted((ROOT / "telehaptic").rglob("*.py"))}


@pytest.mark.parametrize("folder", sorted(ALLOWED))
def test_each_folder_imports_only_what_design_allows(folder):
    own, third = ALLOWED[folder]
    bad = []
    for path in sorted((ROOT / folder).glob("*.py")):
        for name in _imports(path):
            top = name.split(".")[0]
            if name.startswith("telehaptic"):
                if ".".join(name.split(".")[:2]) not in own:
                    bad.append((path.name, name))
            elif top not in sys.stdlib_module_names and top != "__future__" and top not in third:
                bad.append((path.name, name))
    assert bad == []


def test_the_layer_table_names_every_wing_and_the_foundation_is_small():
    wings = {p.parent.name for p in (ROOT / "telehaptic").glob("*/__init__.py")}
    assert wings == {w for w in LAYERS if w not in ("telehaptic", *PACKAGES)}
    assert set(PACKAGES) <= set(LAYERS) and "telehaptic" in LAYERS
    top = sorted(p.name for p in (ROOT / "telehaptic").glob("*.py"))
    assert len(top) <= MOST_TOP_LEVEL_MODULES, top


def test_every_application_import_goes_to_its_own_wing_or_a_lower_layer():
    bad = []
    for mod, path in application_modules().items():
        own = wing_of(mod)
        for name in _imports(path):
            if not name.startswith("telehaptic") or name == "telehaptic":
                continue
            parts = name.split(".")
            other = parts[1] if len(parts) > 1 and parts[1] in PACKAGES else wing_of(name)
            if other != own and LAYERS[other] >= LAYERS[own]:
                bad.append(f"{mod} ({own}, layer {LAYERS[own]}) imports {name} ({other}, layer {LAYERS[other]})")
    assert bad == []


def test_wing_of_reads_the_layers():
    assert wing_of("telehaptic.drivers.sim") == "drivers" and LAYERS["drivers"] > LAYERS["link"]
    assert wing_of("telehaptic.session") == "telehaptic" and LAYERS["telehaptic"] < LAYERS["results"]
    assert LAYERS["cli"] == max(LAYERS.values()) and LAYERS["common"] == 0


def test_no_import_cycle_in_the_application():
    modules = application_modules()
    graph = {}
    for mod, path in modules.items():
        graph[mod] = {n for n in _imports(path) if n in modules and n != mod and n != "telehaptic"}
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
