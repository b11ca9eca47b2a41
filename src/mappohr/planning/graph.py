"""The move graph (docs/model.md#moves-and-headings): which one-tick moves a footprint can make, with or without others.

A move from cell u along heading h (step ``(dx, dy)``) is valid when the footprint, at heading
h, is admissible at u and at v = u + (dx, dy); a diagonal move also needs u + (dx, 0) and
u + (0, dy) (no corner cutting, for every shape). Validity depends on the heading, so the graph
is directed: ``edges[y, x, h]`` says whether the move out of (x, y) along h is valid; the
predecessors of v are the u = v - step with ``edges[u, h]``.

Dynamic obstacles are other agents ``(x, y, heading)``: the footprint at heading h is blocked
at every cell where the grid test (both ways, the pairwise offset masks) finds a collision with
one of them, and the same move rule applies to static and dynamic blocking together.

A mixed fleet (docs/model.md#mixed-fleets) has one move graph per kind of agent
(:func:`fleet_graphs`): each its own footprint's static moves, all reading the other agents
through one pose table (:func:`~mappohr.geometry.pose_table`), where another agent's heading
is its *pose*, ``8 * kind + heading``. With one kind, poses are headings.

Two implementations of that rule, kept apart on purpose: :meth:`MoveGraph.edges` builds whole
arrays with numpy (readable; the tests' oracle and the pictures use it), while the compiled
searches call :func:`edge_valid`, which looks the other agents up lazily, edge by edge, in the
offset table. The tests check that the two agree.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numba
import numpy as np

from ..geometry import DIRECTIONS, STEP_COST, STEPS, CollisionModel, pose_table

SQRT2 = math.sqrt(2.0)

Cell = tuple[int, int]
Obstacle = tuple[int, int, int]  # another agent: x, y, pose (its heading, plus 8 * its kind in a mixed fleet)


def move_headings(connectivity: int) -> tuple[int, ...]:
    """The headings of the moves: all 8, or the straight ones for 4-connectivity."""
    if connectivity not in (4, 8):
        raise ValueError(f"connectivity must be 4 or 8, got {connectivity}")
    return tuple(range(8)) if connectivity == 8 else (0, 2, 4, 6)


def shifted(free: np.ndarray, dx: int, dy: int) -> np.ndarray:
    """``out[y, x] = free[y + dy, x + dx]``, False off the map."""
    height, width = free.shape
    out = np.zeros_like(free)
    out[max(0, -dy):height - max(0, dy), max(0, -dx):width - max(0, dx)] = \
        free[max(0, dy):height - max(0, -dy), max(0, dx):width - max(0, -dx)]
    return out


def move_edges(free: np.ndarray, connectivity: int) -> np.ndarray:
    """``edges[y, x, h]``: the move out of (x, y) along h is valid, given ``free[h]`` per heading."""
    height, width = free.shape[1:]
    edges = np.zeros((height, width, 8), dtype=bool)
    for h in move_headings(connectivity):
        dx, dy = DIRECTIONS[h]
        valid = free[h] & shifted(free[h], dx, dy)
        if dx and dy:
            valid &= shifted(free[h], dx, 0) & shifted(free[h], 0, dy)
        edges[:, :, h] = valid
    return edges


@numba.njit(cache=True, inline="always")
def clear_of(table, reach, others, h, x, y):
    """Whether my footprint at heading h at (x, y) is clear of every other agent (x, y, heading)."""
    for j in range(others.shape[0]):
        dx, dy = others[j, 0] - x, others[j, 1] - y
        if -reach <= dx <= reach and -reach <= dy <= reach and table[h, others[j, 2], dy + reach, dx + reach]:
            return False
    return True


@numba.njit(cache=True, inline="always")
def edge_valid(static, table, reach, others, width, u, k):
    """Whether the move out of node u (= y * width + x) along k is valid with ``others`` as obstacles."""
    if not static[u, k]:
        return False
    if others.shape[0] == 0:
        return True
    x, y = u % width, u // width
    dx, dy = STEPS[k, 0], STEPS[k, 1]
    if not (clear_of(table, reach, others, k, x, y) and clear_of(table, reach, others, k, x + dx, y + dy)):
        return False
    return dx == 0 or dy == 0 or (clear_of(table, reach, others, k, x + dx, y)
                                  and clear_of(table, reach, others, k, x, y + dy))


@dataclass(frozen=True, eq=False)
class MoveGraph:
    """The directed move graph of one collision model and connectivity (build with
    :func:`move_graph`, or :func:`fleet_graphs` for the kinds of a mixed fleet)."""

    model: CollisionModel
    connectivity: int
    static_edges: np.ndarray  # (H, W, 8) bool, read-only
    kind: int = 0                     # its kind in a mixed fleet
    fleet_table: np.ndarray | None = None   # the fleet's pose table; None: one kind

    @property
    def pose_table(self) -> np.ndarray:
        """(P, P, 2r+1, 2r+1): how agents of every pose collide (one kind: the model's offset table)."""
        return self.model.offset_table if self.fleet_table is None else self.fleet_table

    @property
    def table(self) -> np.ndarray:
        """(8, P, 2r+1, 2r+1): the offsets at which this graph's footprint, at each heading,
        collides with another agent at each pose."""
        return self.pose_table[8 * self.kind:8 * self.kind + 8]

    @property
    def reach(self) -> int:
        """r: no collision with another agent beyond this offset on either axis."""
        return self.table.shape[-1] // 2

    def collides(self, cell: Cell, heading: int, other: Cell, pose: int) -> bool:
        """Whether this footprint at ``cell``, ``heading`` collides with another agent at
        ``other``, ``pose`` (grid test)."""
        m, dx, dy = self.reach, other[0] - cell[0], other[1] - cell[1]
        return max(abs(dx), abs(dy)) <= m and bool(self.table[heading, pose, dy + m, dx + m])

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width) of the map."""
        return self.static_edges.shape[:2]

    @property
    def headings(self) -> tuple[int, ...]:
        """The headings along which moves are made."""
        return move_headings(self.connectivity)

    def heuristic(self, a: Cell, b: Cell) -> float:
        """Octile distance (8-connected) or Manhattan (4-connected): admissible and consistent."""
        dx, dy = abs(a[0] - b[0]), abs(a[1] - b[1])
        if self.connectivity == 4:
            return float(dx + dy)
        return SQRT2 * min(dx, dy) + abs(dx - dy)

    def collisions_with(self, cells: np.ndarray, poses: np.ndarray, cell: Cell, heading: int) -> np.ndarray:
        """(K,) bool: whether another agent at ``cells[k]``, pose ``poses[k]`` collides with this
        footprint at ``cell``, ``heading`` (grid test), for every k at once."""
        cells, poses = np.asarray(cells, np.int64).reshape(-1, 2), np.asarray(poses, np.int64)
        m = self.reach
        dx, dy = cells[:, 0] - cell[0], cells[:, 1] - cell[1]
        near = (np.abs(dx) <= m) & (np.abs(dy) <= m)
        out = np.zeros(len(cells), bool)
        out[near] = self.table[heading, poses[near], dy[near] + m, dx[near] + m]
        return out

    def blocked_by(self, others: Iterable[Obstacle]) -> np.ndarray:
        """(8, H, W): where my footprint at each heading collides with one of the other agents."""
        height, width = self.shape
        blocked = np.zeros((8, height, width), dtype=bool)
        table, reach = self.table, self.reach
        for ox, oy, pose in others:
            for h in range(8):
                dy, dx = np.nonzero(table[h, pose])  # p_other - p_me at which we collide, + reach
                xs, ys = ox - dx + reach, oy - dy + reach
                inside = (xs >= 0) & (xs < width) & (ys >= 0) & (ys < height)
                blocked[h, ys[inside], xs[inside]] = True
        return blocked

    def edges(self, others: Sequence[Obstacle] = ()) -> np.ndarray:
        """(H, W, 8): the valid moves with the other agents as obstacles (the static ones without)."""
        if not others:
            return self.static_edges
        edges = move_edges(~self.model.cspace & ~self.blocked_by(others), self.connectivity)
        edges.setflags(write=False)
        return edges

    @functools.cached_property
    def compiled(self) -> tuple[np.ndarray, np.ndarray, int, np.ndarray]:
        """What the compiled searches read: the node-major static edges (node = y * W + x),
        the offset table and its reach, and the move headings."""
        return (self.static_edges.reshape(-1, 8), self.table, self.reach, np.array(self.headings, dtype=np.int64))

    def successors(self, cell: Cell, edges: np.ndarray | None = None) -> list[tuple[Cell, int, float]]:
        """The moves out of ``cell``: (next cell, heading, cost)."""
        edges = self.static_edges if edges is None else edges
        x, y = cell
        return [((x + DIRECTIONS[h][0], y + DIRECTIONS[h][1]), h, float(STEP_COST[h]))
                for h in self.headings if edges[y, x, h]]

    def is_move(self, u: Cell, v: Cell, edges: np.ndarray | None = None) -> bool:
        """Whether u -> v is one valid move."""
        step = (v[0] - u[0], v[1] - u[1])
        if step not in DIRECTIONS:
            return False
        h = DIRECTIONS.index(step)
        edges = self.static_edges if edges is None else edges
        return h in self.headings and 0 <= u[0] < self.shape[1] and 0 <= u[1] < self.shape[0] and bool(edges[u[1], u[0], h])


@functools.lru_cache(maxsize=32)
def move_graph(model: CollisionModel, connectivity: int) -> MoveGraph:
    """The (cached) move graph of a collision model."""
    edges = move_edges(~model.cspace, connectivity)
    edges.setflags(write=False)
    return MoveGraph(model, connectivity, edges)


@functools.lru_cache(maxsize=8)
def fleet_graphs(models: tuple[CollisionModel, ...], connectivity: int) -> tuple[MoveGraph, ...]:
    """The (cached) move graphs of the kinds of a fleet, kind k of ``models[k]``: one kind is
    :func:`move_graph`'s; several read each other through their pose table."""
    if len(models) == 1:
        return (move_graph(models[0], connectivity),)
    if len({m.footprint.turns for m in models}) > 1:
        raise ValueError("a mixed fleet's footprints must all turn with their heading, or none")
    if len({m.cspace.shape for m in models}) > 1:
        raise ValueError("a mixed fleet's collision models must be on one map")
    table = pose_table(tuple((m.footprint, m.safety_distance) for m in models))
    return tuple(MoveGraph(m, connectivity, move_graph(m, connectivity).static_edges, k, table)
                 for k, m in enumerate(models))


@functools.lru_cache(maxsize=8)
def fleet_static(graphs: tuple[MoveGraph, ...]) -> np.ndarray:
    """(V, 8K) the static moves of every kind side by side, kind k's in columns 8k to 8k + 7 (what
    the searches of several agents read, :class:`.pibt.Grid`); one kind: its own, node-major."""
    if len(graphs) == 1:
        return graphs[0].compiled[0]
    static = np.concatenate([g.compiled[0] for g in graphs], axis=1)
    static.setflags(write=False)
    return static


@functools.cache
def tiny_graph() -> MoveGraph:
    """A 3x3 open map: the searches run on it once, untimed, to load their compiled code."""
    from ..geometry import Footprint, collision_model
    from ..maps import GridMap
    return move_graph(collision_model(GridMap(np.zeros((3, 3), dtype=bool)), Footprint.preset("point"), 0.0), 8)


def obstacle_array(others: Sequence[Obstacle]) -> np.ndarray:
    """Other agents as the (k, 3) int array [x, y, heading] that the compiled searches read."""
    return np.array(list(others), dtype=np.int64).reshape(-1, 3)


@functools.lru_cache(maxsize=4096)
def cost_to_go(graph: MoveGraph, goal: Cell) -> np.ndarray:
    """(H, W): the static shortest distance from every cell to ``goal`` (inf: none). Cached per goal."""
    dist = _dijkstra_to(graph, _reversed_static(graph), goal)
    dist.setflags(write=False)
    return dist


def distances_to(graph: MoveGraph, edges: np.ndarray, goal: Cell) -> np.ndarray:
    """(H, W): the shortest distance from every cell to ``goal`` over ``edges`` (H, W, 8), by
    scipy's Dijkstra on the reversed graph (inf: no way)."""
    return _dijkstra_to(graph, _reversed(graph, edges), goal)


@functools.lru_cache(maxsize=32)
def _reversed_static(graph: MoveGraph):
    """The reversed graph of the static moves, built once per graph: building it is most of a
    cost-to-go's time on a small map (a case of 64 agents asks for 64 of them)."""
    return _reversed(graph, graph.static_edges)


def _reversed(graph: MoveGraph, edges: np.ndarray):
    """The sparse matrix of ``edges`` (H, W, 8) reversed, weighted by the moves' lengths."""
    from scipy.sparse import csr_matrix

    height, width = graph.shape
    ys, xs, hs = np.nonzero(edges)
    u = ys * width + xs
    v = (ys + STEPS[hs, 1]) * width + xs + STEPS[hs, 0]
    return csr_matrix((STEP_COST[hs], (v, u)), shape=(height * width, height * width))


def _dijkstra_to(graph: MoveGraph, reversed_graph, goal: Cell) -> np.ndarray:
    from scipy.sparse.csgraph import dijkstra

    height, width = graph.shape
    return dijkstra(reversed_graph, directed=True, indices=goal[1] * width + goal[0]).reshape(height, width)
