"""Writing files so that a crash leaves either the old file or the new one, never half of one;
and sets of files so that it leaves the old set or the new one, never a mix."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Callable, Iterable


def atomic_write(path: str | os.PathLike, write: Callable[[str], None]) -> Path:
    """Call ``write(temporary_path)``, then rename the temporary file to ``path``.

    The file gets the usual permissions (0666 less the umask), not the 0600 of a temporary file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write text atomically (UTF-8, newline ``\\n``)."""
    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8", newline="\n") as handle:
            handle.write(text)
    return atomic_write(path, write)


# --- Files that belong together --------------------------------------------------------------
# A set of files (results.csv with trajectories.json, the cases of a suite) is replaced as a
# whole by a small write-ahead journal: every new file is first written under a temporary name,
# then the journal naming the renames (and the old files to remove) is written atomically, the
# commit point, then the renames are made and the journal removed. A crash before the commit
# leaves the old set (and stray temporaries); after it, the next reader or writer finishes the
# renames. Readers of such a set call finish_interrupted(folder) first.

JOURNAL = ".mappohr-journal.json"


def replace_together(folder: str | os.PathLike, texts: dict[str, str], remove: Iterable[str] = ()) -> list[Path]:
    """Write ``texts`` (file name -> text) into ``folder`` and remove ``remove``, all or nothing."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    finish_interrupted(folder)
    renames = []
    try:
        for name, text in texts.items():
            fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{name}.", suffix=".tmp")
            renames.append((Path(tmp).name, name))
            with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as handle:
                handle.write(text)
            os.chmod(tmp, 0o666 & ~_umask())
    except BaseException:
        for tmp, _ in renames:
            (folder / tmp).unlink(missing_ok=True)
        raise
    gone = sorted(set(remove) - set(texts))
    atomic_write_text(folder / JOURNAL, json.dumps({"rename": renames, "remove": gone}))
    finish_interrupted(folder)
    return [folder / name for name in texts]


def finish_interrupted(folder: str | os.PathLike) -> bool:
    """Complete a replacement that a crash cut short after its commit point; True if there was one."""
    journal = Path(folder) / JOURNAL
    if not journal.is_file():
        return False
    plan = json.loads(journal.read_text(encoding="utf-8"))
    for tmp, name in plan["rename"]:
        if (journal.parent / tmp).exists():
            os.replace(journal.parent / tmp, journal.parent / name)
    for name in plan["remove"]:
        (journal.parent / name).unlink(missing_ok=True)
    journal.unlink()
    return True


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask
