"""CBS and prioritized planning: the low level, optimality against a joint-space search, plans
the environment plays without a collision, and the offline controllers in evaluate."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from mappohr import Footprint, GridMap, load_map, make_env
from mappohr.evaluate import evaluate
from mappohr.geometry import collision_model
from mappohr.metrics import case_metrics
from mappohr.planning.cbs import cbs, conflicts, prioritized
from mappohr.planning.problem import Problem, Solution, Status, clock
from mappohr.planning.graph import cost_to_go, move_graph
from mappohr.planning.spacetime import Constraints, path_cost, plan_pair, plan_timed
from mappohr.scenario import AgentSpec, Scenario, load_cases
from mappohr.validate import validate_file

from oracle import TurningModel, check_turning_plan, joint_optimum, joint_optimum_turning


def open_graph(width=6, height=5, footprint="point", d=0.0, connectivity=4, blocked=()):
    grid = np.zeros((height, width), dtype=bool)
    for x, y in blocked:
        grid[y, x] = True
    model = collision_model(GridMap(grid), Footprint.preset(footprint), d)
    return move_graph(model, connectivity)


def assert_valid_plan(graph, problem, solution):
    """Each path starts and ends right, makes only valid moves, costs what it says; no conflicts."""
    assert solution.status == Status.SOLVED
    for i, path in enumerate(solution.paths):
        assert tuple(path.cells[0]) == problem.starts[i] and tuple(path.cells[-1]) == problem.goals[i]
        for u, v in zip(path.cells[:-1], path.cells[1:]):
            assert (u == v).all() or graph.is_move(tuple(u), tuple(v))
        assert math.isclose(path.cost, path_cost(path.cells), abs_tol=1e-9)
    assert conflicts(graph, solution.paths) == []


# --- the low level ---------------------------------------------------------------------------

def test_unconstrained_timed_path_is_the_static_shortest_path():
    graph = open_graph(9, 7, connectivity=8, blocked=[(4, y) for y in range(1, 7)])
    path, status, _ = plan_timed(graph, (0, 6), 0, (8, 6))
    assert status == 0 and math.isclose(path.cost, cost_to_go(graph, (8, 6))[6, 0])


def test_constraints_are_honoured_at_their_ticks():
    graph = open_graph(7, 3)
    free, _, _ = plan_timed(graph, (0, 1), 0, (6, 1))
    assert free.cost == 6
    # Forbid its cell at tick 3 on the straight line: it must go round or wait.
    blocked, _, _ = plan_timed(graph, (0, 1), 0, (6, 1), Constraints(forbidden=((3, 3, 1, 0),)))
    assert tuple(blocked.cells[3]) != (3, 1) and blocked.cost == 7
    # Require a detour cell at tick 2.
    detour, _, _ = plan_timed(graph, (0, 1), 0, (6, 1), Constraints(required=((2, 1, 0, 0),)))
    assert tuple(detour.cells[2]) == (1, 0) and detour.cost == 8
    # Another agent standing at (4, 1) until tick 5: wait two ticks or go round (2 more either way).
    obstacles = tuple((t, 4, 1, 0) for t in range(6))
    around, _, _ = plan_timed(graph, (0, 1), 0, (6, 1), Constraints(obstacles=obstacles))
    assert around.cost == 8 and all(tuple(around.cells[t]) != (4, 1) for t in range(min(6, len(around.cells))))


def test_waiting_is_held_to_the_constraints_too():
    # A 3-cell corridor, another agent on the goal until tick 3, and (0,0) at 2 and (1,0) at 3
    # forbidden: the agent must step back to the start at tick 3 instead of waiting in (1,0).
    graph = open_graph(3, 1)
    constraints = Constraints(obstacles=tuple((t, 2, 0, 0) for t in range(4)),
                              forbidden=((2, 0, 0, 0), (3, 1, 0, 0)))
    path, _, _ = plan_timed(graph, (0, 0), 0, (2, 0), constraints)
    assert [tuple(c) for c in path.cells] == [(0, 0), (1, 0), (1, 0), (0, 0), (1, 0), (2, 0)] and path.cost == 5
    # The same agent planned jointly with another in a separate corridor: the same path.
    graph = open_graph(3, 3, blocked=[(0, 1), (1, 1), (2, 1)])
    pair, _, _ = plan_pair(graph, ((0, 0), (0, 2)), (0, 0), ((2, 0), (2, 2)), [constraints, Constraints()])
    assert [tuple(c) for c in pair[0].cells] == [tuple(c) for c in path.cells] and pair[1].cost == 2


def test_resting_obstacles_last_for_ever_and_rest_rules_bind():
    graph = open_graph(7, 3)
    # An agent at rest at (3, 1) from tick 0: the only way is round it, for ever.
    path, _, _ = plan_timed(graph, (0, 1), 0, (6, 1), Constraints(resting=((0, 3, 1, 0),)))
    assert path.cost == 8 and (3, 1) not in map(tuple, path.cells)
    # It may not rest at its goal from a tick <= 10: it arrives at 11 at the earliest.
    late, _, _ = plan_timed(graph, (0, 1), 0, (6, 1), Constraints(no_rest=((10, 0),)))
    assert late.arrival == 11 and late.cost == 11
    # It must rest by tick 5: impossible from 6 cells away.
    none, status, _ = plan_timed(graph, (0, 1), 0, (6, 1), Constraints(must_rest=((5, 0),)))
    assert none is None and status != 0


# --- optimality against the joint-space search -----------------------------------------------

@st.composite
def small_problems(draw):
    footprint, d = draw(st.sampled_from([("point", 0.0), ("point", 1.0), ("square-3", 0.0), ("square-3", 1.0)]))
    size = {("point", 0.0): 4, ("point", 1.0): 5, ("square-3", 0.0): 7, ("square-3", 1.0): 9}[footprint, d]
    width, height = draw(st.integers(size, size + 2)), draw(st.integers(size - 1, size))
    blocked = draw(st.lists(st.tuples(st.integers(0, width - 1), st.integers(0, height - 1)), max_size=3))
    graph = open_graph(width, height, footprint, d, 4, blocked)
    free = [(x, y) for y in range(height) for x in range(width) if not graph.model.cspace[0, y, x]]
    if len(free) < 4:
        return None
    cells = draw(st.lists(st.sampled_from(free), min_size=4, max_size=4, unique=True))
    starts, goals = cells[:2], cells[2:]
    if draw(st.booleans()):  # change places: the two must get past each other
        goals = starts[::-1]
    model = graph.model
    if model.agents_collide(starts[0], 0, starts[1], 0) or model.agents_collide(goals[0], 0, goals[1], 0):
        return None
    if any(not math.isfinite(cost_to_go(graph, g)[s[1], s[0]]) for s, g in zip(starts, goals)):
        return None
    return graph, Problem(graph, tuple(starts), (0, 0), tuple(goals), tick_limit=60)


@pytest.mark.slow
@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(small_problems())
def test_cbs_and_the_pair_search_cost_the_joint_space_optimum_and_never_more_than_pp(case):
    assume(case is not None)
    graph, problem = case
    best = joint_optimum(graph.model, 4, problem.starts, problem.goals)
    if not math.isfinite(best):  # CBS cannot prove that: it must not claim a solution either
        assert cbs(problem, deadline=0.2).status != Status.SOLVED
        return
    for merge_after in (64, 1):  # plain CBS; the pair merged at once and planned jointly
        solution = cbs(problem, deadline=20, merge_after=merge_after)
        assert_valid_plan(graph, problem, solution)
        assert math.isclose(solution.cost, best, abs_tol=1e-9)
    pair, _, _ = plan_pair(graph, problem.starts, problem.headings, problem.goals, [Constraints()] * 2, 60)
    assert_valid_plan(graph, problem, Solution(Status.SOLVED, pair, 0.0, 0))
    assert math.isclose(sum(p.cost for p in pair), best, abs_tol=1e-9)
    pp = prioritized(problem, deadline=20)
    if pp.status == Status.SOLVED:
        assert_valid_plan(graph, problem, pp)
        assert solution.cost <= pp.cost + 1e-9


# Shapes that turn, against the joint search over (cell, heading, at rest) of oracle.py.
# "tri" is asymmetric both ways (nose along +x, one wing along +y): 3 cells at heading 0, 7 on
# the diagonals; "arrow" is asymmetric nose to tail only.
TRI = Footprint([(-0.5, -0.5), (1.5, -0.5), (-0.5, 1.5)])
ARROW = Footprint([(-0.5, -0.5), (1.5, 0.0), (-0.5, 0.5)])


def turning_graph(blocked, footprint, d, connectivity):
    return move_graph(collision_model(GridMap(np.asarray(blocked, dtype=bool)), footprint, d), connectivity)


def check_against_oracle(oracle, problem, paths, best):
    """The plan is valid by the oracle's own rules, and it costs the optimum and what it says."""
    total = check_turning_plan(oracle, [(p.cells, p.headings) for p in paths], problem.starts, problem.headings,
                               problem.goals)
    assert math.isclose(total, best, abs_tol=1e-9) and math.isclose(sum(p.cost for p in paths), best, abs_tol=1e-9)


@st.composite
def turning_problems(draw):
    footprint, d, size = draw(st.sampled_from([(TRI, 0.0, (5, 4)), (ARROW, 0.0, (5, 4)), (TRI, 0.5, (8, 6))]))
    connectivity = draw(st.sampled_from([8, 8, 8, 4]))
    width, height = draw(st.integers(size[0], size[0] + 2)), draw(st.integers(size[1], size[1] + 1))
    blocked = np.zeros((height, width), dtype=bool)
    for x, y in draw(st.lists(st.tuples(st.integers(0, width - 1), st.integers(0, height - 1)), max_size=3)):
        blocked[y, x] = True
    oracle = TurningModel(blocked, footprint, d, connectivity)
    graph = turning_graph(blocked, footprint, d, connectivity)
    fitting = [((x, y), h) for y in range(height) for x in range(width) for h in range(8) if oracle.fits((x, y), h)]
    if not fitting:
        return None
    # Each choice among the ones left valid, not drawn and filtered: hypothesis draws near
    # neighbours, which collide.
    s0, h0 = draw(st.sampled_from(fitting))
    clear = [(c, h) for c, h in fitting if c != s0 and not oracle.collide(s0, h0, c, h)]
    if not clear:
        return None
    s1, h1 = draw(st.sampled_from(clear))
    if draw(st.sampled_from([False, False, False, True])):  # change places: the two must get past each other, turning on the way
        event("places changed")
        return oracle, Problem(graph, (s0, s1), (h0, h1), (s1, s0), tick_limit=60)
    cells = sorted({c for c, _ in fitting})
    reachable = lambda s: [g for g in cells if g != s and math.isfinite(cost_to_go(graph, g)[s[1], s[0]])]  # noqa: E731
    first = reachable(s0)
    if not first:
        return None
    g0 = draw(st.sampled_from(first))
    at_g0 = [h for c, h in fitting if c == g0]
    second = [g for g in reachable(s1) if any(not oracle.collide(g0, h, c, k) for h in at_g0 for c, k in fitting if c == g)]
    if not second:
        return None
    goals = (g0, draw(st.sampled_from(second)))
    return oracle, Problem(graph, (s0, s1), (h0, h1), goals, tick_limit=60)


@pytest.mark.slow
@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(turning_problems())
def test_cbs_and_the_pair_search_match_the_joint_optimum_with_turning_asymmetric_shapes(case):
    assume(case is not None)
    oracle, problem = case
    best = joint_optimum_turning(oracle, problem.starts, problem.headings, problem.goals)
    if not math.isfinite(best):
        event("no joint solution")
        assert cbs(problem, deadline=0.2).status != Status.SOLVED
        return
    for merge_after in (64, 1):
        solution = cbs(problem, deadline=20, merge_after=merge_after)
        assert solution.status == Status.SOLVED
        check_against_oracle(oracle, problem, solution.paths, best)
    event(f"CBS nodes: {'0' if solution.nodes == 0 else '1-9' if solution.nodes < 10 else '10+'}")
    pair, _, _ = plan_pair(problem.graph, problem.starts, problem.headings, problem.goals, [Constraints()] * 2, 60)
    check_against_oracle(oracle, problem, pair, best)


@pytest.mark.slow
def test_two_aircraft_dodge_each_other_on_a_small_map_at_the_joint_optimum():
    # 14 x 14, no obstacles: their wings overlap on row 6 or 7 if both keep their rows, so
    # both step aside diagonally on the way (two oracle seconds; the joint space is large).
    aircraft = Footprint.preset("aircraft")
    blocked = np.zeros((14, 14), dtype=bool)
    oracle = TurningModel(blocked, aircraft, 0.0, 8)
    problem = Problem(turning_graph(blocked, aircraft, 0.0, 8), ((3, 4), (10, 9)), (0, 4), ((10, 4), (3, 9)), 60)
    best = joint_optimum_turning(oracle, problem.starts, problem.headings, problem.goals)
    assert math.isclose(best, 10 + 4 * math.sqrt(2))  # 14 moves of which 4 diagonal, no wait
    solution = cbs(problem, deadline=60)
    assert solution.status == Status.SOLVED and solution.nodes > 0  # they do conflict on their straight lines
    check_against_oracle(oracle, problem, solution.paths, best)
    pair, _, _ = plan_pair(problem.graph, problem.starts, problem.headings, problem.goals, [Constraints()] * 2, 60)
    check_against_oracle(oracle, problem, pair, best)


def test_a_target_conflict_makes_the_first_to_arrive_wait_or_step_aside():
    # A corridor: agent 0's goal lies on agent 1's way; the optimum has 0 step aside into the bay.
    graph = open_graph(5, 2, blocked=[(0, 1), (1, 1), (3, 1), (4, 1)])
    problem = Problem(graph, ((1, 0), (0, 0)), (0, 0), ((2, 0), (4, 0)), tick_limit=40)
    solution = cbs(problem, deadline=20)
    assert_valid_plan(graph, problem, solution)
    assert math.isclose(solution.cost, joint_optimum(graph.model, 4, problem.starts, problem.goals))


@pytest.mark.parametrize("merge_after", [64, 2, 1])
def test_three_agents_match_the_joint_space_optimum(merge_after):
    # merge_after 1 and 2: a merged pair is planned jointly under constraints from the third agent.
    graph = open_graph(4, 4, blocked=[(1, 1), (2, 2)])
    problem = Problem(graph, ((0, 0), (3, 3), (3, 0)), (0, 0, 0), ((3, 3), (0, 0), (0, 3)), tick_limit=40)
    solution = cbs(problem, deadline=30, merge_after=merge_after)
    assert_valid_plan(graph, problem, solution)
    assert math.isclose(solution.cost, joint_optimum(graph.model, 4, problem.starts, problem.goals))


def test_a_merged_pair_that_keeps_conflicting_with_a_third_agent_is_split_not_merged_again():
    # Merging stops at pairs (cbs's docstring): with merge_after=1 the first conflict merges a
    # pair; the pair's joint plan still conflicts with the third agent, and that conflict is
    # split by CBS constraints instead of growing a group of three. The answer stays optimal.
    graph = open_graph(4, 4, blocked=[(1, 1), (2, 2)])
    problem = Problem(graph, ((0, 0), (3, 3), (3, 0)), (0, 0, 0), ((3, 3), (0, 0), (0, 3)), tick_limit=40)
    solution = cbs(problem, deadline=30, merge_after=1)
    assert_valid_plan(graph, problem, solution)
    assert len(solution.merged) == 1 and len(solution.merged[0]) == 2
    pair = solution.merged[0]
    (third,) = set(range(3)) - set(pair)
    pick = lambda values, group: tuple(values[a] for a in group)  # noqa: E731
    joint, _, _ = plan_pair(graph, pick(problem.starts, pair), (0, 0), pick(problem.goals, pair), [Constraints()] * 2)
    alone, _, _ = plan_timed(graph, problem.starts[third], 0, problem.goals[third])
    assert conflicts(graph, joint + [alone])  # the premise: the merged pair does meet the third agent
    assert math.isclose(solution.cost, joint_optimum(graph.model, 4, problem.starts, problem.goals))


# --- in the environment ----------------------------------------------------------------------

def test_an_agent_may_pass_through_its_goal_and_the_ticks_there_count_as_waiting():
    case = Scenario("pass", GridMap(np.zeros((1, 5), dtype=bool)), (AgentSpec((0, 0), (2, 0)),),
                    Footprint.preset("point"), 0.0, 4)
    env = make_env([case], mode="guided", rule_mask=False, decision_cap=None)
    env.reset(seed=0)
    env.set_guides([[(0, 0), (1, 0), (2, 0), (3, 0), (2, 0)]])
    for action in (0, 0, 1, 0, 0):  # Move, Move (on the goal), Wait there, Move away, Move back
        env.step({"agent_0": action})
    world = env.world
    assert world.agents[0].arrived and world.records[0].arrival_tick == 5
    metrics = case_metrics(world, "plan", offline=(2.5, 7))
    assert metrics.waiting == 1 and math.isclose(metrics.added, 2.0)
    assert metrics.planning == 2.5 and math.isclose(metrics.total, 3.0) and metrics.expansions == 7


@pytest.fixture(scope="module")
def airport_optimum():
    """CBS on airport-test but its cases 01, 02, 06 and 07, whose optima take 3 to 16 s (the
    record headline, docs/results.md, has all ten); a generous limit, so that a slow machine
    does not turn into a failure: the answer does not depend on the time taken."""
    return evaluate("cbs", [c for c in load_cases("airport-test") if c.name not in SLOW_OPTIMA], time_limit=600)


SLOW_OPTIMA = ("case-01", "case-02", "case-06", "case-07")


@pytest.mark.slow
def test_cbs_solves_airport_test_and_its_plans_are_played_collision_free_and_validated(airport_optimum, tmp_path):
    assert airport_optimum.successes == 6
    airport_optimum.write(tmp_path)
    reports = validate_file(tmp_path / "trajectories.json")
    assert len(reports) == 6 and all(r.claimed_success and not r.problems for r in reports)
    for row, record in zip(airport_optimum.rows, airport_optimum.cases):
        assert record["solver"]["status"] == str(Status.SOLVED)
        assert math.isclose(row.total, row.added + row.waiting)  # planning stays out of Total


@pytest.mark.slow
def test_cbs_never_costs_more_than_pp_dstar_or_rules(airport_optimum):
    optimum = {r.case: r.added + r.waiting for r in airport_optimum.rows}
    for name in ("pp", "dstar", "rules"):
        result = evaluate(name, "airport-test")
        for row, record in zip(result.rows, result.cases):
            used_back = any("Back" in agent["actions"] for agent in record["agents"])
            if row.success and not used_back and row.case in optimum:
                assert optimum[row.case] <= row.added + row.waiting + 1e-9, (name, row.case)


@pytest.mark.slow
@settings(max_examples=40, deadline=None)
@given(st.randoms(use_true_random=False))
def test_three_agents_with_a_merged_pair_match_the_joint_space_optimum(rng):
    graph = open_graph(4, 3, blocked=[(rng.randrange(4), rng.randrange(3))])
    free = [(x, y) for y in range(3) for x in range(4) if not graph.model.cspace[0, y, x]]
    cells = rng.sample(free, 6)
    problem = Problem(graph, tuple(cells[:3]), (0, 0, 0), tuple(cells[3:]), tick_limit=30)
    best = joint_optimum(graph.model, 4, problem.starts, problem.goals)
    solution = cbs(problem, deadline=5 if math.isfinite(best) else 0.2, merge_after=1)
    if not math.isfinite(best):
        assert solution.status != Status.SOLVED
        return
    assert_valid_plan(graph, problem, solution)
    assert math.isclose(solution.cost, best, abs_tol=1e-9)


def test_offline_controllers_from_the_command_line(tmp_path, capsys):
    from mappohr.cli import main

    out = tmp_path / "pp"
    assert main(["evaluate", "--controller", "pp", "--cases", "airport-examples", "--time-limit", "30",
                 "--out", str(out)]) == 0
    assert "2 of 2 cases solved" in capsys.readouterr().out
    assert main(["validate", str(out / "trajectories.json")]) == 0
    assert main(["evaluate", "--controller", "dstar", "--cases", "airport-examples", "--time-limit", "5"]) == 2
    assert "takes no --time-limit" in capsys.readouterr().err
    assert main(["evaluate", "--controller", "cbs", "--cases", "airport-examples", "--checkpoint", "x.pt"]) == 2
    assert "takes no --checkpoint" in capsys.readouterr().err


def test_a_solver_that_runs_out_of_time_fails_the_case_instead_of_guessing():
    result = evaluate("cbs", load_cases("airport-test")[1:2], time_limit=1e-9)  # case-01 conflicts at the root
    row, record = result.rows[0], result.cases[0]
    assert record["solver"]["status"] == "timeout" and row.success == 0
    assert row.waiting >= record["tick_limit"]  # everyone waited to the tick limit


# --- the time limit --------------------------------------------------------------------------

def hard_airport_problem() -> Problem:
    """Four aircraft on the airport (generate_cases(airport, 4, 5, 1.0, seed=44)[0], written out
    so that the test does not move with the generator): CBS does not solve it in 40 s here."""
    from mappohr.env.world import case_data
    from mappohr.planning import scenario_graph

    agents = (AgentSpec((156, 10), (26, 56), 5), AgentSpec((83, 79), (119, 61), 1),
              AgentSpec((42, 47), (64, 100), 7), AgentSpec((118, 7), (36, 57), 5))
    scenario = Scenario("hard", load_map("airport"), agents, Footprint.preset("aircraft"), 1.0, 8)
    data = case_data(scenario)
    return Problem(scenario_graph(scenario), tuple(a.start for a in agents), data.headings,
                   tuple(a.goal for a in agents), data.tick_limit)


@pytest.mark.slow
@pytest.mark.parametrize("merge_after", [64, 1])  # 1: a pair search runs from the first conflict on
def test_the_time_limit_holds_inside_the_low_level_searches(merge_after):
    from mappohr.planning.spacetime import load_compiled_code

    problem = hard_airport_problem()
    load_compiled_code()  # the contract is on the solve, not on loading compiled code (cbs does it untimed too)
    limit = 2.0
    began = clock()  # the planning clock, CPU seconds: what the limit counts
    solution = cbs(problem, deadline=limit, merge_after=merge_after)
    elapsed = clock() - began
    assert solution.status == Status.TIMEOUT and solution.paths is None
    # Not before the limit (a search stopped by an estimated budget would), nor 10% after it
    # (a search that cannot see the clock would run on); 0.3 s for Python between searches.
    assert limit <= elapsed < limit * 1.1 + 0.3, elapsed
    assert solution.nodes > 0 or solution.expansions > 0  # the work is reported on a timeout too
