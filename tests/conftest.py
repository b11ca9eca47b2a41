"""Shared test helpers: the ../shared data folder (skipped with a reason where absent); checkpoint
comparison; numba's cache filled before the test workers start; the slow tests run first."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import settings

# The first call of a cached raster is slow; wall-clock deadlines would make tests flaky.
# CI draws the same examples every run (derandomize), so that a red run can be replayed.
settings.register_profile("mappohr", deadline=None, print_blob=True)
settings.register_profile("ci", parent=settings.get_profile("mappohr"), derandomize=True)
settings.load_profile("ci" if os.environ.get("CI") else "mappohr")

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"


def pytest_sessionstart(session):
    """With test workers (pytest-xdist), compile the package's numba code first, in two
    processes side by side (tests/warm_compiled.py), unless numba's cache is already newer than
    every compiled module: otherwise each worker, and each command a test runs, compiles what it
    meets first, often the same functions at the same time (about 80 s of CI's 2 cores)."""
    if session.config.pluginmanager.getplugin("dsession") is None or numba_cache_is_fresh():
        return
    script = Path(__file__).with_name("warm_compiled.py")
    parts = [subprocess.Popen([sys.executable, str(script), part], stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True) for part in ("searches", "rest")]
    for part in parts:
        _, err = part.communicate()
        if part.returncode:  # the tests that use that code will fail and say why
            lines = err.strip().splitlines() or ["(no output)"]
            print(f"tests/warm_compiled.py {part.args[-1]} failed: {lines[-1]}", file=sys.stderr)


def pytest_collection_modifyitems(items):
    """The slow tests first (in their order), then the rest: with every core busy, a long test
    started last leaves the other cores idle while it runs; started first, the short ones fill in
    around it."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


# A compiled function numba caches on its own: not one that is always inlined into its callers
# (planning/graph.py holds only those: no cache index is ever written beside it).
CACHED = re.compile(r'@numba\.njit\((?![^)]*inline="always")')


def numba_cache_is_fresh() -> bool:
    """Whether every module of the package with compiled functions has a numba cache index
    newer than itself, beside it (where numba keeps it when the package folder is writable)."""
    import mappohr

    for module in Path(mappohr.__file__).parent.rglob("*.py"):
        if CACHED.search(module.read_text(encoding="utf-8")):
            indexes = (module.parent / "__pycache__").glob(f"{module.stem}.*.nbi")
            if max((i.stat().st_mtime for i in indexes), default=0.0) < module.stat().st_mtime:
                return False
    return True


def shared_data(*parts: str) -> Path:
    """A file under ../shared/data, or skip the test where it is not there (a user's clone)."""
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"{path} is not here: the shared benchmark data comes with the development checkout only")
    return path


def movable_cells(graph) -> list[tuple[int, int]]:
    """The cells of a move graph that some move leaves, row by row (y, then x)."""
    ys, xs = graph.static_edges.any(axis=2).nonzero()
    return list(zip(xs.tolist(), ys.tolist()))


def differences(a, b, path="") -> list[str]:
    """Where two checkpoint values differ: tensors, dicts, lists and plain values, recursively."""
    import torch  # here: most tests never load torch

    if isinstance(a, torch.Tensor):
        return [] if isinstance(b, torch.Tensor) and torch.equal(a, b) else [path]
    if isinstance(a, dict):
        if not isinstance(b, dict) or set(a) != set(b):
            return [path]
        return [d for k in a for d in differences(a[k], b[k], f"{path}/{k}")]
    if isinstance(a, (list, tuple)):
        if not isinstance(b, (list, tuple)) or len(a) != len(b):
            return [path]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in differences(x, y, f"{path}/{i}")]
    return [] if a == b else [path]
