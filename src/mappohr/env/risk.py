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


@numba.njit(cache=True)
def _against_others(table, reach, i, x, y, h, pos, head):
    """Whether agent i at (x, y, h) collides with another agent at its current cell."""
    for j in range(pos.shape[0]):
        if j != i and _hit(table, reach, h, head[j], pos[j, 0] - x, pos[j, 1] - y):
            return True
    return False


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
    """
    count = pos.shape[0]
    for i in range(count):
        for k in range(probes.shape[1]):
            guide_risk[i, k] = False
        for j in range(count):
            cell_bits, next_bits = np.uint64(0), np.uint64(0)
            if j != i:
                for k in range(counts[i]):
                    x, y, h = probes[i, k, 0], probes[i, k, 1], probes[i, k, 2]
                    bit = np.uint64(1) << np.uint64(k)
                    if _hit(table, reach, h, head[j], pos[j, 0] - x, pos[j, 1] - y):
                        cell_bits |= bit
                        guide_risk[i, k] = True
                    if has_next[j] and _hit(table, reach, h, nxt[j, 2], nxt[j, 0] - x, nxt[j, 1] - y):
                        next_bits |= bit
                        guide_risk[i, k] = True
            at_cell[i, j], at_next[i, j] = cell_bits, next_bits
        x, y, h = pos[i, 0], pos[i, 1], head[i]
        for k in range(lookahead):
            for side in range(2):
                cy = y - (k + 1) if side == 0 else y + (k + 1)
                updown[i, side * lookahead + k] = _off_map(cspace, x, cy, h) or \
                    _against_others(table, reach, i, x, cy, h, pos, head)
        back_risk[i] = False
        if has_back[i]:
            bx, by = back[i, 0], back[i, 1]
            for j in range(count):
                if j != i and (_hit(table, reach, h, head[j], pos[j, 0] - bx, pos[j, 1] - by) or (
                        has_next[j] and _hit(table, reach, h, nxt[j, 2], nxt[j, 0] - bx, nxt[j, 1] - by))):
                    back_risk[i] = True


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
