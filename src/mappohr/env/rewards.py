"""The rewards of one tick (docs/model.md, "Rewards"): a function of what happened in it.

Per agent: ``-1/L`` (the paper's preset) or ``-(step length)``, ``-1`` idle (the ``metric``
preset) for every tick before its final arrival, the collision penalty once, the arrival bonus
once; the team reward is their mean over the agents, plus the rule rewards, which are judged
on the state the actions were chosen in.
"""

from __future__ import annotations

import math

import numpy as np

from .actions import BACK, MOVE, REPLAN, WAIT
from .settings import RewardSettings


def base_rewards(reward: RewardSettings, before: list, after: list, collided_now: list[int],
                 arrived_now: list[int]) -> tuple[list[float], dict]:
    """Each agent's reward of the tick and the components, averaged over the agents, for logs.

    ``before[i]`` is (cell, arrived, L) at the start of the tick, ``after[i]`` the cell at its end.
    """
    count = len(before)
    base = [0.0] * count
    step_term = 0.0
    for i, (cell, arrived, left) in enumerate(before):
        if arrived:
            continue  # arrived before this tick: nothing more
        if reward.preset == "paper":
            term = -1.0 / max(left, 1.0)
        else:  # "metric": -(step length) for a move, -1 for an idle tick
            moved = math.dist(cell, after[i])
            term = -moved if moved else -1.0
        base[i] += term
        step_term += term
    for i in collided_now:
        base[i] += reward.collision
    for i in arrived_now:
        base[i] += reward.arrival
    return base, {"step": step_term / count, "collision": reward.collision * len(collided_now) / count,
                  "arrival": reward.arrival * len(arrived_now) / count}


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
