"""Files written so that a crash leaves the old file or set of files, or the new one, never a mix."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from mappohr import load_cases, load_map
from mappohr.cases import generate_cases, write_cases
from mappohr.files import JOURNAL, finish_interrupted, replace_together


def read_set(folder):
    if not folder.exists():
        return {}
    finish_interrupted(folder)
    return {p.name: p.read_text() for p in sorted(folder.iterdir()) if not p.name.startswith(".")}


def test_a_set_is_replaced_whole(tmp_path):
    replace_together(tmp_path, {"a.txt": "old a", "b.txt": "old b", "c.txt": "old c"})
    replace_together(tmp_path, {"a.txt": "new a", "b.txt": "new b"}, remove=["c.txt"])
    assert read_set(tmp_path) == {"a.txt": "new a", "b.txt": "new b"}
    assert not (tmp_path / JOURNAL).exists() and not list(tmp_path.glob(".*.tmp"))


def test_a_crash_before_the_commit_leaves_the_old_set(tmp_path, monkeypatch):
    replace_together(tmp_path, {"a.txt": "old a", "b.txt": "old b"})
    real = os.fdopen
    calls = []

    def failing(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise OSError("disk full")
        return real(*args, **kwargs)

    monkeypatch.setattr(os, "fdopen", failing)
    with pytest.raises(OSError, match="disk full"):
        replace_together(tmp_path, {"a.txt": "new a", "b.txt": "new b"})
    monkeypatch.undo()
    assert read_set(tmp_path) == {"a.txt": "old a", "b.txt": "old b"}
    assert not list(tmp_path.glob(".*.tmp")), "its temporaries are removed"


def test_a_crash_after_the_commit_is_finished_by_the_next_reader(tmp_path, monkeypatch):
    replace_together(tmp_path, {"a.txt": "old a", "b.txt": "old b"})
    real, calls = os.replace, []

    def dies_after_one(src, dst):
        if str(dst).endswith(".txt"):
            calls.append(dst)
            if len(calls) == 2:
                raise KeyboardInterrupt  # killed between the two renames
        return real(src, dst)

    monkeypatch.setattr(os, "replace", dies_after_one)
    with pytest.raises(KeyboardInterrupt):
        replace_together(tmp_path, {"a.txt": "new a", "b.txt": "new b"})
    monkeypatch.undo()
    assert (tmp_path / JOURNAL).exists(), "the commit point was passed"
    assert read_set(tmp_path) == {"a.txt": "new a", "b.txt": "new b"}


WRITER = """
import sys
from mappohr.files import replace_together
folder = sys.argv[1]
generation = 0
while True:
    generation += 1
    body = str(generation) * 20000
    replace_together(folder, {"results.csv": body, "trajectories.json": body, "agents.csv": body})
"""


@pytest.mark.slow
def test_kill_9_at_any_moment_leaves_one_generation(tmp_path):
    """A real writer killed by SIGKILL at 12 moments: every time, all files of the set are one generation's."""
    for k in range(12):
        folder = tmp_path / f"run{k}"
        writer = subprocess.Popen([sys.executable, "-c", WRITER, str(folder)])
        time.sleep(0.3 + 0.037 * k)
        writer.send_signal(signal.SIGKILL)
        writer.wait()
        files = read_set(folder)
        if not files:
            continue  # killed before the first set was in place
        assert set(files) == {"results.csv", "trajectories.json", "agents.csv"}
        assert len(set(files.values())) == 1, f"a mix of generations after kill {k}"


def test_generating_fewer_cases_into_a_suite_folder_leaves_only_them(tmp_path):
    grid = load_map("airport")
    write_cases(generate_cases(grid, 2, 5, 1.0, seed=1), tmp_path)
    (tmp_path / "notes.toml.txt").write_text("mine")
    fewer = generate_cases(grid, 2, 3, 1.0, seed=2)
    write_cases(fewer, tmp_path)
    assert [c.agents for c in load_cases(tmp_path)] == [c.agents for c in fewer]
    assert (tmp_path / "notes.toml.txt").read_text() == "mine", "files the generator did not write stay"


def test_an_evaluation_writes_its_pair_together(tmp_path):
    from mappohr.evaluate import evaluate

    first = evaluate("follow", "airport-examples")
    first.write(tmp_path)
    pair = {p: (tmp_path / p).read_text() for p in ("results.csv", "trajectories.json")}
    assert json.loads(pair["trajectories.json"])["controller"] == "follow"
    assert pair["results.csv"].count("\n") == 3  # a header and two cases
