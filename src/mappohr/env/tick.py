"""The compiled halves of a tick (docs/model.md#actions, #collision-model, #rewards).

:meth:`World.step` runs :func:`begin_tick` (forbidden actions become Wait; what the rules and
the rule rewards judge on the state the actions were chosen in), then the Replans in Python
(D* Lite), then :func:`finish_tick` (moves, Backs, collisions, arrivals, the cap, the record,
the base rewards, and last the risk probes of :mod:`.risk`). One compiled call per half,
whatever the number of agents: a tick of two aircraft is then a handful of calls, not hundreds
of small numpy operations, and a tick of 64 agents has no Python loop over them.

Both take the world's records (:mod:`.state`) as one :class:`.state.WorldArrays` and change
them in place; the world owns them.
"""

from __future__ import annotations

import numba
import numpy as np

from ..geometry import STEPS
from .actions import BACK, MOVE, REPLAN, WAIT
from .rewards import base_rewards
from .risk import probe_world

LENGTH_TOLERANCE = 1e-9  # a guide path this much longer than the shortest way is the shortest way


@numba.njit(cache=True)
def begin_tick(world, actions, masks):
    """Fill the buffers' ``executed`` / ``forbidden`` (a masked or unknown action becomes the
    rules' ``wait``) and ``left`` (each agent's L: guided, its guide path ahead; grid, its static
    cost-to-go, 1 where there is no way home); mark rule 2's once-only Replan; count the
    decisions (masks with two or more actions). ``counts`` receives, over the agents able to
    move: [all Wait, all Replan, ordered pairs at risk of each other where one Moves or Backs
    and the other Replans], and ``counts[5]`` the number of Replans executed."""
    rules, agents, guides, buffers = world.rules, world.agents, world.guides, world.buffers
    n_actions, wait, guided, rule_mask = rules.n_actions, rules.wait, rules.guided, rules.rule_mask
    cells, k, arrived, collided, capped = agents.cells, agents.k, agents.arrived, agents.collided, agents.capped
    replanned_alone, decisions = agents.replanned_alone, agents.decisions
    path_len, path_cumulative, cost_stack = guides.length, guides.cumulative, world.tables.costs
    pair_risk = world.risks.pair_risk
    executed, forbidden, left, counts = buffers.executed, buffers.forbidden, buffers.left, buffers.counts
    count = actions.shape[0]
    arrived_total = 0
    for i in range(count):
        a = actions[i]
        ok = 0 <= a < n_actions and masks[i, a] != 0
        forbidden[i] = not ok
        executed[i] = a if ok else wait
        x, y = cells[i, 0], cells[i, 1]
        if guided:
            left[i] = path_cumulative[i, path_len[i] - 1] - path_cumulative[i, k[i]]
        else:
            value = cost_stack[i, y, x]
            left[i] = value if np.isfinite(value) else 1.0
        arrived_total += arrived[i]
        allowed = 0
        for u in range(masks.shape[1]):
            allowed += masks[i, u]
        if allowed >= 2:
            decisions[i] += 1
    all_wait, all_replan, unfinished, pairs = True, True, 0, 0
    for i in range(count):
        if arrived[i] or collided[i] or capped[i]:
            continue
        unfinished += 1
        all_wait &= executed[i] == WAIT
        all_replan &= executed[i] == REPLAN
        if executed[i] == MOVE or executed[i] == BACK:
            for j in range(count):
                if executed[j] == REPLAN and not (arrived[j] or collided[j] or capped[j]) and \
                        (pair_risk[i, j] or pair_risk[j, i]):
                    pairs += 1
        # Rule 2: alone on the field and off the shortest way; a Replan now is that Replan.
        if rule_mask and guided and executed[i] == REPLAN and not replanned_alone[i] and \
                arrived_total - arrived[i] == count - 1:
            remaining = path_cumulative[i, path_len[i] - 1] - path_cumulative[i, k[i]]
            if remaining > cost_stack[i, cells[i, 1], cells[i, 0]] + LENGTH_TOLERANCE:
                replanned_alone[i] = True
    counts[0] = unfinished > 0 and all_wait
    counts[1] = unfinished > 0 and all_replan
    counts[2] = pairs
    counts[5] = 0
    for i in range(count):
        counts[5] += executed[i] == REPLAN


@numba.njit(cache=True)
def finish_tick(world, tick):
    """Execute every Move, Back and grid move (Replans are done), then flag this tick's
    collisions (grid test or swap) and arrivals, apply the cap, write the record of ``tick``.
    The history and path rows must have room for one more entry (the world sees to it).
    Then ``active``, ``last_action`` := ``executed``, and the buffers' ``summary`` = [arrived
    and not collided, collided, active] over the agents, ``counts[3:5]`` = this tick's
    collisions and arrivals, and the base rewards; last, the risk probes of the new state."""
    _move(world)
    _judge(world, tick)
    rules, b = world.rules, world.buffers
    base_rewards(rules.paper_rewards, rules.collision_reward, rules.arrival_reward, b.before, b.arrived_before, b.left,
                 world.agents.cells, b.collided_now, b.arrived_now, b.terms, b.base)
    probe_world(world)


@numba.njit(cache=True)
def _move(world):
    """The moves of :func:`finish_tick`: every Move, Back and grid move, from the buffers' ``executed``."""
    rules, tables, agents, history, guides, b = world.rules, world.tables, world.agents, world.history, \
        world.guides, world.buffers
    executed, guided, n_actions, grid_headings = b.executed, rules.guided, rules.n_actions, tables.grid_headings
    cells, headings, k, replan_failed, arrived = agents.cells, agents.headings, agents.k, agents.replan_failed, \
        agents.arrived
    path_cells, path_headings = guides.cells, guides.headings
    before, arrived_before = b.before, b.arrived_before
    count = executed.shape[0]
    for i in range(count):
        before[i, 0], before[i, 1] = cells[i, 0], cells[i, 1]
        arrived_before[i] = arrived[i]
    for i in range(count):
        a = executed[i]
        if guided:
            if a == MOVE:
                _push(history, cells, i)
                node = k[i] + 1
                cells[i, 0], cells[i, 1], headings[i] = path_cells[i, node, 0], path_cells[i, node, 1], path_headings[i, node]
                k[i], replan_failed[i] = node, False
            elif a == BACK:
                _back(i, cells, k, guides, history)
                replan_failed[i] = False
        elif a < n_actions - 1:
            h = grid_headings[a]
            _push(history, cells, i)
            cells[i, 0] += STEPS[h, 0]
            cells[i, 1] += STEPS[h, 1]
            headings[i], replan_failed[i] = h, False


@numba.njit(cache=True)
def _judge(world, tick):
    """The rest of :func:`finish_tick` but the rewards and the probes: collisions, arrivals, the
    cap, the record of ``tick``, the flags and the counts."""
    rules, agents, guides, trail, b = world.rules, world.agents, world.guides, world.trail, world.buffers
    guided, cap, executed = rules.guided, rules.cap, b.executed
    cells, headings, k, goals = agents.cells, agents.headings, agents.k, agents.goals
    arrived, collided, capped, decisions, active = agents.arrived, agents.collided, agents.capped, agents.decisions, \
        agents.active
    path_len = guides.length
    arrival_tick, travelled, waiting = trail.arrival_tick, trail.travelled, trail.waiting
    trail_cells, trail_headings, trail_actions = trail.cells, trail.headings, trail.actions
    before, arrived_before, collided_now, arrived_now = b.before, b.arrived_before, b.collided_now, b.arrived_now
    summary, counts = b.summary, b.counts
    count = executed.shape[0]
    _collisions(world.tables, cells, headings, before, collided, collided_now)
    for i in range(count):
        at_end = cells[i, 0] == goals[i, 0] and cells[i, 1] == goals[i, 1] and (not guided or k[i] == path_len[i] - 1)
        arrived_now[i] = at_end and not arrived[i] and not collided[i]
        if arrived_now[i]:
            arrived[i], arrival_tick[i] = True, tick
        # The cap's last decision is executed; from the next tick on the agent only Waits.
        if cap >= 0 and not (arrived[i] or collided[i] or capped[i]) and decisions[i] >= cap:
            capped[i] = True
        dx, dy = cells[i, 0] - before[i, 0], cells[i, 1] - before[i, 1]
        travelled[i] += np.sqrt(dx * dx + dy * dy)
        if not arrived_before[i] and dx == 0 and dy == 0:
            waiting[i] += 1
        trail_cells[tick, i, 0], trail_cells[tick, i, 1], trail_headings[tick, i] = cells[i, 0], cells[i, 1], headings[i]
        trail_actions[tick - 1, i] = executed[i]
    summary[0], summary[1], summary[2], counts[3], counts[4] = 0, 0, 0, 0, 0
    for i in range(count):
        active[i] = not (arrived[i] or collided[i] or capped[i])
        summary[0] += arrived[i] and not collided[i]
        summary[1] += collided[i]
        summary[2] += active[i]
        counts[3] += collided_now[i]
        counts[4] += arrived_now[i]
        agents.last_action[i] = executed[i]


@numba.njit(cache=True, inline="always")
def _push(history, cells, i):
    """Agent i's cell onto its history stack."""
    history_cells, history_len = history.cells, history.length
    history_cells[i, history_len[i], 0], history_cells[i, history_len[i], 1] = cells[i, 0], cells[i, 1]
    history_len[i] += 1


@numba.njit(cache=True)
def _back(i, cells, k, guides, history):
    """Pop the history and reverse into that cell, keeping the heading; the cell left goes back
    on the front of the guide path (or the path's previous node is that cell already)."""
    path_cells, path_headings, path_cumulative, path_len = guides.cells, guides.headings, guides.cumulative, \
        guides.length
    history_cells, history_len = history.cells, history.length
    history_len[i] -= 1
    tx, ty = history_cells[i, history_len[i], 0], history_cells[i, history_len[i], 1]
    cells[i, 0], cells[i, 1] = tx, ty
    node = k[i]
    if node > 0 and path_cells[i, node - 1, 0] == tx and path_cells[i, node - 1, 1] == ty:
        k[i] = node - 1
        return
    # The new path: the target, then the old one from node k on.
    tail = path_cells[i, node:path_len[i]].copy()
    size = tail.shape[0] + 1
    path_cells[i, 0, 0], path_cells[i, 0, 1] = tx, ty
    path_headings[i, 0], path_cumulative[i, 0] = -1, 0.0
    for m in range(1, size):
        # Cell by cell: a slice assignment would compile numba's shape-error formatting (~5 s).
        path_cells[i, m, 0], path_cells[i, m, 1] = tail[m - 1, 0], tail[m - 1, 1]
        dx, dy = path_cells[i, m, 0] - path_cells[i, m - 1, 0], path_cells[i, m, 1] - path_cells[i, m - 1, 1]
        for h in range(8):
            if STEPS[h, 0] == dx and STEPS[h, 1] == dy:
                path_headings[i, m] = h
        path_cumulative[i, m] = path_cumulative[i, m - 1] + np.hypot(dx, dy)
    path_len[i], k[i] = size, 0


@numba.njit(cache=True)
def _collisions(tables, pos, head, previous, collided, collided_now):
    """``collided_now[i]``: agent i collides for the first time at the end of the tick with
    another agent (grid test at their cells and headings) or swapped cells with one; it is then
    flagged ``collided``."""
    table, reach, kind8 = tables.table, tables.reach, tables.kind8
    count = pos.shape[0]
    for i in range(count):
        collided_now[i] = False
    for i in range(count):
        for j in range(i + 1, count):
            dx, dy = pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1]
            swap = pos[i, 0] == previous[j, 0] and pos[i, 1] == previous[j, 1] and \
                pos[j, 0] == previous[i, 0] and pos[j, 1] == previous[i, 1] and not (dx == 0 and dy == 0)
            if swap or (-reach <= dx <= reach and -reach <= dy <= reach and
                        table[kind8[i] + head[i], kind8[j] + head[j], dy + reach, dx + reach]):
                collided_now[i] = collided_now[j] = True
    for i in range(count):
        collided_now[i] = collided_now[i] and not collided[i]
        collided[i] = collided[i] or collided_now[i]
