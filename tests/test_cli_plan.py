"""mappohr plan: tables, JSON, MovingAI scenarios, overrides and errors."""

import json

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
