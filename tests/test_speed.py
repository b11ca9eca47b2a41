"""The vectorized and compiled per-tick code against plain per-agent and per-pair oracles
(tests/env_oracle.py), over random states: risk probes, end-of-tick collisions, action masks,
observations and the recorded trajectories. No wall-clock times here: benchmarks/bench_scale.py."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings, strategies as st

import env_oracle as oracle
from mappohr import Footprint, GridMap, load_cases, make_env
from mappohr.env.observation import observe
from mappohr.env.rules import action_masks
from mappohr.scenario import AgentSpec, Scenario


def random_scenario(seed, agents, footprint, d, connectivity, size=14, density=0.15):
    """A random map, and random distinct starts and goals where the footprint fits at every heading."""
    rng = np.random.default_rng(seed)
    blocked = rng.random((size, size)) < density
    probe = Scenario("random", GridMap(blocked), (AgentSpec((0, 0), (0, 0)),), Footprint.preset(footprint), d, connectivity)
    free = np.argwhere(~probe.collision.cspace.any(axis=0))
    if len(free) < 2 * agents:
        return None
    picks = free[rng.choice(len(free), 2 * agents, replace=False)]
    specs = tuple(AgentSpec((int(picks[2 * i, 1]), int(picks[2 * i, 0])), (int(picks[2 * i + 1, 1]), int(picks[2 * i + 1, 0])))
                  for i in range(agents))
    return Scenario("random", probe.map, specs, probe.footprint, d, connectivity)


def crowd_env(seed, agents, shape, connectivity, **fields):
    """An environment on a random crowd, or None when some agent cannot reach its goal."""
    big = shape[0] == "aircraft"
    scenario = random_scenario(seed, agents, *shape, connectivity, size=30 if big else 14, density=0.02 if big else 0.15)
    if scenario is None:
        return None
    try:
        env = make_env([scenario], **fields)
        env.reset(seed=seed)
    except (ValueError, TypeError):  # no room, or some agent cannot reach its goal
        return None
    return env


def check_tick(env):
    """Every per-tick quantity of the world equals the oracle's."""
    world = env.world
    at_cell, at_next, guide_risk, updown, back_risk = oracle.probes(world)
    assert (world.at_cell == at_cell).all() and (world.at_next == at_next).all()
    assert (world.guide_risk == guide_risk).all() and (world.updown == updown).all()
    assert (world.back_risk == back_risk).all()
    assert (action_masks(world) == oracle.masks(world, back_risk)).all()
    assert (observe(world) == oracle.observations(world, guide_risk, updown)).all()


def play(env, seed, ticks):
    """Random masked actions for up to ``ticks`` ticks, checking every tick and every collision."""
    rng = np.random.default_rng(seed)
    observations, _ = env.reset(seed=seed)
    world = env.world
    trail = [[[0, *a.cell, a.heading]] for a in world.agents]
    travelled = [0.0] * len(world.agents)
    check_tick(env)
    for _ in range(ticks):
        if not env.agents:
            break
        before = [a.cell for a in world.agents]
        collided = world.collided.copy()
        state = oracle.before_tick(world)
        actions = {a: int(rng.choice(np.flatnonzero(observations[a]["action_mask"]))) for a in env.agents}
        observations, rewards, _, _, infos = env.step(actions)
        assert (world.collided == collided | oracle.end_of_tick_collisions(world, before)).all()
        executed = [infos[a]["executed"] for a in env.possible_agents]
        assert rewards["agent_0"] == np.float32(oracle.team_reward(world, state, executed))
        for i, a in enumerate(world.agents):
            trail[i].append([world.tick, *a.cell, a.heading])
            travelled[i] += math.dist(before[i], a.cell)
        check_tick(env)
    assert [r.states for r in world.records] == trail
    assert [r.travelled for r in world.records] == travelled


SETTINGS = st.sampled_from([{}, {"rule_mask": False}, {"mode": "grid", "rule_mask": False},
                            {"k_nearest": 3, "lookahead": 4}, {"mode": "grid", "k_nearest": 2, "lookahead": 6},
                            {"decision_cap": 3, "reward": "metric"}, {"collision": "end", "rule_mask": False},
                            {"mode": "grid", "rule_mask": False, "reward": "metric"}])


@pytest.mark.slow
@settings(max_examples=12, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), fields=SETTINGS, case=st.integers(0, 9))
def test_two_aircraft_match_the_oracle(seed, fields, case):
    env = make_env(load_cases("airport-train")[case:case + 1], **fields)
    play(env, seed, 40)


@pytest.mark.slow
@settings(max_examples=20, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), fields=SETTINGS, agents=st.integers(2, 9),
       shape=st.sampled_from([("point", 0.0), ("point", 1.0), ("square-3", 0.0), ("aircraft", 0.0)]),
       connectivity=st.sampled_from([4, 8]))
def test_crowds_of_small_footprints_match_the_oracle(seed, fields, agents, shape, connectivity):
    env = crowd_env(seed, agents, shape, connectivity, **fields)
    assume(env is not None)
    play(env, seed, 30)


def test_the_oracle_sees_collisions_and_backs():
    # The random episodes above must exercise the branches, or the comparisons prove little.
    env = next(e for e in (crowd_env(s, 9, ("point", 0.0), 8, rule_mask=False) for s in range(20)) if e)
    seen = {"collision": 0, "back": 0, "updown": 0, "risk": 0}
    for seed in range(4):
        rng = np.random.default_rng(seed)
        observations, _ = env.reset(seed=seed)
        while env.agents:
            seen["updown"] += int(env.world.updown.any())
            seen["risk"] += int(env.world.guide_risk.any())
            actions = {a: int(rng.choice(np.flatnonzero(observations[a]["action_mask"]))) for a in env.agents}
            observations, _, _, _, infos = env.step(actions)
            seen["back"] += sum(i["executed"] == 2 for i in infos.values())
        seen["collision"] += int(env.world.collided.any())
    assert all(seen.values()), seen
