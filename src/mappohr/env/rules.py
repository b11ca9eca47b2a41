"""The action mask: validity, then the paper's domain rules, step by step in order.

See docs/model.md#rules-and-the-action-mask.

Each step can only remove actions; an empty result becomes {Wait}. Building a mask changes
nothing: what the rules remember (rule 2's once-only Replan, the decision count and the cap) is
updated by the world when the tick is executed.

0. Validity (always): an agent at its goal, collided or out of decisions has only Wait; no Back
   without history, when the Back move is invalid or at risk; no Move past the end of the
   path; grid moves must be valid moves.
2. When every other agent is at its goal and my remaining guide path is longer than the static
   shortest distance from my cell, Replan, once, and skip steps 3 to 6.
3. No risk along the next n guide nodes: only Move.
4. Risk at the next node: no Move.
5. After a Back: no Back.
6. Every other unfinished agent that can still move Waited on the previous tick: no Wait, no Back.

A tick is a *decision* for an agent when its mask leaves two or more actions.
"""

from __future__ import annotations

import numpy as np

from .world import BACK, MOVE, REPLAN, WAIT, World


def validity_masks(world: World) -> np.ndarray:
    """(N, A) int8: step 0 alone, the actions that are possible at all, for every agent."""
    count, active = len(world.agents), world.active
    masks = np.zeros((count, world.n_actions), dtype=np.int8)
    if world.settings.mode == "grid":
        masks[:, :-1] = world.grid_moves_valid() & active[:, None]
        masks[:, -1] = 1
        return masks
    masks[:, WAIT] = 1
    masks[:, MOVE] = active & (world.k + 1 < world.path_len)
    masks[:, BACK] = active & world.backs_valid() & ~world.back_risk
    masks[:, REPLAN] = active
    return masks


def rule_masks(world: World) -> np.ndarray:
    """(N, A) int8: steps 0 to 6 for every agent (guided mode; in grid mode the rules have no
    actions to act on)."""
    masks = validity_masks(world)
    if world.settings.mode != "guided":
        return masks
    active, team = world.active, world.team()
    # Step 2: alone on the field, take the shortest way, once (and skip steps 3 to 6).
    alone = world.alone_off_the_shortest_ways(team)
    ruled = active & ~alone
    risks = world.guide_risk
    # Step 3: nothing ahead within n nodes: follow the guide (past the goal the probes are False).
    free = ruled & ~risks.any(axis=1)
    masks[free, WAIT] = masks[free, BACK] = masks[free, REPLAN] = 0
    # Step 4: a risk at the next node forbids Move.
    masks[ruled & risks[:, 0], MOVE] = 0
    # Step 5: no second Back in a row.
    masks[ruled & (world.last_action == BACK), BACK] = 0
    # Step 6: if everyone else who could move waited, do not wait (or back) too.
    movers = team.active - active
    waited = team.active_waited - (active & (world.last_action == WAIT))
    idle_others = ruled & (movers > 0) & (waited == movers)
    masks[idle_others, WAIT] = masks[idle_others, BACK] = 0
    masks[ruled & ~masks.any(axis=1), WAIT] = 1
    masks[alone] = 0
    masks[alone, REPLAN] = 1  # an active agent may always Replan
    return masks


def action_masks(world: World) -> np.ndarray:
    """(N, A) int8: every agent's mask under the world's settings (a capped agent has only Wait)."""
    return rule_masks(world) if world.settings.rule_mask else validity_masks(world)
