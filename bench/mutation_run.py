"""A small mutation run over the modules that carry the science (``make mutation``).

Each mutant is one careless edit made by ``ast`` in a copy of the project: an arithmetic
operator swapped (``+``/``-``, ``*``/``/``, ``**`` to ``*``), a sign dropped (unary
minus), a comparison inverted (``<``/``>=``, ``>``/``<=``, ``==``/``!=``), ``and``/``or``
swapped, or a number changed (an integer ``n`` to ``n + 1``, a float ``x`` to ``2 x``,
0.0 to 1.0; not the rounding thresholds below 1e-6).  Only function bodies are
mutated, and not their docstrings, ``raise`` and ``assert`` statements, strings,
indices, slices or keyword arguments (array plumbing: a changed index fails on a shape
at once): what is left is the arithmetic and the logic.
For every mutant the module's chosen tests run (``pytest -x``, one process, in the
copy); a mutant is *killed* when they fail (or run past the time limit), and
*survives* when they pass.  The kill rate and each survivor (file, line, the edit) are
printed, and with ``--json`` written out; ``docs/testing.md`` holds the last result
and says why each survivor survives.

The working tree is never touched: the copy is a temporary directory (the packages
and tests of ``git ls-files``, as they are on disk), and each mutant's file is
restored before the next.

Usage::

    .venv/bin/python bench/mutation_run.py                 # every module below
    .venv/bin/python bench/mutation_run.py models/se3.py   # one of them
    .venv/bin/python bench/mutation_run.py --list          # the mutants, not run
    .venv/bin/python bench/mutation_run.py --only models/se3.py#54 \\
        --only "tracking/errors.py:70:Div -> Mult"         # chosen mutants only

``--only`` (repeatable) re-runs a previous run's survivors without the whole run:
``FILE#INDEX`` is one mutant (the index ``--list`` and a run print, stable while the
file is unchanged), ``FILE:LINE`` the mutants of a line, ``FILE:LINE:EDIT`` those whose
edit starts with ``EDIT``.  A selection that matches no mutant is an error (a line that
moved since would otherwise pass as "nothing survived").
"""

from __future__ import annotations

import argparse
import ast
import copy
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

# The modules and the fast tests that are to catch their mutants (each set runs in 1 to
# 15 s on the shared 2-core machine, start-up included; the paper's tables, with sympy,
# are the slowest).
MODULES: dict[str, list[str]] = {
    "planning/timescaling.py": ["tests/planning/test_timescaling.py"],
    "tracking/errors.py": ["tests/tracking/test_errors.py"],
    "models/remus100.py": ["tests/models/test_remus100_forces.py"],
    "models/connection.py": ["tests/models/test_connection.py", "tests/reference/test_tables.py"],
    "models/se3.py": ["tests/models/test_se3.py"],
}
TIME_LIMIT_S = 120.0  # per mutant: far beyond a passing run, so a hang counts as killed

_SWAP_BINOPS: dict[type[ast.operator], type[ast.operator]] = {
    ast.Add: ast.Sub,
    ast.Sub: ast.Add,
    ast.Mult: ast.Div,
    ast.Div: ast.Mult,
    ast.Pow: ast.Mult,
}
# A comparison is inverted (``<`` to ``>=``): a rule turned around.  Its boundary
# shifted (``<`` to ``<=``) is, on continuous floats, the same rule but at exact
# equality, an equivalent mutant nearly always (the first run's 9 boundary survivors
# in planning/timescaling.py were all equivalent).
_SWAP_COMPARE: dict[type[ast.cmpop], type[ast.cmpop]] = {
    ast.Lt: ast.GtE,
    ast.LtE: ast.Gt,
    ast.Gt: ast.LtE,
    ast.GtE: ast.Lt,
    ast.Eq: ast.NotEq,
    ast.NotEq: ast.Eq,
}
# Numbers below this size are rounding thresholds (1e-9 on an imaginary part, a
# 1 + 1e-12 margin): doubled, they are the same test nearly always.
SMALLEST_MUTATED = 1e-6


@dataclass(frozen=True)
class Mutant:
    """One edit: the ``index``-th mutable node (in ``ast.walk`` order) of ``path``."""

    path: str
    index: int
    line: int
    description: str


@dataclass
class Outcome:
    mutant: Mutant
    killed: bool
    seconds: float
    detail: str


def _protected(tree: ast.Module) -> set[int]:
    """Ids of the nodes not to mutate: outside function bodies, docstrings, strings,
    ``raise`` and ``assert`` statements (what they say, not what the code computes)."""
    inside: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            body = node.body if isinstance(node.body, list) else [node.body]
            for stmt in body:
                inside.update(id(n) for n in ast.walk(stmt))
            # default values and annotations are interface, not arithmetic
            for arg in ast.walk(node.args):
                inside.discard(id(arg))
    protected: set[int] = set()
    for node in ast.walk(tree):
        if id(node) not in inside:
            protected.add(id(node))
        if isinstance(node, ast.Raise | ast.Assert | ast.JoinedStr):
            protected.update(id(n) for n in ast.walk(node))
        # indices, slices and keyword arguments (axis=1, dtype=...) are array plumbing:
        # a changed one fails on a shape at once, and says nothing about the science
        if isinstance(node, ast.Subscript):
            protected.update(id(n) for n in ast.walk(node.slice) if isinstance(n, ast.Constant))
        if isinstance(node, ast.keyword):
            protected.update(id(n) for n in ast.walk(node.value) if isinstance(n, ast.Constant))
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                protected.update(id(n) for n in ast.walk(first))
        if isinstance(node, ast.AnnAssign | ast.arg):
            protected.update(id(n) for n in ast.walk(node.annotation or ast.Pass()))
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.returns:
            protected.update(id(n) for n in ast.walk(node.returns))
    return protected


def _edits(node: ast.AST) -> Iterator[tuple[str, ast.AST]]:
    """The mutations of one node: (description, replacement node)."""
    if isinstance(node, ast.BinOp) and type(node.op) in _SWAP_BINOPS:
        new = copy.copy(node)
        new.op = _SWAP_BINOPS[type(node.op)]()
        yield f"{type(node.op).__name__} -> {type(new.op).__name__}", new
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        yield "drop unary minus", node.operand
    elif isinstance(node, ast.Compare) and len(node.ops) == 1:
        op = type(node.ops[0])
        if op in _SWAP_COMPARE:
            new = copy.copy(node)
            new.ops = [_SWAP_COMPARE[op]()]
            yield f"{op.__name__} -> {_SWAP_COMPARE[op].__name__}", new
    elif isinstance(node, ast.BoolOp):
        new = copy.copy(node)
        new.op = ast.Or() if isinstance(node.op, ast.And) else ast.And()
        yield f"{type(node.op).__name__} -> {type(new.op).__name__}", new
    elif (
        isinstance(node, ast.Constant)
        and type(node.value) in (int, float)
        and (node.value == 0 or abs(node.value) >= SMALLEST_MUTATED)
    ):
        value = node.value
        if isinstance(value, int):
            changed: int | float = value + 1
        else:
            changed = 1.0 if value == 0.0 else 2.0 * value
        yield f"constant {value!r} -> {changed!r}", ast.Constant(changed)


class _Replace(ast.NodeTransformer):
    def __init__(self, target: ast.AST, replacement: ast.AST) -> None:
        self.target, self.replacement = target, replacement

    def visit(self, node: ast.AST) -> ast.AST:
        if node is self.target:
            return ast.copy_location(self.replacement, node)
        return super().visit(node)


def mutants(path: str) -> list[tuple[Mutant, str]]:
    """Every mutant of ``path`` (relative to the repository) with its source."""
    source = (REPO / path).read_text()
    out = []
    index = 0
    tree = ast.parse(source)
    protected = _protected(tree)
    nodes = [n for n in ast.walk(tree) if id(n) not in protected]
    for position, node in enumerate(nodes):
        for description, _ in _edits(node):
            # edit a fresh tree, the same node found by its position in the walk
            fresh = ast.parse(source)
            shielded = _protected(fresh)
            target = [n for n in ast.walk(fresh) if id(n) not in shielded][position]
            replacement = dict(_edits(target))[description]
            mutated = ast.fix_missing_locations(_Replace(target, replacement).visit(fresh))
            line = getattr(node, "lineno", 0)
            out.append((Mutant(path, index, line, description), ast.unparse(mutated)))
            index += 1
    return out


def _copy_project(destination: Path) -> None:
    listed = subprocess.run(
        ["git", "ls-files"], cwd=REPO, check=True, capture_output=True, text=True
    ).stdout.split()
    keep = ("models/", "tracking/", "planning/", "ocp/", "missions/", "service/", "tests/")
    for name in listed + ["pyproject.toml"]:
        if name.startswith(keep) or name == "pyproject.toml":
            target = destination / name
            target.parent.mkdir(parents=True, exist_ok=True)
            if (REPO / name).exists():
                shutil.copy2(REPO / name, target)
    # the new tests not yet committed are part of the run too
    for test in {t for tests in MODULES.values() for t in tests}:
        shutil.copy2(REPO / test, destination / test)


def _run_tests(workdir: Path, tests: list[str]) -> tuple[bool, float, str]:
    """Whether the tests pass in ``workdir``, the time they took, and their last line."""
    env = dict(os.environ, AUVPLAN_COMPILE_RHS="0", PYTHONDONTWRITEBYTECODE="1")
    env["PYTHONPATH"] = str(workdir)
    # single process, and without the plugins these tests do not use: their loading
    # was 4 of a 5.3 s run of tests/planning/test_timescaling.py
    plugins = ("cacheprovider", "xdist", "schemathesis", "hypothesispytest", "anyio", "cov")
    command = [sys.executable, "-m", "pytest", "-q", "-x"]
    command += [arg for name in plugins for arg in ("-p", f"no:{name}")]
    started = time.perf_counter()
    try:
        result = subprocess.run(
            [*command, *tests], cwd=workdir, env=env, capture_output=True, text=True,
            timeout=TIME_LIMIT_S,
        )  # fmt: skip
    except subprocess.TimeoutExpired:
        return False, time.perf_counter() - started, f"timeout after {TIME_LIMIT_S:g} s"
    lines = [line for line in result.stdout.splitlines() if line.strip()]
    return result.returncode == 0, time.perf_counter() - started, lines[-1] if lines else ""


def _write(path: Path, outcomes: list[Outcome]) -> None:
    rows = [{**asdict(o.mutant), **asdict(o)} for o in outcomes]
    path.write_text(json.dumps(rows, indent=1, default=str))


@dataclass(frozen=True)
class Selector:
    """``--only``: one mutant (``FILE#INDEX``), the mutants of a line (``FILE:LINE``), or
    those of one edit on it (``FILE:LINE:EDIT``, the edit as ``--list`` prints it)."""

    text: str
    path: str
    index: int | None = None
    line: int | None = None
    edit: str | None = None

    @classmethod
    def parse(cls, text: str) -> Selector:
        if "#" in text:
            path, _, index = text.partition("#")
            if index.isdigit():
                return cls(text, path, index=int(index))
        else:
            path, _, rest = text.partition(":")
            line, _, edit = rest.partition(":")
            if line.isdigit():
                return cls(text, path, line=int(line), edit=edit.strip() or None)
        raise SystemExit(f"--only {text!r}: expected FILE#INDEX, FILE:LINE or FILE:LINE:EDIT")

    def matches(self, mutant: Mutant) -> bool:
        if mutant.path != self.path:
            return False
        if self.index is not None:
            return mutant.index == self.index
        return mutant.line == self.line and (
            self.edit is None or mutant.description.startswith(self.edit)
        )


def run(
    paths: list[str], json_path: Path | None = None, only: list[Selector] | None = None
) -> list[Outcome]:
    outcomes = []
    with tempfile.TemporaryDirectory(prefix="auvplan-mutation-") as tmp:
        workdir = Path(tmp)
        _copy_project(workdir)
        for path in paths:
            tests = MODULES[path]
            passed, seconds, last = _run_tests(workdir, tests)
            if not passed:
                raise SystemExit(f"{path}: its tests fail before any mutation ({last})")
            print(f"{path}: tests pass unmutated in {seconds:.1f} s ({last})", flush=True)
            original = (workdir / path).read_text()
            try:
                for mutant, source in mutants(path):
                    if only and not any(sel.matches(mutant) for sel in only):
                        continue
                    (workdir / path).write_text(source)
                    passed, seconds, last = _run_tests(workdir, tests)
                    outcome = Outcome(mutant, not passed, seconds, last)
                    outcomes.append(outcome)
                    if json_path is not None:  # as it goes: a stopped run keeps its part
                        _write(json_path, outcomes)
                    verdict = "killed  " if outcome.killed else "SURVIVED"
                    print(
                        f"  {verdict} {path}#{mutant.index} line {mutant.line} "
                        f"{mutant.description} ({seconds:.1f} s)",
                        flush=True,
                    )
            finally:
                (workdir / path).write_text(original)
    return outcomes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="*", help="modules to mutate (default: all)")
    parser.add_argument("--list", action="store_true", help="list the mutants, run nothing")
    parser.add_argument("--json", type=Path, help="write the outcomes to this file")
    parser.add_argument(
        "--only", action="append", default=[], metavar="FILE:LINE[:EDIT]",
        help="run only these mutants (repeatable); their modules need not be named",
    )  # fmt: skip
    args = parser.parse_args()
    only = [Selector.parse(text) for text in args.only]
    paths = list(dict.fromkeys(args.paths + [s.path for s in only])) or list(MODULES)
    unknown = [p for p in paths if p not in MODULES]
    if unknown:
        raise SystemExit(f"not in the run: {unknown} (known: {', '.join(MODULES)})")
    listed = {path: [m for m, _ in mutants(path)] for path in paths}  # each file once
    for selector in only:
        if not any(selector.matches(m) for m in listed[selector.path]):
            raise SystemExit(f"--only {selector.text}: no such mutant (see --list)")
    if args.list:
        for path in paths:
            for mutant in listed[path]:
                if not only or any(sel.matches(mutant) for sel in only):
                    print(f"{path}#{mutant.index} {path}:{mutant.line} {mutant.description}")
        return
    started = time.perf_counter()
    outcomes = run(paths, args.json, only)
    killed = sum(o.killed for o in outcomes)
    total = len(outcomes)
    print(f"\n{killed} of {total} mutants killed ({100 * killed / max(total, 1):.1f} %) "
          f"in {time.perf_counter() - started:.0f} s")  # fmt: skip
    for path in paths:
        mine = [o for o in outcomes if o.mutant.path == path]
        dead = sum(o.killed for o in mine)
        print(f"  {path}: {dead} of {len(mine)}")
    survivors = [o for o in outcomes if not o.killed]
    if survivors:
        print("survivors:")
        for o in survivors:
            print(f"  {o.mutant.path}#{o.mutant.index} line {o.mutant.line} {o.mutant.description}")
    if args.json:
        _write(args.json, outcomes)


if __name__ == "__main__":
    main()
