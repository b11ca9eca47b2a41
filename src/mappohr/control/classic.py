"""Classic controllers: follow, the paper's D* Lite baseline, rules, random (SPEC 6 and 8)."""

from __future__ import annotations

import numpy as np

from ..env.world import BACK, MOVE, REPLAN, WAIT

# The settings each controller runs under (SPEC 6's table); every one has the tick limit.
VALIDITY_ONLY = {"mode": "guided", "rule_mask": False, "decision_cap": None}
RULES = {"mode": "guided", "rule_mask": True, "decision_cap": 60}


class FollowController:
    """Always Move along the guide path: shows the conflicts of the guide paths."""

    name, settings = "follow", VALIDITY_ONLY

    def reset(self, env, seed):
        """Nothing to reset."""

    def act(self, env, observations, infos):
        """Move for everyone (the environment makes it Wait where Move is impossible)."""
        return {a: MOVE for a in env.agents}


class RulesController:
    """The rule mask, then the first allowed of Move, Wait, Replan, Back."""

    name, settings = "rules", RULES
    preference = (MOVE, WAIT, REPLAN, BACK)

    def reset(self, env, seed):
        """Nothing to reset."""

    def act(self, env, observations, infos):
        """The first allowed action in order of preference."""
        return {a: next(u for u in self.preference if observations[a]["action_mask"][u]) for a in env.agents}


class RandomController:
    """Uniform over the mask, from a seeded generator."""

    name, settings = "random", VALIDITY_ONLY

    def __init__(self):
        self.rng = np.random.default_rng(0)

    def reset(self, env, seed):
        """Reseed: the same seed gives the same episode."""
        self.rng = np.random.default_rng(seed)

    def act(self, env, observations, infos):
        """An allowed action, uniformly."""
        return {a: int(self.rng.choice(np.flatnonzero(observations[a]["action_mask"]))) for a in env.agents}


class DStarController:
    """The paper's D* Lite baseline at its best (SPEC 8).

    Follow the guide path and Replan when it is at risk; when two agents are at risk of each
    other, the one with the higher index Waits (a fixed priority, so that they do not both
    detour) and the other Replans. "At its best" means three refinements, none of which gives
    it an action or knowledge the paper's baseline lacks:

    - risk is looked for ``horizon`` guide nodes ahead, not only at the next one, so that the
      agents part while they can still turn (an aircraft that waits until the next cell is
      taken is hemmed in: every turn collides);
    - an agent that stands (arrived, collided, or yielding this tick) is an obstacle that a
      Replan can route around, so any guide node within the look-ahead n that meets it
      triggers a Replan; the moving agents are judged at their cells and next nodes;
    - an agent whose last Replan found no path loses its priority until it moves again, so
      that the other replans around it instead of both waiting for ever.

    ``horizon = 3`` was chosen on ``airport-train`` and 40 generated validation cases (seed
    100), never on ``airport-test``: with 1 (the risk of the next node only) it solved 11 of 20
    and 20 of 40 there; with 3, 20 of 20 and 40 of 40.
    """

    name, settings = "dstar", VALIDITY_ONLY

    def __init__(self, horizon: int = 3):
        self.horizon = horizon

    def reset(self, env, seed):
        """Nothing to reset."""

    def act(self, env, observations, infos):
        """Move, Wait (yield) or Replan for every agent."""
        world = env.world
        agents, model = world.agents, world.model
        active = [i for i, a in enumerate(agents) if a.active]
        yielding = set()
        for a in active:
            for b in active:
                if a < b and (self._conflict(model, agents[a], agents[b]) or self._conflict(model, agents[b], agents[a])):
                    yielding.add(a if agents[a].replan_failed and not agents[b].replan_failed else b)
        actions = {}
        for i, name in enumerate(env.agents):
            if i not in active or i in yielding:
                actions[name] = WAIT
                continue
            agent = agents[i]
            moving = [o for j, o in enumerate(agents) if j != i and o.active and j not in yielding]
            standing = [o for j, o in enumerate(agents) if j != i and (not o.active or j in yielding)]
            ahead = _guide_nodes(agent, world.settings.lookahead)
            next_at_risk = bool(ahead) and (
                any(model.agents_collide(*ahead[0], o.cell, o.heading) for o in standing)
                or any(model.agents_collide(*ahead[0], *place) for o in moving for place in _places(o)))
            blocked_ahead = any(model.agents_collide(*node, o.cell, o.heading) for node in ahead for o in standing) \
                or any(self._conflict(model, agent, o) for o in moving)
            replan = next_at_risk or (blocked_ahead and not agent.replan_failed)
            actions[name] = REPLAN if replan else MOVE
        return actions

    def _conflict(self, model, agent, other) -> bool:
        """One of the agent's next ``horizon`` guide nodes meets the other at its cell or next node."""
        return any(model.agents_collide(*node, *place)
                   for node in _guide_nodes(agent, self.horizon) for place in _places(other))


def _guide_nodes(agent, count: int) -> list[tuple[tuple[int, int], int]]:
    """The next ``count`` guide nodes with the headings of their steps."""
    last = min(len(agent.path) - 1, agent.k + count)
    return [(agent.path.cell(k), int(agent.path.headings[k])) for k in range(agent.k + 1, last + 1)]


def _places(agent) -> list[tuple[tuple[int, int], int]]:
    """Where an agent may be after this tick: its cell, and its next node if it can move."""
    places = [(agent.cell, agent.heading)]
    if agent.active and agent.next_node is not None:
        places.append((agent.next_node, int(agent.path.headings[agent.k + 1])))
    return places
