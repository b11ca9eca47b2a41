"""Shared test helpers: the ../shared data folder (skipped with a reason where absent); checkpoint comparison."""

import os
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


def shared_data(*parts: str) -> Path:
    """A file under ../shared/data, or skip the test where it is not there (a user's clone)."""
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"{path} is not here: the shared benchmark data comes with the development checkout only")
    return path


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
