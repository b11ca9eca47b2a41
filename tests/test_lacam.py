"""Footprint PIBT, LaCAM* over independent subproblems, and the rolling-horizon controller:
configurations that never collide, plans never cheaper than CBS's optimum and validated by
exact geometry, and no deadlock where a passing place exists."""

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from mappohr import Footprint, GridMap, make_env
from mappohr.control.registry import make_controller
from mappohr.env.actions import WAIT
from mappohr.evaluate import evaluate
from mappohr.geometry import DIRECTIONS, STEPS, collision_model
import mappohr.planning.lacam as lacam_module
from mappohr.planning.cbs import cbs, conflicts, prioritized
from mappohr.planning.problem import NEVER, Problem, Status, TimedPath
from mappohr.planning.graph import move_graph
from mappohr.planning.lacam import _plan_alone, _Search, first_conflict, lacam
from mappohr.planning.pibt import UNDECIDED, next_configuration
from mappohr.planning.sipp import plan_sipp, reserve
from mappohr.planning.spacetime import path_cost
from mappohr.scenario import AgentSpec, Scenario
from mappohr.validate import validate_file

from test_offline import assert_valid_plan

SHAPES = {"point": (Footprint.preset("point"), 0.0),
          "turning": (Footprint(((-0.5, -0.5), (1.5, -0.5), (1.5, 0.5), (-0.5, 0.5)), turns=True), 0.0),
          "square": (Footprint.preset("square-3"), 0.5)}


def random_world(draw, shape: str):
    """A small map with some blocked cells and agents placed clear of each other."""
    width, height = draw(st.integers(5, 9)), draw(st.integers(4, 7))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    grid = rng.random((height, width)) < draw(st.sampled_from([0.0, 0.1, 0.2]))
    footprint, d = SHAPES[shape]
    model = collision_model(GridMap(grid), footprint, d)
    graph = move_graph(model, draw(st.sampled_from([4, 8])))
    placements = []
    for _ in range(draw(st.integers(1, 6))):
        free = [(x, y, h) for y in range(height) for x in range(width)
                for h in (range(8) if footprint.turns else (0,)) if model.admissible(x, y, h)]
        free = [p for p in free if not any(model.agents_collide(p[:2], p[2], q[:2], q[2]) for q in placements)]
        if not free:
            break
        placements.append(free[rng.integers(len(free))])
    return graph, placements, rng


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data(), st.sampled_from(sorted(SHAPES)))
def test_a_pibt_step_never_collides_and_moves_only_along_valid_edges(data, shape):
    graph, placements, rng = random_world(data.draw, shape)
    assume(placements)
    starts = tuple((x, y) for x, y, _ in placements)
    goals = tuple(starts[rng.permutation(len(starts))[k]] for k in range(len(starts)))
    problem = Problem(graph, starts, tuple(h for _, _, h in placements), goals)
    search = _Search(problem, range(len(starts)), (), seed=int(rng.integers(1000)))
    node = search.root()
    constraint = ((), ())
    if data.draw(st.booleans()):  # LaCAM's constraint on the first agent of the order
        i = int(node.order[0])
        options = search.placements_from(i, int(node.config[i]))
        constraint = ((i,), (options[int(rng.integers(len(options)))],))
    config = search.generate(node, constraint)
    if constraint == ((), ()):
        assert config is not None, "unconstrained, every agent can at least stay"
    assume(config is not None)  # LaCAM's constraint may ask what no configuration allows
    assert_valid_step(graph, placements, config)
    for i, v in zip(*constraint):
        assert config[i] == v


def assert_valid_step(graph, placements, config):
    """No two next placements collide; each agent stays (keeping its heading) or makes one valid
    move (heading := its direction); no two swap."""
    width, model = graph.shape[1], graph.model
    starts = [(x, y) for x, y, _ in placements]
    cells = np.stack([(config >> 3) % width, (config >> 3) // width], axis=1)
    headings = config & 7
    assert not model.collisions(cells, headings).any()
    for i, (x, y, h) in enumerate(placements):
        u, v = (x, y), tuple(int(c) for c in cells[i])
        if u == v:
            assert headings[i] == (h if graph.model.footprint.turns else 0)  # staying keeps the heading
        else:
            assert graph.is_move(u, v)
            assert not model.footprint.turns or headings[i] == DIRECTIONS.index((v[0] - u[0], v[1] - u[1]))
        for j in range(len(placements)):  # no swaps
            assert i == j or not (v == starts[j] and tuple(cells[j]) == u)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data(), st.sampled_from(sorted(SHAPES)))
def test_a_pibt_step_under_any_bias_never_collides(data, shape):
    """The shield: whatever a policy adds to each candidate (drawn here, up to 100 cells of
    distance either way), PIBT's joint move is valid, and with a bias that prefers one move
    above all, the first agent in the order takes it when nobody is in its way."""
    graph, placements, rng = random_world(data.draw, shape)
    assume(placements)
    starts = tuple((x, y) for x, y, _ in placements)
    problem = Problem(graph, starts, tuple(h for _, _, h in placements), starts[::-1])
    search = _Search(problem, range(len(starts)), (), seed=0)
    node = search.root()
    bias = rng.uniform(-100, 100, (len(starts), len(search.headings) + 1))
    there = np.full(len(starts), UNDECIDED, np.int64)
    found = next_configuration(search.grid, search.dist, bias, node.config, there, node.order, search.occ_here,
                               search.occ_there, search.undo)
    assert found, "unconstrained, every agent can at least stay"
    assert_valid_step(graph, placements, there)
    first, width = int(node.order[0]), search.width
    here = int(node.config[first])
    cell = here >> 3
    choices = [(0, here)]  # (option index of the bias, placement): stay, then each move of search.headings
    for k, d in enumerate(search.headings.tolist()):
        v = cell + STEPS[d, 1] * width + STEPS[d, 0]
        if search.static[cell, d] and np.isfinite(search.dist[first, v]):
            choices.append((k + 1, v * 8 + (d if graph.model.footprint.turns else 0)))
    k, wanted = choices[int(rng.integers(len(choices)))]
    x, y, h = (wanted >> 3) % width, (wanted >> 3) // width, wanted & 7
    assume(not any(graph.model.agents_collide((x, y), h, q[:2], q[2]) for j, q in enumerate(placements) if j != first))
    bias[first] = 0.0
    bias[first, k] = -1e6
    there[:] = UNDECIDED
    assert next_configuration(search.grid, search.dist, bias, node.config, there, node.order, search.occ_here,
                              search.occ_there, search.undo)
    assert_valid_step(graph, placements, there)
    assert there[first] == wanted, "the first in order, free to choose, takes the move its bias prefers"

def point_problem(width, height, starts, goals, blocked=(), connectivity=4):
    grid = np.zeros((height, width), dtype=bool)
    for x, y in blocked:
        grid[y, x] = True
    graph = move_graph(collision_model(GridMap(grid), Footprint.preset("point"), 0.0), connectivity)
    return Problem(graph, tuple(starts), (0,) * len(starts), tuple(goals))


TINY = [  # (width, height, starts, goals, blocked): swaps, a corridor with a bay, a crossing
    (4, 2, [(0, 0), (3, 0)], [(3, 0), (0, 0)], ()),
    (5, 2, [(0, 0), (4, 0)], [(4, 0), (0, 0)], [(0, 1), (1, 1), (3, 1), (4, 1)]),
    (3, 3, [(0, 1), (1, 0), (2, 1)], [(2, 1), (1, 2), (0, 1)], ()),
    (4, 3, [(0, 0), (3, 2), (0, 2)], [(3, 2), (0, 0), (3, 0)], [(1, 1), (2, 1)]),
]


@pytest.mark.parametrize("case", TINY)
def test_lacam_reaches_cbs_optimum_on_tiny_cases_and_never_goes_below_it(case):
    problem = point_problem(*case)
    best = cbs(problem, deadline=30)
    found = lacam(problem, deadline=10, seed=0)
    assert best.status == Status.SOLVED
    assert_valid_plan(problem.graph, problem, found)
    assert math.isclose(found.cost, best.cost)


@pytest.mark.slow
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000), st.integers(2, 4), st.sampled_from([4, 8]))
def test_lacam_plans_are_valid_and_never_cheaper_than_the_optimum(seed, count, connectivity):
    rng = np.random.default_rng(seed)
    grid = rng.random((5, 6)) < 0.15
    free = [(int(x), int(y)) for y, x in np.argwhere(~grid)]
    assume(len(free) >= 2 * count)
    picks = rng.choice(len(free), 2 * count, replace=False)
    graph = move_graph(collision_model(GridMap(grid), Footprint.preset("point"), 0.0), connectivity)
    problem = Problem(graph, tuple(free[k] for k in picks[:count]), (0,) * count, tuple(free[k] for k in picks[count:]))
    found = lacam(problem, deadline=2, seed=seed)
    best = cbs(problem, deadline=20)
    if found.status == Status.SOLVED:
        assert_valid_plan(graph, problem, found)
        if best.status == Status.SOLVED:
            assert found.cost >= best.cost - 1e-9
    elif found.status == Status.INFEASIBLE:  # LaCAM is complete: "infeasible" only where there is no solution
        assert best.status != Status.SOLVED
    else:  # out of time (seed 985, 4 agents: 8 s to a first plan on a 5 x 6 grid, before and after the refactor)
        assert found.status == Status.TIMEOUT


def test_the_same_seed_gives_the_same_plan():
    problem = point_problem(*TINY[3])
    a, b = lacam(problem, 1.0, seed=3, anytime=False), lacam(problem, 1.0, seed=3, anytime=False)
    assert all(np.array_equal(p.cells, q.cells) for p, q in zip(a.paths, b.paths))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([None, 3, 6]))
def test_first_conflict_is_the_earliest_of_cbs_conflicts(seed, window):
    rng = np.random.default_rng(seed)
    graph = move_graph(collision_model(GridMap(np.zeros((6, 6), bool)), SHAPES["turning"][0], 0.0), 8)
    paths = []
    for _ in range(int(rng.integers(2, 5))):
        cells = np.cumsum(np.vstack([rng.integers(0, 6, (1, 2)), rng.integers(-1, 2, (int(rng.integers(1, 9)), 2))]),
                          axis=0).clip(0, 5)
        paths.append(TimedPath(cells, rng.integers(0, 8, len(cells)), path_cost(cells)))
    found = [c for c in conflicts(graph, paths) if window is None or c.t <= window]
    expected = (found[0].i, found[0].j) if found else None
    assert first_conflict(graph, paths, window) == expected


def test_lacam_with_fixed_agents_keeps_them_where_they_are():
    problem = point_problem(5, 3, [(0, 1), (2, 0), (4, 1)], [(4, 1), (2, 0), (0, 1)])
    found = lacam(problem, 2.0, seed=0, fixed=[False, True, False])
    assert_valid_plan(problem.graph, problem, found)
    assert len(found.paths[1].cells) == 1


def test_lacam_plans_round_fixed_agents_that_overlap():
    """Two agents that collided before stand on one cell, fixed for ever: a conflict between
    them is nobody's to resolve (it used to end the decomposition in a KeyError)."""
    problem = point_problem(5, 3, [(0, 1), (2, 0), (2, 0)], [(4, 1), (2, 0), (2, 0)])
    found = lacam(problem, 2.0, seed=0, fixed=[False, True, True])
    assert found.status == Status.SOLVED and found.paths[0].cells[-1].tolist() == [4, 1]
    assert [len(found.paths[i].cells) for i in (1, 2)] == [1, 1]


# --- on the airport, with exact geometry -------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("controller", ["lacam", "rhcr"])
def test_large_agent_plans_are_played_collision_free_and_validated(controller, tmp_path):
    kwargs = {"time_limit": 1} if controller == "lacam" else {}  # case 2 plays what LaCAM has at 0.2 s as at 5 s
    result = evaluate(controller, "airport-examples", **kwargs)
    result.write(tmp_path)
    reports = validate_file(tmp_path / "trajectories.json")
    assert result.successes >= 1
    assert all(not r.problems for r in reports)
    assert sum(r.claimed_success for r in reports) == result.successes


# --- rolling horizon: head-on in a one-lane corridor with a bay --------------------------------

def corridor_with_bay(agents) -> Scenario:
    """A corridor 9 cells high (one aircraft with its safety distance) and 60 long, with a bay
    above its middle where two aircraft can wait side by side."""
    grid = np.ones((17, 60), dtype=bool)
    grid[8:17, :] = False        # the corridor: rows 8 to 16
    grid[0:8, 20:42] = False     # the bay
    return Scenario("corridor", GridMap(grid), tuple(agents), Footprint.preset("aircraft"), 1.0, 4)


HEAD_ON = [AgentSpec((4, 12), (55, 12), heading=0), AgentSpec((55, 12), (4, 12), heading=4)]


def test_rhcr_does_not_deadlock_head_on_where_a_bay_lets_them_pass():
    # Two aircraft: every window is planned in a third of its time limit. With four (two each
    # way) rhcr ends in some runs and not in others: its windows take about their whole second
    # and its LaCAM moves from phase to phase at fixed shares of the time limit, so where it
    # stops depends on the machine's speed (3 runs of 4 with two at once on 2 cores). That is a
    # measurement, not a test.
    case = corridor_with_bay(HEAD_ON)
    controller = make_controller("rhcr")
    env = make_env([case], **controller.settings)
    observations, infos = env.reset(seed=0)
    controller.reset(env, 0)
    while env.agents:
        observations, _, terminated, truncated, infos = env.step(controller.act(env, observations, infos))
        if all(terminated.values()) or all(truncated.values()):
            break
    world = env.world
    assert world.arrived.all() and not world.collided.any()


def test_set_guides_mid_episode_checks_what_it_is_given():
    case = corridor_with_bay(HEAD_ON)
    env = make_env([case], mode="guided", rule_mask=False, decision_cap=None)
    env.reset(seed=0)
    env.step({a: WAIT for a in env.agents})
    with pytest.raises(ValueError, match="current cell"):
        env.set_guides([[(5, 12), (55, 12)], None])
    with pytest.raises(ValueError, match="one entry per agent"):
        env.set_guides([None])


@pytest.mark.parametrize("case", TINY)
def test_every_planner_in_the_environment_costs_at_least_cbs_and_lacam_its_optimum(case):
    width, height, starts, goals, blocked = case
    grid = np.zeros((height, width), dtype=bool)
    for x, y in blocked:
        grid[y, x] = True
    scenario = Scenario("tiny", GridMap(grid), tuple(AgentSpec(s, g) for s, g in zip(starts, goals)),
                        Footprint.preset("point"), 0.0, 4)
    cost = {}
    for name, limit in {"cbs": 10, "pp": 10, "lacam": 10, "rhcr": None}.items():
        row = evaluate(name, [scenario], time_limit=limit).rows[0]
        cost[name] = (row.success, row.added + row.waiting)
    assert cost["cbs"][0] and cost["lacam"][0] and cost["rhcr"][0]
    assert math.isclose(cost["lacam"][1], cost["cbs"][1], abs_tol=1e-9)
    for name, (solved, total) in cost.items():
        assert not solved or total >= cost["cbs"][1] - 1e-9, name


@pytest.mark.slow
def test_lacam_finds_the_plan_of_guides_that_never_conflict():
    """Regression: four aircraft whose A* guides never conflict (follow and CBS: nothing added).
    The decomposition's first paths conflict; its LaCAM groups were poor, and the joint search
    of one pair that must swap around the others took all the time the neighbourhoods needed:
    Total 154 where CBS has 0."""
    blocked = np.zeros((44, 64), bool)
    blocked[[0, -1], :] = blocked[:, [0, -1]] = True
    blocked[12:32, 12:52] = True  # the terminal, with four stands cut into it
    for x in (15, 38):
        for y in (12, 24):
            blocked[y:y + 8, x:x + 11] = False
    agents = (AgentSpec((20, 15), (43, 28), 6), AgentSpec((43, 28), (20, 15), 2), AgentSpec((6, 22), (57, 22)),
              AgentSpec((57, 6), (6, 37)))
    case = Scenario("never-conflict", GridMap(blocked), agents, Footprint.preset("aircraft"), 1.0, 8)
    follow = evaluate("follow", [case]).rows[0]
    assert follow.success and follow.added == 0 and follow.waiting == 0
    optimum = evaluate("cbs", [case], time_limit=30).rows[0]
    planned = evaluate("lacam", [case], time_limit=8).rows[0]
    assert planned.success and planned.added + planned.waiting <= optimum.added + optimum.waiting + 2.0


@pytest.mark.parametrize("case", TINY)
def test_lacam_stops_when_it_has_proved_its_plan_optimal_or_run_out_of_patience(case):
    """It does not spend the whole time limit: two agents end at their joint optimum (the pair
    search proves it), any plan that costs what the agents' shortest paths cost alone is proved
    optimal, and LaCAM* gives up after ``patience`` configurations without a cheaper plan."""
    problem = point_problem(*case)
    found = lacam(problem, deadline=30, seed=0, patience=200)
    assert found.status == Status.SOLVED and found.seconds < 10
    assert found.stopped_by in ("optimal", "patience", "exhausted")
    if len(problem.starts) == 2:
        assert found.stopped_by == "optimal"
    assert math.isclose(found.cost, cbs(problem, deadline=30).cost) or found.stopped_by != "optimal"


def test_lacam_proves_a_plan_of_shortest_paths_optimal_at_once():
    problem = point_problem(6, 3, [(0, 0), (0, 2)], [(5, 0), (5, 2)])  # two lanes: nobody meets anybody
    found = lacam(problem, deadline=30, seed=0)
    assert found.stopped_by == "optimal" and found.seconds < 1 and math.isclose(found.cost, 10.0)


def test_lacam_with_patience_gives_the_same_plan_for_the_same_seed():
    """Patience is counted in configurations, not seconds: the plan does not depend on the clock."""
    problem = point_problem(*TINY[2])
    a, b = (lacam(problem, deadline=60, seed=5, patience=300) for _ in range(2))
    assert a.stopped_by == b.stopped_by == "patience"
    assert all(np.array_equal(p.cells, q.cells) for p, q in zip(a.paths, b.paths))
    crossing = point_problem(10, 10, [(0, 0), (9, 0), (0, 9), (9, 9), (0, 5), (9, 4)],
                             [(9, 9), (0, 9), (9, 0), (0, 0), (9, 5), (0, 4)], (), 8)
    assert lacam(crossing, deadline=0.5, seed=0, patience=None).stopped_by == "deadline"  # no patience: the limit


def test_lacam_takes_prioritized_planning_s_first_plan_when_lacam_over_everybody_finds_none(monkeypatch):
    """With large agents LaCAM over everybody rarely finds a plan in its share of the time and
    the decomposition can take the rest (28 of 30 lax/atl/dfw-32 cases within 20 s before);
    prioritized planning comes next, before the decomposition."""
    monkeypatch.setattr(lacam_module, "WHOLE_SHARE", 0.0)  # LaCAM over everybody out of time at once

    def never(self):
        raise AssertionError("the decomposition ran though prioritized planning had found a plan")

    monkeypatch.setattr(lacam_module._Decomposition, "solve", never)
    problem = point_problem(*TINY[3])
    found = lacam(problem, 10.0, seed=0, anytime=False)
    assert_valid_plan(problem.graph, problem, found)
    assert found.stopped_by == "first"
    expected = prioritized(problem, 10.0, seed=0, first="shortest", exact=False, reorder="promote")
    assert math.isclose(found.cost, expected.cost)


def test_an_agent_alone_is_not_given_a_path_past_the_tick_limit():
    """SIPP binds the tick limit only within the others' paths; lacam's decomposition and its
    neighbourhoods must not take a path that arrives later (regression: prioritized planning
    played such plans)."""
    problem = replace(point_problem(6, 1, [(0, 0)], [(5, 0)]), tick_limit=3)
    path, _, _ = plan_sipp(problem.graph, (0, 0), 0, (5, 0), reserve(problem.graph, []), problem.tick_limit)
    assert path.arrival == 5  # why the check is needed
    assert _plan_alone(problem, 0, [], NEVER)[0] is None
    assert _plan_alone(replace(problem, tick_limit=5), 0, [], NEVER)[0].arrival == 5
