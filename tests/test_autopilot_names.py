"""Code outside gcs/autopilot asks an Autopilot what it needs instead of comparing autopilot
names (``== "px4"``, ``firmware.name == "ardupilot"``, ``in ("px4", ...)``)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from gcs.autopilot import AUTOPILOTS

GCS = Path(__file__).resolve().parents[1] / "gcs"
SOURCES = sorted(p for p in GCS.rglob("*.py") if p.relative_to(GCS).parts[0] != "autopilot")


def _names_in(node: ast.expr) -> bool:
    """Whether ``node`` is an autopilot name literal, or a tuple/list/set holding one."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value.lower() in AUTOPILOTS
    if isinstance(node, ast.Tuple | ast.List | ast.Set):
        return any(_names_in(e) for e in node.elts)
    return False


def comparisons(source: str) -> list[int]:
    """Lines of ``source`` that compare something with an autopilot name."""
    return [node.lineno for node in ast.walk(ast.parse(source))
            if isinstance(node, ast.Compare)
            and any(_names_in(e) for e in (node.left, *node.comparators))]


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(GCS)))
def test_no_autopilot_name_is_compared(path):
    lines = comparisons(path.read_text(encoding="utf-8"))
    assert not lines, f"{path.relative_to(GCS)}: autopilot name compared on lines {lines}"


def test_the_check_sees_each_form():
    assert comparisons('if p.autopilot == "ardupilot":\n    pass\n') == [1]
    assert comparisons('x = fw.name != "PX4"\n') == [1]
    assert comparisons('x = kind in ("px4", "generic")\n') == [1]
    assert comparisons('x = AUTOPILOTS.get(kind, PX4)\nif a == b:\n    pass\n') == []
