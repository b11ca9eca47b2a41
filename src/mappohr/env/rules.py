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

import numba
import numpy as np

from ..geometry import STEPS
from .tick import LENGTH_TOLERANCE
from .world import BACK, MOVE, REPLAN, WAIT, World


def action_masks(world: World) -> np.ndarray:
    """(N, A) int8: every agent's mask under the world's settings (a capped agent has only Wait),
    in one compiled pass over the agents."""
    out = np.zeros((len(world.agents), world.n_actions), dtype=np.int8)
    _masks(world.arrays, out)
    return out


@numba.njit(cache=True)
def _masks(world, out):
    """Steps 0 (validity) to 6 for every agent, into ``out`` (zeros on entry)."""
    agents, history, guides, tables = world.agents, world.history, world.guides, world.tables
    guided, rule_mask = world.rules.guided, world.rules.rule_mask
    arrived, collided, capped, cells, headings, k = agents.arrived, agents.collided, agents.capped, agents.cells, \
        agents.headings, agents.k
    replanned_alone, last_action = agents.replanned_alone, agents.last_action
    history_cells, history_len, path_len, path_cumulative = history.cells, history.length, guides.length, \
        guides.cumulative
    static_edges, grid_headings, cost_stack, kind8 = tables.static_edges, tables.grid_headings, tables.costs, \
        tables.kind8
    back_risk, guide_risk = world.risks.back_risk, world.risks.guide_risk
    count, n_actions = out.shape
    arrived_total, active_total, active_waited = 0, 0, 0
    for i in range(count):
        arrived_total += arrived[i]
        if not (arrived[i] or collided[i] or capped[i]):
            active_total += 1
            active_waited += last_action[i] == WAIT
    for i in range(count):
        active = not (arrived[i] or collided[i] or capped[i])
        x, y, h = cells[i, 0], cells[i, 1], headings[i]
        if not guided:
            out[i, n_actions - 1] = 1
            if active:
                for m in range(n_actions - 1):
                    out[i, m] = static_edges[y, x, kind8[i] + grid_headings[m]]
            continue
        out[i, WAIT] = 1
        if not active:
            continue
        # Step 0: Move while the path goes on; Back into the history's top cell, exactly against
        # the heading (the forward move from there valid), not at risk; Replan always.
        out[i, MOVE] = k[i] + 1 < path_len[i]
        if history_len[i] > 0 and not back_risk[i]:
            tx, ty = history_cells[i, history_len[i] - 1, 0], history_cells[i, history_len[i] - 1, 1]
            out[i, BACK] = tx - x == -STEPS[h, 0] and ty - y == -STEPS[h, 1] and static_edges[ty, tx, kind8[i] + h]
        out[i, REPLAN] = 1
        if not rule_mask:
            continue
        # Step 2: alone on the field, take the shortest way, once (and skip steps 3 to 6).
        remaining = path_cumulative[i, path_len[i] - 1] - path_cumulative[i, k[i]]
        if not replanned_alone[i] and arrived_total - arrived[i] == count - 1 and \
                remaining > cost_stack[i, y, x] + LENGTH_TOLERANCE:
            out[i, MOVE] = out[i, WAIT] = out[i, BACK] = 0
            continue
        # Step 3: nothing ahead within n nodes: follow the guide (past the goal the probes are False).
        at_risk = False
        for m in range(guide_risk.shape[1]):
            at_risk |= guide_risk[i, m]
        if not at_risk:
            out[i, WAIT] = out[i, BACK] = out[i, REPLAN] = 0
        # Step 4: a risk at the next node forbids Move.
        if guide_risk[i, 0]:
            out[i, MOVE] = 0
        # Step 5: no second Back in a row.
        if last_action[i] == BACK:
            out[i, BACK] = 0
        # Step 6: if everyone else who could move waited, do not wait (or back) too.
        movers, waited = active_total - 1, active_waited - (last_action[i] == WAIT)
        if movers > 0 and waited == movers:
            out[i, WAIT] = out[i, BACK] = 0
        if out[i, MOVE] + out[i, WAIT] + out[i, BACK] + out[i, REPLAN] == 0:
            out[i, WAIT] = 1
