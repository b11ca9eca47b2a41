"""The rewards of one tick (docs/model.md, "Rewards"): a function of what happened in it.

Per agent: ``-1/L`` (the paper's preset) or ``-(step length)``, ``-1`` idle (the ``metric``
preset) for every tick before its final arrival, the collision penalty once, the arrival bonus
once; the team reward is their mean over the agents, plus the rule rewards, which are judged
on the state the actions were chosen in: every unfinished agent Waits; every one Replans; for
every ordered pair of unfinished agents at risk of each other where one Moves or Backs and the
other Replans. What they count is found in the same compiled pass that applies the masks
(:func:`.tick.begin_tick`); :meth:`World.step` pays them.
"""

from __future__ import annotations

import numba
import numpy as np

from .settings import RewardSettings


@numba.njit(cache=True)
def base_rewards(paper, collision, arrival, before, arrived_before, left, after, collided_now, arrived_now,
                 terms, base):
    """Each agent's reward of the tick, ``base[i]``, and its step term, ``terms[i]`` (0 once
    arrived). At the start of the tick agent i was at ``before[i]``, had arrived or not
    (``arrived_before``) and had ``left[i]`` = L to go; ``after`` is its cell at the end;
    ``collided_now`` / ``arrived_now`` flag this tick's collisions and arrivals. ``paper``: the
    paper's ``-1/L``; otherwise the ``metric`` preset, ``-(step length)``, ``-1`` idle."""
    for i in range(before.shape[0]):
        term = 0.0
        if not arrived_before[i]:
            if paper:
                term = -1.0 / max(left[i], 1.0)
            else:
                dx, dy = after[i, 0] - before[i, 0], after[i, 1] - before[i, 1]
                moved = np.sqrt(dx * dx + dy * dy)
                term = -moved if moved > 0 else -1.0
        terms[i] = term
        # The same additions in the same order as term, then penalty, then bonus.
        base[i] = term + (collision if collided_now[i] else 0.0) + (arrival if arrived_now[i] else 0.0)


def components(reward: RewardSettings, terms: np.ndarray, collided: int, arrived: int) -> dict:
    """The reward components averaged over the agents, for logs (``collided`` / ``arrived``:
    this tick's collisions and arrivals)."""
    count = len(terms)
    return {"step": sum(terms.tolist()) / count, "collision": reward.collision * collided / count,
            "arrival": reward.arrival * arrived / count}
