"""A* and D* Lite against oracles: scipy's Dijkstra, fresh searches, the MovingAI optimal lengths."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mappohr import Footprint, GridMap, collision_model, load_map
from mappohr.planning import DStarLite, Status, astar, move_graph
from mappohr.scenario import movingai_rows

from conftest import movable_cells, shared_data
from oracle import check_path, dijkstra_lengths, oracle_edges
from test_geometry import footprints

connectivities = st.sampled_from([4, 8])
distances = st.sampled_from([0.0, 0.5, 1.0])


@st.composite
def worlds(draw, max_size=14):
    """A random map with a footprint, distance, connectivity, start, goal and other agents."""
    height, width = draw(st.integers(4, max_size)), draw(st.integers(4, max_size))
    density = draw(st.sampled_from([0.0, 0.1, 0.25]))
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    grid = GridMap(rng.random((height, width)) < density)
    footprint = draw(st.one_of(st.sampled_from([Footprint.preset("point"), Footprint.preset("square-3")]), footprints()))
    model = collision_model(grid, footprint, draw(distances))
    graph = move_graph(model, draw(connectivities))
    cell = st.tuples(st.integers(0, width - 1), st.integers(0, height - 1))
    others = draw(st.lists(st.tuples(st.integers(0, width - 1), st.integers(0, height - 1), st.integers(0, 7)), max_size=2))
    return graph, draw(cell), draw(cell), others


@settings(max_examples=150)
@given(worlds())
def test_astar_length_equals_scipy_dijkstra(world):
    graph, start, goal, others = world
    edges = oracle_edges(graph.model, graph.connectivity, others)
    expected = dijkstra_lengths(edges, graph.shape, start)[goal[1], goal[0]]
    result = astar(graph, start, goal, others)
    if math.isinf(expected):
        assert not result.found and result.status == Status.INFEASIBLE
    else:
        assert result.found and math.isclose(result.length, expected, abs_tol=1e-9)
        check_path(result.path, start, goal, edges, result.length)


@settings(max_examples=100)
@given(worlds())
def test_numpy_edges_equal_the_definition(world):
    graph, _, _, others = world
    edges = oracle_edges(graph.model, graph.connectivity, others)
    ours = graph.edges(others)
    listed = {(u, v) for (u, v) in edges}
    height, width = graph.shape
    found = {((x, y), (x + dx, y + dy)) for y in range(height) for x in range(width)
             for h, (dx, dy) in enumerate([(1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1)])
             if ours[y, x, h]}
    assert found == listed


@settings(max_examples=100)
@given(worlds())
def test_dstar_lite_first_plan_equals_astar(world):
    graph, start, goal, others = world
    expected = astar(graph, start, goal, others)
    result = DStarLite(graph, start, goal, others).plan()
    assert result.found == expected.found
    if expected.found:
        assert math.isclose(result.length, expected.length, abs_tol=1e-9)
        check_path(result.path, start, goal, oracle_edges(graph.model, graph.connectivity, others), result.length)


def random_walk_episode(graph, rng, agents_moving, steps):
    """The agent follows its D* Lite path while others wander; after each change, D* Lite = fresh A*.

    Returns how many repairs were checked, and how many of them found a path.
    """
    free = movable_cells(graph)
    if len(free) < 2 + agents_moving:
        return 0, 0
    picks = rng.choice(len(free), size=2 + agents_moving, replace=False)
    start, goal = free[picks[0]], free[picks[1]]
    others = [(*free[i], int(rng.integers(8))) for i in picks[2:]]
    planner = DStarLite(graph, start, goal, others)
    result = planner.plan()
    checked = found = 0
    for _ in range(steps):
        if result.found and len(result.path) > 1:
            start = result.path[1]
        moved = []
        for ox, oy, oh in others:
            options = [(v, h) for v, h, _ in graph.successors((ox, oy))] + [((ox, oy), oh)]
            (vx, vy), vh = options[rng.integers(len(options))]
            moved.append((vx, vy, vh))
        others = moved
        result = planner.replan(start, others)
        expected = astar(graph, start, goal, others)
        assert result.found == expected.found, (start, goal, others)
        if expected.found:
            assert math.isclose(result.length, expected.length, abs_tol=1e-9)
            assert result.path[0] == start and result.path[-1] == goal
            edges = graph.edges(others)  # once a check: it computes the whole map's edges
            assert all(graph.is_move(u, v, edges) for u, v in zip(result.path, result.path[1:]))
            found += 1
        checked += 1
    return checked, found


def test_dstar_lite_repairs_equal_fresh_astar_on_random_maps():
    rng = np.random.default_rng(7)
    checked = found = 0
    for episode in range(12):
        height, width = rng.integers(8, 20, size=2)
        grid = GridMap(rng.random((height, width)) < 0.15)
        footprint = [Footprint.preset("point"), Footprint.preset("square-3"),
                     Footprint([(1.2, 0), (-0.8, 1.1), (-0.6, -0.9)])][episode % 3]
        graph = move_graph(collision_model(grid, footprint, [0.0, 0.5, 1.0][episode % 3 if episode < 6 else 0]),
                           [8, 4][episode % 2])
        c, f = random_walk_episode(graph, rng, agents_moving=1 + episode % 3, steps=30)
        checked, found = checked + c, found + f
    assert checked >= 200 and found >= 100


def test_dstar_lite_repairs_equal_fresh_astar_for_aircraft_on_the_airport():
    graph = move_graph(collision_model(load_map("airport"), Footprint.preset("aircraft"), 1.0), 8)
    checked, found = random_walk_episode(graph, np.random.default_rng(3), agents_moving=2, steps=60)
    assert checked == 60 and found > 0


# --- The known faults of public D* Lite implementations --------------------------------------

def corridor():
    """A 3-row open map: an obstacle agent can block the middle and step aside again."""
    blocked = np.zeros((5, 12), dtype=bool)
    blocked[[0, 4], :] = True
    return move_graph(collision_model(GridMap(blocked), Footprint.preset("point"), 0.0), 8)


def test_km_accumulates_over_repairs():
    graph = corridor()
    planner = DStarLite(graph, (0, 2), (11, 2))
    planner.plan()
    planner.replan((1, 2), [(6, 2, 0)])
    planner.replan((2, 2), [(6, 1, 0)])
    assert planner.km == pytest.approx(graph.heuristic((0, 2), (1, 2)) + graph.heuristic((1, 2), (2, 2)))
    again = planner.replan((3, 2), [(6, 3, 0)])
    assert again.length == pytest.approx(astar(graph, (3, 2), (11, 2), [(6, 3, 0)]).length)


def test_km_advances_when_only_the_start_moves():
    """No edge changes, yet the search runs from the new start: its keys need km advanced."""
    graph = move_graph(collision_model(GridMap(np.zeros((4, 4), bool)), Footprint.preset("point"), 0.0), 8)
    planner = DStarLite(graph, (0, 0), (2, 2))
    planner.plan()
    jumped = planner.replan((2, 0), [])
    assert planner.changed_edges == 0 and planner.km == pytest.approx(2.0)
    assert jumped.length == pytest.approx(2.0) == astar(graph, (2, 0), (2, 2)).length


AIRPORT_ROUNDING_CASES = [  # (start, goal, others), then repairs (start, others); found by the repair property test
    (((10, 9), (162, 77), [(161, 53, 7)]), [((17, 9), [(21, 7, 5)]), ((40, 9), [(155, 56, 1)])]),
    (((162, 19), (133, 54), [(143, 57, 1), (161, 27, 3)]),
     [((150, 7), [(143, 57, 1), (121, 98, 2)]), ((146, 11), [(137, 9, 3), (121, 98, 2)])]),
]


@pytest.mark.parametrize("chunk", [None, 7])
@pytest.mark.parametrize("case", AIRPORT_ROUNDING_CASES)
def test_keys_equal_up_to_rounding_do_not_end_the_search(case, chunk):
    """A key one float rounding above the start's (equal) key used to end the search before the
    path was found: infeasible where A* finds one. Also in budget chunks resumed with plan()."""
    graph = move_graph(collision_model(load_map("airport"), Footprint.preset("aircraft"), 1.0), 8)
    (start, goal, others), repairs = case
    planner = DStarLite(graph, start, goal, others, budget=chunk)
    result = planner.plan()
    for start, others in repairs:
        while result.status == Status.BUDGET:
            result = planner.plan()
        result = planner.replan(start, others)
    while result.status == Status.BUDGET:
        result = planner.plan()
    expected = astar(graph, start, goal, others)
    assert expected.found and result.found and result.length == pytest.approx(expected.length, abs=1e-9)


def test_a_start_touching_another_agent_has_the_answer_of_astar():
    """The start is held to the move rule: no move leaves it along a heading at which the
    footprint collides there; colliding at every heading means no path, unless it is the goal."""
    graph = move_graph(collision_model(GridMap(np.zeros((24, 40), bool)), Footprint.preset("aircraft"), 1.0), 8)
    start, goal = (12, 12), (30, 12)
    blocked = lambda others: graph.blocked_by(others)[:, start[1], start[0]] & ~graph.model.cspace[:, start[1], start[0]]
    everywhere = [(14, 12, 0)]
    assert blocked(everywhere).all()
    near = [[(start[0] + dx, start[1] + dy, h)] for dx in range(-9, 10) for dy in range(-9, 10) for h in range(8)]
    partly = next(o for o in near if 0 < blocked(o).sum() < 8 and astar(graph, start, goal, o).found)
    planner = DStarLite(graph, start, goal)
    assert planner.plan().found
    for others in (everywhere, partly, [], everywhere):
        expected = astar(graph, start, goal, others)
        fresh = DStarLite(graph, start, goal, others).plan()
        repaired = planner.replan(start, others)
        for result in (fresh, repaired):
            assert result.status == expected.status
            assert result.length == pytest.approx(expected.length) if expected.found else math.isinf(result.length)
        if others is everywhere:
            assert expected.status == Status.INFEASIBLE
        else:
            h = [(1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1)].index(
                (repaired.path[1][0] - start[0], repaired.path[1][1] - start[1]))
            assert not blocked(others)[h], "the first move leaves along a heading that is clear at the start"
    at_goal = DStarLite(graph, start, start, everywhere)
    for result in (astar(graph, start, start, everywhere), at_goal.plan(), at_goal.replan(start, everywhere)):
        assert result.found and result.path == (start,) and result.length == 0.0


def test_old_edge_cost_is_read_before_the_update():
    """An obstacle that leaves the shortest path makes it short again (a cost decrease)."""
    graph = corridor()
    planner = DStarLite(graph, (0, 2), (11, 2), [(5, 2, 0), (5, 1, 0)])
    detour = planner.plan()
    assert detour.found and detour.length > 11
    straight = planner.replan((0, 2), [(5, 3, 0)])
    assert straight.length == pytest.approx(astar(graph, (0, 2), (11, 2), [(5, 3, 0)]).length)
    blocked = planner.replan((0, 2), [(5, 1, 0), (5, 2, 0), (5, 3, 0)])
    assert not blocked.found and blocked.status == Status.INFEASIBLE
    back = planner.replan((0, 2), [])
    assert back.length == pytest.approx(11.0)


def test_reachability_is_read_from_rhs_when_g_of_the_start_is_infinite():
    graph = corridor()
    planner = DStarLite(graph, (0, 2), (11, 2))
    result = planner.plan()
    start = planner.start
    assert math.isinf(planner.g[start]) and planner.rhs[start] == pytest.approx(11.0), \
        "the search stops with the start locally overconsistent"
    assert result.found and result.length == pytest.approx(11.0)


def test_unreachable_goals_and_budgets_give_a_clear_no_path():
    blocked = np.zeros((6, 6), dtype=bool)
    blocked[:, 3] = True
    graph = move_graph(collision_model(GridMap(blocked), Footprint.preset("point"), 0.0), 8)
    assert astar(graph, (0, 0), (5, 5)).status == Status.INFEASIBLE
    assert DStarLite(graph, (0, 0), (5, 5)).plan().status == Status.INFEASIBLE
    open_graph = move_graph(collision_model(GridMap(np.zeros((30, 30), bool)), Footprint.preset("point"), 0.0), 8)
    assert astar(open_graph, (0, 0), (29, 29), budget=10).status == Status.BUDGET
    limited = DStarLite(open_graph, (0, 0), (29, 29), budget=10)
    assert limited.plan().status == Status.BUDGET
    limited.budget = 10**9
    assert limited.plan().length == pytest.approx(29 * math.sqrt(2)), "a budget hit can be resumed"


def test_the_move_graph_is_directed_for_the_aircraft():
    graph = move_graph(collision_model(load_map("airport"), Footprint.preset("aircraft"), 1.0), 8)
    edges = graph.static_edges
    one_way = 0
    for h in range(8):
        dx, dy = [(1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1)][h]
        forward = edges[1:-1, 1:-1, h]
        backward = edges[1 + dy:edges.shape[0] - 1 + dy, 1 + dx:edges.shape[1] - 1 + dx, (h + 4) % 8]
        one_way += int((forward & ~backward).sum())
    assert one_way > 0


# --- MovingAI optimal lengths ------------------------------------------------------------------

SCENARIOS = ["den312d-random-1.scen", "empty-32-32-random-1.scen", "maze-32-32-2-even-1.scen",
             "maze-32-32-2-random-1.scen", "random-32-32-10-random-1.scen", "room-32-32-4-random-1.scen",
             "warehouse-10-20-10-2-1-random-1.scen"]


@pytest.mark.parametrize("name", SCENARIOS)
def test_point_agents_have_the_movingai_optimal_lengths(name):
    path = shared_data("movingai", name)
    rows = movingai_rows(path, path.read_text().splitlines())
    grid = load_map(path.parent / rows[0]["map"])
    graph = move_graph(collision_model(grid, Footprint.preset("point"), 0.0), 8)
    for i, row in enumerate(rows):
        result = astar(graph, row["start"], row["goal"])
        assert result.length == pytest.approx(row["optimal"], abs=1e-6), (name, i, row)
        if i % 25 == 0:
            assert DStarLite(graph, row["start"], row["goal"]).plan().length == pytest.approx(row["optimal"], abs=1e-6)
