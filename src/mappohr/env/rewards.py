"""The rewards of one tick (docs/model.md, "Rewards"): a function of what happened in it.

Per agent: ``-1/L`` (the paper's preset) or ``-(step length)``, ``-1`` idle (the ``metric``
preset) for every tick before its final arrival, the collision penalty once, the arrival bonus
once; the team reward is their mean over the agents, plus the rule rewards, which are judged
on the state the actions were chosen in.
"""

from __future__ import annotations

import numpy as np

from .actions import BACK, MOVE, REPLAN, WAIT
from .settings import RewardSettings


def base_rewards(reward: RewardSettings, before: np.ndarray, arrived_before: np.ndarray, left: np.ndarray,
                 after: np.ndarray, collided_now: np.ndarray, arrived_now: np.ndarray) -> tuple[np.ndarray, dict]:
    """(N,) each agent's reward of the tick, and the components averaged over the agents, for logs.

    At the start of the tick agent i was at ``before[i]`` (N, 2), had arrived or not
    (``arrived_before``) and had ``left[i]`` = L to go; ``after`` is its cell at the end;
    ``collided_now`` / ``arrived_now`` (N,) bool flag this tick's collisions and arrivals.
    """
    count = len(before)
    if reward.preset == "paper":
        terms = -1.0 / np.maximum(left, 1.0)
    else:  # "metric": -(step length) for a move, -1 for an idle tick
        step = after - before
        moved = np.sqrt((step * step).sum(axis=1))
        terms = np.where(moved > 0, -moved, -1.0)
    terms = np.where(arrived_before, 0.0, terms)  # arrived before this tick: nothing more
    # The same additions in the same order as term, then penalty, then bonus, agent by agent.
    base = terms + np.where(collided_now, reward.collision, 0.0) + np.where(arrived_now, reward.arrival, 0.0)
    collided, arrived = int(collided_now.sum()), int(arrived_now.sum())
    return base, {"step": sum(terms.tolist()) / count, "collision": reward.collision * collided / count,
                  "arrival": reward.arrival * arrived / count}


def rule_rewards(reward: RewardSettings, executed: list[int], unfinished: np.ndarray,
                 pair_risk: np.ndarray) -> dict:
    """The rule rewards, each given once to the team: every unfinished agent Waits; every one
    Replans; for every ordered pair of unfinished agents at risk of each other (``pair_risk``,
    either way) where one Moves or Backs and the other Replans."""
    executed = np.asarray(executed)
    terms = {"all_wait": 0.0, "all_replan": 0.0, "replan_against_move": 0.0}
    if unfinished.any():
        chosen = executed[unfinished]
        terms["all_wait"] = reward.all_wait if (chosen == WAIT).all() else 0.0
        terms["all_replan"] = reward.all_replan if (chosen == REPLAN).all() else 0.0
    movers = unfinished & ((executed == MOVE) | (executed == BACK))
    replanners = unfinished & (executed == REPLAN)
    if movers.any() and replanners.any():
        pairs = (pair_risk | pair_risk.T) & movers[:, None] & replanners[None, :]
        terms["replan_against_move"] = reward.replan_against_move * int(pairs.sum())
    return terms
