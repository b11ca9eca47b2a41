"""Collision risk, the one test behind the observation, the rules, the rule rewards and the
D* Lite baseline (SPEC 4): ``risk(a, k)`` is true when agent a, at its guide node k at the
heading of that step, fails the grid test against another agent placed at its current cell or
at its own next guide node.

One compiled call per tick computes every probe of every agent, because the environment must
run at thousands of ticks per second (benchmarks/bench_env.py).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def _hit(table, reach, h, other_h, dx, dy):
    return -reach <= dx <= reach and -reach <= dy <= reach and table[h, other_h, dy + reach, dx + reach]


@numba.njit(cache=True)
def _against_others(table, reach, i, x, y, h, pos, head, nxt, has_next, use_next):
    """Whether agent i at (x, y, h) collides with another agent at its cell (or its next node)."""
    for j in range(pos.shape[0]):
        if j == i:
            continue
        if _hit(table, reach, h, head[j], pos[j, 0] - x, pos[j, 1] - y):
            return True
        if use_next and has_next[j] and _hit(table, reach, h, nxt[j, 2], nxt[j, 0] - x, nxt[j, 1] - y):
            return True
    return False


@numba.njit(cache=True, inline="always")
def _off_map(cspace, x, y, h):
    return not (0 <= x < cspace.shape[2] and 0 <= y < cspace.shape[1]) or cspace[h, y, x]


@numba.njit(cache=True)
def probe_all(table, reach, cspace, pos, head, nxt, has_next, probes, counts, probes_check_map,
              back, has_back, lookahead, guide_risk, pair_risk, updown, back_risk):
    """Fill, for every agent i:

    - ``guide_risk[i, k-1]``: probe k (its guide node k, or in grid mode the k-th cell ahead)
      collides with another agent at its cell or next node (and, in grid mode, with the map);
    - ``pair_risk[i, j]``: its next guide node collides with agent j at j's cell or next node;
    - ``updown[i, :n]`` / ``updown[i, n:]``: its footprint at its heading, k cells up (-y) / down
      (+y), collides with the map or with another agent's current raster;
    - ``back_risk[i]``: the Back target, at its heading, collides with another agent.
    """
    count = pos.shape[0]
    for i in range(count):
        for k in range(probes.shape[1]):
            guide_risk[i, k] = False
            if k < counts[i]:
                x, y, h = probes[i, k, 0], probes[i, k, 1], probes[i, k, 2]
                guide_risk[i, k] = (probes_check_map and _off_map(cspace, x, y, h)) or \
                    _against_others(table, reach, i, x, y, h, pos, head, nxt, has_next, True)
        for j in range(count):
            pair_risk[i, j] = False
            if j != i and has_next[i]:
                x, y, h = nxt[i, 0], nxt[i, 1], nxt[i, 2]
                pair_risk[i, j] = _hit(table, reach, h, head[j], pos[j, 0] - x, pos[j, 1] - y) or (
                    has_next[j] and _hit(table, reach, h, nxt[j, 2], nxt[j, 0] - x, nxt[j, 1] - y))
        x, y, h = pos[i, 0], pos[i, 1], head[i]
        for k in range(lookahead):
            for side in range(2):
                cy = y - (k + 1) if side == 0 else y + (k + 1)
                updown[i, side * lookahead + k] = _off_map(cspace, x, cy, h) or \
                    _against_others(table, reach, i, x, cy, h, pos, head, nxt, has_next, False)
        back_risk[i] = has_back[i] and _against_others(
            table, reach, i, back[i, 0], back[i, 1], head[i], pos, head, nxt, has_next, True)
