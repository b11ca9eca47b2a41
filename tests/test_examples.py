"""The examples in examples/ run as a user runs them, and do what their READMEs say.

Each example is started in a fresh temporary folder with this Python (``sys.executable``),
``mappohr`` taken from this checkout's ``src`` whatever else is installed; the tests then read
the files it wrote; some run their later commands in their own process (a fresh interpreter
with torch costs seconds). The MovingAI example's optimal lengths are checked against a shortest-path
oracle written here from MovingAI's definition, sharing nothing with mappohr.
"""

from __future__ import annotations

import ast
import csv
import json
import math
import os
import runpy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from mappohr.validate import validate_file

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
FOUR = EXAMPLES / "four-aircraft" / "four-aircraft.toml"
SCEN = EXAMPLES / "movingai" / "blocks-32-32-random-1.scen"
SCRIPTS = sorted(EXAMPLES.rglob("*.py"))


def run(args: list, cwd: Path, expect: int = 0) -> subprocess.CompletedProcess:
    """Run ``python ARGS...`` in ``cwd`` with this checkout's mappohr first on the path; check the exit status."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT / "src"), os.environ.get("PYTHONPATH")]))}
    done = subprocess.run([sys.executable, *map(str, args)], cwd=cwd, env=env, capture_output=True, text=True,
                          stdin=subprocess.DEVNULL)
    assert done.returncode == expect, f"exit {done.returncode}\nstdout:\n{done.stdout}\nstderr:\n{done.stderr}"
    return done


def mappohr(*args, cwd: Path, expect: int = 0) -> subprocess.CompletedProcess:
    """The ``mappohr`` command, as ``python -m mappohr``."""
    return run(["-m", "mappohr", *args], cwd, expect)


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def assert_picture(path: Path, min_width: int = 300, min_height: int = 200) -> None:
    """A PNG that holds a real picture: big enough, and not one flat colour."""
    from PIL import Image

    assert path.is_file(), f"{path} was not written"
    with Image.open(path) as image:
        width, height = image.size
        assert width >= min_width and height >= min_height, f"{path}: only {width} x {height} pixels"
        colours = image.convert("RGB").getcolors(maxcolors=width * height)  # in C: np.unique(axis=0) takes 3 s
    assert len(colours) > 20, f"{path}: {len(colours)} colours, nothing drawn"


# --- four-aircraft/ -------------------------------------------------------------------------

def test_four_aircraft_scenario_is_valid_and_commented(tmp_path):
    out = mappohr("check", FOUR, cwd=tmp_path).stdout
    assert "map apron 64 x 44" in out and "footprint aircraft" in out and "1 scenario valid" in out
    agents = [line.split()[1] for line in out.splitlines() if line.strip().startswith("agent ")]
    assert agents == ["0:", "1:", "2:", "3:"]
    text = FOUR.read_text(encoding="utf-8")
    for field in ("map", "connectivity", "safety_distance", "footprint", "start", "goal", "heading"):
        assert any(line.startswith(field) and "#" in line for line in text.splitlines()), f"{field} is not explained"


@pytest.mark.slow
def test_four_aircraft_guide_paths_conflict(tmp_path):
    """As the README says: always moving along the guide paths collides, so the case is a test."""
    mappohr("evaluate", "--controller", "follow", "--cases", FOUR, "--out", "follow", cwd=tmp_path)
    [row] = read_csv(tmp_path / "follow" / "results.csv")
    assert (row["success"], row["reason"]) == ("0", "collision")


def test_a_broken_copy_of_the_scenario_is_refused(tmp_path):
    """The check the examples rely on can fail: a start moved into the terminal is reported."""
    (tmp_path / "apron.map").write_bytes((FOUR.parent / "apron.map").read_bytes())
    text = FOUR.read_text(encoding="utf-8").replace("start = [19, 20]", "start = [30, 29]")
    (tmp_path / "broken.toml").write_text(text, encoding="utf-8")
    done = mappohr("check", "broken.toml", cwd=tmp_path, expect=2)
    assert "agents[0].start" in done.stderr


# --- movingai/ ------------------------------------------------------------------------------

def octile_lengths(map_file: Path, starts: list[tuple[int, int]]) -> np.ndarray:
    """MovingAI's optimal lengths from each start to every cell (row-major), by scipy's Dijkstra
    over the 8-connected grid of the map file, read here: straight steps cost 1, diagonal ones
    sqrt 2 and only where both cells beside the corner are free."""
    lines = map_file.read_text(encoding="utf-8").splitlines()
    height, width = int(lines[1].split()[1]), int(lines[2].split()[1])
    blocked = np.array([[c not in ".GS" for c in row] for row in lines[4:4 + height]])
    edges = []
    for y, x in zip(*np.nonzero(~blocked)):
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                nx, ny = x + dx, y + dy
                if (dx, dy) == (0, 0) or not (0 <= nx < width and 0 <= ny < height) or blocked[ny, nx]:
                    continue
                if dx and dy and (blocked[y, nx] or blocked[ny, x]):
                    continue
                edges.append((y * width + x, ny * width + nx, math.hypot(dx, dy)))
    rows, cols, costs = zip(*edges)
    graph = csr_matrix((costs, (rows, cols)), shape=(height * width, height * width))
    return dijkstra(graph, indices=[y * width + x for x, y in starts])


def test_movingai_scen_is_well_formed_with_honest_optimal_lengths():
    lines = SCEN.read_text(encoding="utf-8").splitlines()
    assert lines[0] == "version 1"
    tasks = [line.split("\t") for line in lines[1:]]
    assert len(tasks) == 32 and all(len(t) == 9 for t in tasks)
    assert {t[1] for t in tasks} == {"blocks-32-32.map"} and {(t[2], t[3]) for t in tasks} == {("32", "32")}
    starts = [(int(t[4]), int(t[5])) for t in tasks]
    goals = [(int(t[6]), int(t[7])) for t in tasks]
    assert len(set(starts)) == len(starts) and len(set(goals)) == len(goals)
    lengths = octile_lengths(SCEN.parent / "blocks-32-32.map", starts)
    for i, (task, (gx, gy)) in enumerate(zip(tasks, goals)):
        optimal = float(task[8])
        assert math.isfinite(optimal) and optimal > 0
        assert optimal == pytest.approx(lengths[i, gy * 32 + gx], abs=1e-7), f"task {i}"
        assert int(task[0]) == int(optimal // 4), f"task {i}: bucket"


@pytest.mark.slow
def test_movingai_files_are_what_the_seeded_script_writes(tmp_path):
    run([EXAMPLES / "movingai" / "make_benchmark.py", "--out", "made"], tmp_path)
    for name in ("blocks-32-32.map", "blocks-32-32-random-1.scen"):
        assert (tmp_path / "made" / name).read_bytes() == (SCEN.parent / name).read_bytes(), name


@pytest.mark.slow
def test_movingai_scen_runs_like_the_benchmark(tmp_path, monkeypatch, capsys):
    """The README's commands: check, evaluate 16 point agents, validate, plot (the first as a
    user runs it, the others in this process: a fresh interpreter costs seconds)."""
    from mappohr.cli import main

    assert "1 scenario valid" in mappohr("check", SCEN, "--agents", "16", cwd=tmp_path).stdout
    monkeypatch.chdir(tmp_path)
    assert main(["evaluate", "--controller", "pp", "--cases", str(SCEN), "--agents", "16", "--out", "pp"]) == 0
    [row] = read_csv(tmp_path / "pp" / "results.csv")
    assert (row["case"], row["n_agents"], row["success"]) == ("blocks-32-32-random-1-16", "16", "1")
    capsys.readouterr()
    assert main(["validate", "pp/trajectories.json"]) == 0 and "1 confirmed, 0 refuted" in capsys.readouterr().out
    [case] = json.loads((tmp_path / "pp" / "trajectories.json").read_text())["cases"]
    assert case["safety_distance"] == 0 and len(case["agents"]) == 16
    assert len(case["agents"][0]["polygon"]) == 4  # the point footprint: one cell's square
    assert main(["plot", "pp/trajectories.json", "--out", "plots"]) == 0
    assert_picture(tmp_path / "plots" / "blocks-32-32-random-1-16.png")


# --- compare_controllers.py -----------------------------------------------------------------

@pytest.mark.slow
def test_compare_controllers_on_four_aircraft(tmp_path):
    done = run([EXAMPLES / "compare_controllers.py", "--out", "cmp", "--seed", "3"], tmp_path)
    out = tmp_path / "cmp"
    rows = read_csv(out / "comparison.csv")
    assert sorted((r["case"], r["controller"]) for r in rows) == [("four-aircraft", "dstar"), ("four-aircraft", "pp")]
    assert all(r["success"] == "1" and r["validated"] == "confirmed" for r in rows), rows
    for r in rows:  # the comparison holds what each evaluation wrote
        [result] = read_csv(out / r["controller"] / "results.csv")
        assert (result["controller"], result["success"], result["seed"]) == (r["controller"], "1", "3")
        assert float(result["total"]) == pytest.approx(float(r["total"]), abs=0.01)
        [report] = validate_file(out / r["controller"] / "trajectories.json")  # what `mappohr validate` runs
        assert report.claimed_success and not report.problems
        assert_picture(out / r["controller"] / "plots" / "four-aircraft.png")
    assert_picture(out / "comparison.png")
    table = done.stdout.splitlines()
    header = next(line for line in table if line.startswith("case"))
    assert "dstar Total" in header and "pp Total" in header
    assert next(line for line in table if line.startswith("four-aircraft")).split()[2::2] == ["yes", "yes"]
    assert "2 successes confirmed, 0 refuted" in done.stdout


@pytest.mark.slow
def test_compare_controllers_has_a_row_per_case_and_controller(tmp_path):
    """Several cases (the built-in airport-examples), controllers in the order given."""
    run([EXAMPLES / "compare_controllers.py", "--controllers", "pp,follow", "--cases", "airport-examples",
         "--out", "cmp"], tmp_path)
    rows = read_csv(tmp_path / "cmp" / "comparison.csv")
    assert [(r["controller"], r["case"]) for r in rows] == [
        ("pp", "crossing"), ("pp", "head-on"), ("follow", "crossing"), ("follow", "head-on")]
    for r in rows:
        assert r["validated"] == ("confirmed" if r["success"] == "1" else "not a success")
        assert_picture(tmp_path / "cmp" / r["controller"] / "plots" / f"{r['case']}.png")
    assert [r["success"] for r in rows if r["controller"] == "pp"] == ["1", "1"]
    assert [r["reason"] for r in read_csv(tmp_path / "cmp" / "follow" / "results.csv")] == ["collision", "collision"]


# --- train_and_evaluate.py ------------------------------------------------------------------

@pytest.mark.slow
def test_train_and_evaluate_trains_and_evaluates_the_checkpoint(tmp_path, monkeypatch):
    from mappohr.cli import main as mappohr_main
    from mappohr.learn.checkpoint import read

    ticks = 3000
    done = run([EXAMPLES / "train_and_evaluate.py", "--ticks", ticks, "--eval-cases", 2, "--seed", 1,
                "--out", "te"], tmp_path)
    out = tmp_path / "te"
    checkpoint = out / "train" / f"checkpoint-{ticks:010d}.pt"
    assert sorted(p.name for p in (out / "train").glob("*.pt")) == [checkpoint.name]
    saved = read(checkpoint)  # verified: its digest, finite weights
    assert saved["progress"]["ticks"] == ticks and saved["progress"]["updates"] >= 1  # it learned
    assert (saved["settings"]["algo"], saved["settings"]["seed"]) == ("mappohr", 1)
    log = read_csv(out / "train" / "log.csv")
    assert log and int(log[-1]["ticks"]) == ticks
    assert_picture(out / "training.png")
    assert f"brief (mappohr, {Path('te') / 'train' / checkpoint.name})" in done.stdout  # our checkpoint was played
    for label, controller in (("brief", "mappohr"), ("shipped", "mappohr"), ("dstar", "dstar")):
        rows = read_csv(out / f"evaluate-{label}" / "results.csv")
        assert [(r["case"], r["controller"], r["seed"]) for r in rows] == [
            ("case-00", controller, "1"), ("case-01", controller, "1")]
        reports = validate_file(out / f"evaluate-{label}" / "trajectories.json")  # what `mappohr validate` runs
        assert len(reports) == 2 and not any(r.refuted or r.faulty for r in reports)
    assert "far too short for a good policy" in done.stdout
    # The script played our checkpoint: `mappohr evaluate --checkpoint` on the same two cases
    # with the same seed decides the same (greedy actions are deterministic; only the measured
    # Planning seconds differ).
    from mappohr.scenario import builtin_suites

    (tmp_path / "two").mkdir()
    for name in ("case-00.toml", "case-01.toml"):
        (tmp_path / "two" / name).write_bytes((builtin_suites()["airport-test"] / name).read_bytes())
    # The rest in this process (the first run showed the script runs as a user runs it): a
    # fresh interpreter with torch costs several seconds.
    monkeypatch.chdir(tmp_path)
    assert mappohr_main(["evaluate", "--controller", "mappohr", "--checkpoint", str(checkpoint), "--cases", "two",
                         "--seed", "1", "--out", "cli"]) == 0
    same = ("case", "added", "waiting", "success", "ticks", "decisions", "reason")
    assert ([[r[k] for k in same] for r in read_csv(tmp_path / "cli" / "results.csv")]
            == [[r[k] for k in same] for r in read_csv(out / "evaluate-brief" / "results.csv")])
    # Run again into the same folder: the earlier run is replaced, not mixed with the new one.
    script = runpy.run_path(str(EXAMPLES / "train_and_evaluate.py"))  # not as __main__: nothing runs on import
    assert script["main"](["--ticks", "1000", "--eval-cases", "1", "--out", "te"]) == 0
    assert [p.name for p in (out / "train").glob("*.pt")] == ["checkpoint-0000001000.pt"]


# --- all of them ----------------------------------------------------------------------------

@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.relative_to(EXAMPLES).as_posix())
def test_scripts_are_documented_and_run_nothing_on_import(script):
    """Each script has a module docstring, docstrings on its functions and a guarded main, so
    importing it (as a test collector might) runs nothing."""
    tree = ast.parse(script.read_text(encoding="utf-8"))
    assert ast.get_docstring(tree), f"{script.name}: no module docstring"
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef):
            assert ast.get_docstring(node), f"{script.name}: {node.name} has no docstring"
    top = [type(node).__name__ for node in tree.body]
    assert top[-1] == "If" and "__main__" in ast.unparse(tree.body[-1].test)
    assert set(top) <= {"Expr", "ImportFrom", "Import", "Assign", "FunctionDef", "If", "AnnAssign"}


def test_examples_are_not_packaged_nor_collected():
    """examples/ stays out of the wheel (only the package under src/ is) and out of the test run."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert project["tool"]["setuptools"]["packages"]["find"]["where"] == ["src"]
    assert {p.relative_to(ROOT / "src").parts[0] for p in (ROOT / "src").rglob("__init__.py")} == {"mappohr"}
    assert project["tool"]["pytest"]["ini_options"]["testpaths"] == ["tests"]
    assert not list(EXAMPLES.rglob("test_*.py")) and not list(EXAMPLES.rglob("__init__.py"))
    readme = (EXAMPLES / "README.md").read_text(encoding="utf-8")
    for script in SCRIPTS:  # every example is introduced in examples/README.md
        assert script.name in readme, script.name
