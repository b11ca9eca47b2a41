"""A* over the directed move graph (docs/model.md#moves-and-headings), compiled with numba.

Octile heuristic (Manhattan with 4-connectivity), Euclidean step costs, deterministic
tie-breaking: lowest f, then lowest h (the node nearer the goal), remaining ties in the
binary heap's fixed order, so the same inputs always give the same path. Other
agents can be given as dynamic obstacles; a budget bounds the node expansions.

numba, because a whole-map search must be within 2x of libtcod's C A* (benchmarks/
bench_planners.py); a heapq A* in plain Python is about ten times slower.
"""

from __future__ import annotations

import functools
import math
import time
from typing import Sequence

import numba
import numpy as np

from ..geometry import STEP_COST, STEPS
from .graph import MoveGraph, Obstacle, edge_valid, obstacle_array, tiny_graph
from .problem import Cell, PlanResult, Status

UNLIMITED = np.iinfo(np.int64).max
_SQRT2 = math.sqrt(2.0)


@numba.njit(cache=True)
def heuristic(x0, y0, x1, y1, octile):
    """Octile (8-connected) or Manhattan distance between two cells."""
    dx, dy = abs(x0 - x1), abs(y0 - y1)
    if octile:
        return _SQRT2 * min(dx, dy) + abs(dx - dy)
    return float(dx + dy)


@numba.njit(cache=True)
def _first(f1, h1, f2, h2):
    """Lower f first, then lower h (the node nearer the goal)."""
    return f1 < f2 or (f1 == f2 and h1 < h2)


@numba.njit(cache=True)
def _push(hf, hh, hn, size, f, h, v):
    """Insert (f, h, v) into the binary heap of the first ``size`` entries; returns the new size."""
    i = size
    while i > 0:
        parent = (i - 1) // 2
        if not _first(f, h, hf[parent], hh[parent]):
            break
        hf[i], hh[i], hn[i] = hf[parent], hh[parent], hn[parent]
        i = parent
    hf[i], hh[i], hn[i] = f, h, v
    return size + 1


@numba.njit(cache=True)
def _pop(hf, hh, hn, size):
    """Remove the first entry; returns (its node, the new size)."""
    top = hn[0]
    size -= 1
    f, h, v = hf[size], hh[size], hn[size]
    i = 0
    while True:
        child = 2 * i + 1
        if child >= size:
            break
        if child + 1 < size and _first(hf[child + 1], hh[child + 1], hf[child], hh[child]):
            child += 1
        if not _first(hf[child], hh[child], f, h):
            break
        hf[i], hh[i], hn[i] = hf[child], hh[child], hn[child]
        i = child
    hf[i], hh[i], hn[i] = f, h, v
    return top, size


@numba.njit(cache=True)
def _astar(static, table, reach, headings, others, width, start, goal, octile, budget):
    """Returns (parent array, g of goal, expansions, a Status: solved, infeasible or budget)."""
    n = static.shape[0]
    g = np.full(n, np.inf)
    parent = np.full(n, -1, np.int64)
    closed = np.zeros(n, np.bool_)
    capacity = len(headings) * n + 1  # at most one push per edge, plus the start
    hf, hh, hn = np.empty(capacity), np.empty(capacity), np.empty(capacity, np.int64)
    gx, gy = goal % width, goal // width
    g[start] = 0.0
    h0 = heuristic(start % width, start // width, gx, gy, octile)
    size = _push(hf, hh, hn, np.int64(0), h0, h0, start)  # not a literal 0: _push would compile twice
    expansions = 0
    while size > 0:
        u, size = _pop(hf, hh, hn, size)
        if closed[u]:
            continue
        if u == goal:
            return parent, g[goal], expansions, Status.SOLVED
        if expansions >= budget:
            return parent, np.inf, expansions, Status.BUDGET
        closed[u] = True
        expansions += 1
        ux, uy = u % width, u // width
        for k in headings:
            if edge_valid(static, table, reach, others, width, u, k):
                vx, vy = ux + STEPS[k, 0], uy + STEPS[k, 1]
                v = vy * width + vx
                cost = g[u] + STEP_COST[k]
                if cost < g[v]:
                    g[v], parent[v] = cost, u
                    hv = heuristic(vx, vy, gx, gy, octile)
                    size = _push(hf, hh, hn, size, cost + hv, hv, v)
    return parent, np.inf, expansions, Status.INFEASIBLE


def astar(graph: MoveGraph, start: Cell, goal: Cell, others: Sequence[Obstacle] = (),
          budget: int | None = None) -> PlanResult:
    """The shortest path from start to goal, with other agents ``(x, y, heading)`` as obstacles.

    ``time_s`` is the search alone: the static graph is built once per map, footprint and
    safety distance, and the other agents are looked up edge by edge during the search.

    A start where the footprint collides with another agent (or the map) is held to the move
    rule like any other cell: no move leaves it along a heading at which the footprint there
    collides, so a start that collides at every heading has no path, and a start that is the
    goal has the one-cell path of length 0 (nothing has to move). D* Lite answers the same.
    """
    load_compiled_code()
    height, width = graph.shape
    s, t = start[1] * width + start[0], goal[1] * width + goal[0]
    others_array = obstacle_array(others)
    began = time.perf_counter()
    parent, cost, expansions, status = _astar(*graph.compiled, others_array, width, s, t, graph.connectivity == 8,
                                              UNLIMITED if budget is None else int(budget))
    elapsed = time.perf_counter() - began
    if status != Status.SOLVED:
        return PlanResult((), math.inf, int(expansions), elapsed, Status(status))
    return PlanResult(_walk_back(parent, t, width), float(cost), int(expansions), elapsed, Status.SOLVED)


@functools.cache
def load_compiled_code() -> None:
    """Compile (or load from numba's cache) once per process, outside any timed search."""
    _astar(*tiny_graph().compiled, obstacle_array([(0, 0, 0)]), 3, 0, 8, True, UNLIMITED)


def _walk_back(parent: np.ndarray, goal: int, width: int) -> tuple[Cell, ...]:
    path = [goal]
    while parent[path[-1]] >= 0:
        path.append(int(parent[path[-1]]))
    return tuple((int(v % width), int(v // width)) for v in reversed(path))
