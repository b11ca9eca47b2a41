"""Independent computations the planner tests compare against (plain Python and scipy)."""

from __future__ import annotations

import heapq
import itertools
import math

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from mappohr.geometry import DIRECTIONS


def oracle_edges(model, connectivity, others=()):
    """{(u, v): cost} of the model's moves, written from the definition with plain loops."""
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
    """The optimal sum of costs, Added + Waiting (moves' length + idle ticks before the final arrival),
    by Dijkstra over the joint states of every agent, written from the definitions: each tick
    every agent waits (1), moves (its length) or, at its goal, rests there for good (0); no two
    agents may collide (grid test) at the end of a tick or swap cells. For footprints that do
    not turn (the heading never matters). inf when there is no solution."""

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

    return _joint_dijkstra([tuple(c) for c in starts], lambda i, cell, rested: options(cell, rested, goals[i]),
                           clash, limit)


def _joint_dijkstra(starts, options, clash, limit):
    """Dijkstra over joint states, one (place, at rest) per agent: ``options(i, place, rested)``
    lists agent i's (place, rested, cost) for the next tick, ``clash(before, after)`` forbids a
    joint step by the places before and after it. The cost once every agent rests, or inf."""
    start = tuple((place, False) for place in starts)
    best = {start: 0.0}
    queue = [(0.0, start)]
    while queue:
        cost, state = heapq.heappop(queue)
        if cost > best[state] or cost > limit:
            continue
        if all(rested for _, rested in state):
            return cost
        before = [place for place, _ in state]
        for joint in itertools.product(*(options(i, place, rested) for i, (place, rested) in enumerate(state))):
            if clash(before, [place for place, _, _ in joint]):
                continue
            nxt = tuple((place, rested) for place, rested, _ in joint)
            total = cost + sum(k for _, _, k in joint)
            if total < best.get(nxt, math.inf) - 1e-12:
                best[nxt] = total
                heapq.heappush(queue, (total, nxt))
    return math.inf


class TurningModel:
    """The collision model of docs/model.md for a footprint that turns, rebuilt from its rasters
    with plain sets: no configuration space, no offset table, nothing the planners use.

    ``blocked`` is an (H, W) bool array; the rasters ``R(A, h, d)`` and ``R(A, h, 0)`` come from
    ``footprint.cells`` (the geometry, tested on its own in test_geometry)."""

    def __init__(self, blocked, footprint, d, connectivity):
        self.blocked = np.asarray(blocked, dtype=bool)
        self.height, self.width = self.blocked.shape
        self.grown = [{tuple(o) for o in footprint.cells(h, d).tolist()} for h in range(8)]
        self.body = [{tuple(o) for o in footprint.cells(h, 0.0).tolist()} for h in range(8)]
        self.headings = range(8) if connectivity == 8 else (0, 2, 4, 6)
        self._fits, self._moves, self._collide = {}, {}, {}

    def fits(self, cell, h):
        """R(A at heading h, d) placed at cell lies on the map and meets no blocked cell."""
        if (cell, h) not in self._fits:
            x, y = cell
            self._fits[cell, h] = all(0 <= x + dx < self.width and 0 <= y + dy < self.height
                                      and not self.blocked[y + dy, x + dx] for dx, dy in self.grown[h])
        return self._fits[cell, h]

    def moves(self, cell):
        """[(next cell, its heading, cost)]: the move along heading h is valid when the footprint
        at heading h fits at both ends, and for a diagonal also at the two corner cells."""
        if cell not in self._moves:
            x, y = cell
            out = []
            for h in self.headings:
                dx, dy = DIRECTIONS[h]
                cells = [(x, y), (x + dx, y + dy)] + ([(x + dx, y), (x, y + dy)] if dx and dy else [])
                if all(self.fits(c, h) for c in cells):
                    out.append(((x + dx, y + dy), h, math.hypot(dx, dy)))
            self._moves[cell] = out
        return self._moves[cell]

    def collide(self, a, ha, b, hb):
        """The grid test both ways: R(A, d) meets R(B, 0), or R(B, d) meets R(A, 0)."""
        key = (b[0] - a[0], b[1] - a[1], ha, hb)  # it depends on the offset only: memoized
        if key not in self._collide:
            def placed(offsets, at):
                return {(at[0] + dx, at[1] + dy) for dx, dy in offsets}
            self._collide[key] = bool(placed(self.grown[ha], a) & placed(self.body[hb], b)
                                      or placed(self.grown[hb], b) & placed(self.body[ha], a))
        return self._collide[key]


def joint_optimum_turning(model, starts, headings, goals, limit=1e9):
    """The optimal sum of costs by Dijkstra over the joint states of every agent, each state
    (cell, heading, at rest): each tick every agent waits (cost 1, heading kept), moves (its
    length; heading := the direction of the move) or, at its goal, rests there for good (0);
    no two agents may collide at the end of a tick at their headings (``model.collide``) or swap
    cells. ``model`` is a :class:`TurningModel`. inf when there is no solution."""

    goals = [tuple(g) for g in goals]

    def options(i, place, rested):
        if rested:
            return [(place, True, 0.0)]
        out = [(place, False, 1.0)] + [((v, hv), False, cost) for v, hv, cost in model.moves(place[0])]
        if place[0] == goals[i]:
            out.append((place, True, 0.0))
        return out

    def clash(before, after):
        for i, j in itertools.combinations(range(len(after)), 2):
            (ci, hi), (cj, hj) = after[i], after[j]
            if model.collide(ci, hi, cj, hj):
                return True
            if ci == before[j][0] and cj == before[i][0] and ci != cj:
                return True
        return False

    return _joint_dijkstra([(tuple(c), h) for c, h in zip(starts, headings)], options, clash, limit)


def check_turning_plan(model, paths, starts, headings, goals):
    """Timed paths (cells (L, 2), headings (L,)) checked against the definitions: from start
    (at its heading) to goal, every step a wait (heading kept) or a valid move (heading := its
    direction), no collision at the end of any tick (an arrived agent rests at its goal) and
    no swap. Returns the sum of costs: moves' length plus idle ticks before the arrival."""
    total = 0.0
    for (cells, hs), s, h0, g in zip(paths, starts, headings, goals):
        cells = [tuple(int(v) for v in c) for c in cells]
        hs = [int(h) for h in hs]
        assert cells[0] == tuple(s) and hs[0] == h0 and cells[-1] == tuple(g)
        for k in range(1, len(cells)):
            if cells[k] == cells[k - 1]:
                assert hs[k] == hs[k - 1], "waiting keeps the heading"
                total += 1
            else:
                step = next((m for m in model.moves(cells[k - 1]) if m[0] == cells[k]), None)
                assert step is not None, f"{cells[k - 1]} -> {cells[k]} is not a valid move"
                assert hs[k] == step[1], "a move sets the heading to its direction"
                total += step[2]
    horizon = max(len(cells) for cells, _ in paths)
    at = lambda p, t: (tuple(int(v) for v in p[0][min(t, len(p[0]) - 1)]), int(p[1][min(t, len(p[1]) - 1)]))  # noqa: E731
    for t in range(horizon):
        for i, j in itertools.combinations(range(len(paths)), 2):
            (ci, hi), (cj, hj) = at(paths[i], t), at(paths[j], t)
            assert not model.collide(ci, hi, cj, hj), f"agents {i} and {j} collide at tick {t}"
            if t:
                assert not (ci == at(paths[j], t - 1)[0] and cj == at(paths[i], t - 1)[0] and ci != cj), \
                    f"agents {i} and {j} swap at tick {t}"
    return total
