"""Shared test helpers: the ../shared data folder (skipped with a reason where absent)."""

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
