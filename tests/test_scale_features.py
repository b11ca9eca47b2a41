"""The observation for many agents (``features="scale"``): a size that does not depend on N,
PIBT's kind of priority (ticks stalled, rank by distance left) and whether two agents' guides
cross ahead, each against a computation of its own, tick by tick; and no lockstep tie."""

import math

import numpy as np
import pytest

from mappohr import Footprint, GridMap, make_env
from mappohr.control.registry import make_controller
from mappohr.env.observation import STALL_TICKS
from mappohr.geometry import DIRECTIONS
from mappohr.planning import scenario_graph
from mappohr.planning.graph import cost_to_go, move_headings
from mappohr.scenario import AgentSpec, Scenario


@pytest.mark.parametrize("suite, count", [("airport-test", 2), ("lax-4", 4), ("lax-16", 16)])
def test_the_size_does_not_depend_on_the_number_of_agents(suite, count):
    env = make_env(suite, features="scale", k_nearest=4)
    observations, _ = env.reset(seed=0)
    assert len(env.possible_agents) == count
    assert observations["agent_0"]["observation"].shape == (3 + 2 + 4 * (5 + 4) + 3 * 20,)
    grid = make_env(suite, features="scale", k_nearest=4, mode="grid", rule_mask=False, decision_cap=None)
    observations, _ = grid.reset(seed=0)
    assert observations["agent_0"]["observation"].shape == (3 + 2 + 8 + 4 * (4 + 9) + 3 * 20,)


def test_each_move_is_worth_its_change_of_the_planners_cost_to_go():
    """``o_c`` (grid mode, at scale), worked out in Python from the planners' cost-to-go and move
    graph, for every agent at every tick of a PIBT episode."""
    env = make_env("lax-8", mode="grid", features="scale", k_nearest=4, rule_mask=False, decision_cap=None)
    controller = make_controller("pibt")
    observations, infos = env.reset(seed=0)
    controller.reset(env, 0)
    graph = scenario_graph(env.world.scenario)
    fields = [cost_to_go(graph, a.goal) for a in env.world.scenario.agents]
    moves, layout, checked = move_headings(env.world.scenario.connectivity), env.layout, 0
    for _ in range(40):
        for i, agent in enumerate(env.world.agents):
            (x, y), here = agent.cell, fields[i][agent.cell[1], agent.cell[0]]
            expected = []
            for h in moves:
                dx, dy = DIRECTIONS[h]
                valid = graph.static_edges[y, x, h] and np.isfinite(here) and np.isfinite(fields[i][y + dy, x + dx])
                expected.append(np.clip((fields[i][y + dy, x + dx] - here) / math.hypot(dx, dy), -1, 1) if valid else 1)
            assert env.vectors[i, layout.moves] == pytest.approx(expected, abs=1e-6), (env.world.tick, i)
            checked += int(min(expected) < 1)
        if not env.agents:
            break
        observations, _, _, _, infos = env.step(controller.act(env, observations, infos))
    assert checked > 100, "agents with moves to weigh"


def _heading(cells, m) -> int:
    """The heading of the step into guide node m, from the cells themselves."""
    step = (int(cells[m][0] - cells[m - 1][0]), int(cells[m][1] - cells[m - 1][1]))
    return DIRECTIONS.index(step)


def _cross(world, i, j, n) -> bool:
    """Whether one of i's next n guide nodes collides with one of j's, placement by placement."""
    def ahead(agent):
        cells = agent.path.cells.tolist()
        return [(tuple(cells[m]), _heading(cells, m)) for m in range(agent.k + 1, min(agent.k + n + 1, len(cells)))]

    mine, theirs = ahead(world.agents[i]), ahead(world.agents[j])
    return any(world.model.agents_collide(a, ha, b, hb) for a, ha in mine for b, hb in theirs)


@pytest.mark.slow
def test_priority_and_crossing_features_equal_an_independent_computation():
    env = make_env("lax-8", features="scale", k_nearest=4, **make_controller("dstar").settings)
    controller = make_controller("dstar")
    observations, infos = env.reset(seed=0, options={"case": 1})
    controller.reset(env, 0)
    layout, world = env.layout, env.world
    fields = world.data.cost_to_go
    closest = [fields[i][a.cell[1], a.cell[0]] for i, a in enumerate(world.agents)]
    stalled = [0] * len(closest)
    crossings = 0
    for _ in range(120):
        vectors = env.vectors
        left = [fields[i][a.cell[1], a.cell[0]] for i, a in enumerate(world.agents)]
        moving = [i for i, a in enumerate(world.agents) if a.active]
        order = sorted(moving, key=lambda i: (-left[i], i))  # the farthest first, ties by index
        for i, agent in enumerate(world.agents):
            stall, rank = vectors[i, layout.priority]
            if agent.active:
                assert rank == pytest.approx(order.index(i) / (len(world.agents) - 1))
                assert stall == pytest.approx(min(stalled[i] / STALL_TICKS, 1.0))
            else:
                assert (stall, rank) == (0.0, 1.0)
            others = sorted((math.dist(agent.cell, b.cell), j) for j, b in enumerate(world.agents) if j != i)
            for slot, (_, j) in enumerate(others[:layout.k_nearest]):
                feature = vectors[i, layout.neighbours.start + (slot + 1) * layout.neighbour_size - 1]
                assert feature == _cross(world, i, j, layout.lookahead), (world.tick, i, j)
                crossings += int(feature)
        if not env.agents:
            break
        observations, _, _, _, infos = env.step(controller.act(env, observations, infos))
        for i, a in enumerate(world.agents):
            now = fields[i][a.cell[1], a.cell[0]]
            stalled[i] = 0 if now < closest[i] - 1e-9 else stalled[i] + 1
            closest[i] = min(closest[i], now)
    assert crossings > 20, "the case has guides that cross"
    assert max(stalled) > 0, "someone waited"


def test_two_aircraft_in_lockstep_at_a_crossing_still_differ_in_their_priority():
    """Two aircraft the same distance from a crossing, arriving at the same tick with the same
    mask: with the paper's features a policy may see two mirror images and pick the same
    action for both; the rank tells them apart, every tick."""
    blocked = np.ones((41, 41), bool)
    blocked[16:25, :] = blocked[:, 16:25] = False  # a plus: two taxiways crossing at (20, 20)
    case = Scenario("lockstep", GridMap(blocked), (AgentSpec((4, 20), (36, 20)), AgentSpec((20, 4), (20, 36))),
                    Footprint.preset("aircraft"), 1.0, 8)
    env = make_env(case, features="scale", k_nearest=1)
    observations, infos = env.reset(seed=0)
    layout = env.layout
    met = False
    while env.agents and env.world.tick < 40:
        masks = [observations[a]["action_mask"] for a in env.possible_agents]
        ranks = sorted(float(observations[a]["observation"][layout.priority][1]) for a in env.possible_agents)
        assert ranks == [0.0, 1.0], "one ahead of the other, always"
        met |= bool(np.array_equal(masks[0], masks[1]) and masks[0].sum() >= 2
                    and observations["agent_0"]["observation"][layout.neighbours.start + 3])
        observations, _, _, _, infos = env.step({a: 0 for a in env.agents})
    assert met, "the aircraft met at the crossing with the same mask: a tie only the rank breaks"
