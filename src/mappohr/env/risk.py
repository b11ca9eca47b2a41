"""Collision risk, the one test behind the observation, the rules, the rule rewards and the
D* Lite baseline (docs/model.md#collision-risk): ``risk(a, k)`` is true when agent a, at its guide node k at the
heading of that step, fails the grid test against another agent placed at its current cell or
at its own next guide node.

One compiled call per tick computes every probe of every agent, because the environment must
run at thousands of ticks per second (benchmarks/bench_env.py). The guide probes are kept per
pair of agents, as bit sets over the look-ahead, so that a controller (the D* Lite baseline)
asks the same test about one other agent, or about the next few nodes only, without a loop of
its own.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def hit(table, reach, h, other_h, dx, dy):
    """Whether a placement at heading h collides with one at other_h offset by (dx, dy): the
    grid test (docs/model.md#collision-model), read from the offset table."""
    return -reach <= dx <= reach and -reach <= dy <= reach and table[h, other_h, dy + reach, dx + reach]


@numba.njit(cache=True, inline="always")
def _off_map(cspace, x, y, h):
    return not (0 <= x < cspace.shape[2] and 0 <= y < cspace.shape[1]) or cspace[h, y, x]


@numba.njit(cache=True)
def probe_world(world):
    """Gather the probe inputs from the world's records (each agent's next ``lookahead`` guide
    nodes, its next node if it can move there, its Back target), run :func:`_probe_all`, and
    fill ``risks.pair_risk[i, j]``: i's next step (if it can take one) meets j at j's cell or
    next node."""
    agents, history, guides, risks = world.agents, world.history, world.guides, world.risks
    guided, lookahead = world.rules.guided, world.rules.lookahead
    cells, headings, k, active = agents.cells, agents.headings, agents.k, agents.active
    nxt, has_next, at_cell, at_next, pair_risk = risks.next_nodes, risks.has_next, risks.at_cell, risks.at_next, \
        risks.pair_risk
    count = cells.shape[0]
    probes, counts = np.zeros((count, lookahead, 3), np.int64), np.zeros(count, np.int64)
    back, has_back = np.zeros((count, 3), np.int64), np.zeros(count, np.bool_)
    for i in range(count):
        counts[i] = min(lookahead, guides.length[i] - 1 - k[i]) if guided else 0  # grid mode: no guide probes
        for m in range(counts[i]):
            node = k[i] + 1 + m
            probes[i, m, 0], probes[i, m, 1], probes[i, m, 2] = guides.cells[i, node, 0], guides.cells[i, node, 1], \
                guides.headings[i, node]
        has_next[i] = counts[i] > 0 and active[i]
        if has_next[i]:
            nxt[i, 0], nxt[i, 1], nxt[i, 2] = probes[i, 0, 0], probes[i, 0, 1], probes[i, 0, 2]
        top = history.length[i]
        has_back[i] = top > 0
        if has_back[i]:
            back[i, 0], back[i, 1] = history.cells[i, top - 1, 0], history.cells[i, top - 1, 1]
        back[i, 2] = headings[i]
    _probe_all(world.tables, cells, headings, probes, counts, back, has_back, risks)
    for i in range(count):
        for j in range(count):
            pair_risk[i, j] = has_next[i] and ((at_cell[i, j] | at_next[i, j]) & np.uint64(1)) != 0


@numba.njit(cache=True)
def _probe_all(tables, pos, head, probes, counts, back, has_back, risks):
    """Fill, for every agent i (at ``pos[i]``, ``head[i]``; its next node, if ``risks.has_next[i]``,
    in ``risks.next_nodes``):

    - ``at_cell[i, j]`` / ``at_next[i, j]``: bit k-1 is set when i's guide node k (at the heading
      of that step, k = 1..n) collides with agent j at j's cell / at j's next guide node (j able to
      move); the per-pair form of the risk that controllers read;
    - ``guide_risk[i, k-1]``: ``risk(i, k)``, node k against any other agent, either way;
    - ``updown[i, :n]`` / ``updown[i, n:]``: its footprint at its heading, k cells up (-y) / down
      (+y), collides with the map or with another agent's current raster;
    - ``back_risk[i]``: the Back target, at its heading, collides with another agent at its cell
      or next node.

    A coarse pre-filter first: only the agents within ``reach`` (+ 1 for a next node) of the box
    around i's probes can meet them, so the exact look-ups run for those alone.
    """
    table, reach, cspace, kind8 = tables.table, tables.reach, tables.cspace, tables.kind8
    nxt, has_next, at_cell, at_next = risks.next_nodes, risks.has_next, risks.at_cell, risks.at_next
    guide_risk, updown, back_risk = risks.guide_risk, risks.updown, risks.back_risk
    count, lookahead = pos.shape[0], probes.shape[1]
    near = np.empty(count, np.int64)
    for i in range(count):
        for k in range(probes.shape[1]):
            guide_risk[i, k] = False
        for j in range(count):
            at_cell[i, j], at_next[i, j] = np.uint64(0), np.uint64(0)
        if counts[i] > 0:
            _guide_probes(tables, i, pos, head, probes, counts[i], near, risks)
        x, y, h = pos[i, 0], pos[i, 1], kind8[i] + head[i]  # h: its pose
        found = _near_box(pos, i, x, x, y - lookahead, y + lookahead, reach, near)
        for k in range(lookahead):
            for side in range(2):
                cy = y - (k + 1) if side == 0 else y + (k + 1)
                blocked = _off_map(cspace, x, cy, h)
                for m in range(found):
                    if blocked:
                        break
                    j = near[m]
                    blocked = hit(table, reach, h, kind8[j] + head[j], pos[j, 0] - x, pos[j, 1] - cy)
                updown[i, side * lookahead + k] = blocked
        back_risk[i] = False
        if has_back[i]:
            bx, by = back[i, 0], back[i, 1]
            for j in range(count):
                if j != i and (hit(table, reach, h, kind8[j] + head[j], pos[j, 0] - bx, pos[j, 1] - by) or (
                        has_next[j] and hit(table, reach, h, kind8[j] + nxt[j, 2], nxt[j, 0] - bx, nxt[j, 1] - by))):
                    back_risk[i] = True


@numba.njit(cache=True, inline="always")
def _near_box(pos, i, x0, x1, y0, y1, margin, near):
    """Write into ``near`` the agents other than i whose cell lies within ``margin`` of the box
    [x0, x1] x [y0, y1]; return how many."""
    found = 0
    for j in range(pos.shape[0]):
        if j != i and x0 - margin <= pos[j, 0] <= x1 + margin and y0 - margin <= pos[j, 1] <= y1 + margin:
            near[found] = j
            found += 1
    return found


@numba.njit(cache=True)
def _guide_probes(tables, i, pos, head, probes, count, near, risks):
    """The guide-node part of :func:`_probe_all` for agent i (``count`` probes)."""
    table, reach, kind8 = tables.table, tables.reach, tables.kind8
    nxt, has_next, guide_risk = risks.next_nodes, risks.has_next, risks.guide_risk
    x0, x1, y0, y1 = probes[i, 0, 0], probes[i, 0, 0], probes[i, 0, 1], probes[i, 0, 1]
    for k in range(1, count):
        x0, x1 = min(x0, probes[i, k, 0]), max(x1, probes[i, k, 0])
        y0, y1 = min(y0, probes[i, k, 1]), max(y1, probes[i, k, 1])
    found = _near_box(pos, i, x0, x1, y0, y1, reach + 1, near)  # + 1: a next node is one step away
    for m in range(found):
        j = near[m]
        cell_bits, next_bits = np.uint64(0), np.uint64(0)
        for k in range(count):
            x, y, h = probes[i, k, 0], probes[i, k, 1], kind8[i] + probes[i, k, 2]
            bit = np.uint64(1) << np.uint64(k)
            if hit(table, reach, h, kind8[j] + head[j], pos[j, 0] - x, pos[j, 1] - y):
                cell_bits |= bit
                guide_risk[i, k] = True
            if has_next[j] and hit(table, reach, h, kind8[j] + nxt[j, 2], nxt[j, 0] - x, nxt[j, 1] - y):
                next_bits |= bit
                guide_risk[i, k] = True
        risks.at_cell[i, j], risks.at_next[i, j] = cell_bits, next_bits
