"""evaluate and validate: the baseline solves the test suite, validate confirms it and refutes fakes."""

import copy
import csv
import json

import pytest

from mappohr import load_cases, load_map
from mappohr.cases import first_conflict, generate_cases
from mappohr.cli import main
from mappohr.evaluate import evaluate
from mappohr.planning import guide_paths
from mappohr.validate import validate_case, validate_file


@pytest.fixture(scope="module")
def dstar_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("dstar")
    result = evaluate("dstar", "airport-test")
    result.write(out)
    return result, out


def test_dstar_solves_airport_test_and_validate_confirms_every_success(dstar_run):
    result, out = dstar_run
    assert result.successes == 10
    reports = validate_file(out / "trajectories.json")
    assert [r.claimed_success for r in reports] == [True] * 10
    assert not any(r.problems for r in reports)


def test_result_files_follow_the_spec(dstar_run):
    result, out = dstar_run
    with open(out / "results.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0]) == ["case", "controller", "added", "planning", "waiting", "total", "success",
                             "expansions", "ticks", "decisions", "n_agents", "seed", "reason", "solve_s"]
    assert len(rows) == 10 and {r["success"] for r in rows} == {"1"} and rows[0]["controller"] == "dstar"
    assert {(r["n_agents"], r["seed"], r["reason"], r["solve_s"]) for r in rows} == {("2", "0", "goal", "")}
    with open(out / "agents.csv") as handle:
        agents = list(csv.DictReader(handle))
    assert len(agents) == 20 and {a["reason"] for a in agents} == {"goal"}
    for row in rows:  # the agents' Added and Waiting sum to the case's
        mine = [a for a in agents if a["case"] == row["case"]]
        assert sum(float(a["added"]) for a in mine) == pytest.approx(float(row["added"]), abs=1e-5)
        assert sum(int(a["waiting"]) for a in mine) == float(row["waiting"])
    data = json.loads((out / "trajectories.json").read_text())
    case = data["cases"][0]
    assert {"name", "map", "connectivity", "safety_distance", "success", "metrics", "agents"} <= set(case)
    agent = case["agents"][0]
    assert {"id", "polygon", "turns", "start", "goal", "guide_path", "states", "actions", "reached_goal",
            "collided"} <= set(agent)
    assert len(agent["actions"]) == len(agent["states"]) - 1 and agent["states"][0][0] == 0
    assert case["map"].endswith("airport.map")


def test_a_failed_episode_says_why(tmp_path):
    result = evaluate("follow", "airport-examples")  # both cases conflict: always Move collides
    result.write(tmp_path)
    with open(tmp_path / "results.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert {r["reason"] for r in rows} == {"collision"} and {r["success"] for r in rows} == {"0"}
    with open(tmp_path / "agents.csv") as handle:
        assert "collision" in {a["reason"] for a in csv.DictReader(handle)}


def test_follow_fails_exactly_on_the_conflicting_cases():
    cases = load_cases("airport-train")
    result = evaluate("follow", cases)
    conflicting = [first_conflict(c, [g.path for g in guide_paths(c)]) is not None for c in cases]
    assert [r.success for r in result.rows] == [int(not c) for c in conflicting]
    assert sum(conflicting) == 18


def corrupt(case, change):
    fake = copy.deepcopy(case)
    change(fake["agents"])
    return fake


def test_validate_refutes_each_kind_of_fault(dstar_run):
    _, out = dstar_run
    data = json.loads((out / "trajectories.json").read_text())
    case = next(c for c in data["cases"] if len(c["agents"][0]["states"]) > 20)
    assert not validate_case(case, out).problems

    def teleport(agents):
        agents[0]["states"][5][1] += 3

    def turn_in_place(agents):
        states = agents[0]["states"]
        states[-1][3] = (states[-1][3] + 1) % 8
        states.append([states[-1][0] + 1, states[-1][1], states[-1][2], (states[-1][3] + 2) % 8])
        agents[0]["actions"].append("Wait")

    def collide(agents):
        other = agents[1]["states"]
        for state in agents[0]["states"]:
            t = min(state[0], len(other) - 1)
            state[1:] = other[t][1:]
        agents[0]["start"] = agents[0]["states"][0][1:3]

    def wrong_goal(agents):
        agents[0]["goal"] = [agents[0]["goal"][0] + 1, agents[0]["goal"][1]]

    def into_a_wall(agents):
        agents[0]["states"][3][1:3] = [1, 1]

    def arrived_early(agents):
        agents[0]["actions"][0] = "arrived"

    for fault, expected in ((teleport, "jumped"), (turn_in_place, "turned"), (collide, "closer than"),
                            (wrong_goal, "reached its goal"), (into_a_wall, "blocked cell"),
                            (arrived_early, "recorded as arrived")):
        report = validate_case(corrupt(case, fault), out)
        assert report.refuted, fault.__name__
        assert any(expected in p for p in report.problems), (fault.__name__, report.problems[:3])


def test_after_arriving_an_agent_is_recorded_as_arrived(dstar_run):
    _, out = dstar_run
    for case in json.loads((out / "trajectories.json").read_text())["cases"]:
        for agent in case["agents"]:
            arrival = agent["arrival_tick"]
            assert set(agent["actions"][arrival:]) <= {"arrived"}
            assert "arrived" not in agent["actions"][:arrival]
            assert agent["states"][arrival][1:3] == agent["goal"]


def test_validate_finds_swaps():
    from mappohr.validate import CaseReport, Geometry, _check_pairs
    import numpy as np

    geometry = Geometry(np.zeros((3, 3), bool), [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]], False, 0.0)
    report = CaseReport("swap", True)
    _check_pairs(report, [geometry, geometry], [np.array([[0, 0, 1, 0], [1, 1, 1, 0]]),
                                                np.array([[0, 1, 1, 4], [1, 0, 1, 4]])], 0.0)
    assert any("swap" in p for p in report.problems)


@pytest.mark.parametrize("agents, rate", [(4, 0.5), (8, 1.0)])
def test_controllers_run_many_aircraft_and_their_successes_validate(tmp_path, agents, rate):
    cases = generate_cases(load_map("airport"), agents, 2, rate, seed=31)  # 8 aircraft always conflict
    for controller in ("dstar", "rules", "random"):
        result = evaluate(controller, cases, seed=1)
        result.write(tmp_path / controller)
        assert not any(r.refuted for r in validate_file(tmp_path / controller / "trajectories.json"))


def test_evaluate_and_validate_cli(tmp_path, capsys):
    assert main(["evaluate", "--controller", "dstar", "--cases", "airport-examples", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "Total" in out and "Mean" in out and "2 of 2 cases solved" in out
    assert main(["validate", str(tmp_path / "trajectories.json")]) == 0
    assert "2 confirmed, 0 refuted" in capsys.readouterr().out
    data = json.loads((tmp_path / "trajectories.json").read_text())
    data["cases"][0]["agents"][0]["states"][3][1] += 2
    (tmp_path / "fake.json").write_text(json.dumps(data))
    assert main(["validate", str(tmp_path / "fake.json")]) == 1
    assert main(["evaluate", "--controller", "nope", "--cases", "airport-test"]) == 2
    assert "unknown controller 'nope'" in capsys.readouterr().err
    assert main(["evaluate", "--controller", "dstar", "--cases", str(tmp_path / "none")]) == 2
    assert main(["validate", str(tmp_path / "missing.json")]) == 2
