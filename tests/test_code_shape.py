"""The code's shape (issue 26): no function outside the tests takes more than 8
parameters or runs over 80 lines (docs/architecture.md).

Counted by ``ast`` over the packages, ``bench/`` and ``deploy/``: parameters are every
positional, keyword-only and star parameter except a method's ``self`` or ``cls``;
lines run from the ``def`` to the function's last line, its docstring included.  A
function that must break the rule goes in ``ALLOWED`` with the reason, and the docs say
why."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ROOMS = ("models", "tracking", "planning", "ocp", "missions", "service", "bench", "deploy")
MAX_PARAMETERS = 8
MAX_LINES = 80
ALLOWED: dict[str, str] = {}  # "path:name" -> why


def _functions(path: Path) -> list[tuple[str, int, int]]:
    """(name, parameters, lines) of every function in ``path``."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        a = node.args
        count = len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs)
        count += (a.vararg is not None) + (a.kwarg is not None)
        positional = a.posonlyargs + a.args
        if positional and positional[0].arg in ("self", "cls"):
            count -= 1
        assert node.end_lineno is not None
        out.append((node.name, count, node.end_lineno - node.lineno + 1))
    return out


def _sources() -> list[Path]:
    return sorted(p for room in ROOMS for p in (ROOT / room).rglob("*.py"))


def test_the_rooms_have_code_to_check() -> None:
    # not vacuous: the walk finds the packages' functions
    assert sum(len(_functions(p)) for p in _sources()) > 500


@pytest.mark.parametrize("room", ROOMS)
def test_no_function_takes_more_than_8_parameters_or_runs_over_80_lines(room: str) -> None:
    offenders = []
    for path in sorted((ROOT / room).rglob("*.py")):
        for name, parameters, lines in _functions(path):
            key = f"{path.relative_to(ROOT)}:{name}"
            if key in ALLOWED:
                continue
            if parameters > MAX_PARAMETERS or lines > MAX_LINES:
                offenders.append(f"{key} ({parameters} parameters, {lines} lines)")
    assert not offenders, offenders


def test_the_rule_catches_a_long_signature(tmp_path: Path) -> None:
    # the counter itself, on a function just past each limit
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_LINES))
    source = (
        "def wide(a, b, c, d, e, f, g, h, i):\n    pass\n\n"
        f"def tall():\n{body}\n\n"
        "class K:\n    def ok(self, a, b, c, d, e, f, g, h):\n        pass\n"
    )
    path = tmp_path / "sample.py"
    path.write_text(source)
    shapes = {name: (parameters, lines) for name, parameters, lines in _functions(path)}
    assert shapes["wide"] == (9, 2)
    assert shapes["tall"] == (0, MAX_LINES + 1)
    assert shapes["ok"] == (8, 2)
