"""docs/design.md "Small rooms", held by the code: no module over 350 lines and no function
over 60 in the product, but for the exemptions its table lists (each with its reason)."""

import re
from pathlib import Path

from bench.house import LONG_FUNCTION_LINES, LONG_MODULE_LINES, measure

ROOT = Path(__file__).resolve().parents[2]


def exemptions(design: Path = ROOT / "docs" / "design.md") -> set[str]:
    """The table between `<!-- exemptions -->` and `<!-- end exemptions -->`: `path` or `path:function`."""
    text = design.read_text()
    body = text[text.index("<!-- exemptions -->") : text.index("<!-- end exemptions -->")]
    return set(re.findall(r"^\| `([^`]+)` \|", body, re.M))


def test_no_room_is_larger_than_design_allows_but_the_listed_ones():
    house = measure(ROOT)
    allowed = exemptions()
    assert len(allowed) <= 5
    large = {m for m, _ in house.long_modules} | {f for f, _ in house.long_functions}
    assert large - allowed == set(), (LONG_MODULE_LINES, LONG_FUNCTION_LINES)
    assert allowed - large == set()  # an exemption no longer needed leaves the list


def test_the_measure_finds_a_long_function_and_a_long_module(tmp_path):
    (tmp_path / "telehaptic").mkdir()
    body = "\n".join(f"    x{i} = {i}" for i in range(LONG_FUNCTION_LINES))
    filler = "\n" * LONG_MODULE_LINES
    (tmp_path / "telehaptic" / "big.py").write_text(f"def long():\n{body}\n{filler}")
    (tmp_path / "tests").mkdir()
    house = measure(tmp_path)
    assert [f for f, _ in house.long_functions] == ["telehaptic/big.py:long"]
    assert [m for m, _ in house.long_modules] == ["telehaptic/big.py"]
