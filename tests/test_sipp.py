"""SIPP, the low level of prioritized planning: the same optimum as space-time A* under the same
reservations, conflict-free and valid paths, prioritized planning on top of it, and its limits."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from mappohr import load_cases
from mappohr.planning.cbs import cbs, conflicts, prioritized, reservations
from mappohr.planning.problem import CLOCK_EVERY, Deadline, Problem, Status, TimedPath
from mappohr.geometry import STEPS
from mappohr.planning.graph import cost_to_go
from mappohr.planning.sipp import plan_sipp, reserve
from mappohr.planning.spacetime import path_cost, plan_timed

from test_offline import ARROW, TRI, assert_valid_plan, open_graph, small_problems, turning_graph

WAIT = -1


def walk(graph, cell, heading, actions) -> TimedPath:
    """A timed path from (cell, heading): each action a move heading (skipped when the move is
    not valid: a wait then) or WAIT."""
    turns = graph.model.footprint.turns
    cells, headings = [cell], [heading]
    for a in actions:
        x, y = cells[-1]
        if a != WAIT and graph.static_edges[y, x, a]:
            cells.append((x + int(STEPS[a, 0]), y + int(STEPS[a, 1])))
            headings.append(a if turns else headings[-1])
        else:
            cells.append(cells[-1])
            headings.append(headings[-1])
    cells = np.array(cells, dtype=np.int64)
    return TimedPath(cells, np.array(headings, dtype=np.int64), path_cost(cells))


@st.composite
def reserved_cases(draw):
    """A small map, one footprint, a few earlier agents' random timed paths (they need not be
    clear of each other), and a start, heading and goal for the agent to plan."""
    kind = draw(st.sampled_from(["point", "point-d1", "square-3", "tri", "tri-d", "arrow"]))
    connectivity = draw(st.sampled_from([8, 8, 4]))
    if kind.startswith("point") or kind == "square-3":
        footprint, d = ("square-3", 0.0) if kind == "square-3" else ("point", 1.0 if kind == "point-d1" else 0.0)
        width = draw(st.integers(4, 7) if footprint == "point" else st.integers(6, 8))
        height = draw(st.integers(3, 5) if footprint == "point" else st.integers(5, 6))
        blocked = draw(st.lists(st.tuples(st.integers(0, width - 1), st.integers(0, height - 1)), max_size=4))
        graph = open_graph(width, height, footprint, d, connectivity, blocked)
    else:
        shape, d = {"tri": (TRI, 0.0), "tri-d": (TRI, 0.5), "arrow": (ARROW, 0.0)}[kind]
        width, height = draw(st.integers(5, 8)), draw(st.integers(4, 6))
        grid = np.zeros((height, width), dtype=bool)
        for x, y in draw(st.lists(st.tuples(st.integers(0, width - 1), st.integers(0, height - 1)), max_size=3)):
            grid[y, x] = True
        graph = turning_graph(grid, shape, d, connectivity)
    height, width = graph.shape
    fitting = [((x, y), h) for y in range(height) for x in range(width) for h in range(8)
               if graph.model.admissible(x, y, h)]
    if not fitting:
        return None
    moves = st.sampled_from([WAIT, *graph.headings, *graph.headings])  # waits less often than moves
    earlier = []
    for _ in range(draw(st.integers(0, 4))):
        cell, heading = draw(st.sampled_from(fitting))
        if draw(st.booleans()):  # a random walk
            earlier.append(walk(graph, cell, heading, draw(st.lists(moves, max_size=20))))
            continue
        # A purposeful one: a few waits, then a shortest path across the map (through others).
        to, _ = draw(st.sampled_from(fitting))
        route, _, _ = plan_timed(graph, cell, heading, to, tick_limit=40)
        if route is not None:
            cells = route.cells[[0] * draw(st.integers(0, 4)) + list(range(len(route.cells)))]
            headings = route.headings[[0] * (len(cells) - len(route.cells)) + list(range(len(route.cells)))]
            earlier.append(TimedPath(cells, headings, path_cost(cells)))
    # Start clear of the others at tick 0 and the goal clear of where they rest, most of the
    # time (choices among the valid ones, not filtered: hypothesis would draw near neighbours).
    model = graph.model
    clear = lambda cell, h, states: not any(model.agents_collide(cell, h, (x, y), k) for x, y, k in states)  # noqa: E731
    starts = [(c, h) for c, h in fitting if clear(c, h, [p.state(0) for p in earlier])]
    start, heading = draw(st.sampled_from(starts if starts and draw(st.integers(0, 9)) else fitting))
    reachable = [c for c, h in fitting if math.isfinite(cost_to_go(graph, c)[start[1], start[0]])
                 and clear(c, h, [p.state(p.arrival) for p in earlier])]
    goal = draw(st.sampled_from(reachable if reachable and draw(st.integers(0, 9)) else [c for c, _ in fitting]))
    tick_limit = draw(st.sampled_from([40, 40, 40, 8]))
    return graph, earlier, start, heading, goal, tick_limit


def check_sipp_path(graph, earlier, start, goal, path):
    """Starts and ends right, only valid moves (heading := the move's), costs what it says, and
    clear of every earlier path (the earlier ones may conflict among themselves)."""
    assert tuple(path.cells[0]) == start and tuple(path.cells[-1]) == goal
    for k in range(1, len(path.cells)):
        u, v = tuple(path.cells[k - 1]), tuple(path.cells[k])
        if u == v:
            assert path.headings[k] == path.headings[k - 1]
        else:
            assert graph.is_move(u, v)
            assert tuple(STEPS[path.headings[k]]) == (v[0] - u[0], v[1] - u[1])
    assert math.isclose(path.cost, path_cost(path.cells), abs_tol=1e-9)
    me = len(earlier)
    assert [c for c in conflicts(graph, [*earlier, path]) if me in (c.i, c.j)] == []


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(reserved_cases())
def test_sipp_costs_what_space_time_astar_costs_under_the_same_reservations(case):
    assume(case is not None)
    graph, earlier, start, heading, goal, tick_limit = case
    reference, ref_status, _ = plan_timed(graph, start, heading, goal, reservations(earlier), tick_limit)
    path, status, _ = plan_sipp(graph, start, heading, goal, reserve(graph, earlier), tick_limit)
    assert (path is None) == (reference is None) and status == ref_status
    if path is None:
        event("no path")
        return
    free, _, _ = plan_timed(graph, start, heading, goal, tick_limit=tick_limit)
    event("delayed by the others" if reference.cost > free.cost + 1e-9 else "not delayed")
    event("diagonals" if np.any(np.all(np.diff(path.cells, axis=0) != 0, axis=1)) else "no diagonal")
    assert math.isclose(path.cost, reference.cost, abs_tol=1e-9)
    check_sipp_path(graph, earlier, start, goal, path)


def reaches_early(path: TimedPath, goal) -> bool:
    return bool((path.cells[:path.arrival] == goal).all(axis=1).any())


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(reserved_cases())
def test_a_path_for_an_agent_that_parks_never_reaches_its_goal_before_it_arrives(case):
    """``parks``: the cheapest path that does not pass through the goal before its final arrival:
    never cheaper than the free optimum, and equal to it whenever the free one does not."""
    assume(case is not None)
    graph, earlier, start, heading, goal, tick_limit = case
    free, _, _ = plan_sipp(graph, start, heading, goal, reserve(graph, earlier), tick_limit)
    parked, status, _ = plan_sipp(graph, start, heading, goal, reserve(graph, earlier), tick_limit, parks=True)
    assume(free is not None)
    event("the free optimum passes through its goal" if reaches_early(free, goal) else "it does not")
    if not reaches_early(free, goal):
        assert status == Status.SOLVED and math.isclose(parked.cost, free.cost, abs_tol=1e-9)
    if parked is not None:
        assert not reaches_early(parked, goal) and parked.cost >= free.cost - 1e-9
        check_sipp_path(graph, earlier, start, goal, parked)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(reserved_cases(), st.booleans())
def test_the_earliest_arrival_search_finds_a_path_whenever_the_exact_one_does(case, parks):
    """``exact=False``: the same status as the exact search, a valid path clear of the others,
    never cheaper than the optimum."""
    assume(case is not None)
    graph, earlier, start, heading, goal, tick_limit = case
    best, best_status, _ = plan_sipp(graph, start, heading, goal, reserve(graph, earlier), tick_limit, parks=parks)
    fast, status, _ = plan_sipp(graph, start, heading, goal, reserve(graph, earlier), tick_limit, parks=parks,
                                exact=False)
    assert status == best_status and (fast is None) == (best is None)
    if fast is not None:
        event("dearer" if fast.cost > best.cost + 1e-9 else "as cheap")
        assert fast.cost >= best.cost - 1e-9 and not (parks and reaches_early(fast, goal))
        check_sipp_path(graph, earlier, start, goal, fast)


def test_an_agent_that_parks_does_not_pass_through_its_goal_to_make_way():
    # Row 0: S G .    The earlier agent waits at (0, 1), steps into S at tick 2, through G at
    # Row 1: E . .    tick 3 and down to rest at (1, 1). Free, the agent escapes through G and
    # comes back at tick 4; one that parks where it first reaches G has no way out of S.
    graph = open_graph(3, 2, connectivity=4)
    earlier = [walk(graph, (0, 1), 0, [WAIT, 2, 0, 6])]
    free, _, _ = plan_sipp(graph, (0, 0), 0, (1, 0), reserve(graph, earlier))
    assert free.cells.tolist() == [[0, 0], [1, 0], [2, 0], [2, 0], [1, 0]] and reaches_early(free, (1, 0))
    parked, status, _ = plan_sipp(graph, (0, 0), 0, (1, 0), reserve(graph, earlier), parks=True)
    assert parked is None and status == Status.INFEASIBLE


def test_an_earlier_arrival_with_more_diagonals_does_not_hide_a_later_cheaper_one():
    # Row 0: S . # .    The goal G = (2, 1) is reached only through X = (1, 1) (the diagonal
    # Row 1: . X G .    from (1, 0) cuts the blocked corner), and the earlier agent stands on G
    # until tick 3, then steps east and rests. X is safe for ever; it is first reached at tick 1
    # by the diagonal (cost 1.41), later at tick 2 by two straight moves (cost 2). Both wait
    # there and enter G at tick 4: 4 + 0.41 against 4. A SIPP that keeps only the earliest
    # arrival per interval keeps the diagonal and ends 0.41 too dear.
    graph = open_graph(4, 2, connectivity=8, blocked=[(2, 0)])
    earlier = [walk(graph, (2, 1), 0, [WAIT, WAIT, WAIT, 0])]
    reference, _, _ = plan_timed(graph, (0, 0), 0, (2, 1), reservations(earlier))
    path, status, _ = plan_sipp(graph, (0, 0), 0, (2, 1), reserve(graph, earlier))
    assert status == Status.SOLVED and math.isclose(reference.cost, 4.0) and math.isclose(path.cost, 4.0)
    check_sipp_path(graph, earlier, (0, 0), (2, 1), path)
    fast, status, _ = plan_sipp(graph, (0, 0), 0, (2, 1), reserve(graph, earlier), exact=False)
    assert status == Status.SOLVED and math.isclose(fast.cost, 3.0 + math.sqrt(2.0))  # kept the diagonal


@pytest.mark.slow
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(small_problems())
def test_prioritized_with_sipp_is_valid_and_never_cheaper_than_cbs(case):
    assume(case is not None)
    graph, problem = case
    pp = prioritized(problem, deadline=20)
    assert pp.status != Status.TIMEOUT, "small cases are decided well within the time limit"
    event(f"pp: {pp.status}")
    assume(pp.status == Status.SOLVED)  # prioritized planning is incomplete: some orders all fail
    event("pp solved" if pp.nodes == 1 else "pp solved after reordering")
    assert_valid_plan(graph, problem, pp)
    best = cbs(problem, deadline=20)
    assert best.status == Status.SOLVED and best.cost <= pp.cost + 1e-9


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(small_problems())
def test_prioritized_plans_around_the_agents_it_keeps_fixed(case):
    """A fixed agent stands where it is for ever; the other's path is its cheapest around it, as
    space-time A* finds it."""
    assume(case is not None)
    graph, problem = case
    solution = prioritized(problem, deadline=20, fixed=[False, True])
    standing = problem.standing(1)
    best, _, _ = plan_timed(graph, problem.starts[0], problem.headings[0], problem.goals[0],
                            reservations([standing]), problem.tick_limit)
    assert (solution.status == Status.SOLVED) == (best is not None)
    assume(best is not None)
    moving, kept = solution.paths
    assert kept.cells.tolist() == [list(problem.starts[1])] and kept.cost == 0
    assert math.isclose(moving.cost, best.cost, abs_tol=1e-9)
    check_sipp_path(graph, [standing], problem.starts[0], problem.goals[0], moving)


def corridor_problem() -> Problem:
    """Agent 0's goal lies on agent 1's way through a corridor with a bay: index order fails
    (0 rests in 1's way), so prioritized planning has to draw other orders."""
    graph = open_graph(5, 2, blocked=[(0, 1), (1, 1), (3, 1), (4, 1)])
    return Problem(graph, ((1, 0), (0, 0)), (0, 0), ((2, 0), (4, 0)), tick_limit=40)


def test_prioritized_with_sipp_is_reproducible_and_reorders_when_an_order_fails():
    problem = corridor_problem()
    first, second = prioritized(problem, deadline=20, seed=3), prioritized(problem, deadline=20, seed=3)
    assert first.status == Status.SOLVED and first.nodes > 1  # the index order failed, a drawn one worked
    assert_valid_plan(problem.graph, problem, first)
    assert first.nodes == second.nodes and len(first.paths) == len(second.paths)
    for a, b in zip(first.paths, second.paths):
        assert np.array_equal(a.cells, b.cells) and np.array_equal(a.headings, b.headings) and a.cost == b.cost


def test_prioritized_can_move_the_agent_that_found_no_path_to_the_front():
    # Index order fails at agent 1 (agent 0 rests in its way); promoted, agent 1 goes first on
    # its free optimum (4 moves) while agent 0 waits in the bay, and the second order works.
    problem = corridor_problem()
    solution = prioritized(problem, deadline=20, reorder="promote")
    assert solution.status == Status.SOLVED and solution.nodes == 2 and solution.paths[1].cost == 4.0
    assert_valid_plan(problem.graph, problem, solution)
    with pytest.raises(ValueError, match="reorder must be"):
        prioritized(problem, reorder="sorted")


def test_prioritized_finds_no_plan_that_arrives_after_the_tick_limit():
    # Alone, nothing is reserved, so the search itself does not bind the limit (.sipp).
    graph = open_graph(10, 1, connectivity=4)
    late, in_time = (prioritized(Problem(graph, ((0, 0),), (0,), ((8, 0),), tick_limit=limit), deadline=20)
                     for limit in (7, 8))
    assert late.status == Status.INFEASIBLE and in_time.status == Status.SOLVED and in_time.paths[0].arrival == 8


def test_prioritized_can_plan_the_shortest_way_first():
    """Agent 0 crosses the middle row (3 to go), agent 1 the middle column (2 to go), both
    through (2, 1) at tick 1: the one planned first keeps its free optimum, the other waits."""
    graph = open_graph(5, 3, connectivity=4)
    problem = Problem(graph, ((1, 1), (2, 0)), (0, 0), ((4, 1), (2, 2)), tick_limit=40)
    by_index, shortest = prioritized(problem, deadline=20), prioritized(problem, deadline=20, first="shortest")
    assert [p.cost for p in by_index.paths] == [3.0, 3.0] and [p.cost for p in shortest.paths] == [4.0, 2.0]
    assert_valid_plan(graph, problem, shortest)
    with pytest.raises(ValueError, match="first must be"):
        prioritized(problem, first="longest")


def test_prioritized_rejects_an_unknown_low_level():
    with pytest.raises(ValueError, match="low_level"):
        prioritized(corridor_problem(), low_level="astar")
    with pytest.raises(ValueError, match="need low_level='sipp'"):
        prioritized(corridor_problem(), low_level="spacetime", exact=False)


@pytest.fixture(scope="module")
def lax_problem():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from bench_offline import problem_of

    return problem_of(load_cases("lax-8")[0])[0]


def test_the_clock_and_the_budget_hold_inside_the_search(lax_problem):
    problem, a = lax_problem, 3  # agent 3 crosses the airport: a long search
    args = (problem.graph, problem.starts[a], problem.headings[a], problem.goals[a], reserve(problem.graph, []),
            problem.tick_limit)
    path, status, expansions = plan_sipp(*args)
    assert status == Status.SOLVED and expansions > CLOCK_EVERY  # the premise: the clock is looked at on the way
    assert plan_sipp(*args, deadline=Deadline(0.0))[1] == Status.TIMEOUT
    assert plan_sipp(*args, budget=CLOCK_EVERY // 2)[1] == Status.BUDGET


def test_prioritized_with_a_tiny_time_limit_on_a_large_case_times_out(lax_problem):
    solution = prioritized(lax_problem, deadline=1e-4)
    assert solution.status == Status.TIMEOUT and solution.paths is None
