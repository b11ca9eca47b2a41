"""evaluate and validate: the baseline solves the test suite, validate confirms it and refutes fakes."""

import copy
import csv
import json

import numpy as np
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


@pytest.mark.slow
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
    assert case["map"] == "airport" and case["scenario"] == "package:suites/airport-test/case-00.toml"


def test_a_failed_episode_says_why(tmp_path):
    result = evaluate("follow", "airport-examples")  # both cases conflict: always Move collides
    result.write(tmp_path)
    with open(tmp_path / "results.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert {r["reason"] for r in rows} == {"collision"} and {r["success"] for r in rows} == {"0"}
    with open(tmp_path / "agents.csv") as handle:
        assert "collision" in {a["reason"] for a in csv.DictReader(handle)}
    # The tick each collided on, as the environment's infos say it, stepped here with Move.
    from mappohr import make_env
    from mappohr.control import controller_spec

    env = make_env("airport-examples", **controller_spec("follow").settings)
    for k, case in enumerate(json.loads((tmp_path / "trajectories.json").read_text())["cases"]):
        env.reset(options={"case": k})
        collided = {}
        while env.agents:
            _, _, _, _, infos = env.step({a: 0 for a in env.agents})
            for i, a in enumerate(env.possible_agents):
                if infos[a]["stopped"] == "collided":
                    collided.setdefault(i, env.world.tick)
        assert collided
        assert {i: a["stopped_tick"] for i, a in enumerate(case["agents"]) if a["stopped_tick"] is not None} == collided


def test_the_guide_log_holds_every_new_guide_from_the_state_it_took_effect(dstar_run, tmp_path):
    _, out = dstar_run
    replanned = 0
    for case in json.loads((out / "trajectories.json").read_text())["cases"]:
        for agent in case["agents"]:
            first, *later = agent["guides"]
            assert first == {"tick": 0, "path": agent["guide_path"]}
            assert len(later) <= agent["replans"]
            for entry in later:  # D* Lite from the cell where the agent replanned, to its goal
                t, path = entry["tick"], entry["path"]
                assert agent["actions"][t - 1] == "Replan"
                assert path[0] == agent["states"][t][1:3] == agent["states"][t - 1][1:3] and path[-1] == agent["goal"]
                assert all(max(abs(a - c), abs(b - d)) == 1 for (a, b), (c, d) in zip(path, path[1:]))
            replanned += len(later)
    assert replanned >= 5, "the baseline replans on airport-test"
    evaluate("rhcr", "airport-examples").write(tmp_path)  # a new plan every few ticks
    for case in json.loads((tmp_path / "trajectories.json").read_text())["cases"]:
        for agent in case["agents"]:
            assert len(agent["guides"]) > 1 and [g["tick"] for g in agent["guides"]] == \
                sorted({g["tick"] for g in agent["guides"]})
            for entry in agent["guides"]:
                assert entry["path"][0] == agent["states"][entry["tick"]][1:3] and entry["path"][-1] == agent["goal"]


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
                                                np.array([[0, 1, 1, 4], [1, 0, 1, 4]])])
    assert any("swap" in p for p in report.problems)


# random at 8 aircraft would replan at random for 500 ticks a case (10 s) to refute nothing more.
@pytest.mark.slow
@pytest.mark.parametrize("agents, rate, controllers", [(4, 0.5, ("dstar", "rules", "random")),
                                                       (8, 1.0, ("dstar", "rules"))])
def test_controllers_run_many_aircraft_and_their_successes_validate(tmp_path, agents, rate, controllers):
    cases = generate_cases(load_map("airport"), agents, 2, rate, seed=31)  # 8 aircraft always conflict
    for controller in controllers:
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


def rewritten(case, change):
    fake = copy.deepcopy(case)
    change(fake)
    return fake


def test_validate_re_derives_what_the_file_could_fake(dstar_run, tmp_path):
    """Each fake passed the old validator as a success; each is caught now."""
    _, out = dstar_run
    case = json.loads((out / "trajectories.json").read_text())["cases"][3]
    assert not validate_case(case, out).problems
    failed = json.loads(json.dumps(evaluate("follow", "airport-test").cases[3]))  # a failure to dress up
    failed["map"], failed["scenario"] = case["map"], case["scenario"]
    free = tmp_path / "free.map"
    free.write_text("type octile\nheight 111\nwidth 171\nmap\n" + ("." * 171 + "\n") * 111)

    def no_agents(c):
        c["agents"] = []

    def negative_d(c):
        c["safety_distance"] = -5

    def fractional(c):
        c["agents"][0]["states"][4][1] += 0.5

    def past_the_limit(c):
        c["tick_limit"] = len(c["agents"][0]["states"]) - 5

    def faked_metrics(c):
        c["metrics"]["waiting"] -= 3
        c["metrics"]["total"] -= 3

    def faked_added(c):
        c["metrics"]["added"] -= 10
        c["metrics"]["total"] -= 10

    def other_map(c):
        c["map"] = str(free)

    def longer_guide_claimed_short(c):
        c["agents"][0]["guide_path"] = c["agents"][0]["guide_path"][:-3]

    def goals_moved_to_the_ends(c):  # a failed run made to look solved
        for agent in c["agents"]:
            agent["goal"] = agent["states"][-1][1:3]
            agent["reached_goal"], agent["collided"] = True, False
            agent["arrival_tick"] = len(agent["states"]) - 1
            agent["actions"] = [a if a != "arrived" else "Wait" for a in agent["actions"]]
        c["success"] = True

    for fault, source, expected in ((no_agents, case, "no agents"), (negative_d, case, "safety distance -5"),
                                    (fractional, case, "whole numbers"), (past_the_limit, case, "past the tick limit"),
                                    (faked_metrics, case, "Waiting is"), (faked_added, case, "Added is"),
                                    (other_map, case, "its map is not the record's"),
                                    (longer_guide_claimed_short, case, "guide path"),
                                    (goals_moved_to_the_ends, failed, "starts and goals are not the record's")):
        report = validate_case(rewritten(source, fault), out)
        assert any(expected in p for p in report.problems), (fault.__name__, report.problems[:4])


@pytest.mark.parametrize("change", [
    lambda c: c.pop("agents"), lambda c: c.update(agents="x"), lambda c: c["agents"][0].update(states=[]),
    lambda c: c["agents"][0].update(states=[[0, 1]]), lambda c: c["agents"][0].pop("polygon"),
    lambda c: c["agents"][0]["states"][2].__setitem__(3, 9), lambda c: c.update(map=7),
    lambda c: c.update(safety_distance="far"), lambda c: c["agents"][0].update(actions=None),
    lambda c: c.update(scenario="missing.toml"), lambda c: c.update(metrics=[]),
])
def test_a_malformed_record_is_a_problem_not_a_crash(dstar_run, change):
    _, out = dstar_run
    case = json.loads((out / "trajectories.json").read_text())["cases"][0]
    change(case)
    report = validate_case(case, out)
    assert report.problems and report.refuted


def test_a_tick_s_time_holds_its_replans():
    from mappohr.evaluate import run_case
    from mappohr.control import make_controller

    episode = run_case(make_controller("dstar"), load_cases("airport-test")[4], seed=4)
    assert episode.world.replan_seconds > 0, "D* Lite replanned in this case"
    assert len(episode.tick_seconds) == episode.world.tick
    assert sum(episode.tick_seconds) >= episode.world.replan_seconds


def test_agents_go_round_grass_and_validate_refutes_a_nose_gear_on_it(tmp_path):
    """A point agent's only cell is its reference point: it must go round a strip of grass (8:
    up, six along, down; no diagonal cuts a grass corner; 6 across); a record whose cell became
    grass is refuted by the validator, which reads the terrain on its own."""
    from mappohr import Footprint, GridMap, save_map, save_scenario
    from mappohr.scenario import AgentSpec, Scenario

    rows = [".......", ".SSSSS.", "......."]
    grid = save_map(GridMap(np.zeros((3, 7), bool), grass=np.array([[c == "S" for c in r] for r in rows])),
                    tmp_path / "strip.map")
    case = Scenario("strip", load_map(grid), (AgentSpec((0, 1), (6, 1)),), Footprint.preset("point"), 0.0)
    save_scenario(case, tmp_path / "strip.toml")
    result = evaluate("dstar", load_cases(tmp_path / "strip.toml"))
    result.write(tmp_path / "run")
    record = json.loads((tmp_path / "run" / "trajectories.json").read_text())["cases"][0]
    states = record["agents"][0]["states"]
    assert record["success"] and all(rows[y][x] == "." for _, x, y, _ in states)
    assert guide_paths(load_cases(tmp_path / "strip.toml")[0])[0].length == 8
    assert not validate_case(record, tmp_path / "run").problems
    _, x, y, _ = states[2]
    rows[y] = rows[y][:x] + "S" + rows[y][x + 1:]
    save_map(GridMap(np.zeros((3, 7), bool), grass=np.array([[c == "S" for c in r] for r in rows])), grid)
    problems = validate_case(record, tmp_path / "run").problems
    assert any("nose gear" in p and "stands on grass" in p for p in problems), problems
