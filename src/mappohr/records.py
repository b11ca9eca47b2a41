"""The record of a run: what was run, on which code, when, on what machine, with which software.

A published table is made from one run's record (``docs/records/NAME.json``, rendered by
``docs/tables.py``). :func:`run_record` makes a record's header; the command that made the run
adds its results beside it (``mappohr benchmark`` writes ``OUT/record.json``).
"""

from __future__ import annotations

import json
import math
import os
import platform
import shlex
import subprocess
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Sequence

from .files import atomic_write_text

#: The packages whose versions a record names, beside Python and mappohr itself.
SOFTWARE = ("numpy", "numba", "torch", "shapely")


def run_record(command: Sequence[str]) -> dict:
    """The header of a record: ``command`` (a list of command lines; here the one given, as a
    shell would read it), ``commit`` (of the code that runs, ``git rev-parse HEAD`` where the
    package lies in a git checkout, ``-dirty`` appended when tracked files differ from it, else
    ``"unknown"``), ``date`` (ISO 8601, UTC), ``machine`` (``cores``: ``os.cpu_count()``,
    ``platform``) and ``software`` (the versions of Python, mappohr and :data:`SOFTWARE`)."""
    return {
        "command": [shlex.join(str(part) for part in command)],
        "commit": commit(),
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": {"cores": os.cpu_count(), "platform": platform.platform()},
        "software": {"python": platform.python_version(),
                     **{name: _version(name) for name in ("mappohr", *SOFTWARE)}},
    }


def commit(where: Path | None = None) -> str:
    """The commit of the git checkout that tracks ``where`` (default: this package's source), with
    ``-dirty`` when tracked files differ from it; ``"unknown"`` outside a checkout, for files it
    does not track (an installed copy inside some other checkout) or without git."""
    folder = Path(where or Path(__file__).resolve().parent)

    def git(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=folder, capture_output=True, text=True, timeout=30,
                              check=True).stdout.strip()

    try:
        if not git("ls-files", "--", "."):
            return "unknown"
        head, changed = git("rev-parse", "HEAD"), git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{head}-dirty" if changed else (head or "unknown")


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"


def write_record(path: str | os.PathLike, record: dict) -> Path:
    """``record`` as JSON, atomically; a number that is not finite (a mean over no episode) is null."""
    return atomic_write_text(path, json.dumps(_finite(record), indent=1) + "\n")


def _finite(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {key: _finite(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(item) for item in value]
    return value
