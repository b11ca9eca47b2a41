"""The environment: PettingZoo API, spaces, masks and rules, rewards, episode rules."""

import math

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from mappohr import Footprint, GridMap, load_cases, load_map, make_env
from mappohr.cases import generate_cases
from mappohr.env import BACK, MOVE, REPLAN, WAIT
from mappohr.scenario import AgentSpec, Scenario


def corridor(agents, width=9, height=3, footprint="point", d=0.0, connectivity=8, blocked=()):
    grid = np.zeros((height, width), dtype=bool)
    for x, y in blocked:
        grid[y, x] = True
    return Scenario("corridor", GridMap(grid), tuple(agents), Footprint.preset(footprint), d, connectivity)


@pytest.fixture(scope="module")
def crowds():
    grid = load_map("airport")
    return {4: generate_cases(grid, 4, 2, 0.5, seed=21), 8: generate_cases(grid, 8, 1, 1.0, seed=21)}


@pytest.mark.parametrize("mode", ["guided", "grid"])
def test_passes_the_pettingzoo_parallel_api_test(mode):
    env = make_env("airport-train", mode=mode, rule_mask=mode == "guided")
    parallel_api_test(env, num_cycles=150)


def rollout_observations(env, episodes=3, seed=0, max_ticks=150):
    rng = np.random.default_rng(seed)
    for episode in range(episodes):
        observations, _ = env.reset(seed=seed + episode)
        yield observations
        for _ in range(max_ticks):
            if not env.agents:
                break
            actions = {a: int(rng.choice(np.flatnonzero(observations[a]["action_mask"]))) for a in env.agents}
            observations, *_ = env.step(actions)
            yield observations


@pytest.mark.slow
@pytest.mark.parametrize("agents", [2, 4, 8])
@pytest.mark.parametrize("settings", [{}, {"rule_mask": False}, {"mode": "grid", "rule_mask": False},
                                      {"k_nearest": 3, "lookahead": 5}])
def test_every_observation_lies_in_its_space(crowds, agents, settings):
    cases = load_cases("airport-train")[:3] if agents == 2 else crowds[agents]
    env = make_env(cases, **settings)
    space = env.observation_space(env.possible_agents[0])
    assert space is env.observation_space(env.possible_agents[0])
    seen = 0
    for observations in rollout_observations(env):
        for observation in observations.values():
            assert space.contains(observation), observation
            seen += 1
    assert seen > 50


def test_the_papers_sizes():
    guided = make_env("airport-train")
    assert guided.observation_space("agent_0")["observation"].shape == (71,)
    guided.reset(seed=0)
    assert guided.critic_observation("agent_0").shape == (145,) and guided.critic_size == 145
    assert guided.state().shape == (142,)
    grid = make_env("airport-train", mode="grid")
    assert grid.observation_space("agent_0")["observation"].shape == (76,)
    grid.reset(seed=0)
    assert grid.critic_observation("agent_1").shape == (155,)
    assert grid.action_space("agent_0").n == 9


def test_critic_input_layout():
    env = make_env("airport-train")
    env.reset(seed=0, options={"case": 2})
    critic = env.critic_observation("agent_1")
    vectors = env.vectors
    assert np.array_equal(critic[:71], vectors[1]) and np.array_equal(critic[71:142], vectors[0])
    assert critic[142:144].tolist() == [0.0, 1.0]
    a, b = env.world.agents[0].cell, env.world.agents[1].cell
    assert critic[144] == pytest.approx(math.dist(a, b) / math.hypot(171, 111), rel=1e-6)


def test_reset_picks_cases_by_option_or_seed_and_ignores_unknown_options():
    env = make_env("airport-train")
    _, infos = env.reset(seed=3, options={"case": 7, "colour": "red"})
    assert env.case_index == 7 and infos["agent_0"]["case"] == 7
    env.reset(seed=11)
    first = env.case_index
    env.reset(seed=11)
    assert env.case_index == first
    with pytest.raises(ValueError, match="out of range"):
        env.reset(options={"case": 99})


def test_forbidden_actions_become_wait_and_are_flagged():
    env = make_env([corridor([AgentSpec((0, 1), (8, 1))])], rule_mask=False)
    observations, _ = env.reset(seed=0)
    assert observations["agent_0"]["action_mask"][BACK] == 0, "no history yet"
    _, _, _, _, infos = env.step({"agent_0": BACK})
    assert infos["agent_0"]["forbidden"] and infos["agent_0"]["executed"] == WAIT
    assert env.world.agents[0].cell == (0, 1)


def scripted(scenario, actions, **settings):
    env = make_env([scenario], **settings)
    env.reset(seed=0)
    rewards, masks = [], []
    for action in actions:
        masks.append(env.masks[0].copy())
        _, reward, term, trunc, infos = env.step({"agent_0": action})
        rewards.append(reward["agent_0"])
        if not env.agents:
            break
    return env, rewards, masks


def test_back_reverses_keeping_the_heading_and_returns_along_the_same_step():
    env, _, _ = scripted(corridor([AgentSpec((0, 1), (8, 1))]), [MOVE, MOVE, BACK], rule_mask=False)
    agent = env.world.agents[0]
    assert agent.cell == (1, 1) and agent.heading == 0 and agent.history == [(0, 1)]
    assert agent.next_node == (2, 1), "the cell left is back at the front of the guide path"
    assert env.world.records[0].actions == ["Move", "Move", "Back"]


def test_metrics_and_rewards_by_hand():
    from mappohr.metrics import case_metrics

    actions = [MOVE, WAIT, MOVE, BACK, MOVE, MOVE, MOVE, MOVE, MOVE, MOVE, MOVE]
    env, rewards, _ = scripted(corridor([AgentSpec((0, 1), (8, 1))]), actions, rule_mask=False)
    metrics = case_metrics(env.world, "script")
    assert metrics.success == 1 and metrics.ticks == 11
    assert metrics.added == pytest.approx(2.0), "one step back and one again"
    assert metrics.waiting == 1 and metrics.total == pytest.approx(3.0 + metrics.planning)
    # -1/L per tick with L the guide length left at the tick's start, then +200 on arrival.
    left = [8, 7, 7, 6, 7, 6, 5, 4, 3, 2, 1]
    expected = [-1 / max(l, 1) for l in left]
    expected[1] -= 1.0  # the rule reward: every unfinished agent (here, the only one) waited
    expected[-1] += 200
    assert rewards == pytest.approx(expected)


def test_an_agent_that_does_not_arrive_pays_the_way_left_and_waits_to_the_limit():
    from mappohr.metrics import case_metrics

    env, _, _ = scripted(corridor([AgentSpec((0, 1), (8, 1))]), [MOVE, MOVE, WAIT, WAIT, WAIT],
                         rule_mask=False, tick_limit=5)
    metrics = case_metrics(env.world, "script")
    assert metrics.success == 0 and env.world.tick == 5
    assert metrics.added == pytest.approx(0.0), "2 travelled + 6 left - 8"
    assert metrics.waiting == 3


def test_metric_reward_preset_pays_minus_added_and_waiting():
    env, rewards, _ = scripted(corridor([AgentSpec((0, 1), (2, 2))]), [MOVE, WAIT, MOVE], rule_mask=False,
                               reward="metric")
    guide = env.world.data.guides[0]
    steps = [math.dist(a, b) for a, b in zip(guide, guide[1:])]
    assert sorted(steps) == pytest.approx([1.0, math.sqrt(2)])
    assert rewards[0] == pytest.approx(-steps[0]), "a move pays its length"
    assert rewards[1] == pytest.approx(-1.0), "an idle tick pays 1"
    assert rewards[2] == pytest.approx(-steps[1] + 200.0), "the last move, then the arrival"


def test_collisions_freeze_the_colliders_and_fail_the_case():
    # Two agents meet head-on in the upper corridor; a third one has the lower one to itself.
    walls = [(x, 2) for x in range(9)]
    scenario = corridor([AgentSpec((0, 0), (8, 0)), AgentSpec((8, 0), (0, 0)), AgentSpec((0, 4), (8, 4))],
                        height=5, blocked=walls)
    env = make_env([scenario], rule_mask=False)
    env.reset(seed=0)
    frozen_at = None
    while env.agents:
        _, _, terminations, truncations, infos = env.step({a: MOVE for a in env.agents})
        if frozen_at is None and env.world.agents[0].collided:
            frozen_at = [a.cell for a in env.world.agents[:2]]
    assert [infos[a]["stopped"] for a in env.possible_agents] == ["collided", "collided", "arrived"]
    world = env.world
    assert world.agents[0].collided and world.agents[1].collided and not world.agents[2].collided
    assert [a.cell for a in world.agents[:2]] == frozen_at, "the colliders stay where they collided"
    assert world.agents[2].arrived and world.tick == 8
    assert all(truncations.values()) and not any(terminations.values()), "no one left who can move"
    ended = make_env([scenario], rule_mask=False, collision="end")
    ended.reset(seed=0)
    while ended.agents:
        _, _, terminations, _, _ = ended.step({a: MOVE for a in ended.agents})
    assert ended.world.tick < 8 and all(terminations.values())


def head_on(width=12):
    """Two point agents (d = 1) facing each other in a one-lane corridor."""
    return corridor([AgentSpec((1, 2), (width - 2, 2)), AgentSpec((width - 2, 2), (1, 2))], width=width, d=1.0,
                    height=5, blocked=[(x, 0) for x in range(width)] + [(x, 4) for x in range(width)])


def test_rule_steps_in_order():
    env = make_env([head_on()], lookahead=2)
    env.reset(seed=0)
    assert env.masks[0].tolist() == [1, 0, 0, 0], "step 3: no risk within n: only Move"
    while env.masks[0].tolist() == [1, 0, 0, 0]:
        env.step({"agent_0": MOVE, "agent_1": MOVE})
    world = env.world
    assert world.risk(0, 1) and math.dist(world.agents[0].cell, world.agents[1].cell) == 3
    assert env.masks[0][MOVE] == 0, "step 4: a risk at the next node forbids Move"
    assert env.masks[0][BACK] == 1 and env.masks[0][REPLAN] == 1
    env.step({"agent_0": BACK, "agent_1": WAIT})
    assert env.masks[0][BACK] == 0, "step 5: no Back after a Back"
    assert env.masks[0][WAIT] == 0, "step 6: the other waited, so no Wait"


def head_on_at_risk():
    env = make_env([head_on()], lookahead=2)
    env.reset(seed=0)
    while env.masks[0][MOVE]:
        env.step({"agent_0": MOVE, "agent_1": MOVE})
    assert env.world.at_risk_of_each_other(0, 1)
    return env


@pytest.mark.parametrize("actions,term", [((WAIT, WAIT), "all_wait"), ((REPLAN, REPLAN), "all_replan"),
                                          ((BACK, REPLAN), "replan_against_move"),
                                          ((REPLAN, BACK), "replan_against_move")])
def test_rule_rewards(actions, term):
    env = head_on_at_risk()
    _, rewards, _, _, infos = env.step(dict(zip(env.agents, actions)))
    components = infos["agent_0"]["reward_components"]
    rules = {k: components[k] for k in ("all_wait", "all_replan", "replan_against_move")}
    assert rules == {k: (-1.0 if k == term else 0.0) for k in rules}
    assert rewards["agent_0"] == pytest.approx(components["step"] - 1.0)


def detour_corridor():
    """Two lanes joined at both ends; agent 1 parks for good on agent 0's straight lane."""
    blocked = [(x, 2) for x in range(1, 9)]
    return corridor([AgentSpec((0, 1), (9, 1)), AgentSpec((5, 1), (5, 1))], width=10, height=4, blocked=blocked)


def test_rule_two_replans_once_when_alone():
    env = make_env([detour_corridor()], lookahead=2)
    env.reset(seed=0)
    world = env.world
    while env.masks[0][MOVE]:
        env.step({"agent_0": MOVE, "agent_1": WAIT})
    assert env.masks[0][REPLAN] and world.risk(0, 1), "agent 1 blocks the lane at the next node"
    env.step({"agent_0": REPLAN, "agent_1": WAIT})
    detour = world.agents[0].remaining_length()
    assert detour > world.data.cost_to_go[0][world.agents[0].cell[1], world.agents[0].cell[0]] + 1
    assert env.masks[0].tolist() == [0, 0, 0, 1], "alone (agent 1 has arrived) off the shortest way: only Replan"
    assert not world.agents[0].replanned_alone, "building the mask remembers nothing"
    env.step({"agent_0": REPLAN, "agent_1": WAIT})
    assert world.agents[0].replanned_alone
    assert world.agents[0].remaining_length() == pytest.approx(detour), "the parked agent still blocks the lane"
    assert env.masks[0].tolist() != [0, 0, 0, 1], "only once: no second forced Replan"


def test_a_forbidden_action_under_rule_two_does_not_count_as_its_replan():
    env = make_env([detour_corridor()], lookahead=2)
    env.reset(seed=0)
    while env.masks[0][MOVE]:
        env.step({"agent_0": MOVE, "agent_1": WAIT})
    env.step({"agent_0": REPLAN, "agent_1": WAIT})
    env.step({"agent_0": MOVE, "agent_1": WAIT})  # forbidden: executed as Wait
    assert env.masks[0].tolist() == [0, 0, 0, 1], "rule 2 still owes its Replan"


def agent_state(world):
    """Everything an agent's record holds, as comparable plain data."""
    return [({k: (list(v) if isinstance(v, list) else v) for k, v in vars(a).items() if k not in ("path", "planner")},
             a.path.cells.tobytes()) for a in world.agents]


@pytest.mark.parametrize("settings", [{}, {"rule_mask": False}, {"mode": "grid", "rule_mask": False},
                                      {"decision_cap": 3, "lookahead": 4}])
def test_building_a_mask_changes_nothing(crowds, settings):
    from mappohr.env.rules import action_masks

    env = make_env(load_cases("airport-train")[:2] + [detour_corridor()] if not settings.get("mode") else
                   load_cases("airport-train")[:2], **settings)
    rng = np.random.default_rng(0)
    checked = 0
    for episode in range(len(env.cases)):
        observations, _ = env.reset(seed=episode, options={"case": episode})
        while env.agents and env.world.tick < 120:
            before = agent_state(env.world)
            first, second = action_masks(env.world), action_masks(env.world)
            assert (first == env.masks).all() and (second == env.masks).all()
            assert agent_state(env.world) == before
            checked += 1
            actions = {a: int(rng.choice(np.flatnonzero(observations[a]["action_mask"]))) for a in env.agents}
            observations, *_ = env.step(actions)
    assert checked > 100


def test_decision_cap_stops_the_agent_after_its_last_decision():
    # Agent 0's second decision is the Replan onto the detour; without the cap, forced Moves would
    # take it home. With the cap it stops there: only Wait, and the case fails.
    env = make_env([detour_corridor()], lookahead=2, decision_cap=2)
    env.reset(seed=0)
    world = env.world
    while env.masks[0][MOVE]:
        env.step({"agent_0": MOVE, "agent_1": WAIT})
    assert env.masks[0].sum() >= 2 and world.agents[0].decisions == 1, "one decision (a Move) made, one left"
    env.step({"agent_0": REPLAN, "agent_1": WAIT})
    agent = world.agents[0]
    assert agent.decisions == 2 and agent.capped
    stopped_at = agent.cell
    while env.agents:
        assert env.masks[0].tolist() == [0, 1, 0, 0], "a capped agent only Waits"
        _, _, _, _, infos = env.step({"agent_0": MOVE, "agent_1": WAIT})
        assert (infos["agent_0"]["stopped"], infos["agent_1"]["stopped"]) == ("capped", "arrived")
    assert agent.cell == stopped_at and not agent.arrived and agent.decisions == 2
    assert world.status() == (False, True), "no one can move any more: truncated"


def test_grid_mode_moves_by_direction():
    env = make_env([corridor([AgentSpec((0, 1), (8, 1))])], mode="grid", rule_mask=False)
    observations, _ = env.reset(seed=0)
    mask = observations["agent_0"]["action_mask"]
    assert mask.tolist() == [1, 1, 1, 0, 0, 0, 1, 1, 1], "E NE N; W SW blocked by the edge; S SE; Wait"
    env.step({"agent_0": 7})  # SE
    agent = env.world.agents[0]
    assert agent.cell == (1, 2) and agent.heading == 7 and env.world.records[0].actions == ["SE"]


def test_grid_mode_is_shaped_by_the_cost_to_go():
    # Open 9 x 3 floor, a point agent: the cost-to-go is the octile distance to the goal.
    env = make_env([corridor([AgentSpec((0, 1), (8, 1))])], mode="grid", rule_mask=False, lookahead=10)
    observations, _ = env.reset(seed=0)
    layout = env.layout
    o_p = observations["agent_0"]["observation"][layout.path]
    assert o_p.tolist() == pytest.approx([(8 - k) / 8 for k in range(1, 9)] + [2.0, 2.0]), \
        "the cells ahead (east), then off the map"
    rewards = []
    for tick in range(8):
        observations, reward, *_ = env.step({"agent_0": 0})  # E
        rewards.append(reward["agent_0"])
        if tick < 7:
            assert observations["agent_0"]["observation"][2] == pytest.approx((7 - tick) / 8), "o_g: cost-to-go left"
    assert rewards[:7] == pytest.approx([-1 / max(8 - t, 1) for t in range(7)]), "-1/L, L the cost-to-go before the tick"
    assert rewards[7] == pytest.approx(-1.0 + 200.0), "the last step, then the arrival"
    assert env.observation_space("agent_0")["observation"].high[layout.path].tolist() == [2.0] * 10


def test_grid_mode_cost_ahead_follows_the_heading():
    env = make_env([corridor([AgentSpec((4, 1), (0, 1))], width=9, height=3)], mode="grid", rule_mask=False,
                   lookahead=3)
    env.reset(seed=0)
    observations, *_ = env.step({"agent_0": 2})  # N to (4, 0), heading north: off the map ahead
    assert observations["agent_0"]["observation"][env.layout.path].tolist() == [2.0, 2.0, 2.0]
    observations, *_ = env.step({"agent_0": 6})  # S to (4, 1), heading south: (4, 2) is 3 + sqrt 2 from the goal
    assert observations["agent_0"]["observation"][env.layout.path].tolist() == pytest.approx([(3 + math.sqrt(2)) / 4, 2.0, 2.0]), "octile"


def test_the_view_is_a_read_only_snapshot():
    env = make_env("airport-test", rule_mask=False)
    env.reset(seed=0, options={"case": 1})
    view = env.view()
    with pytest.raises(ValueError):
        view.cells[0, 0] = 5
    with pytest.raises(ValueError):
        view.at_cell[0, 1] = 1
    env.step({a: MOVE for a in env.agents})
    assert view.tick == 0 and env.view().tick == 1
    assert view.cells.tolist() == [list(a.start) for a in env.cases[1].agents], "a snapshot: it does not move on"
    assert env.view().cells.tolist() == [list(a.cell) for a in env.world.agents]


def test_a_tick_limit_stops_whoever_is_left():
    env = make_env([head_on()], rule_mask=False, tick_limit=3)
    env.reset(seed=0)
    while env.agents:
        _, _, _, truncations, infos = env.step({a: WAIT for a in env.agents})
    assert all(truncations.values()) and [i["stopped"] for i in infos.values()] == ["tick limit"] * 2


def test_the_same_seed_gives_the_same_episode():
    from mappohr.evaluate import evaluate

    cases = load_cases("airport-test")[:3]
    first, again, other = (evaluate("random", cases, seed=s) for s in (4, 4, 5))

    def runs(result):
        return [[a["states"] for a in c["agents"]] for c in result.cases]
    assert len(first.rows) == 3 and runs(first) == runs(again)
    # Planning is measured time; everything else repeats exactly.
    assert [(r.added, r.waiting, r.ticks) for r in first.rows] == [(r.added, r.waiting, r.ticks) for r in again.rows]
    assert runs(other) != runs(first), "another seed, other random actions"


def test_a_replan_sees_the_others_where_they_stood_when_the_actions_were_chosen():
    env = make_env([head_on()], rule_mask=False)
    env.reset(seed=0)
    seen = []
    world = env.world
    original = world.replan

    def recording(i):
        seen.append([a.cell for a in world.agents])
        original(i)
    world.replan = recording
    start = [a.cell for a in world.agents]
    env.step({"agent_0": MOVE, "agent_1": REPLAN})
    assert seen == [start], "agent 0's move comes after agent 1's replan"
