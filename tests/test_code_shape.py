"""The shape of the code, as issue-level rules a reader relies on: compiled functions take
named records, not long positional lists; no module reaches into another's private names;
the eight directions are written down once (and once more, independently, by the validator)."""

import ast
from pathlib import Path

import numpy as np

import mappohr
from mappohr import geometry, validate

PACKAGE = Path(mappohr.__file__).parent
MOST_POSITIONAL = 12  # beyond this, two same-typed arrays swapped compile and run silently


def sources():
    return sorted(PACKAGE.rglob("*.py"))


def compiled_functions(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef) and any("njit" in ast.unparse(d) or "numba.jit" in ast.unparse(d)
                                                     for d in node.decorator_list):
            yield node


def test_no_compiled_function_takes_more_than_twelve_positional_parameters():
    long = [f"{path.relative_to(PACKAGE)}:{f.name} ({len(f.args.args)})" for path in sources()
            for f in compiled_functions(ast.parse(path.read_text())) if len(f.args.args) > MOST_POSITIONAL]
    assert sum(1 for path in sources() for _ in compiled_functions(ast.parse(path.read_text()))) > 30, "the check sees them"
    assert not long, "pass a named record instead: " + ", ".join(long)


def test_no_module_imports_another_modules_private_names():
    found = []
    for path in sources():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level and node.module:
                found += [f"{path.relative_to(PACKAGE)}: {node.module}.{a.name}" for a in node.names
                          if a.name.startswith("_") and not a.name.startswith("__")]
    assert not found, "private names imported across modules: " + ", ".join(found)


def test_the_directions_are_written_once_and_the_validators_witness_agrees():
    table = [list(step) for step in geometry.DIRECTIONS]
    where = []
    for path in sources():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.Tuple, ast.List)) and len(node.elts) == 8:
                try:
                    value = [list(step) for step in ast.literal_eval(node)]
                except (ValueError, TypeError, SyntaxError):
                    continue
                if value == table:
                    where.append(path.relative_to(PACKAGE).as_posix())
    assert sorted(where) == ["geometry.py"], f"the eight directions are written in {where}"
    assert {step: h for step, h in validate.STEPS.items()} == {tuple(s): h for h, s in enumerate(geometry.STEPS.tolist())}
    for h, (dx, dy) in enumerate(geometry.DIRECTIONS):
        assert geometry.HEADING_OF_STEP[dx + 1, dy + 1] == h and geometry.heading_of(dx, dy) == h
        assert np.isclose(geometry.STEP_COST[h], np.hypot(dx, dy))
    assert geometry.HEADING_OF_STEP[1, 1] == -1
