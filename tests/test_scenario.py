"""Scenarios: the TOML format, MovingAI .scen files, suites, and every kind of bad input."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mappohr import Footprint, InputError, load_cases, load_movingai_scen, load_scenario, save_scenario
from mappohr.cli import main
from mappohr.scenario import builtin_suites, movingai_rows

from conftest import shared_data

GOOD = """\
name = "t"
map = "airport"
connectivity = 8
safety_distance = 1.0
footprint = "aircraft"
[[agents]]
start = [20, 9]
goal = [150, 9]
heading = 0
[[agents]]
start = [148, 9]
goal = [22, 9]
"""


def write(tmp_path: Path, text: str, name: str = "case.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_good_scenario_loads_with_defaults_and_stated_heading(tmp_path):
    scenario = load_scenario(write(tmp_path, GOOD))
    assert scenario.name == "t" and scenario.map.name == "airport"
    assert [a.start for a in scenario.agents] == [(20, 9), (148, 9)]
    assert scenario.agents[0].heading == 0 and scenario.agents[1].heading is None
    minimal = load_scenario(write(tmp_path, 'map = "airport"\n[[agents]]\nstart = [20, 9]\ngoal = [150, 9]\n', "m.toml"))
    assert (minimal.name, minimal.connectivity, minimal.safety_distance, minimal.footprint.name) == ("m", 8, 1.0, "aircraft")


def test_map_path_is_relative_to_the_scenario_file(tmp_path):
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "open.map").write_text("type octile\nheight 5\nwidth 6\nmap\n" + "......\n" * 5)
    path = write(tmp_path, 'map = "maps/open.map"\nfootprint = "point"\nsafety_distance = 0\n'
                           '[[agents]]\nstart = [0, 0]\ngoal = [5, 4]\n[[agents]]\nstart = [1, 0]\ngoal = [4, 4]\n')
    scenario = load_scenario(path)
    assert (scenario.map.width, scenario.map.height) == (6, 5)


def test_save_and_load_round_trip(tmp_path):
    original = load_scenario(write(tmp_path, GOOD))
    again = load_scenario(save_scenario(original, tmp_path / "out" / "again.toml"))
    assert again.agents == original.agents and again.map == original.map
    polygon = Footprint([(1, 0), (-1, 1), (-1, -1)])
    custom = type(original)("c", original.map, original.agents, polygon, 0.5, 4)
    loaded = load_scenario(save_scenario(custom, tmp_path / "c.toml"))
    assert loaded.footprint.vertices == polygon.vertices and loaded.connectivity == 4


BAD = [
    ("TOML syntax", 'map = "airport"\nagents = [\n'),
    ("colour", 'colour = "red"\n' + GOOD),
    ("agents[0].speed", GOOD.replace("heading = 0", "heading = 0\nspeed = 3")),
    ("map", GOOD.replace('"airport"', '"nowhere.map"')),
    ("map", GOOD.replace('map = "airport"\n', "")),
    ("connectivity", GOOD.replace("connectivity = 8", "connectivity = 6")),
    ("safety_distance", GOOD.replace("safety_distance = 1.0", "safety_distance = -1")),
    ("safety_distance", GOOD.replace("safety_distance = 1.0", "safety_distance = inf")),
    ("footprint", GOOD.replace('"aircraft"', "[[0, 0], [2, 0], [0.5, 0.5], [0, 2]]")),
    ("footprint", GOOD.replace('"aircraft"', '"blimp"')),
    ("agents[0].heading", GOOD.replace("heading = 0", "heading = 8")),
    ("agents[1].start", GOOD.replace("start = [148, 9]", "start = [148, 200]")),
    ("agents[1].goal", GOOD.replace("goal = [22, 9]", "goal = [-1, 9]")),
    ("agents[0].start", GOOD.replace("start = [20, 9]", "start = [1, 1]")),
    ("agents[0].start", GOOD.replace("heading = 0", "heading = 2").replace("start = [20, 9]", "start = [20, 12]")),
    ("agents[1].goal", GOOD.replace("goal = [22, 9]", "goal = [85, 55]")),
    ("agents[0].start, agents[1].start", GOOD.replace("start = [148, 9]", "start = [26, 9]")),
    ("agents[0].goal, agents[1].goal", GOOD.replace("goal = [22, 9]", "goal = [144, 9]")),
    ("agents", 'map = "airport"\n'),
    ("agents", 'map = "airport"\nagents = []\n'),
    ("agents[0].goal", GOOD.replace("goal = [150, 9]", "goal = [150.5, 9]")),
]


@pytest.mark.parametrize("field, text", BAD, ids=[f"{i}-{f}" for i, (f, _) in enumerate(BAD)])
def test_each_kind_of_bad_scenario_gets_one_line_naming_file_and_field(tmp_path, field, text):
    path = write(tmp_path, text)
    with pytest.raises(InputError) as err:
        load_scenario(path)
    lines = [line for line in err.value.problems if f": {field}: " in line]
    assert lines, err.value.problems
    assert all(line.startswith(f"{path}: ") and "\n" not in line for line in err.value.problems)


def test_several_problems_are_all_reported(tmp_path):
    text = GOOD.replace("connectivity = 8", "connectivity = 5").replace("heading = 0", "heading = -1")
    with pytest.raises(InputError) as err:
        load_scenario(write(tmp_path, text))
    assert len(err.value.problems) == 2


def test_malformed_map_reports_the_map_file(tmp_path):
    (tmp_path / "bad.map").write_text("type octile\nheight 2\nwidth 2\nmap\n..\n.x\n")
    with pytest.raises(InputError, match=r"bad\.map: row 1 \(line 6\), column 1: unknown character"):
        load_scenario(write(tmp_path, GOOD.replace('"airport"', '"bad.map"')))


def test_suites_are_folders_files_or_builtin_names(tmp_path):
    assert "airport-examples" in builtin_suites()
    assert [s.name for s in load_cases("airport-examples")] == ["crossing", "head-on"]
    write(tmp_path, GOOD, "b.toml")
    write(tmp_path, GOOD.replace('name = "t"', 'name = "a"'), "a.toml")
    assert [s.name for s in load_cases(tmp_path)] == ["a", "t"], "taken in file-name order"
    with pytest.raises(InputError, match="no such file, folder or built-in suite"):
        load_cases("no-such-suite")


def test_movingai_scen_takes_the_first_agents(tmp_path):
    path = shared_data("movingai", "empty-32-32-random-1.scen")
    scenario = load_movingai_scen(path, agents=3)
    rows = movingai_rows(path, path.read_text().splitlines())
    assert [a.start for a in scenario.agents] == [r["start"] for r in rows[:3]]
    assert scenario.footprint.name == "point" and scenario.safety_distance == 0
    with pytest.raises(InputError, match="asked for 5000 agents"):
        load_movingai_scen(path, agents=5000)


def test_movingai_scen_checks_large_footprints(tmp_path):
    path = shared_data("movingai", "maze-32-32-2-random-1.scen")
    with pytest.raises(InputError, match="collides with the map"):
        load_movingai_scen(path, agents=4, footprint="aircraft", safety_distance=1.0)


def test_malformed_scen_names_the_line(tmp_path):
    path = write(tmp_path, "version 1\n1\tm.map\t32\t32\t1\t2\n", "x.scen")
    with pytest.raises(InputError, match=r"x\.scen: line 2: expected 9 tab-separated columns"):
        load_movingai_scen(path, agents=1)


# --- mappohr check --------------------------------------------------------------------------

def test_check_describes_valid_scenarios(capsys):
    assert main(["check", "airport-examples"]) == 0
    out = capsys.readouterr().out
    assert "head-on: map airport 171 x 111" in out and "2 scenarios valid" in out
    assert "23 cells occupied" in out


def test_check_reports_each_problem_on_one_line_and_exits_2(tmp_path, capsys):
    bad = write(tmp_path, GOOD.replace("connectivity = 8", "connectivity = 6"), "bad.toml")
    worse = write(tmp_path, GOOD.replace("heading = 0", "heading = 9").replace("start = [148, 9]", "start = [1, 1]"), "worse.toml")
    assert main(["check", str(bad), str(worse), "airport-examples"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and err[0].startswith(f"{bad}: connectivity: ")
    assert all("Traceback" not in line for line in err)


def test_console_script_runs_without_traceback(tmp_path):
    bad = write(tmp_path, "not toml at all = = =\n")
    result = subprocess.run([sys.executable, "-m", "mappohr", "check", str(bad)], capture_output=True, text=True)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.startswith(f"{bad}: TOML syntax: ")
    help_text = subprocess.run([sys.executable, "-m", "mappohr", "--help"], capture_output=True, text=True).stdout
    assert "check" in help_text and "airport-examples" in help_text


def test_import_prints_nothing():
    result = subprocess.run([sys.executable, "-c", "import mappohr"], capture_output=True, text=True)
    assert result.returncode == 0 and result.stdout == "" and result.stderr == ""


def test_two_starts_collide_exactly_where_the_collision_model_says():
    """Two aircraft side by side, 1 to reach + 2 cells apart, on an open map: the starts are
    reported as colliding exactly when the model's offset table holds a collision at that offset
    for some pair of headings, near or beyond its reach (where the check stops looking)."""
    from mappohr import GridMap, collision_model
    from mappohr.scenario import AgentSpec, Scenario, placement_problems

    grid, aircraft = GridMap(np.zeros((30, 40), dtype=bool)), Footprint.preset("aircraft")
    model = collision_model(grid, aircraft, 1.0)
    outcomes = set()
    for gap in range(1, model.reach + 3):
        starts = ((10, 15), (10 + gap, 15))
        case = Scenario("pair", grid, (AgentSpec(starts[0], (10, 7)), AgentSpec(starts[1], (10 + gap, 23))),
                        aircraft, 1.0, 8)
        m = model.reach  # the offset table's half-width: it holds every pair of headings at offset (gap, 0)
        collide = gap <= m and bool(model.offset_table[:, :, m, m + gap].any())
        reported = [p for p in placement_problems(case) if "the two starts collide" in p]
        assert bool(reported) == collide, gap
        outcomes.add(collide)
    assert outcomes == {True, False}, "both answers met"
