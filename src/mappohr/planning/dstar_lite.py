"""D* Lite (Koenig & Likhachev 2002, the optimized version of their Fig. 4), compiled with numba.

It searches backwards from the goal over the directed move graph (predecessors and successors
kept apart), so that when other agents move and the agent has moved, only the changed edges
are repaired. The guards against the known faults of public implementations, each with a
regression test:

- ``km`` accumulates ``h(s_last, s_start)`` at every move of the start, whether edges changed
  or not (the search always runs from the new start); it is never reset;
- an edge's old cost is read from the old edges, before the update, and the new from the new;
- reachability and cost are read from ``rhs(start)``: the search may stop with the start
  locally overconsistent, ``g(start) = inf`` and ``rhs(start)`` finite;
- keys, ``g`` and ``rhs`` are compared with one tolerance, ``EPS``, everywhere (below).

Every cost, heuristic value, ``km`` and key is ``a + b*sqrt(2)`` with integers a, b, summed in
floats. Two different such values differ by more than 1e-5 while ``|b| < 10**4`` (the
continued fraction of sqrt(2)); two float sums of the same value, of up to 10**4 terms below
10**4, differ by less than 2e-8. So comparing with ``EPS = 1e-7`` orders them as exact
arithmetic would. Exact float comparison did not: a key one rounding above the start's equal
key ended the search early, and the path was lost.
"""

from __future__ import annotations

import functools
import math
import time
from typing import Sequence

import numba
import numpy as np

from .astar import UNLIMITED, heuristic
from ..geometry import STEP_COST, STEPS
from .graph import SQRT2, MoveGraph, Obstacle, edge_valid, obstacle_array, tiny_graph
from .problem import Cell, PlanResult, Status

EPS = 1e-7  # see the module docstring


@numba.njit(cache=True, inline="always")
def _same(a, b):
    """a = b up to EPS (inf = inf)."""
    return a == b or abs(a - b) <= EPS


@numba.njit(cache=True, inline="always")
def _less(a1, a2, b1, b2):
    """Key (a1, a2) < key (b1, b2), components equal up to EPS."""
    return a1 < b1 - EPS or (a1 <= b1 + EPS and a2 < b2 - EPS)


@numba.njit(cache=True)
def _sift_up(queue, i):
    heap, pos, k1, k2, _ = queue
    u = heap[i]
    while i > 0:
        parent = (i - 1) // 2
        w = heap[parent]
        if not _less(k1[u], k2[u], k1[w], k2[w]):
            break
        heap[i], pos[w] = w, i
        i = parent
    heap[i], pos[u] = u, i


@numba.njit(cache=True)
def _sift_down(queue, i):
    heap, pos, k1, k2, size = queue
    u = heap[i]
    while True:
        child = 2 * i + 1
        if child >= size[0]:
            break
        if child + 1 < size[0] and _less(k1[heap[child + 1]], k2[heap[child + 1]], k1[heap[child]], k2[heap[child]]):
            child += 1
        w = heap[child]
        if not _less(k1[w], k2[w], k1[u], k2[u]):
            break
        heap[i], pos[w] = w, i
        i = child
    heap[i], pos[u] = u, i


@numba.njit(cache=True)
def _queue_set(queue, u, a, b):
    """Insert u with key (a, b), or update its key when it is queued already."""
    heap, pos, k1, k2, size = queue
    k1[u], k2[u] = a, b
    if pos[u] < 0:
        heap[size[0]], pos[u] = u, size[0]
        size[0] += 1
        _sift_up(queue, size[0] - 1)
    else:
        _sift_up(queue, pos[u])
        _sift_down(queue, pos[u])


@numba.njit(cache=True)
def _queue_remove(queue, u):
    heap, pos, _, _, size = queue
    i = pos[u]
    size[0] -= 1
    last = heap[size[0]]
    pos[u] = -1
    if i < size[0]:
        heap[i], pos[last] = last, i
        _sift_up(queue, i)
        _sift_down(queue, pos[last])


@numba.njit(cache=True)
def _key(g, rhs, s, start, width, km, octile):
    m = min(g[s], rhs[s])
    return m + heuristic(start % width, start // width, s % width, s // width, octile) + km, m


@numba.njit(cache=True)
def _update_vertex(queue, g, rhs, u, start, width, km, octile):
    if not _same(g[u], rhs[u]):
        a, b = _key(g, rhs, u, start, width, km, octile)
        _queue_set(queue, u, a, b)
    elif queue[1][u] >= 0:
        _queue_remove(queue, u)


@numba.njit(cache=True)
def _best_successor(graph, others, g, s, width):
    """min over successors s' of c(s, s') + g(s'), and the heading that gives it (-1: none)."""
    static, table, reach, headings = graph
    best, best_k = np.inf, -1
    for k in headings:
        if edge_valid(static, table, reach, others, width, s, k):
            value = STEP_COST[k] + g[s + STEPS[k, 1] * width + STEPS[k, 0]]
            if value < best:
                best, best_k = value, k
    return best, best_k


@numba.njit(cache=True)
def _compute(queue, g, rhs, graph, others, width, height, start, goal, km, octile, budget):
    """ComputeShortestPath; returns (expansions, Status: solved, or budget)."""
    static, table, reach, headings = graph
    heap, _, k1, k2, size = queue
    expansions = 0
    while True:
        top1, top2 = (k1[heap[0]], k2[heap[0]]) if size[0] > 0 else (np.inf, np.inf)
        s1, s2 = _key(g, rhs, start, start, width, km, octile)
        if not (_less(top1, top2, s1, s2) or rhs[start] > g[start] + EPS) or size[0] == 0:
            return expansions, Status.SOLVED
        if expansions >= budget:
            return expansions, Status.BUDGET
        u = heap[0]
        new1, new2 = _key(g, rhs, u, start, width, km, octile)
        if _less(top1, top2, new1, new2):
            _queue_set(queue, u, new1, new2)
            continue
        expansions += 1
        ux, uy = u % width, u // width
        overconsistent = g[u] > rhs[u]  # queued nodes are inconsistent by more than EPS
        g_old = g[u]
        if overconsistent:
            g[u] = rhs[u]
            _queue_remove(queue, u)
        else:
            g[u] = np.inf
        for k in headings:  # the predecessors s of u: s + step(k) = u
            sx, sy = ux - STEPS[k, 0], uy - STEPS[k, 1]
            if not (0 <= sx < width and 0 <= sy < height):
                continue
            s = sy * width + sx
            if s == goal or not edge_valid(static, table, reach, others, width, s, k):
                continue
            if overconsistent:
                rhs[s] = min(rhs[s], STEP_COST[k] + g[u])
            elif _same(rhs[s], STEP_COST[k] + g_old):
                rhs[s] = _best_successor(graph, others, g, s, width)[0]
            _update_vertex(queue, g, rhs, s, start, width, km, octile)
        if not overconsistent:
            if u != goal:
                rhs[u] = _best_successor(graph, others, g, u, width)[0]
            _update_vertex(queue, g, rhs, u, start, width, km, octile)


@numba.njit(cache=True)
def _repair(queue, g, rhs, graph, moved, seen, width, height, start, goal, km, octile):
    """The edge-cost updates of D* Lite's main loop for every edge whose cost the move of the
    other agents changed, ``moved`` = (their placements before, after); only edges near their
    old and new cells can change. Returns how many."""
    static, table, reach, headings = graph
    changed = 0
    seen[:] = False
    for group in moved:
        for j in range(group.shape[0]):
            ox, oy = group[j, 0], group[j, 1]
            for y in range(max(0, oy - reach - 1), min(height, oy + reach + 2)):
                for x in range(max(0, ox - reach - 1), min(width, ox + reach + 2)):
                    u = y * width + x
                    if seen[u]:
                        continue
                    seen[u] = True
                    for k in headings:
                        was = edge_valid(static, table, reach, moved[0], width, u, k)  # c_old: the old edges
                        now = edge_valid(static, table, reach, moved[1], width, u, k)
                        if was == now:
                            continue
                        changed += 1
                        if u != goal:
                            g_v = g[u + STEPS[k, 1] * width + STEPS[k, 0]]
                            if now:  # the cost fell from inf to the step
                                rhs[u] = min(rhs[u], STEP_COST[k] + g_v)
                            elif _same(rhs[u], STEP_COST[k] + g_v):
                                rhs[u] = _best_successor(graph, moved[1], g, u, width)[0]
                        _update_vertex(queue, g, rhs, u, start, width, km, octile)
    return changed


@numba.njit(cache=True)
def _extract(graph, others, g, start, goal, width):
    """Follow argmin c(s, s') + g(s') from the start; returns (nodes, whether it reached the goal)."""
    path = [start]
    s = start
    for _ in range(len(g)):
        if s == goal:
            return path, True
        value, k = _best_successor(graph, others, g, s, width)
        if k < 0 or value == np.inf:
            break
        s = s + STEPS[k, 1] * width + STEPS[k, 0]
        path.append(s)
    return path, False


class DStarLite:
    """D* Lite for one agent: plan once, then repair after others and the agent have moved.

    >>> planner = DStarLite(graph, start=(20, 9), goal=(150, 9))
    >>> first = planner.plan()
    >>> repaired = planner.replan(start=(21, 9), others=[(60, 9, 4)])

    ``others`` are the other agents ``(x, y, heading)``; each call replaces the previous ones
    (they are not accumulated). ``budget`` bounds the node expansions of each call; after a
    ``"budget"`` answer, ``plan()`` resumes the same search, and the final answer is the one an
    unbudgeted call gives. ``time_s`` of a repair counts finding the changed edges as well as
    the search. Every final answer (not ``budget``) has the status and length of a fresh
    :func:`~mappohr.planning.astar.astar` from the current start.

    A start where the footprint collides with another agent is held to the move rule like any
    other cell, as by ``astar``: no move leaves it along a heading at which the footprint there
    collides, so a start that collides at every heading has no path, and a start that is the
    goal has the one-cell path of length 0 (nothing has to move).
    """

    def __init__(self, graph: MoveGraph, start: Cell, goal: Cell, others: Sequence[Obstacle] = (),
                 budget: int | None = None):
        if graph is not tiny_graph():
            load_compiled_code()
        height, width = graph.shape
        n = height * width
        self.graph, self.width, self.height = graph, width, height
        self.budget = UNLIMITED if budget is None else int(budget)
        self.goal = goal[1] * width + goal[0]
        self.start = self.last = start[1] * width + start[0]
        self.km = 0.0
        self._km_terms = [0, 0]  # km = terms[0] + terms[1] * sqrt(2), kept exact over long episodes
        self.g = np.full(n, np.inf)
        self.rhs = np.full(n, np.inf)
        self.queue = (np.empty(n, np.int64), np.full(n, -1, np.int64), np.zeros(n), np.zeros(n), np.zeros(1, np.int64))
        self.others = obstacle_array(others)
        self._compiled = graph.compiled
        self._octile = graph.connectivity == 8
        self._seen = np.zeros(n, dtype=bool)
        self.changed_edges = 0  # by the last repair
        self.rhs[self.goal] = 0.0
        _queue_set(self.queue, self.goal, self._h(self.start, self.goal), 0.0)

    def _h(self, a: int, b: int) -> float:
        return self.graph.heuristic((a % self.width, a // self.width), (b % self.width, b // self.width))

    def _advance_km(self) -> None:
        """km += h(last, start), then last = start."""
        (x0, y0), (x1, y1) = divmod(self.last, self.width)[::-1], divmod(self.start, self.width)[::-1]
        dx, dy = abs(x0 - x1), abs(y0 - y1)
        if self._octile:
            self._km_terms[0] += abs(dx - dy)
            self._km_terms[1] += min(dx, dy)
        else:
            self._km_terms[0] += dx + dy
        self.km = self._km_terms[0] + self._km_terms[1] * SQRT2
        self.last = self.start

    def plan(self) -> PlanResult:
        """The shortest path from the current start (the first plan, or a resumed one)."""
        return self._search(time.perf_counter())

    def replan(self, start: Cell, others: Sequence[Obstacle] = ()) -> PlanResult:
        """Repair after the agent moved to ``start`` and the other agents are now ``others``."""
        began = time.perf_counter()
        self.start = start[1] * self.width + start[0]
        old, self.others = self.others, obstacle_array(others)
        # On every start move, edges changed or not: the search below runs from the new start,
        # and the queued keys are lower bounds of the new ones only with km advanced.
        self._advance_km()
        self.changed_edges = _repair(self.queue, self.g, self.rhs, self._compiled, (old, self.others), self._seen,
                                     self.width, self.height, self.start, self.goal, self.km, self._octile)
        return self._search(began)

    def _search(self, began: float) -> PlanResult:
        expansions, status = _compute(self.queue, self.g, self.rhs, self._compiled, self.others, self.width,
                                      self.height, self.start, self.goal, self.km, self._octile, self.budget)
        if status == Status.BUDGET:
            return PlanResult((), math.inf, int(expansions), time.perf_counter() - began, Status.BUDGET)
        cost = self.rhs[self.start] if self.start != self.goal else 0.0  # by rhs: g(start) may be inf
        path, reached = _extract(self._compiled, self.others, self.g, self.start, self.goal, self.width) \
            if cost < math.inf else ([], False)
        elapsed = time.perf_counter() - began
        if not reached:
            return PlanResult((), math.inf, int(expansions), elapsed, Status.INFEASIBLE)
        cells = tuple((int(v % self.width), int(v // self.width)) for v in path)
        return PlanResult(cells, float(cost), int(expansions), elapsed, Status.SOLVED)


@functools.cache
def load_compiled_code() -> None:
    """Compile (or load from numba's cache) once per process, outside any timed search."""
    planner = DStarLite(tiny_graph(), (0, 0), (2, 2))
    planner.plan()
    planner.replan((1, 1), [(0, 2, 0)])
