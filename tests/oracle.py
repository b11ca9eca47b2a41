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
