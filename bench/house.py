"""How the house is kept, measured from the source: modules over ~350 lines, functions over
~60, parameters typed `Any` or `argparse.Namespace` below the command line's edge, imports
inside functions, modules directly in telehaptic/, and fixed sleeps in the tests.

    python -m bench.house [CHECKOUT]   # default: this one; any older checkout works too
"""

from __future__ import annotations

import ast
import sys
from dataclasses import dataclass
from pathlib import Path

PRODUCT = ("telehaptic", "common", "master", "slave", "netem")
LONG_MODULE_LINES = 350
LONG_FUNCTION_LINES = 60


@dataclass(frozen=True)
class House:
    long_modules: list[tuple[str, int]]
    long_functions: list[tuple[str, int]]
    any_params: list[str]
    namespace_params: list[str]
    inner_imports: list[str]
    top_level_modules: int
    fixed_sleeps: list[str]


def _edge(rel: str) -> bool:
    """The command line's edge: telehaptic/cli/ (before the wings: telehaptic/cli.py)."""
    return rel.startswith("telehaptic/cli")


def _functions(tree: ast.AST) -> list[ast.FunctionDef | ast.AsyncFunctionDef]:
    return [n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]


def _annotation(arg: ast.arg) -> str:
    return ast.unparse(arg.annotation) if arg.annotation is not None else ""


def _inner_imports(fn: ast.AST) -> list[ast.Import | ast.ImportFrom]:
    return [n for n in ast.walk(fn) if isinstance(n, (ast.Import, ast.ImportFrom))]


def measure(root: Path) -> House:
    long_modules, long_functions, any_params, ns_params, inner = [], [], [], [], []
    for top in PRODUCT:
        for path in sorted((root / top).rglob("*.py")):
            rel = str(path.relative_to(root))
            text = path.read_text()
            if (n := len(text.splitlines())) > LONG_MODULE_LINES:
                long_modules.append((rel, n))
            tree = ast.parse(text)
            outer = set()
            for fn in _functions(tree):
                length = (fn.end_lineno or fn.lineno) - fn.lineno + 1
                if length > LONG_FUNCTION_LINES:
                    long_functions.append((f"{rel}:{fn.name}", length))
                args = fn.args.posonlyargs + fn.args.args + fn.args.kwonlyargs
                for a in args:
                    kind = _annotation(a)
                    if not _edge(rel) and kind in ("Any", "typing.Any"):
                        any_params.append(f"{rel}:{fn.name}({a.arg})")
                    if not _edge(rel) and "Namespace" in kind:
                        ns_params.append(f"{rel}:{fn.name}({a.arg})")
                for imp in _inner_imports(fn):
                    if id(imp) not in outer:
                        outer.add(id(imp))
                        inner.append(f"{rel}:{imp.lineno}")
    top_level = len(list((root / "telehaptic").glob("*.py")))
    return House(long_modules, long_functions, any_params, ns_params, inner, top_level, _fixed_sleeps(root))


def _fixed_sleeps(root: Path) -> list[str]:
    """`time.sleep(constant)` in the tests outside a loop (a loop's sleep paces it or polls):
    a wait of a fixed time, each with its seconds."""
    out = []
    for path in sorted((root / "tests").rglob("*.py")):
        tree = ast.parse(path.read_text())
        in_loop = {id(n) for loop in ast.walk(tree) if isinstance(loop, (ast.For, ast.While)) for n in ast.walk(loop)}
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Call)
                and id(node) not in in_loop
                and ast.unparse(node.func) in ("time.sleep", "sleep")
                and node.args
                and isinstance(node.args[0], ast.Constant)
            ):
                out.append(f"{path.relative_to(root)}:{node.lineno} {node.args[0].value!s} s")
    return out


def _seconds(sleeps: list[str]) -> str:
    return f"{sum(float(s.split()[1]) for s in sleeps):.1f} s in all"


def report(h: House) -> str:
    rows = [
        (
            f"modules over {LONG_MODULE_LINES} lines",
            len(h.long_modules),
            ", ".join(f"{m} {n}" for m, n in h.long_modules),
        ),
        (
            f"functions over {LONG_FUNCTION_LINES} lines",
            len(h.long_functions),
            ", ".join(f"{f} {n}" for f, n in h.long_functions),
        ),
        ("parameters typed Any below the edge", len(h.any_params), ""),
        ("parameters typed argparse.Namespace below the edge", len(h.namespace_params), ""),
        ("imports inside functions", len(h.inner_imports), ""),
        ("modules directly in telehaptic/", h.top_level_modules, ""),
        ("fixed sleeps in tests/ (a constant, outside a loop)", len(h.fixed_sleeps), _seconds(h.fixed_sleeps)),
    ]
    return "\n".join(f"{what:<52} {n:>4}  {detail}".rstrip() for what, n, detail in rows) + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    root = Path(argv[0]) if argv else Path(__file__).resolve().parents[1]
    sys.stdout.write(report(measure(root)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
