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

from .world import BACK, MOVE, REPLAN, WAIT, Team, World


def validity_mask(world: World, i: int) -> np.ndarray:
    """Step 0 alone: the actions that are possible at all."""
    agent = world.agents[i]
    mask = np.zeros(world.n_actions, dtype=np.int8)
    wait = WAIT if world.settings.mode == "guided" else world.n_actions - 1
    mask[wait] = 1
    if not agent.active:
        return mask
    if world.settings.mode == "grid":
        for move in range(world.n_actions - 1):
            mask[move] = world.grid_move_valid(i, move)
        return mask
    mask[MOVE] = agent.next_node is not None
    mask[BACK] = world.back_valid(i) and not world.back_risk[i]
    mask[REPLAN] = 1
    return mask


def rule_mask(world: World, i: int, team: Team | None = None) -> np.ndarray:
    """Steps 0 to 6 (guided mode; in grid mode the rules have no actions to act on). ``team``
    is ``world.team()``, passed in when masks are built for every agent at once."""
    mask = validity_mask(world, i)
    agent = world.agents[i]
    if world.settings.mode != "guided" or not agent.active:
        return mask
    team = team or world.team()
    # Step 2: alone on the field, take the shortest way, once.
    if world.alone_off_the_shortest_way(i, team):
        return _only(mask, REPLAN)
    # Step 3: nothing ahead within n nodes: follow the guide.
    risks = world.guide_risk[i]
    if not risks.any():  # past the goal the probes are False
        mask = _only(mask, MOVE)
    # Step 4: a risk at the next node forbids Move.
    if risks[0]:
        mask[MOVE] = 0
    # Step 5: no second Back in a row.
    if agent.last_action == BACK:
        mask[BACK] = 0
    # Step 6: if everyone else who could move waited, do not wait (or back) too.
    if team.others_all_waited(agent):
        mask[WAIT] = mask[BACK] = 0
    if not mask.any():
        mask[WAIT] = 1
    return mask


def _only(mask: np.ndarray, action: int) -> np.ndarray:
    out = np.zeros_like(mask)
    out[action] = mask[action]
    return out


def action_masks(world: World) -> np.ndarray:
    """(N, A) int8: every agent's mask under the world's settings (a capped agent has only Wait)."""
    if not world.settings.rule_mask:
        return np.stack([validity_mask(world, i) for i in range(len(world.agents))])
    team = world.team()
    return np.stack([rule_mask(world, i, team) for i in range(len(world.agents))])
