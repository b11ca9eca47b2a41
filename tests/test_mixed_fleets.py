"""Mixed fleets (docs/model.md#mixed-fleets): agents of several footprints and safety distances
in one case. The pose table against the grid test written as sets (at the pair's larger
distance), and every planner's plans of a mixed fleet against an independent check: each path
by its own kind's moves, no two agents within the larger of their distances, no swaps."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mappohr import Footprint, GridMap, collision_model
from mappohr.geometry import offset_table, pose_table
from mappohr.planning.cbs import cbs, prioritized
from mappohr.planning.graph import fleet_graphs, move_graph
from mappohr.planning.lacam import lacam
from mappohr.planning.problem import Problem, Status
from mappohr.scenario import AgentSpec, Scenario, load_scenario

from oracle import oracle_edges
from test_geometry import distances, footprints, grid_test, headings

POINT, SQUARE = Footprint.preset("point"), Footprint.preset("square-3")


@settings(max_examples=200, deadline=None)
@given(footprints(), footprints(), distances, distances, headings, headings, st.integers(-12, 12),
       st.integers(-12, 12))
def test_the_pose_table_is_the_grid_test_at_the_larger_distance(fa, fb, da, db, ha, hb, dx, dy):
    table = pose_table(((fa, da), (fb, db)))
    m = table.shape[-1] // 2
    within = max(abs(dx), abs(dy)) <= m
    pairs = ((0, fa, ha, 0, fa, ha, da), (0, fa, ha, 1, fb, hb, max(da, db)), (1, fb, hb, 0, fa, ha, max(da, db)),
             (1, fb, hb, 1, fb, hb, db))
    for ka, a, pa, kb, b, pb, d in pairs:
        found = within and bool(table[8 * ka + pa, 8 * kb + pb, dy + m, dx + m])
        assert found == grid_test(a, pa, b, pb, d, dx, dy)


def test_one_kind_keeps_its_own_offset_table():
    assert np.array_equal(pose_table(((SQUARE, 0.5),)), offset_table(SQUARE, SQUARE, 0.5))
    grid = GridMap(np.zeros((6, 6), bool))
    (graph,) = fleet_graphs((collision_model(grid, SQUARE, 0.5),), 8)
    assert graph is move_graph(collision_model(grid, SQUARE, 0.5), 8) and graph.kind == 0


def random_map(rng, size):
    return GridMap(rng.random((size, size)) < 0.12)


def mixed_problem(rng, grid, kinds, count):
    """``count`` agents on ``grid``, alternately of each kind, at distinct random cells where
    their own footprints fit, starts and goals clear of each other (None: no such draw)."""
    models = tuple(collision_model(grid, fp, d) for fp, d in kinds)
    graphs = fleet_graphs(models, 8)
    own = [i % len(kinds) for i in range(count)]
    for _ in range(200):
        ends = []
        for which in range(2):
            placed = []
            for i in range(count):
                fits = np.argwhere(~models[own[i]].cspace[0])
                if not len(fits):
                    return None
                y, x = fits[rng.integers(len(fits))]
                placed.append((int(x), int(y)))
            ends.append(placed)
        if all(not graphs[own[i]].collides(a[i], 0, a[j], 8 * own[j])
               for a in ends for i, j in itertools.combinations(range(count), 2)):
            return Problem(graphs[0], tuple(ends[0]), (0,) * count, tuple(ends[1]), 200, graphs, tuple(own))
    return None


def check_plan(problem, kinds, paths):
    """Each path from its start to its goal by its own kind's moves (the oracle's), and every
    two agents apart at the grid test of their own footprints at the larger distance (written
    as sets), no swaps."""
    edges = [oracle_edges(graph.model, 8) for graph in problem.graphs]
    for i, path in enumerate(paths):
        cells = [tuple(int(v) for v in c) for c in path.cells]
        assert cells[0] == problem.starts[i] and cells[-1] == problem.goals[i]
        moves = edges[problem.kinds[i]]
        assert all(u == v or (u, v) in moves for u, v in zip(cells, cells[1:])), f"agent {i}: a move its kind cannot make"
    horizon = max(p.arrival for p in paths) + 1
    for i, j in itertools.combinations(range(len(paths)), 2):
        (fa, da), (fb, db) = kinds[problem.kinds[i]], kinds[problem.kinds[j]]
        for t in range(horizon):
            (ax, ay, ha), (bx, by, hb) = paths[i].state(t), paths[j].state(t)
            assert not grid_test(fa, ha, fb, hb, max(da, db), bx - ax, by - ay), f"agents {i}, {j} meet at tick {t}"
            if t:
                before_a, before_b = paths[i].state(t - 1)[:2], paths[j].state(t - 1)[:2]
                assert not ((ax, ay) == before_b and (bx, by) == before_a and (ax, ay) != (bx, by)), "a swap"


KINDS = ((POINT, 0.0), (SQUARE, 1.0))


@pytest.mark.slow
@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 10_000), count=st.integers(2, 4))
def test_every_offline_planner_keeps_a_mixed_fleet_apart(seed, count):
    rng = np.random.default_rng(seed)
    problem = mixed_problem(rng, random_map(rng, 12), KINDS, count)
    if problem is None:
        return
    solutions = {"pp": prioritized(problem, 10.0, seed), "lacam": lacam(problem, 10.0, seed),
                 "cbs": cbs(problem, 10.0)}
    for name, solution in solutions.items():
        if solution.status == Status.SOLVED:
            check_plan(problem, KINDS, solution.paths)
    if solutions["cbs"].status == Status.SOLVED:  # the optimum: no plan cheaper
        for name in ("pp", "lacam"):
            if solutions[name].status == Status.SOLVED:
                assert solutions["cbs"].cost <= solutions[name].cost + 1e-9


def test_a_small_agent_passes_where_a_large_one_cannot():
    """A corridor one cell wide through a block: the point agent takes it, the 3x3 square at
    d = 1 does not fit there and goes round below."""
    blocked = np.zeros((12, 14), bool)
    blocked[3:6, 2:10] = True
    blocked[4, 2:10] = False  # a one-cell corridor through the block
    grid = GridMap(blocked)
    graphs = fleet_graphs(tuple(collision_model(grid, fp, d) for fp, d in KINDS), 8)
    assert graphs[0].model.admissible(5, 4, 0) and not graphs[1].model.admissible(5, 4, 0)
    problem = Problem(graphs[0], ((0, 4), (3, 9)), (0, 0), ((11, 4), (10, 9)), 100, graphs, (0, 1))
    solution = lacam(problem, 10.0)
    assert solution.status == Status.SOLVED
    check_plan(problem, KINDS, solution.paths)
    assert any(tuple(c) == (5, 4) for c in solution.paths[0].cells)  # the point goes through


def test_a_fleet_of_turning_and_fixed_footprints_is_refused_in_one_line(tmp_path):
    from mappohr import InputError

    (tmp_path / "m.map").write_text("type octile\nheight 12\nwidth 30\nmap\n" + ("." * 30 + "\n") * 12)
    (tmp_path / "s.toml").write_text('map = "m.map"\n[[agents]]\nstart = [5, 5]\ngoal = [20, 5]\n'
                                     'footprint = "square-3"\n')
    with pytest.raises(InputError, match=r"agents\[0\]\.footprint: square-3 does not turn .* must all turn, or none"):
        load_scenario(tmp_path / "s.toml")


def test_scenarios_give_each_agent_its_own_type_and_write_it_back(tmp_path):
    (tmp_path / "m.map").write_text("type octile\nheight 12\nwidth 30\nmap\n" + ("." * 30 + "\n") * 12)
    (tmp_path / "s.toml").write_text(
        'map = "m.map"\nfootprint = "point"\nsafety_distance = 0.0\n'
        '[[agents]]\nstart = [1, 1]\ngoal = [28, 1]\n'
        '[[agents]]\nstart = [3, 8]\ngoal = [25, 8]\nfootprint = "square-3"\n')
    scenario = load_scenario(tmp_path / "s.toml")
    assert scenario.mixed and scenario.agent_kinds == (0, 1)
    assert [fp.name for fp, _ in scenario.kinds] == ["point", "square-3"]
    (tmp_path / "again.toml").write_text(scenario.to_toml(tmp_path / "again.toml"))
    again = load_scenario(tmp_path / "again.toml")
    assert again.kinds == scenario.kinds and again.agents == scenario.agents


def test_two_starts_of_different_types_collide_at_the_larger_distance():
    """A point (d = 0) beside a 3x3 square at d = 1 two cells from its centre: apart at the
    point's distance, too close at the square's."""
    scenario = Scenario("s", GridMap(np.zeros((10, 10), bool)),
                        (AgentSpec((2, 5), (8, 1)), AgentSpec((4, 5), (7, 7), footprint=SQUARE, safety_distance=1.0)),
                        POINT, 0.0)
    problems = scenario.problems()
    assert len(problems) == 1 and "the two starts collide" in problems[0] and "safety distance 1" in problems[0]
    far = Scenario("s", scenario.map, (AgentSpec((1, 5), (8, 1)), scenario.agents[1]), POINT, 0.0)
    assert far.problems() == []


def three_kinds(folder):
    """An open map at 5 m per cell and three aircraft types, each at its own size and clearance:
    an A320 (0.9 cells), an A380 (1.5) and an E190 (0.9)."""
    (folder / "m.map").write_text("type octile\nheight 44\nwidth 90\nmap\n" + ("." * 90 + "\n") * 44)
    (folder / "s.toml").write_text(
        'map = "m.map"\nfootprint = "A320"\ncell_m = 5.0\n'
        '[[agents]]\nstart = [10, 10]\ngoal = [78, 33]\n'
        '[[agents]]\nstart = [60, 24]\ngoal = [12, 32]\nfootprint = "A388"\n'
        '[[agents]]\nstart = [40, 8]\ngoal = [80, 12]\nfootprint = "E190"\n')
    return load_scenario(folder / "s.toml")


@pytest.mark.parametrize("controller", ["pibt", "dstar", "pp", "rhcr", "mappo-n-shield"])
def test_controllers_play_a_mixed_fleet_and_the_validator_confirms(controller, tmp_path):
    from mappohr.evaluate import evaluate
    from mappohr.validate import validate_file

    result = evaluate(controller, [three_kinds(tmp_path)], time_limit=10 if controller == "pp" else None)
    result.write(tmp_path / "run")
    (report,) = validate_file(tmp_path / "run" / "trajectories.json")
    assert result.rows[0].success and report.claimed_success and not report.problems, report.problems


def test_the_record_and_the_viewer_draw_each_agent_at_its_own_size(tmp_path):
    import json

    import shapely

    from mappohr import plots, viewer
    from mappohr.cli import main
    from mappohr.evaluate import evaluate

    evaluate("pibt", [three_kinds(tmp_path)]).write(tmp_path / "run")
    case = json.loads((tmp_path / "run" / "trajectories.json").read_text())["cases"][0]
    assert [a["safety_distance"] for a in case["agents"]] == [0.9, 1.5, 0.9]
    assert main(["view", str(tmp_path / "run" / "trajectories.json")]) == 0
    shown = viewer.embedded_data((tmp_path / "run" / "view.html").read_text(encoding="utf-8"))["cases"][0]["agents"]
    areas = []
    for agent, a in zip(case["agents"], shown):
        _, x, y, h = agent["states"][0]
        zone = shapely.Polygon(np.array(a["zone"][h]) + (x + 0.5, y + 0.5))
        exact = shapely.Polygon(plots._placed(agent, x, y, h)).buffer(agent["safety_distance"])
        assert zone.symmetric_difference(exact).area < 0.02 * exact.area
        areas.append(zone.area)
    assert areas[1] > areas[0] > areas[2]  # the A380's zone, the A320's, the E190's
