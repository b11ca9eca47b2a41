"""Independent computations the planner tests compare against (plain Python and scipy)."""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from mappohr.geometry import DIRECTIONS


def oracle_edges(model, connectivity, others=()):
    """{(u, v): cost} of SPEC 3's moves, written from the definition with plain loops."""
    _, height, width = model.cspace.shape
    headings = range(8) if connectivity == 8 else (0, 2, 4, 6)

    def fits(x, y, h):
        return model.admissible(x, y, h) and not any(
            model.agents_collide((x, y), h, (ox, oy), oh) for ox, oy, oh in others)

    edges = {}
    for y in range(height):
        for x in range(width):
            for h in headings:
                dx, dy = DIRECTIONS[h]
                cells = [(x, y), (x + dx, y + dy)] + ([(x + dx, y), (x, y + dy)] if dx and dy else [])
                if all(fits(cx, cy, h) for cx, cy in cells):
                    edges[(x, y), (x + dx, y + dy)] = math.hypot(dx, dy)
    return edges


def dijkstra_lengths(edges, shape, start):
    """scipy's directed Dijkstra from start: an (H, W) array of shortest lengths (inf: unreachable)."""
    height, width = shape
    node = lambda c: c[1] * width + c[0]
    rows = [node(u) for u, _ in edges]
    cols = [node(v) for _, v in edges]
    graph = csr_matrix((list(edges.values()), (rows, cols)), shape=(height * width,) * 2)
    return dijkstra(graph, directed=True, indices=node(start)).reshape(height, width)


def check_path(path, start, goal, edges, length):
    """The path runs from start to goal by oracle moves and has the claimed length."""
    assert path[0] == tuple(start) and path[-1] == tuple(goal)
    assert all((u, v) in edges for u, v in zip(path, path[1:])), "every step is a valid move"
    assert math.isclose(sum(edges[u, v] for u, v in zip(path, path[1:])), length, abs_tol=1e-9)


def joint_optimum(model, connectivity, starts, goals, limit=1e9):
    """The optimal sum of costs of SPEC 9 (moves' length + idle ticks before the final arrival)
    by Dijkstra over the joint states of every agent, written from the definitions: each tick
    every agent waits (1), moves (its length) or, at its goal, rests there for good (0); no two
    agents may collide (grid test) at the end of a tick or swap cells. For footprints that do
    not turn (the heading never matters). inf when there is no solution."""
    import heapq
    import itertools

    edges = oracle_edges(model, connectivity)
    moves = {}
    for (u, v), cost in edges.items():
        moves.setdefault(u, []).append((v, cost))

    def options(cell, rested, goal):
        if rested:
            return [(cell, True, 0.0)]
        out = [(cell, False, 1.0)] + [(v, False, cost) for v, cost in moves.get(cell, [])]
        if cell == goal:
            out.append((cell, True, 0.0))
        return out

    def clash(before, after):
        for i, j in itertools.combinations(range(len(after)), 2):
            if model.agents_collide(after[i], 0, after[j], 0):
                return True
            if after[i] == before[j] and after[j] == before[i] and after[i] != after[j]:
                return True
        return False

    start = tuple((s, False) for s in starts)
    best = {start: 0.0}
    queue = [(0.0, start)]
    while queue:
        cost, state = heapq.heappop(queue)
        if cost > best[state] or cost > limit:
            continue
        if all(rested for _, rested in state):
            return cost
        before = [c for c, _ in state]
        for joint in itertools.product(*(options(c, r, g) for (c, r), g in zip(state, goals))):
            after = [c for c, _, _ in joint]
            if clash(before, after):
                continue
            nxt = tuple((c, r) for c, r, _ in joint)
            total = cost + sum(k for _, _, k in joint)
            if total < best.get(nxt, math.inf) - 1e-12:
                best[nxt] = total
                heapq.heappush(queue, (total, nxt))
    return math.inf
