"""Places in scenarios: names resolved through the places file to cells where the footprint
stands, aircraft types as footprints, departures and arrivals drawn among the places."""

import json

import numpy as np
import pytest

from mappohr import InputError, load_cases, load_scenario, save_scenario
from mappohr.cli import main
from mappohr.fleet import aircraft_type
from mappohr.maps.places import Places

from conftest import shared_data

PLACES = {
    "cell_m": 5.0,
    "gates": [{"name": "A1", "osm": "node/1", "cell": [10, 4], "heading": 6},
              {"name": "A2", "osm": "node/2", "cell": [14, 4], "heading": 6},
              {"name": "A2", "osm": "node/3", "cell": [18, 4], "heading": 6}],
    "parking": [], "holding": [{"name": "H1", "osm": "node/9", "cell": [5, 9], "runway": "09/27"}],
    "runways": [{"name": "09/27", "ends": [{"name": "09", "cell": [2, 20]}, {"name": "27", "cell": [40, 20]}],
                 "junctions": [{"taxiway": "K", "cell": [8, 20]}, {"taxiway": "K", "cell": [34, 20]},
                               {"taxiway": "L", "cell": [20, 20]}]}],
}


@pytest.fixture
def places(tmp_path):
    return Places(tmp_path / "x.places.json", PLACES)


def test_places_resolve_to_cells_and_headings(places):
    assert places.resolve("gate:A1").cell == (10, 4) and places.resolve("gate:A1").heading == 6
    assert places.resolve("gate:A1").stand and not places.resolve("runway:09").stand
    assert places.resolve("gate:node/3").cell == (18, 4)
    # a runway end faces along the runway: 09 eastwards, 27 westwards
    assert places.resolve("runway:09").heading == 0 and places.resolve("runway:27").heading == 4
    # a taxiway that meets the runway twice: the meeting nearest the named end
    assert places.resolve("runway:09@K").cell == (8, 20) and places.resolve("runway:27@K").cell == (34, 20)
    assert places.resolve("holding:H1").heading is None
    assert "runway:09@L" in places.names("runway") and "gate:A1" in places.names("gate")


@pytest.mark.parametrize("text, message", [
    ("gate:A2", "2 places are named 'gate:A2': name one by its element, gate:node/2 or gate:node/3"),
    ("gate:Z9", "no gate 'Z9' in x.places.json (its gate names: A1, A2, A2)"),
    ("runway:18", "no runway end '18'"),
    ("runway:09@Q", "taxiway 'Q' does not meet runway 09/27"),
    ("apron:1", "is not a place"),
])
def test_a_place_that_is_not_there_says_what_is(places, text, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        places.resolve(text)


@pytest.fixture(scope="module")
def lax(tmp_path_factory):
    """True-scale LAX at 5 m per cell, with its places file, in a folder of its own."""
    from mappohr.maps.airports import import_airport

    folder = tmp_path_factory.mktemp("lax")
    import_airport(shared_data("airports", "osm", "lax.osm.json.gz"), 5.0).write(folder)
    return folder


def scenario_text(start="gate:21", goal="runway:24R@AA", footprint="A320", more=""):
    return (f'map = "lax.map"\nfootprint = "{footprint}"\n{more}\n[[agents]]\nstart = "{start}"\ngoal = "{goal}"\n'
            '[[agents]]\nstart = "gate:22"\ngoal = "runway:07L"\n')


def test_an_aircraft_stands_out_from_its_gate_on_pavement_and_the_names_survive_a_round_trip(lax):
    (lax / "dep.toml").write_text(scenario_text())
    scenario = load_scenario(lax / "dep.toml")
    kind = aircraft_type("A320")
    assert scenario.footprint == kind.footprint(5.0) and scenario.safety_distance == pytest.approx(0.9)
    places = json.loads((lax / "lax.places.json").read_text())
    gate = next(p for p in places["gates"] if p["name"] == "21")
    agent = scenario.agents[0]
    assert agent.heading == gate["heading"] and agent.start_place == "gate:21"
    # out along the heading from the gate's node, the first cell where it fits
    dx, dy = [(1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1)][gate["heading"]]
    steps = max(abs(agent.start[0] - gate["cell"][0]), abs(agent.start[1] - gate["cell"][1]))
    assert agent.start == (gate["cell"][0] + steps * dx, gate["cell"][1] + steps * dy)
    model = scenario.collision
    assert model.admissible(*agent.start, agent.heading)
    assert not any(model.admissible(gate["cell"][0] + k * dx, gate["cell"][1] + k * dy, agent.heading) for k in range(steps))
    assert scenario.map.pavement[agent.start[1], agent.start[0]]
    save_scenario(scenario, lax / "again.toml")
    text = (lax / "again.toml").read_text()
    assert 'start = "gate:21"' in text and 'cell_m = 5.0' in text
    again = load_scenario(lax / "again.toml")
    assert [(a.start, a.goal) for a in again.agents] == [(a.start, a.goal) for a in scenario.agents]


@pytest.mark.parametrize("text, field, message", [
    (scenario_text(start="gate:nowhere"), "agents[0].start", "no gate 'nowhere'"),
    (scenario_text(goal="runway:99"), "agents[0].goal", "no runway end '99'"),
    (scenario_text(footprint="B747"), "footprint", "unknown footprint 'B747'"),
    (scenario_text(more="cell_m = -2"), "cell_m", "expected metres per cell"),
])
def test_bad_places_and_types_get_one_line_each(lax, capsys, text, field, message):
    (lax / "bad.toml").write_text(text)
    assert main(["check", str(lax / "bad.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"bad.toml: {field}: " in err[0] and message in err[0], err


def test_places_need_a_places_file_and_a_type_needs_its_metres(tmp_path):
    (tmp_path / "m.map").write_text("type octile\nheight 3\nwidth 3\nmap\n...\n...\n...\n")
    (tmp_path / "s.toml").write_text('map = "m.map"\nfootprint = "point"\n[[agents]]\nstart = "gate:1"\ngoal = [2, 2]\n')
    with pytest.raises(InputError, match="names a place, but the map has no places file"):
        load_scenario(tmp_path / "s.toml")
    (tmp_path / "t.toml").write_text('map = "m.map"\nfootprint = "A320"\n[[agents]]\nstart = [0, 0]\ngoal = [2, 2]\n')
    with pytest.raises(InputError, match="needs the map's metres per cell"):
        load_scenario(tmp_path / "t.toml")


@pytest.mark.parametrize("kind", ["departures", "arrivals"])
def test_departures_and_arrivals_run_between_gates_and_runways_and_repeat_by_seed(lax, kind, tmp_path):
    for out in ("one", "two"):
        assert main(["cases", "generate", "--map", str(lax / "lax.map"), "--agents", "6", "--count", "2", "--dense",
                     f"--{kind}", "--fleet", "A320", "--seed", "3", "--out", str(tmp_path / out)]) == 0
    files = sorted((tmp_path / "one").glob("*.toml"))
    assert [f.read_text() for f in files] == [(tmp_path / "two" / f.name).read_text() for f in files]
    for case in load_cases(tmp_path / "one"):
        stands = [a.start_place if kind == "departures" else a.goal_place for a in case.agents]
        runway = [a.goal_place if kind == "departures" else a.start_place for a in case.agents]
        assert all(s.split(":")[0] in ("gate", "stand") for s in stands)
        assert all(r.startswith("runway:") for r in runway)
        assert case.footprint.name == "A320" and case.cell_m == 5.0
        assert len({a.goal for a in case.agents}) == len(case.agents)


def test_an_unknown_type_or_a_mix_that_misses_the_agents_is_refused_in_one_line(lax, tmp_path, capsys):
    for fleet, message in (("A320:3,B747:3", "unknown aircraft type"), ("B747", "unknown aircraft type"),
                           ("A320:5", "the counts add up to 5, not to the agents (6)"),
                           ("A320:4,B77W", "expected TYPE:N with N a whole number of agents")):
        assert main(["cases", "generate", "--map", str(lax / "lax.map"), "--agents", "6", "--count", "1",
                     "--departures", "--fleet", fleet, "--out", str(tmp_path)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err


@pytest.mark.slow
def test_lacam_solves_departures_at_true_scale_and_the_validator_confirms(lax, tmp_path):
    from mappohr.evaluate import evaluate
    from mappohr.validate import validate_file

    assert main(["cases", "generate", "--map", str(lax / "lax.map"), "--agents", "4", "--count", "1", "--dense",
                 "--departures", "--fleet", "B77W", "--seed", "5", "--out", str(tmp_path / "cases")]) == 0
    result = evaluate("lacam", tmp_path / "cases")
    result.write(tmp_path / "run")
    reports = validate_file(tmp_path / "run" / "trajectories.json")
    assert all(r.claimed_success and not r.refuted for r in reports)
    assert np.isclose(load_cases(tmp_path / "cases")[0].safety_distance, 7.5 / 5)


@pytest.mark.slow
def test_a_mixed_fleet_departs_each_aircraft_at_its_own_size_and_lacam_plans_it(lax, tmp_path):
    from mappohr.evaluate import evaluate
    from mappohr.validate import validate_file

    assert main(["cases", "generate", "--map", str(lax / "lax.map"), "--agents", "4", "--count", "2", "--dense",
                 "--departures", "--fleet", "A320:2,A388:2", "--seed", "5", "--out", str(tmp_path / "cases")]) == 0
    cases = load_cases(tmp_path / "cases")
    for case in cases:
        names = [case.kind_spec(a)[0].name for a in case.agents]
        assert names == ["A320", "A320", "A388", "A388"] and case.mixed
        a320, a388 = (aircraft_type(n) for n in ("A320", "A388"))
        distances = [case.kind_spec(a)[1] for a in case.agents]
        assert np.allclose(distances, [a320.safety_distance(5.0)] * 2 + [a388.safety_distance(5.0)] * 2)
        for agent, model in zip(case.agents, (case.models[k] for k in case.agent_kinds)):
            assert model.admissible(*agent.start, agent.heading)  # where its own type stands
    result = evaluate("lacam", cases, time_limit=30)
    result.write(tmp_path / "run")
    reports = validate_file(tmp_path / "run" / "trajectories.json")
    assert all(r.claimed_success and not r.refuted for r in reports), [r.problems for r in reports]
    recorded = json.loads((tmp_path / "run" / "trajectories.json").read_text())["cases"][0]["agents"]
    assert recorded[0]["polygon"] != recorded[2]["polygon"] and recorded[2]["safety_distance"] > recorded[0]["safety_distance"]
