"""Classic controllers: follow, the paper's D* Lite baseline, rules, random.

Each runs under the settings its registration gives (docs/model.md#controllers-and-their-settings).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..env.actions import BACK, MOVE, REPLAN, WAIT
from ..env.view import PRIORITIES
from .base import Controller

HORIZON = 3  # guide nodes the D* Lite baseline looks ahead for a conflict (tuned, see DStarController)


class FollowController(Controller):
    """Always Move along the guide path: shows the conflicts of the guide paths."""

    name = "follow"

    def reset(self, env, seed):
        """Nothing to reset."""

    def act(self, env, observations, infos):
        """Move for everyone (the environment makes it Wait where Move is impossible)."""
        return {a: MOVE for a in env.agents}


class RulesController(Controller):
    """The rule mask, then the first allowed of Move, Wait, Replan, Back."""

    name = "rules"
    preference = (MOVE, WAIT, REPLAN, BACK)

    def reset(self, env, seed):
        """Nothing to reset."""

    def act(self, env, observations, infos):
        """The first allowed action in order of preference."""
        return {a: next(u for u in self.preference if observations[a]["action_mask"][u]) for a in env.agents}


class RandomController(Controller):
    """Uniform over the mask, from a seeded generator."""

    name = "random"

    def __init__(self):
        self.rng = np.random.default_rng(0)

    def reset(self, env, seed):
        """Reseed: the same seed gives the same episode."""
        self.rng = np.random.default_rng(seed)

    def act(self, env, observations, infos):
        """An allowed action, uniformly."""
        return {a: int(self.rng.choice(np.flatnonzero(observations[a]["action_mask"]))) for a in env.agents}


class DStarController(Controller):
    """The paper's D* Lite baseline at its best (docs/model.md#the-d-lite-baseline).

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

    ``priority="progress"`` lets the agent farther from its goal go first instead (see
    :data:`PRIORITIES`). ``horizon = 3`` was chosen on ``airport-train`` and 40 generated
    validation cases (seed 100), never on ``airport-test``: with 1 (the risk of the next node
    only) it solved 11 of 20 and 20 of 40 there; with 3, 20 of 20 and 40 of 40.
    """

    name = "dstar"

    def __init__(self, horizon: int = HORIZON, priority: str = "index"):
        if horizon < 1:
            raise ValueError(f"the D* Lite baseline's horizon must be at least 1, got {horizon}")
        if priority not in PRIORITIES:
            raise ValueError(f"the D* Lite baseline's priority is one of {', '.join(PRIORITIES)}, not {priority!r}")
        self.horizon, self.priority = horizon, priority

    def reset(self, env, seed):
        """Nothing to reset."""

    def act(self, env, observations, infos):
        """Move, Wait (yield) or Replan for every agent, from the environment's risk probes."""
        view = env.view()
        if self.horizon > view.lookahead:
            raise ValueError(f"the D* Lite baseline looks {self.horizon} nodes ahead, the environment's "
                             f"risk probes only {view.lookahead}")
        active, failed = view.active, view.replan_failed
        near, next_node = np.uint64((1 << self.horizon) - 1), np.uint64(1)
        # conflict[i, j]: one of i's next `horizon` guide nodes meets j at its cell or next node.
        conflict = ((view.at_cell | view.at_next) & near) != 0
        conflict &= active[:, None] & active[None, :]
        first, second = np.nonzero(np.triu(conflict | conflict.T, 1))
        order = view.progress_rank if self.priority == "progress" else np.arange(len(active))
        first_yields = (failed[first] & ~failed[second]) | ((failed[first] == failed[second]) &
                                                            (order[first] > order[second]))
        yielding = np.zeros(len(active), bool)
        yielding[np.where(first_yields, first, second)] = True
        # Standing agents (stopped, or yielding this tick) are judged at their cells anywhere
        # within the look-ahead; moving ones at their cells and next nodes, within the horizon.
        standing, moving = ~active | yielding, active & ~yielding
        next_at_risk = (((view.at_cell & next_node) != 0) & standing[None, :]).any(axis=1) | \
            ((((view.at_cell | view.at_next) & next_node) != 0) & moving[None, :]).any(axis=1)
        blocked_ahead = ((view.at_cell != 0) & standing[None, :]).any(axis=1) | \
            (conflict & moving[None, :]).any(axis=1)
        replan = next_at_risk | (blocked_ahead & ~failed)
        chosen = np.where(~active | yielding, WAIT, np.where(replan, REPLAN, MOVE))
        return {name: int(chosen[i]) for i, name in enumerate(env.agents)}


def dstar_expert(priority: str = "index") -> Callable[..., np.ndarray]:
    """The DAgger expert of ``mappohr train --set imitation=W``: a function of an environment
    giving the D* Lite baseline's action for every agent (docs/model.md#the-d-lite-baseline), with
    ``priority`` deciding who yields, in MAPPOHR's own action space and a function of the tick
    alone, so that it can label any state the learner reaches. An object, not a closure, so that
    rollout workers can be sent it."""
    return DStarLabels(DStarController(priority=priority))


@dataclass
class DStarLabels:
    """D* Lite's action for every agent of an environment (see :func:`dstar_expert`)."""

    controller: "DStarController"

    def __call__(self, env) -> np.ndarray:
        chosen = self.controller.act(env, None, None)
        return np.array([chosen.get(a, WAIT) for a in env.possible_agents], dtype=np.int64)
