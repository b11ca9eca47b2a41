"""Case generation and the built-in suites: conflict rates, determinism, validity."""


import hashlib
import importlib.util

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mappohr import Footprint, GridMap, load_cases, load_map
from mappohr.cases import conflict_rate, first_conflict, follow, generate_cases, write_cases
from mappohr.cli import main
from mappohr.planning import guide_paths, start_heading
from mappohr.errors import InputError
from mappohr.planning import scenario_graph
from mappohr.planning.astar import astar
from mappohr.scenario import AgentSpec, Scenario, builtin_suites, suite_files

from conftest import ROOT


def as_set(cells, at=(0, 0)):
    return {(int(x) + at[0], int(y) + at[1]) for x, y in cells}


def conflicts_by_rasters(scenario):
    """Guide-following re-simulated with the raster sets of the collision model (not the offset table)."""
    fp, d = scenario.footprint, scenario.safety_distance

    def rasters_meet(a, ha, b, hb):
        return bool(as_set(fp.cells(ha, d), a) & as_set(fp.cells(hb, 0.0), b) or
                    as_set(fp.cells(hb, d), b) & as_set(fp.cells(ha, 0.0), a))

    return first_conflict_pairwise(scenario, [g.path for g in guide_paths(scenario)], rasters_meet) is not None


def open_scenario(agents, footprint="point", d=0.0, size=(5, 12)):
    return Scenario("t", GridMap(np.zeros(size, bool)), tuple(agents), Footprint.preset(footprint), d, 8)


def test_head_on_points_conflict_by_swapping_and_parallel_ones_do_not():
    head_on = open_scenario([AgentSpec((0, 2), (11, 2)), AgentSpec((11, 2), (0, 2))])
    paths = [g.path for g in guide_paths(head_on)]
    conflict = first_conflict(head_on, paths)
    assert conflict is not None and (conflict.i, conflict.j) == (0, 1)
    odd = open_scenario([AgentSpec((0, 2), (11, 2)), AgentSpec((11, 2), (1, 2))])
    assert first_conflict(odd, [g.path for g in guide_paths(odd)]).kind == "swap"
    parallel = open_scenario([AgentSpec((0, 0), (11, 0)), AgentSpec((0, 4), (11, 4))])
    assert first_conflict(parallel, [g.path for g in guide_paths(parallel)]) is None
    near = open_scenario([AgentSpec((1, 1), (10, 1)), AgentSpec((1, 2), (10, 2))], d=1.0)
    assert first_conflict(near, [g.path for g in guide_paths(near)]).kind == "collision"


def test_following_keeps_the_last_heading_after_arrival():
    path = [(0, 0), (1, 1), (2, 1)]
    assert follow(path, 5, 0) == ((0, 0), 5)
    assert follow(path, 5, 1) == ((1, 1), 7)
    assert follow(path, 5, 9) == ((2, 1), 0)


@pytest.mark.parametrize("rate, count", [(0.9, 10), (0.5, 6), (0.0, 4), (1.0, 4)])
def test_generated_cases_have_the_asked_rate_and_are_valid(rate, count):
    cases = generate_cases(load_map("airport"), 2, count, rate, seed=11)
    assert conflict_rate(cases) == round(rate * count) / count
    assert sum(conflicts_by_rasters(c) for c in cases) == round(rate * count)
    for case in cases:
        assert case.problems() == []
        assert all(len(g.path) >= 30 for g in guide_paths(case))


def test_generation_is_reproducible_by_seed(tmp_path):
    grid = load_map("airport")
    first = [c.agents for c in generate_cases(grid, 3, 4, 0.5, seed=5)]
    assert first == [c.agents for c in generate_cases(grid, 3, 4, 0.5, seed=5)]
    assert first != [c.agents for c in generate_cases(grid, 3, 4, 0.5, seed=6)]


def test_frozen_two_aircraft_suites_are_unchanged():
    """airport-train and airport-test were drawn by version 0.1's generator and are frozen (the
    published figures were measured on them): their content is pinned here."""
    digests = {"airport-train": (20, "324254600c9e5dae31fc80ed79e03d047a3d0458"),
               "airport-test": (10, "38511392ac83166203fae8a811f63e2d750b186a")}
    for name, (count, digest) in digests.items():
        files = suite_files(name)
        assert len(files) == count
        assert hashlib.sha1(b"".join(f.read_bytes() for f in files)).hexdigest() == digest
        assert sum(conflicts_by_rasters(c) for c in load_cases(name)) == round(0.9 * count)
    train = {c.agents for c in load_cases("airport-train")}
    assert not train & {c.agents for c in load_cases("airport-test")}, "no test case is a training case"


def regenerate_data():
    """tools/regenerate_data.py as a module: its table of suites and seeds."""
    spec = importlib.util.spec_from_file_location("regenerate_data", ROOT / "tools" / "regenerate_data.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_suite_at_scale_is_shipped():
    tool = regenerate_data()
    scale = {n for n in builtin_suites() if n not in ("airport-examples", "airport-train", "airport-test")}
    assert scale == {tool.suite_name(m, n, t) for m, ns in tool.SCALE_SUITES.items() for n in ns for t in (0, 1)} \
        | set(tool.movement_suites())


@pytest.mark.slow
@pytest.mark.parametrize("name", ["lax-5m-dep-16-train", "atl-5m-arr-8", "lax-5m-mix-32"])
def test_movement_suites_are_what_the_generator_makes_and_run_between_places(name):
    tool = regenerate_data()
    shipped = load_cases(name)
    assert [c.agents for c in shipped] == [c.agents for c in tool.movement_suite(*tool.movement_suites()[name])]
    departures = "-arr-" not in name
    mix = [kind for kind, count in tool.MIXED_FLEET[32] for _ in range(count)] if "-mix-" in name else None
    for case in shipped:
        assert case.footprint.name == tool.MOVEMENT_FLEET and case.cell_m == 5.0
        assert [case.kind_spec(a)[0].name for a in case.agents] == (mix or [tool.MOVEMENT_FLEET] * len(case.agents))
        for agent in case.agents:
            stand, runway = (agent.start_place, agent.goal_place)[::1 if departures else -1]
            assert stand.split(":")[0] in ("gate", "stand") and runway.startswith("runway:")


@pytest.mark.slow
@pytest.mark.parametrize("map_name", sorted(regenerate_data().SCALE_SUITES))
def test_the_suites_at_scale_of_a_map_are_sound(map_name):
    tool = regenerate_data()
    for agents in tool.SCALE_SUITES[map_name]:
        test, train = (load_cases(tool.suite_name(map_name, agents, t)) for t in (False, True))
        for cases in (test, train):
            assert len(cases) == tool.SCALE_CASES
            assert all(len(c.agents) == agents and c.map == load_map(map_name) for c in cases)
        assert not {c.agents for c in test} & {c.agents for c in train}, "no test case is a training case"
        case = test[agents % len(test)]  # one case a suite, a different one each: all of them take a minute
        assert case.problems() == []
        assert well_formed(case)


@pytest.mark.slow
@pytest.mark.parametrize("map_name, agents, train", [("airport", 4, False), ("lax", 16, True), ("atl-crop", 8, False)])
def test_suites_at_scale_are_what_the_generator_makes(map_name, agents, train):
    tool = regenerate_data()
    shipped = load_cases(tool.suite_name(map_name, agents, train))
    assert [c.agents for c in shipped] == [c.agents for c in tool.scale_suite(map_name, agents, train)]


def test_cases_generate_writes_files_and_reports_the_rate(tmp_path, capsys):
    out = tmp_path / "cases"
    assert main(["cases", "generate", "--map", "airport", "--agents", "2", "--count", "5",
                 "--conflict-rate", "0.6", "--seed", "3", "--out", str(out)]) == 0
    assert "measured conflict rate 0.60" in capsys.readouterr().out
    files = sorted(out.glob("*.toml"))
    assert [f.name for f in files] == [f"case-0{i}.toml" for i in range(5)]
    assert conflict_rate(load_cases(out)) == 0.6
    assert main(["cases", "generate", "--map", "airport", "--count", "5", "--conflict-rate", "1.5",
                 "--out", str(out)]) == 2
    assert "--conflict-rate" in capsys.readouterr().err


def test_write_cases_round_trips(tmp_path):
    cases = generate_cases(load_map("airport"), 2, 2, 0.5, seed=4)
    write_cases(cases, tmp_path)
    assert [c.agents for c in load_cases(tmp_path)] == [c.agents for c in cases]


# --- Placement one at a time --------------------------------------------------------------

def well_formed(case) -> bool:
    """Oracle: every agent's A* finds a path with every other agent's goal, parked at each heading
    that fits there, as an obstacle (the compiled searches' lazy test, not the generator's masks)."""
    graph, fits = scenario_graph(case), ~case.collision.cspace
    for i, agent in enumerate(case.agents):
        goals = [(b.goal[0], b.goal[1], h) for j, b in enumerate(case.agents) if j != i
                 for h in range(8) if fits[h, b.goal[1], b.goal[0]]]
        if not astar(graph, agent.start, agent.goal, others=goals).found:
            return False
    return True


def endpoints_clear(case) -> bool:
    """Oracle: no start or goal of one agent collides with one of another, at any fitting headings."""
    model = case.collision
    points = [(i, cell, [h for h in range(8) if model.admissible(*cell, h)])
              for i, a in enumerate(case.agents) for cell in (a.start, a.goal)]
    for m, (i, a, fitting_a) in enumerate(points):
        for j, b, fitting_b in points[m + 1:]:
            if i != j and any(model.agents_collide(a, ha, b, hb) for ha in fitting_a for hb in fitting_b):
                return False
    return True


def first_conflict_pairwise(scenario, paths, collide=None):
    """Oracle: the first conflict, pair by pair in order (collision before swap), by ``collide``
    (default: the collision model's offset table)."""
    collide = collide or scenario.collision.agents_collide
    headings = [start_heading(a, p) for a, p in zip(scenario.agents, paths)]
    previous = None
    for tick in range(max(len(p) for p in paths)):
        now = [follow(p, h, tick) for p, h in zip(paths, headings)]
        for i in range(len(now)):
            for j in range(i + 1, len(now)):
                (a, ha), (b, hb) = now[i], now[j]
                if collide(a, ha, b, hb):
                    return (tick, i, j, "collision")
                if previous and previous[i][0] == b and previous[j][0] == a and a != b:
                    return (tick, i, j, "swap")
        previous = now
    return None


def two_rooms(corridor: int = 9) -> GridMap:
    """Two open rooms joined by a one-lane corridor: a goal in it cuts the rooms apart."""
    blocked = np.zeros((7, 9 + corridor + 9), bool)
    blocked[:3, 9:9 + corridor] = blocked[4:, 9:9 + corridor] = True
    return GridMap(blocked)


def test_a_goal_on_a_bridge_is_refused_unless_asked_for():
    grid, point = two_rooms(), Footprint.preset("point")
    made = generate_cases(grid, 3, 6, None, seed=0, footprint=point, safety_distance=0.0, min_length=4)
    assert all(well_formed(c) and endpoints_clear(c) for c in made)
    loose = generate_cases(grid, 3, 30, None, seed=0, footprint=point, safety_distance=0.0, min_length=4,
                           well_formed=False)
    assert not all(well_formed(c) for c in loose), "without the check some goal sits in the corridor"


@pytest.mark.slow
@given(seed=st.integers(0, 2**16), density=st.floats(0.0, 0.3), agents=st.integers(2, 6))
def test_generated_cases_are_well_formed_on_random_maps(seed, density, agents):
    rng = np.random.default_rng(seed)
    grid = GridMap(rng.random((14, 18)) < density)
    try:
        cases = generate_cases(grid, agents, 2, None, seed=seed, footprint=Footprint.preset("point"),
                               safety_distance=0.0, min_length=3, max_attempts=20)
    except InputError as err:
        assert "made" in str(err)  # a map too small or cut up says so
        return
    for case in cases:
        assert well_formed(case) and endpoints_clear(case)
        assert all(len(g.path) >= 3 for g in guide_paths(case))


def test_many_aircraft_are_placed_well_formed_on_a_real_airport():
    cases = generate_cases(load_map("atl-crop"), 16, 2, None, seed=7)
    assert [len(c.agents) for c in cases] == [16, 16]
    for case in cases:
        assert case.problems() == [] and endpoints_clear(case) and well_formed(case)
        assert all(len(g.path) >= 30 for g in guide_paths(case))


def test_first_conflict_is_the_pairwise_first_with_many_agents():
    for case in generate_cases(load_map("airport"), 8, 3, None, seed=3) + load_cases("airport-examples"):
        paths = [g.path for g in guide_paths(case)]
        found = first_conflict(case, paths)
        assert (found and (found.tick, found.i, found.j, found.kind)) == first_conflict_pairwise(case, paths)


@pytest.mark.slow
def test_a_full_map_says_how_many_agents_it_holds():
    with pytest.raises(InputError, match=r"holds no more than about \d+ such agents"):
        generate_cases(load_map("airport"), 40, 1, None, seed=0, max_attempts=3)


def test_cases_generate_dense_mode_reports_what_it_made(tmp_path, capsys):
    out = tmp_path / "dense"
    assert main(["cases", "generate", "--map", "atl-crop", "--agents", "12", "--count", "2", "--dense",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "made 2 of 2 cases of 12 agents" in printed and "dense mode" in printed
    assert [len(c.agents) for c in load_cases(out)] == [12, 12]
    assert main(["cases", "generate", "--map", "airport", "--count", "2", "--dense", "--conflict-rate", "1",
                 "--out", str(out)]) == 2
    assert "--dense" in capsys.readouterr().err


def test_training_refuses_every_test_case_wherever_it_lies(tmp_path, capsys):
    from mappohr.cli.command import refuse_test_suite

    copy = tmp_path / "renamed"
    copy.mkdir()
    (copy / "mine.toml").write_text(suite_files("lax-16")[3].read_text().replace('name = "case-03"', 'name = "x"'))
    for spec in ("airport-test", "atl-crop-8", str(copy)):
        with pytest.raises(InputError, match="test suite"):
            refuse_test_suite(load_cases(spec))
    refuse_test_suite(load_cases(["airport-train", "lax-16-train"]))  # training suites pass
    assert main(["train", "--cases", str(copy), "--steps", "10", "--out", str(tmp_path / "run")]) == 2
    assert "case of the test suite lax-16" in capsys.readouterr().err
