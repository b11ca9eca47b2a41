"""The package's import graph: no circle anywhere (function-level imports included), and every
module imports on its own, first, in a fresh interpreter."""

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import mappohr

PACKAGE = Path(mappohr.__file__).parent


def modules() -> dict[str, Path]:
    """Every module of the package by dotted name (a package by its own name)."""
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        if parts[-1] != "__main__":  # running it runs the command line
            found[".".join(parts)] = path
    return found


def imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The package's modules that ``name`` imports, anywhere in it (a function body too)."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([node.module] if node.module else []))
            submodules = {f"{base}.{a.name}" for a in node.names} & known
            found.update(submodules)
            # ``from . import classic`` needs the submodule, not more of the package than Python loads anyway
            if len(submodules) < len(node.names):
                found.add(base)
    return {m for m in found if m in known and m != name}


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every circle a depth-first walk of ``graph`` meets, each as the trail that closes it."""
    state, found = {}, []

    def visit(name, trail):
        state[name] = "open"
        for other in sorted(graph[name]):
            if state.get(other) == "open":
                found.append(trail[trail.index(other):] + [other])
            elif other not in state:
                visit(other, trail + [other])
        state[name] = "done"

    for name in sorted(graph):
        if name not in state:
            visit(name, [name])
    return found


def test_no_import_circle():
    table = modules()
    graph = {name: imports(name, path, set(table)) for name, path in table.items()}
    found = circles(graph)
    assert not found, "import circles: " + "; ".join(" -> ".join(c) for c in found)
    assert "mappohr.learn.mappo" not in graph["mappohr.learn.checkpoint"], "checkpoints know no learner"


def room(module: str) -> str:
    """The package a module lives in: ``mappohr.control.export`` -> ``control``; a module of
    the top level (``mappohr.evaluate``) is a room of its own."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def test_no_arrow_runs_back_up_between_packages():
    """Between the packages (rooms, a top-level module being a room of its own) no circle
    either: a module-level check passes when ``learn.export`` imports ``control`` and
    ``control.learned`` imports ``learn``, though the two packages then lean on each other."""
    table = modules()
    arrows = {room(name): set() for name in table}
    for name, path in table.items():
        arrows[room(name)] |= {room(other) for other in imports(name, path, set(table))} - {room(name)}
    assert "learn" in arrows["control"] and "control" in arrows["cli"], "the check sees the arrows"
    assert not circles(arrows), "package circles: " + "; ".join(" -> ".join(c) for c in circles(arrows))


@pytest.mark.slow
def test_every_module_imports_alone_in_a_fresh_interpreter():
    # One interpreter for all, forgetting every module of ours before the next: a circle shows
    # only in the order in which our modules load, and torch loaded once keeps this to seconds
    # (an interpreter per module would take a minute of CI).
    script = """
import importlib, json, sys, traceback
failures = {}
for name in json.loads(sys.argv[1]):
    for loaded in [m for m in sys.modules if m == "mappohr" or m.startswith("mappohr.")]:
        del sys.modules[loaded]
    try:
        importlib.import_module(name)
    except Exception:
        failures[name] = traceback.format_exc(limit=-3)
print(json.dumps(failures))
"""
    names = sorted(modules())
    assert "mappohr.learn.checkpoint" in names and "mappohr.cli.evaluate" in names
    # Byte code written (where the environment says not to): each module is compiled from source
    # once, not once for every module that imports it (a third of the time).
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    done = subprocess.run([sys.executable, "-c", script, json.dumps(names)], capture_output=True, text=True,
                          check=True, cwd=PACKAGE.parent, env=env)
    failures = json.loads(done.stdout.splitlines()[-1])
    assert not failures, "\n".join(f"{name}:\n{trace}" for name, trace in failures.items())
