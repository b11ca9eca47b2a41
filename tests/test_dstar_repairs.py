"""D* Lite repairs against a fresh A*, as a user of the Python API calls them.

The random walk of test_planning.py moves the start one step along the repaired path only;
here the start also jumps off the path (up to 3 cells, sometimes onto a cell that touches
another agent or the map), some other agents stand near the path while others move or jump,
and each repair is also run in small budget chunks resumed with ``plan()``, as the
environment does.
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from mappohr import Footprint, GridMap, collision_model, load_map
from mappohr.planning import DStarLite, Status, astar, move_graph

from conftest import movable_cells

FOOTPRINTS = ["point", "square-3", "aircraft"]


def airport_graph(connectivity):
    return move_graph(collision_model(load_map("airport"), Footprint.preset("aircraft"), 1.0), connectivity)


def random_graph(rng, footprint, connectivity):
    """A small random map; larger for the aircraft, so that it has room to move."""
    low, high = (8, 16) if footprint == "point" else (14, 24) if footprint == "square-3" else (22, 34)
    height, width = rng.integers(low, high, size=2)
    density = rng.choice([0.0, 0.1, 0.2] if footprint == "point" else [0.0, 0.02, 0.05] if footprint == "square-3"
                         else [0.0, 0.005, 0.01])
    grid = GridMap(rng.random((height, width)) < density)
    distance = 0.0 if footprint == "aircraft" else float(rng.choice([0.0, 0.5, 1.0]))
    return move_graph(collision_model(grid, Footprint.preset(footprint), distance), connectivity)


def near(graph, rng, cell, radius):
    """A cell within ``radius`` (Chebyshev) of ``cell``, on the map; mostly one the agent can leave."""
    height, width = graph.shape
    x0, y0 = cell
    around = [(x, y) for y in range(max(0, y0 - radius), min(height, y0 + radius + 1))
              for x in range(max(0, x0 - radius), min(width, x0 + radius + 1))]
    movable = [c for c in around if graph.static_edges[c[1], c[0]].any()]
    pool = movable if movable and rng.random() < 0.9 else around
    return pool[rng.integers(len(pool))]


def path_length(path):
    return sum(math.dist(u, v) for u, v in zip(path, path[1:]))


def budgeted_replan(planner, start, others, chunk):
    """What World.replan does: a repair in chunks of ``chunk`` expansions, resumed with plan()."""
    planner.budget = chunk
    result = planner.replan(start, others)
    spent = result.expansions
    while result.status == Status.BUDGET:
        result = planner.plan()
        spent += result.expansions
    return result, spent


def check_against_astar(graph, planner, twin, start, goal, others, chunk, tally):
    """One repair: D* Lite (unbudgeted and in chunks) against a fresh A* from the same start."""
    result = planner.replan(start, others)
    expected = astar(graph, start, goal, others)
    context = (start, goal, others)
    assert result.status == expected.status, context
    if expected.found:
        assert math.isclose(result.length, expected.length, abs_tol=1e-9), (result.length, expected.length, context)
        edges = graph.edges(others)
        assert result.path[0] == start and result.path[-1] == goal, context
        assert all(graph.is_move(u, v, edges) for u, v in zip(result.path, result.path[1:])), context
        assert math.isclose(path_length(result.path), result.length, abs_tol=1e-9), context
    resumed, spent = budgeted_replan(twin, start, others, chunk)
    assert (resumed.status, resumed.path, spent) == (result.status, result.path, result.expansions), context
    assert resumed.length == result.length or (math.isinf(resumed.length) and math.isinf(result.length))
    tally["repairs"] += 1
    tally["found"] += expected.found
    x, y = start
    touching = graph.blocked_by(others)[:, y, x] & ~graph.model.cspace[:, y, x]
    tally["touching"] += bool(touching[list(graph.headings)].any())
    return result


def episode(graph, rng, standing, moving, repairs, tally):
    """Plan once, then ``repairs`` times: the start follows the path or jumps off it, the
    standing agents stay (sometimes one is placed anew next to the path), the moving ones step
    or jump; every repair is checked against a fresh A*."""
    free = movable_cells(graph)
    if len(free) < 2:
        return
    start, goal = (free[i] for i in rng.choice(len(free), size=2, replace=False))
    first = astar(graph, start, goal)
    route = first.path if first.found else (start, goal)
    spread = graph.model.reach + 2  # others this near the path block it at some headings, not all
    others_standing = [(*near(graph, rng, route[rng.integers(len(route))], spread), int(rng.integers(8)))
                       for _ in range(standing)]
    others_moving = [(*free[rng.integers(len(free))], int(rng.integers(8))) for _ in range(moving)]
    others = others_standing + others_moving
    chunk = int(rng.integers(1, 40))
    planner = DStarLite(graph, start, goal, others)
    twin = DStarLite(graph, start, goal, others, budget=chunk)
    result = planner.plan()
    twin_first = twin.plan()
    while twin_first.status == Status.BUDGET:  # the twin's first plan, resumed chunk by chunk
        twin_first = twin.plan()
    assert (twin_first.status, twin_first.path) == (result.status, result.path)
    for _ in range(repairs):
        path = result.path if result.found else (start,)
        roll = rng.random()
        if roll < 0.4 and len(path) > 1:
            start = path[1]
        elif roll < 0.9:
            start = near(graph, rng, path[rng.integers(min(len(path), 6))], 3)
        # else: the agent has not moved
        if others_standing and rng.random() < 0.2:
            j = rng.integers(len(others_standing))
            others_standing[j] = (*near(graph, rng, path[rng.integers(len(path))], spread), int(rng.integers(8)))
        for j, (ox, oy, oh) in enumerate(others_moving):
            if rng.random() < 0.15:
                others_moving[j] = (*near(graph, rng, path[rng.integers(len(path))], spread), int(rng.integers(8)))
            else:
                options = [(v, h) for v, h, _ in graph.successors((ox, oy))] + [((ox, oy), oh)]
                (vx, vy), vh = options[rng.integers(len(options))]
                others_moving[j] = (vx, vy, vh)
        others = others_standing + others_moving
        result = check_against_astar(graph, planner, twin, start, goal, others, chunk, tally)


@pytest.mark.slow
def test_dstar_lite_repairs_equal_a_fresh_astar_with_off_path_starts():
    tally = {"repairs": 0, "found": 0, "touching": 0}

    @settings(max_examples=60, suppress_health_check=[HealthCheck.too_slow])
    @given(map_kind=st.sampled_from(["random", "random", "airport"]), footprint=st.sampled_from(FOOTPRINTS),
           connectivity=st.sampled_from([4, 8]), standing=st.integers(0, 2), moving=st.integers(0, 2),
           seed=st.integers(0, 2**32 - 1))
    def run(map_kind, footprint, connectivity, standing, moving, seed):
        rng = np.random.default_rng(seed)
        graph = airport_graph(connectivity) if map_kind == "airport" else random_graph(rng, footprint, connectivity)
        episode(graph, rng, standing, moving, repairs=25, tally=tally)

    run()
    assert tally["repairs"] >= 1000, tally
    assert tally["found"] >= 300 and tally["repairs"] - tally["found"] >= 20, tally
    assert tally["touching"] >= 5, tally
