"""Case generation and the built-in suites: conflict rates, determinism, validity."""


import numpy as np
import pytest

from mappohr import Footprint, GridMap, load_cases, load_map
from mappohr.cases import conflict_rate, first_conflict, follow, generate_cases, write_cases
from mappohr.cli import main
from mappohr.planning import guide_paths, start_heading
from mappohr.scenario import AgentSpec, Scenario


def as_set(cells, at=(0, 0)):
    return {(int(x) + at[0], int(y) + at[1]) for x, y in cells}


def conflicts_by_rasters(scenario):
    """Guide-following re-simulated with the raster sets of the collision model (not the offset table)."""
    paths = [g.path for g in guide_paths(scenario)]
    fp, d = scenario.footprint, scenario.safety_distance
    headings = [start_heading(a, p) for a, p in zip(scenario.agents, paths)]
    previous = None
    for tick in range(max(len(p) for p in paths)):
        now = [follow(p, h, tick) for p, h in zip(paths, headings)]
        for i in range(len(now)):
            for j in range(i + 1, len(now)):
                (a, ha), (b, hb) = now[i], now[j]
                if as_set(fp.cells(ha, d), a) & as_set(fp.cells(hb, 0.0), b) or \
                        as_set(fp.cells(hb, d), b) & as_set(fp.cells(ha, 0.0), a):
                    return True
                if previous and previous[i][0] == b and previous[j][0] == a:
                    return True
        previous = now
    return False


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


def test_builtin_suites_are_what_the_generator_makes():
    grid = load_map("airport")
    for name, count, seed in (("airport-train", 20, 1), ("airport-test", 10, 2)):
        shipped = load_cases(name)
        assert len(shipped) == count
        assert [c.agents for c in shipped] == [c.agents for c in generate_cases(grid, 2, count, 0.9, seed)]
        assert sum(conflicts_by_rasters(c) for c in shipped) == round(0.9 * count)
    train = {c.agents for c in load_cases("airport-train")}
    assert not train & {c.agents for c in load_cases("airport-test")}, "no test case is a training case"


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
