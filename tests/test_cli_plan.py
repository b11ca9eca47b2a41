"""mappohr plan: tables, JSON, MovingAI scenarios, overrides and errors."""

import json
from pathlib import Path

import pytest

from mappohr.cli import main
from mappohr.scenario import movingai_rows

from conftest import shared_data


def test_plan_prints_a_table_for_a_suite(capsys):
    assert main(["plan", "airport-examples"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].split()[:5] == ["case", "agent", "start", "goal", "length"]
    assert len(lines) == 1 + 4
    assert "130.00" in lines[3], "head-on agent 0 goes straight along the taxiway: 130 cells"


@pytest.mark.parametrize("planner", ["astar", "dstar"])
def test_plan_json_has_the_documented_fields(capsys, planner):
    assert main(["plan", "airport-examples", "--planner", planner, "--json"]) == 0
    cases = json.loads(capsys.readouterr().out)["cases"]
    agent = cases[1]["agents"][0]
    assert {"id", "length", "path", "expansions", "time_s"} <= set(agent)
    assert agent["path"][0] == [20, 9] and agent["path"][-1] == [150, 9] and agent["length"] == 130


def test_plan_on_movingai_has_the_optimal_lengths(capsys):
    path = shared_data("movingai", "room-32-32-4-random-1.scen")
    assert main(["plan", "--scen", str(path), "--agents", "5", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    optimal = [row["optimal"] for row in movingai_rows(path, path.read_text().splitlines())[:5]]
    assert [a["length"] for a in report["agents"]] == pytest.approx(optimal, abs=1e-6)


def test_plan_overrides_are_checked(capsys):
    assert main(["plan", "airport-examples", "--footprint", "square-3", "--safety-distance", "0"]) == 0
    capsys.readouterr()
    assert main(["plan", "airport-examples", "--footprint", "square-2"]) == 2
    assert "unknown footprint" in capsys.readouterr().err
    assert main(["plan"]) == 2
    assert "give scenarios" in capsys.readouterr().err


def test_check_reports_a_goal_no_path_reaches(tmp_path, capsys):
    (tmp_path / "cut.map").write_text("type octile\nheight 5\nwidth 9\nmap\n.........\n.........\n@@@@@@@@@\n"
                                      ".........\n.........\n")
    (tmp_path / "cut.toml").write_text('map = "cut.map"\nfootprint = "point"\nsafety_distance = 0\n\n'
                                       "[[agents]]\nstart = [0, 0]\ngoal = [8, 1]\n\n[[agents]]\nstart = [0, 4]\n"
                                       "goal = [8, 0]\n")
    assert main(["check", str(tmp_path / "cut.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"{tmp_path / 'cut.toml'}: agents[1]: its goal (8, 0) cannot be reached from its start (0, 4) "
                   "by the footprint on this map"]
    # evaluate blames the scenario, not the controller, and writes nothing.
    assert main(["evaluate", "--controller", "dstar", "--cases", str(tmp_path / "cut.toml"),
                 "--out", str(tmp_path / "run")]) == 2
    assert capsys.readouterr().err.strip().splitlines() == err
    assert not (tmp_path / "run" / "results.csv").exists()


def test_a_read_only_install_keeps_numba_s_cache_in_the_user_s_folder(tmp_path):
    from mappohr import numba_cache_dir

    package = tmp_path / "site-packages" / "mappohr"
    not_the_package = lambda path, mode: path != package  # noqa: E731
    assert numba_cache_dir(package, {}, writable=lambda path, mode: True) is None
    assert numba_cache_dir(package, {"XDG_CACHE_HOME": str(tmp_path)}, writable=not_the_package) == \
        str(tmp_path / "mappohr" / "numba")
    assert numba_cache_dir(package, {"NUMBA_CACHE_DIR": "/x"}, writable=lambda path, mode: False) is None


def test_a_home_that_cannot_be_written_moves_numba_s_cache_to_the_temporary_folder(tmp_path):
    """Regression: another user's install, run with a home of someone else's, failed at import
    ("cannot cache function '_hit': no locator available")."""
    import tempfile

    from mappohr import numba_cache_dir

    package = tmp_path / "site-packages" / "mappohr"
    (tmp_path / "a-file").write_text("")
    cannot_make = {"XDG_CACHE_HOME": str(tmp_path / "a-file" / "cache")}  # mkdir under a file fails
    folder = numba_cache_dir(package, cannot_make, writable=lambda path, mode: path != package)
    assert Path(folder).parent == Path(tempfile.gettempdir()) and Path(folder).is_dir()
    nothing_writable = numba_cache_dir(package, cannot_make, writable=lambda path, mode: False)
    assert Path(nothing_writable).is_dir() and Path(nothing_writable).name.startswith("mappohr-numba-")
    Path(nothing_writable).rmdir()


def test_version_and_a_closed_pipe(capsys):
    import subprocess
    import sys

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip().startswith("mappohr ")
    many = " ".join(f"{m}-32{t}" for m in ("lax", "atl", "dfw") for t in ("", "-train"))  # more than a pipe holds
    shell = f"{sys.executable} -m mappohr check {many} | head -1; exit ${{PIPESTATUS[0]}}"
    done = subprocess.run(["bash", "-c", shell], capture_output=True, text=True, timeout=120)
    assert done.stdout.startswith("case-00") and done.stderr == "" and done.returncode == 141


def test_a_movingai_scen_file_is_taken_wherever_scenarios_are(tmp_path, capsys):
    scen = str(shared_data("movingai", "room-32-32-4-random-1.scen"))
    assert main(["check", scen, "--agents", "5"]) == 0
    assert "1 scenario valid" in capsys.readouterr().out
    assert main(["evaluate", "--controller", "follow", "--cases", scen, "--agents", "3", "--out", str(tmp_path)]) == 0
    rows = (tmp_path / "results.csv").read_text().splitlines()
    assert len(rows) == 2 and rows[1].startswith("room-32-32-4-random-1-3,")
    assert main(["check", scen]) == 2
    assert capsys.readouterr().err.strip().endswith("agents: a MovingAI .scen file needs a number of agents (--agents N)")


@pytest.mark.slow
def test_a_scen_file_trains_benchmarks_and_makes_an_environment(tmp_path, capsys):
    from mappohr import make_env

    scen = str(shared_data("movingai", "room-32-32-4-random-1.scen"))
    env = make_env(scen, agents=4)
    assert len(env.possible_agents) == 4
    assert main(["benchmark", "--controllers", "follow", "--cases", scen, "--agents", "2",
                 "--out", str(tmp_path / "bench")]) == 0
    rows = (tmp_path / "bench" / "results.csv").read_text().splitlines()
    assert len(rows) == 2 and ",2," in rows[1]
    assert main(["train", "--cases", scen, "--agents", "2", "--steps", "64", "--set", "ticks_per_update=64",
                 "--out", str(tmp_path / "run"), "--quiet"]) == 0
