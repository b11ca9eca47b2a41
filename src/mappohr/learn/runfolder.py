"""The run folder of one training: one writer at a time, no stale files, no mix of two runs.

- ``DIR/.lock`` holds the writer's process id and host; it is made with a hard link of a
  complete temporary file (atomic, never empty), so a second training into the folder is
  refused. A lock whose process is gone (on this host) is stale: it is taken over, with a note.
  The lock is removed when the training ends, however it ends short of ``kill -9``.
- Temporary files the project's atomic writes left behind (a kill during a write) are removed.
- A new run into a folder that holds another run's checkpoints or log is refused, unless it
  resumes that run (``--resume``) or ``--force`` deletes them first; only the project's own
  files are deleted, never anything else in the folder.
"""

from __future__ import annotations

import os
import re
import socket
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

from ..errors import InputError
from .checkpoint import checkpoints

LOCK = ".lock"
# The name files.atomic_write gives a temporary file: ".<name>.<random>.tmp" beside <name>.
TEMPORARY = re.compile(r"^\.(checkpoint-\d{10}\.pt|log\.csv|\.lock)\.[A-Za-z0-9_]+\.tmp$")
TENSORBOARD = "tensorboard"
LOG = "log.csv"


def _alive(pid: int) -> bool:
    """Whether a process of this id runs on this host (one of another user counts as alive)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _owner(lock: Path) -> tuple[int, str] | None:
    """(pid, host) written in a lock file; None when it cannot be read."""
    try:
        pid, host = lock.read_text(encoding="utf-8").split()[:2]
        return int(pid), host
    except (OSError, ValueError):
        return None


class RunFolder:
    """The lock on a run folder and its tidying, as a context manager (see the module's text)."""

    def __init__(self, out: str | os.PathLike, resume: bool = False, force: bool = False,
                 note: Callable[[str], None] | None = None):
        self.out, self.resume, self.force = Path(out), resume, force
        self.lock = self.out / LOCK
        self.note = note or (lambda line: print(line, file=sys.stderr))
        self.held = False

    def __enter__(self) -> "RunFolder":
        if self.out.exists() and not self.out.is_dir():
            raise InputError.one(self.out, "", "not a folder: give --out a folder for the run")
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise InputError.one(self.out, "", f"cannot make the run folder ({err.strerror or err})") from None
        self._acquire()
        try:
            self._remove_temporaries()
            if not self.resume:
                self._start_afresh()
        except BaseException:
            self._release()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self._release()

    # --- the lock -------------------------------------------------------------------------

    def _acquire(self) -> None:
        """Take the lock; take over a stale one once; refuse a live one."""
        mine = f"{os.getpid()} {socket.gethostname()}\n"
        for attempt in range(2):
            if self._link(mine):
                self.held = True
                return
            owner = _owner(self.lock)
            if owner is None and attempt == 0:
                # Unreadable: written by an older version, or damaged. Treat it like a stale lock.
                self.note(f"note: {self.lock}: an unreadable lock, taken over")
                self.lock.unlink(missing_ok=True)
                continue
            if owner is not None and owner[1] == socket.gethostname() and not _alive(owner[0]):
                self.note(f"note: {self.lock}: process {owner[0]} is gone; its stale lock is taken over")
                self.lock.unlink(missing_ok=True)
                continue
            break
        owner = _owner(self.lock)
        who = f"process {owner[0]} on {owner[1]}" if owner else "another process"
        raise InputError.one(self.out, "", f"another training ({who}) is writing this folder; "
                             f"wait for it to end, or remove {self.lock} if it is gone")

    def _link(self, content: str) -> bool:
        """Create the lock with ``content`` in one step: a complete temporary file hard-linked
        to the lock's name (fails if the lock exists)."""
        fd, tmp = tempfile.mkstemp(dir=self.out, prefix=f".{LOCK}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as handle:
                handle.write(content)
            os.link(tmp, self.lock)
            return True
        except FileExistsError:
            return False
        finally:
            Path(tmp).unlink(missing_ok=True)

    def _release(self) -> None:
        """Remove the lock if it is still this process's."""
        if self.held and _owner(self.lock) == (os.getpid(), socket.gethostname()):
            self.lock.unlink(missing_ok=True)
        self.held = False

    # --- tidying --------------------------------------------------------------------------

    def _remove_temporaries(self) -> None:
        """Temporary files of atomic writes cut short: nobody else writes here (we hold the lock)."""
        for path in self.out.iterdir():
            if TEMPORARY.match(path.name) and path.is_file():
                path.unlink(missing_ok=True)

    def run_files(self) -> list[Path]:
        """The files of a run in this folder: checkpoints, log.csv, TensorBoard's folder."""
        found = checkpoints(self.out)
        found += [p for p in (self.out / LOG, self.out / TENSORBOARD) if p.exists()]
        return found

    def _start_afresh(self) -> None:
        """A new run: refuse a folder holding another run's files, or delete them with force."""
        found = self.run_files()
        if not found:
            return
        if not self.force:
            names = ", ".join(p.name for p in found[-3:]) + (f" and {len(found) - 3} more" if len(found) > 3 else "")
            raise InputError.one(self.out, "", f"holds another run ({names}): continue it with --resume, "
                                 "or start over with --force (deletes those files)")
        # Newest checkpoint first: a kill part-way leaves an older run that a resume continues consistently.
        for path in reversed(found):
            if path.is_dir():
                _remove_tensorboard(path)
            else:
                path.unlink(missing_ok=True)


def _remove_tensorboard(folder: Path) -> None:
    """TensorBoard's event files (what the project writes there); the folder if then empty."""
    for path in folder.glob("events.out.tfevents.*"):
        path.unlink(missing_ok=True)
    try:
        folder.rmdir()
    except OSError:  # something else lives there: the user's, left alone
        pass


class Saver:
    """When a training saves: every ``every`` updates (or log rows), and at the first of them
    ``seconds`` or more of wall time after the last save; remembers the last file written."""

    def __init__(self, save: Callable[[], Path], every: int, seconds: float,
                 clock: Callable[[], float] = time.monotonic):
        self._save, self.every, self.seconds, self.clock = save, every, seconds, clock
        self.last: Path | None = None
        self.at = clock()

    def maybe(self, count: int) -> None:
        """After update (or row) number ``count``: save if it is time."""
        if count % self.every == 0 or self.clock() - self.at >= self.seconds:
            self.now()

    def now(self) -> Path:
        """Save now."""
        self.last = self._save()
        self.at = self.clock()
        return self.last
