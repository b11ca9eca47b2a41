"""The classic controllers against independent formulations of their rules."""

import pytest

from mappohr import load_cases, load_map, make_env
from mappohr.cases import generate_cases
from mappohr.control.classic import HORIZON, DStarController
from mappohr.env import MOVE, REPLAN, WAIT


def baseline_by_geometry(world, horizon, priority="index"):
    """The D* Lite baseline written out pair by pair with the collision model's own test."""
    agents, model = world.agents, world.model
    if priority == "index":
        before = {i: i for i in range(len(agents))}
    else:  # the farther from its goal goes first, a tie to the lower index
        ranked = sorted(range(len(agents)), key=lambda i: (-float(world.distance_left[i]), i))
        before = {i: r for r, i in enumerate(ranked)}

    paths = [agent.path for agent in agents]  # each a copy of the world's arrays: read once

    def nodes(agent, count):
        path = paths[agents.index(agent)]
        last = min(len(path) - 1, agent.k + count)
        return [(path.cell(k), int(path.headings[k])) for k in range(agent.k + 1, last + 1)]

    def places(agent):
        out = [(agent.cell, agent.heading)]
        if agent.active and agent.next_node is not None:
            out.append((agent.next_node, int(paths[agents.index(agent)].headings[agent.k + 1])))
        return out

    def conflict(agent, other):
        return any(model.agents_collide(*n, *p) for n in nodes(agent, horizon) for p in places(other))

    active = [i for i, a in enumerate(agents) if a.active]
    yielding = set()
    for a in active:
        for b in active:
            if a < b and (conflict(agents[a], agents[b]) or conflict(agents[b], agents[a])):
                if agents[a].replan_failed != agents[b].replan_failed:
                    yielding.add(a if agents[a].replan_failed else b)
                else:
                    yielding.add(a if before[a] > before[b] else b)
    actions = []
    for i, agent in enumerate(agents):
        if i not in active or i in yielding:
            actions.append(WAIT)
            continue
        moving = [o for j, o in enumerate(agents) if j != i and o.active and j not in yielding]
        standing = [o for j, o in enumerate(agents) if j != i and (not o.active or j in yielding)]
        ahead = nodes(agent, world.settings.lookahead)
        next_at_risk = bool(ahead) and (
            any(model.agents_collide(*ahead[0], o.cell, o.heading) for o in standing)
            or any(model.agents_collide(*ahead[0], *p) for o in moving for p in places(o)))
        blocked = any(model.agents_collide(*n, o.cell, o.heading) for n in ahead for o in standing) \
            or any(conflict(agent, o) for o in moving)
        actions.append(REPLAN if next_at_risk or (blocked and not agent.replan_failed) else MOVE)
    return actions


@pytest.mark.slow
@pytest.mark.parametrize("agents,horizon,priority", [(2, HORIZON, "index"), (4, HORIZON, "index"),
                                                     (8, HORIZON, "index"), (4, 1, "index"), (4, 7, "index"),
                                                     (8, HORIZON, "progress")])
def test_the_dstar_baseline_reads_the_environments_risk_as_geometry_would(agents, horizon, priority):
    if agents == 2:
        cases = load_cases("airport-test")[:4]
    else:
        cases = generate_cases(load_map("airport"), agents, 2, 1.0, seed=30 + agents)
    env = make_env(cases, rule_mask=False, decision_cap=None)
    controller, by_index = DStarController(horizon, priority), DStarController(horizon)
    ticks = replans = differing = 0
    for case in range(len(cases)):
        observations, infos = env.reset(seed=case, options={"case": case})
        while env.agents and env.world.tick < 150:
            actions = controller.act(env, observations, infos)
            assert [actions[a] for a in env.agents] == baseline_by_geometry(env.world, horizon, priority)
            differing += actions != by_index.act(env, observations, infos)
            ticks += 1
            replans += sum(a == REPLAN for a in actions.values())
            observations, _, _, _, infos = env.step(actions)
    assert ticks > 200 and replans > 0
    assert (differing > 0) == (priority != "index"), "the two priorities must meet a pair they order apart"


def test_the_baseline_horizon_must_fit_the_probes():
    env = make_env("airport-test", rule_mask=False, lookahead=2)
    observations, infos = env.reset(seed=0)
    with pytest.raises(ValueError, match="looks 3 nodes ahead"):
        DStarController().act(env, observations, infos)
    with pytest.raises(ValueError, match="at least 1"):
        DStarController(0)
    with pytest.raises(ValueError, match="priority is one of index, progress, not 'age'"):
        DStarController(priority="age")
