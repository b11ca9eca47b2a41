"""Collision risk, the one test behind the observation, the rules, the rule rewards and the
D* Lite baseline (docs/model.md#collision-risk): ``risk(a, k)`` is true when agent a, at its guide node k at the
heading of that step, fails the grid test against another agent placed at its current cell or
at its own next guide node.

The end-of-tick collision test (:func:`collisions`) is here too: the same offset-table
look-up, compiled for the same reason.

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
def _hit(table, reach, h, other_h, dx, dy):
    return -reach <= dx <= reach and -reach <= dy <= reach and table[h, other_h, dy + reach, dx + reach]


@numba.njit(cache=True, inline="always")
def _off_map(cspace, x, y, h):
    return not (0 <= x < cspace.shape[2] and 0 <= y < cspace.shape[1]) or cspace[h, y, x]


@numba.njit(cache=True)
def probe_all(table, reach, cspace, pos, head, nxt, has_next, probes, counts, back, has_back, lookahead,
              at_cell, at_next, guide_risk, updown, back_risk):
    """Fill, for every agent i:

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
    count = pos.shape[0]
    near = np.empty(count, np.int64)
    for i in range(count):
        for k in range(probes.shape[1]):
            guide_risk[i, k] = False
        for j in range(count):
            at_cell[i, j], at_next[i, j] = np.uint64(0), np.uint64(0)
        if counts[i] > 0:
            _guide_probes(table, reach, i, pos, head, nxt, has_next, probes, counts[i], near,
                          at_cell, at_next, guide_risk)
        x, y, h = pos[i, 0], pos[i, 1], head[i]
        found = _near_box(pos, i, x, x, y - lookahead, y + lookahead, reach, near)
        for k in range(lookahead):
            for side in range(2):
                cy = y - (k + 1) if side == 0 else y + (k + 1)
                blocked = _off_map(cspace, x, cy, h)
                for m in range(found):
                    if blocked:
                        break
                    j = near[m]
                    blocked = _hit(table, reach, h, head[j], pos[j, 0] - x, pos[j, 1] - cy)
                updown[i, side * lookahead + k] = blocked
        back_risk[i] = False
        if has_back[i]:
            bx, by = back[i, 0], back[i, 1]
            for j in range(count):
                if j != i and (_hit(table, reach, h, head[j], pos[j, 0] - bx, pos[j, 1] - by) or (
                        has_next[j] and _hit(table, reach, h, nxt[j, 2], nxt[j, 0] - bx, nxt[j, 1] - by))):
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
def _guide_probes(table, reach, i, pos, head, nxt, has_next, probes, count, near, at_cell, at_next, guide_risk):
    """The guide-node part of :func:`probe_all` for agent i (``count`` probes)."""
    x0, x1, y0, y1 = probes[i, 0, 0], probes[i, 0, 0], probes[i, 0, 1], probes[i, 0, 1]
    for k in range(1, count):
        x0, x1 = min(x0, probes[i, k, 0]), max(x1, probes[i, k, 0])
        y0, y1 = min(y0, probes[i, k, 1]), max(y1, probes[i, k, 1])
    found = _near_box(pos, i, x0, x1, y0, y1, reach + 1, near)  # + 1: a next node is one step away
    for m in range(found):
        j = near[m]
        cell_bits, next_bits = np.uint64(0), np.uint64(0)
        for k in range(count):
            x, y, h = probes[i, k, 0], probes[i, k, 1], probes[i, k, 2]
            bit = np.uint64(1) << np.uint64(k)
            if _hit(table, reach, h, head[j], pos[j, 0] - x, pos[j, 1] - y):
                cell_bits |= bit
                guide_risk[i, k] = True
            if has_next[j] and _hit(table, reach, h, nxt[j, 2], nxt[j, 0] - x, nxt[j, 1] - y):
                next_bits |= bit
                guide_risk[i, k] = True
        at_cell[i, j], at_next[i, j] = cell_bits, next_bits


@numba.njit(cache=True)
def collisions(table, reach, pos, head, previous, hit):
    """``hit[i]``: agent i collides at the end of the tick with another agent (grid test at
    their cells and headings), or swapped cells with one (from ``previous``)."""
    count = pos.shape[0]
    for i in range(count):
        hit[i] = False
    for i in range(count):
        for j in range(i + 1, count):
            swap = pos[i, 0] == previous[j, 0] and pos[i, 1] == previous[j, 1] and \
                pos[j, 0] == previous[i, 0] and pos[j, 1] == previous[i, 1] and \
                not (pos[i, 0] == pos[j, 0] and pos[i, 1] == pos[j, 1])
            if swap or _hit(table, reach, head[i], head[j], pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1]):
                hit[i] = hit[j] = True


@numba.njit(cache=True)
def probe_world(table, reach, cspace, guided, lookahead, cells, headings, k, path_cells, path_headings, path_len,
                active, history_cells, history_len, pos, head, nxt, has_next, probes, counts, back, has_back,
                at_cell, at_next, guide_risk, updown, back_risk, pair_risk):
    """Gather the probe inputs from the world's arrays (each agent's next ``lookahead`` guide
    nodes, its next node if it can move there, its Back target), run :func:`probe_all`, and
    fill ``pair_risk[i, j]``: i's next step (if it can take one) meets j at j's cell or next node."""
    count = cells.shape[0]
    for i in range(count):
        pos[i, 0], pos[i, 1], head[i] = cells[i, 0], cells[i, 1], headings[i]
        counts[i] = min(lookahead, path_len[i] - 1 - k[i]) if guided else 0  # grid mode: no guide probes
        for m in range(counts[i]):
            node = k[i] + 1 + m
            probes[i, m, 0], probes[i, m, 1], probes[i, m, 2] = path_cells[i, node, 0], path_cells[i, node, 1], \
                path_headings[i, node]
        has_next[i] = counts[i] > 0 and active[i]
        if has_next[i]:
            nxt[i, 0], nxt[i, 1], nxt[i, 2] = probes[i, 0, 0], probes[i, 0, 1], probes[i, 0, 2]
        has_back[i] = history_len[i] > 0
        if has_back[i]:
            back[i, 0], back[i, 1] = history_cells[i, history_len[i] - 1, 0], history_cells[i, history_len[i] - 1, 1]
        back[i, 2] = headings[i]
    probe_all(table, reach, cspace, pos, head, nxt, has_next, probes, counts, back, has_back, lookahead,
              at_cell, at_next, guide_risk, updown, back_risk)
    for i in range(count):
        for j in range(count):
            pair_risk[i, j] = has_next[i] and ((at_cell[i, j] | at_next[i, j]) & np.uint64(1)) != 0
