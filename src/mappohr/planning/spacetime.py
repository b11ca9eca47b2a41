"""Space-time A*: one agent's cheapest timed path around constraints, the low level of CBS and PP.

A state is (cell, heading, tick); each tick the agent makes one move (heading := its direction;
docs/model.md#moves-and-headings) or stays (heading kept). Costs are Added + Waiting
(docs/model.md#metrics): a move costs its length, a tick without moving costs 1 until the final
arrival, and nothing after it. The final arrival is a choice: the agent may pass through its goal
and leave again (those ticks count); it *rests* when it stays at its goal for ever.

Constraints, all on one agent (:class:`Constraints`), name the tick ``t`` at whose end they hold:

- ``forbidden``: (t, x, y, h) a state it may not be in;
- ``forbidden_moves``: (t, ux, uy, vx, vy) a move it may not make in tick t (swaps);
- ``required``: (t, x, y, h) a state it must be in (CBS's positive constraints);
- ``obstacles``: (t, x, y, p) another agent it must not collide with (grid test, both ways),
  at pose p (its heading, plus 8 times its kind in a mixed fleet: :mod:`.graph`);
- ``resting``: (t, x, y, p) another agent at rest from tick t on, for ever;
- ``no_rest`` / ``must_rest``: (t, h) it may not / must rest at its goal at heading h from a
  tick at or before t (CBS's target conflicts, Li et al. 2020).

The window ``T`` is the latest tick any constraint names. After it nothing changes, so from a
state at tick T + 1 the cheapest completion is the shortest distance on the static map with
the resting agents as obstacles (scipy's Dijkstra): that state's f is exact, and the search ends
when it takes such a state from the queue. Inside the window the heuristic is the static
cost-to-go, raised where a required state lies ahead (the distance through it, and at least
one per tick until then) and by the earliest tick the agent may rest: admissible and
consistent, so the first goal state popped that may rest, and the first state past the
window popped, are optimal.

:func:`plan_pair` plans two agents at once under their constraints, conflict-free with each
other: the joint search of a CBS meta-agent.

Footprints that do not turn collide the same at every heading, so the search drops the heading
from the state for them (8 times fewer states); the path gets its real headings back afterwards.

numba, like the other searches: CBS calls this thousands of times per case. Both searches
look at the planning clock (CPU seconds) every ``CLOCK_EVERY`` expansions (:func:`.problem.now`) and give up
with ``TIMEOUT`` past their :class:`~.problem.Deadline`, so that a solver's time limit holds
inside a long search too.
"""

from __future__ import annotations

import functools
import heapq
from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numba
import numpy as np

from ..geometry import DIRECTIONS, STEP_COST, STEPS, heading_of
from .graph import MoveGraph, clear_of, cost_to_go, distances_to, shifted, tiny_graph
from .problem import CLOCK_EVERY, COST_TOLERANCE, NEVER, Cell, Deadline, State, Status, TimedPath, now

# A g this close to the best g known for a state is that g: the entry is no better (pops and
# pushes; tighter than COST_TOLERANCE, which it predates, so that ties break as they always did).
SAME_G = 1e-12


@dataclass(frozen=True)
class Constraints:
    """What one agent must and must not do (see the module docstring); tuples, so hashable."""

    forbidden: tuple[State, ...] = ()
    forbidden_moves: tuple[tuple[int, int, int, int, int], ...] = ()
    required: tuple[State, ...] = ()
    obstacles: tuple[State, ...] = ()
    resting: tuple[State, ...] = ()
    no_rest: tuple[tuple[int, int], ...] = ()    # (t, h): may not rest at its goal at h from a tick <= t
    must_rest: tuple[tuple[int, int], ...] = ()  # (t, h): must rest at its goal at h from a tick <= t

    def window(self) -> int:
        """The latest tick a constraint names (-1: none)."""
        return max((c[0] for group in (self.forbidden, self.forbidden_moves, self.required, self.obstacles,
                                       self.resting, self.no_rest, self.must_rest) for c in group), default=-1)


class Member(NamedTuple):
    """One agent of a search, its constraints as the arrays the compiled searches read (by
    name: a record, so that no two of its 24 fields can be swapped unseen)."""

    forbid: np.ndarray           # (F, 2) node, heading of the forbidden states, grouped by tick ...
    forbid_ptr: np.ndarray       # ... tick t's are forbid[forbid_ptr[t]:forbid_ptr[t + 1]]
    moves: np.ndarray            # (M, 2) from node, to node of the forbidden moves, grouped by tick
    moves_ptr: np.ndarray
    required: np.ndarray         # (T + 2,) the state required at each tick (node * 8 + heading), -1: none
    obstacles: np.ndarray        # (O, 3) x, y, heading of the agents to keep clear of, grouped by tick
    ob_ptr: np.ndarray
    resting: np.ndarray          # (R, 4) t, x, y, heading: agents at rest from tick t on
    landmarks: np.ndarray        # (L, 2) node, tick of the required cells in time order
    landmark_next: np.ndarray    # (T + 2,) the index of the next landmark at or after each tick
    landmark_dist: np.ndarray    # (L, H*W) the static distance to each landmark
    landmark_rest: np.ndarray    # (L,) a lower bound on the cost from each landmark to the end
    no_rest: np.ndarray          # (N, 2) t, h: may not rest at its goal at h from a tick <= t
    deadline: int                # the latest tick it may start to rest at (NO_DEADLINE: none)
    deadline_heading: int        # the heading it must rest at (-1: any)
    rest_after: int              # the first tick from which it may rest at some heading
    h_static: np.ndarray         # (H*W,) the static distance to its goal
    h_final: np.ndarray          # (H*W,) the same with the resting agents as obstacles
    start: int                   # node
    h0: int                      # start heading
    goal: int                    # node
    static: np.ndarray           # (H*W, 8) its kind's moves (the pair search's agents may be of two kinds)
    table: np.ndarray            # (8, P, 2r+1, 2r+1) its kind's collisions with every pose
    kind8: int                   # 8 * its kind: its pose is kind8 + heading


@numba.njit(cache=True, inline="always")
def _collides(table, reach, h, x, y, ox, oy, oh):
    dx, dy = ox - x, oy - y
    return -reach <= dx <= reach and -reach <= dy <= reach and table[h, oh, dy + reach, dx + reach]


@numba.njit(cache=True)
def _clear_of_resting(table, reach, resting, width, node, h, t):
    x, y = node % width, node // width
    for q in range(resting.shape[0]):
        if resting[q, 0] <= t and _collides(table, reach, h, x, y, resting[q, 1], resting[q, 2], resting[q, 3]):
            return False
    return True


@numba.njit(cache=True)
def _allowed(table, reach, width, node, h, t, forbid, forbid_ptr, required, obstacles, ob_ptr, resting):
    """Whether the state (node, h) at the end of tick t (inside the window) breaks no constraint."""
    for e in range(forbid_ptr[t], forbid_ptr[t + 1]):
        if forbid[e, 0] == node and forbid[e, 1] == h:
            return False
    if required[t] >= 0 and required[t] != node * 8 + h:
        return False
    if not clear_of(table, reach, obstacles[ob_ptr[t]:ob_ptr[t + 1]], h, node % width, node // width):
        return False
    return _clear_of_resting(table, reach, resting, width, node, h, t)


@numba.njit(cache=True)
def _may_rest(m, table, reach, width, h, t, window):
    """Whether the agent ``m`` may stay at its goal at heading h from tick t for ever."""
    if t > m.deadline or (m.deadline_heading >= 0 and h != m.deadline_heading):
        return False
    for q in range(m.no_rest.shape[0]):
        if t <= m.no_rest[q, 0] and h == m.no_rest[q, 1]:
            return False
    for t2 in range(t + 1, window + 1):
        if not _allowed(table, reach, width, m.goal, h, t2, m.forbid, m.forbid_ptr, m.required, m.obstacles, m.ob_ptr,
                        m.resting):
            return False
    return _clear_of_resting(table, reach, m.resting, width, m.goal, h, window + 1)


@numba.njit(cache=True)
def _to_go(node, t, width, goal, h_static, landmarks, landmark_next, landmark_dist, landmark_rest):
    """A lower bound on the cost from (node, t): through the next required state (a landmark) if
    one lies ahead, where every tick before it costs at least 1 unless it is the goal (inf: it
    cannot be reached in time); else the static distance."""
    k = landmark_next[t]
    if k >= landmarks.shape[0]:
        return h_static[node]
    r, due = landmarks[k, 0], landmarks[k, 1]
    x, y, rx, ry = node % width, node // width, r % width, r // width
    if max(abs(x - rx), abs(y - ry)) > due - t:
        return np.inf
    bound = landmark_dist[k, node]
    if r != goal:
        bound = max(bound, float(due - t))
    return bound + landmark_rest[k]


@numba.njit(cache=True, inline="always")
def _member_to_go(m, node, t, window, width):
    """A lower bound on one agent's cost from (node, t): its landmarks and rest rules inside the
    window, the exact distance with the resting agents after it."""
    if t > window:
        return m.h_final[node]
    goal, deadline = m.goal, m.deadline
    if max(abs(node % width - goal % width), abs(node // width - goal // width)) > deadline - t:
        return np.inf  # too far to rest in time
    return max(_to_go(node, t, width, goal, m.h_static, m.landmarks, m.landmark_next, m.landmark_dist, m.landmark_rest), float(m.rest_after - t))


@numba.njit(cache=True, inline="always")
def _member_allows(m, table, reach, width, node, h, t, window):
    """Whether one agent's constraints allow the state (node, h) at the end of tick t."""
    if t > window:
        return _clear_of_resting(table, reach, m.resting, width, node, h, t)
    return _allowed(table, reach, width, node, h, t, m.forbid, m.forbid_ptr, m.required, m.obstacles, m.ob_ptr, m.resting)


@numba.njit(cache=True, inline="always")
def _move_banned(m, t, u, v, window):
    if t > window:
        return False
    for e in range(m.moves_ptr[t], m.moves_ptr[t + 1]):
        if m.moves[e, 0] == u and m.moves[e, 1] == v:
            return True
    return False


@numba.njit(cache=True)
def _options(m, static, table, reach, width, headings, turns, c, h, t, window, rested):
    """One agent's ways through tick t + 1, for the pair search: (cell, heading, cost, rests,
    cost-to-go) each; resting at the goal is decided at tick t (it then stays, for nothing)."""
    out = []
    if rested:
        out.append((c, h, 0.0, True, 0.0))
        return out
    if c == m.goal and _may_rest(m, table, reach, width, h, t, window):
        out.append((c, h, 0.0, True, 0.0))
    t1 = t + 1
    if t1 > m.deadline:
        return out  # past its deadline to rest
    for k in range(-1, headings.shape[0]):
        if k < 0:
            v, hv, cost = c, h, 1.0
        else:
            d = headings[k]
            if not static[c, d]:
                continue
            v, hv, cost = c + STEPS[d, 1] * width + STEPS[d, 0], (d if turns else 0), STEP_COST[d]
            if _move_banned(m, t1, c, v, window):
                continue
        if not _member_allows(m, table, reach, width, v, hv, t1, window):
            continue
        to_go = _member_to_go(m, v, t1, window, width)
        if np.isfinite(to_go):
            out.append((v, hv, cost, False, to_go))
    return out


@numba.njit(cache=True)
def _search(static, table, reach, width, headings, turns, window, tick_limit, m, budget, stop_at):
    """One agent. Returns (status, node ids per tick, headings per tick, cost, expansions);
    TIMEOUT once the clock passes ``stop_at`` (a Deadline's ``at``)."""
    empty = np.zeros(0, dtype=np.int64)
    # Unpacked once: reading the tuple inside the loop is twice as slow.
    (forbid, forbid_ptr, moves, moves_ptr, required, obstacles, ob_ptr, resting, landmarks, landmark_next,
     landmark_dist, landmark_rest, no_rest, deadline, deadline_heading, rest_after, h_static, h_final,
     start, h0, goal, _, _, _) = m
    t0 = np.int64(0)  # tick 0 as a variable: a literal 0 would compile every callee again for it
    if not _member_allows(m, table, reach, width, start, h0, t0, window):
        return Status.INFEASIBLE, empty, empty, 0.0, 0
    cells, hs, ts, gs, parents = [start], [h0], [0], [0.0], [-1]
    size = static.shape[0]
    best = {h0 * size + start: 0.0}
    heap = [(_member_to_go(m, start, t0, window, width), 0.0, 0)]
    expansions = 0
    while heap:
        _, _, n = heapq.heappop(heap)
        c, h, t, g = cells[n], hs[n], ts[n], gs[n]
        if g > best[(t * 8 + h) * size + c] + SAME_G:
            continue  # a stale entry
        if t > window or (c == goal and _may_rest(m, table, reach, width, h, t, window)):
            path_c, path_h = [c], [h]
            k = parents[n]
            while k >= 0:
                path_c.append(cells[k])
                path_h.append(hs[k])
                k = parents[k]
            path_c.reverse()
            path_h.reverse()
            cost = g
            if t > window:  # complete along the exact distances
                cost += h_final[c]
                while c != goal:
                    step = -1
                    for d in headings:
                        if static[c, d]:
                            v = c + STEPS[d, 1] * width + STEPS[d, 0]
                            if abs(h_final[c] - STEP_COST[d] - h_final[v]) < COST_TOLERANCE and \
                                    _clear_of_resting(table, reach, resting, width, v, d if turns else 0, t + 1):
                                step = d
                                break
                    if step < 0:
                        return Status.INFEASIBLE, empty, empty, 0.0, expansions  # cannot happen with exact distances
                    c = c + STEPS[step, 1] * width + STEPS[step, 0]
                    path_c.append(c)
                    path_h.append(step if turns else 0)
            return Status.SOLVED, np.array(path_c), np.array(path_h), cost, expansions
        expansions += 1
        if expansions > budget:
            return Status.BUDGET, empty, empty, 0.0, expansions
        if expansions % CLOCK_EVERY == 0 and now() > stop_at:
            return Status.TIMEOUT, empty, empty, 0.0, expansions
        if t + 1 > tick_limit:
            continue
        if t + 1 > deadline:
            continue  # past its deadline to rest
        for k in range(-1, headings.shape[0]):  # inline, not _options: no list per expansion
            if k < 0:
                v, hv, g1 = c, h, g + 1.0
            else:
                d = headings[k]
                if not static[c, d]:
                    continue
                v, hv, g1 = c + STEPS[d, 1] * width + STEPS[d, 0], (d if turns else 0), g + STEP_COST[d]
                if t < window:
                    banned = False
                    for e in range(moves_ptr[t + 1], moves_ptr[t + 2]):
                        banned |= moves[e, 0] == c and moves[e, 1] == v
                    if banned:
                        continue
            if t < window:
                if not _allowed(table, reach, width, v, hv, t + 1, forbid, forbid_ptr, required, obstacles, ob_ptr,
                                resting):
                    continue
                f = g1 + max(_to_go(v, t + 1, width, goal, h_static, landmarks, landmark_next, landmark_dist,
                                    landmark_rest), float(rest_after - t - 1))
                if max(abs(v % width - goal % width), abs(v // width - goal // width)) > deadline - t - 1:
                    continue  # too far to rest in time
            else:
                if not _clear_of_resting(table, reach, resting, width, v, hv, t + 1):
                    continue
                f = g1 + h_final[v]
            if not np.isfinite(f):
                continue
            key = ((t + 1) * 8 + hv) * size + v
            if key in best and best[key] <= g1 + SAME_G:
                continue
            best[key] = g1
            cells.append(v)
            hs.append(hv)
            ts.append(t + 1)
            gs.append(g1)
            parents.append(n)
            heapq.heappush(heap, (f, -g1, len(cells) - 1))
    return Status.INFEASIBLE, empty, empty, 0.0, expansions


@numba.njit(cache=True)
def _search_pair(reach, width, headings, turns, window, tick_limit, m1, m2, budget, stop_at):
    """Two agents at once (a CBS meta-agent): the cheapest pair of timed paths that do not
    conflict with each other, each under its own constraints and on its own kind's moves. The state is both agents' cells,
    headings and whether they rest; the tick is part of it inside the window only (after it
    nothing depends on time). Returns (status, nodes 1, headings 1, nodes 2, headings 2, cost,
    expansions); TIMEOUT once the clock passes ``stop_at`` (a Deadline's ``at``)."""
    empty = np.zeros(0, dtype=np.int64)
    size = m1.static.shape[0] * 16
    span = window + 2
    t0 = np.int64(0)  # tick 0 as a variable: a literal 0 would compile every callee again for it
    if not (_member_allows(m1, m1.table, reach, width, m1.start, m1.h0, t0, window)
            and _member_allows(m2, m2.table, reach, width, m2.start, m2.h0, t0, window)):
        return Status.INFEASIBLE, empty, empty, empty, empty, 0.0, 0
    c1s, h1s, r1s, c2s, h2s, r2s = [m1.start], [m1.h0], [False], [m2.start], [m2.h0], [False]
    ts, gs, parents = [0], [0.0], [-1]
    best = {((m1.start * 8 + m1.h0) * 2 * size + (m2.start * 8 + m2.h0) * 2) * span: 0.0}
    heap = [(_member_to_go(m1, m1.start, t0, window, width) + _member_to_go(m2, m2.start, t0, window, width), 0.0, 0)]
    expansions = 0
    while heap:
        _, _, n = heapq.heappop(heap)
        c1, h1, r1, c2, h2, r2, t, g = c1s[n], h1s[n], r1s[n], c2s[n], h2s[n], r2s[n], ts[n], gs[n]
        key = (((c1 * 8 + h1) * 2 + r1) * size + (c2 * 8 + h2) * 2 + r2) * span + min(t, window + 1)
        if g > best[key] + SAME_G:
            continue
        if r1 and r2:
            count = 0
            k = n
            while k >= 0:
                count += 1
                k = parents[k]
            n1, hh1, n2, hh2 = np.empty(count, np.int64), np.empty(count, np.int64), np.empty(count, np.int64), \
                np.empty(count, np.int64)
            end1, end2 = 0, 0
            k, i = n, count - 1
            while k >= 0:
                n1[i], hh1[i], n2[i], hh2[i] = c1s[k], h1s[k], c2s[k], h2s[k]
                if not r1s[k] and end1 == 0:
                    end1 = i
                if not r2s[k] and end2 == 0:
                    end2 = i
                k, i = parents[k], i - 1
            return Status.SOLVED, n1[:end1 + 1], hh1[:end1 + 1], n2[:end2 + 1], hh2[:end2 + 1], g, expansions
        expansions += 1
        if expansions > budget:
            return Status.BUDGET, empty, empty, empty, empty, 0.0, expansions
        if expansions % CLOCK_EVERY == 0 and now() > stop_at:
            return Status.TIMEOUT, empty, empty, empty, empty, 0.0, expansions
        if t + 1 > tick_limit:
            continue
        first = _options(m1, m1.static, m1.table, reach, width, headings, turns, c1, h1, t, window, r1)
        second = _options(m2, m2.static, m2.table, reach, width, headings, turns, c2, h2, t, window, r2)
        for v1, g1h, cost1, q1, to_go1 in first:
            x1, y1 = v1 % width, v1 // width
            for v2, g2h, cost2, q2, to_go2 in second:
                if _collides(m1.table, reach, g1h, x1, y1, v2 % width, v2 // width, m2.kind8 + g2h):
                    continue
                if v1 == c2 and v2 == c1 and v1 != v2:
                    continue  # a swap
                g1 = g + cost1 + cost2
                f = g1 + to_go1 + to_go2
                key = (((v1 * 8 + g1h) * 2 + q1) * size + (v2 * 8 + g2h) * 2 + q2) * span + min(t + 1, window + 1)
                if key in best and best[key] <= g1 + SAME_G:
                    continue
                best[key] = g1
                c1s.append(v1)
                h1s.append(g1h)
                r1s.append(q1)
                c2s.append(v2)
                h2s.append(g2h)
                r2s.append(q2)
                ts.append(t + 1)
                gs.append(g1)
                parents.append(n)
                heapq.heappush(heap, (f, -g1, len(c1s) - 1))
    return Status.INFEASIBLE, empty, empty, empty, empty, 0.0, expansions


def _grouped(rows, window: int, columns) -> tuple[np.ndarray, np.ndarray]:
    """Rows (t, ...) as an int array sorted by t with a pointer array: group t is ptr[t]:ptr[t+1]."""
    rows = sorted(rows)
    array = np.array([columns(r) for r in rows], dtype=np.int64).reshape(len(rows), -1) if rows \
        else np.zeros((0, 3), dtype=np.int64)
    times = np.array([r[0] for r in rows], dtype=np.int64)
    return array, np.searchsorted(times, np.arange(window + 3), side="left").astype(np.int64)


@functools.lru_cache(maxsize=1024)
def completion_costs(graph: MoveGraph, goal: Cell, resting: tuple[tuple[int, int, int], ...]) -> np.ndarray:
    """(H*W,) the shortest distance to ``goal`` with agents at rest as obstacles (end of each move)."""
    edges = graph.static_edges
    if resting:
        blocked = graph.blocked_by(resting)
        edges = edges.copy()
        for h in graph.headings:
            dx, dy = DIRECTIONS[h]
            edges[:, :, h] &= ~shifted(blocked[h], dx, dy)
    return distances_to(graph, edges, goal).ravel()


NO_DEADLINE = 1 << 40


def _member(graph: MoveGraph, start: Cell, heading: int, goal: Cell, constraints: Constraints,
            window: int) -> Member | None:
    """One agent's constraints as the arrays the compiled searches read (None: contradictory)."""
    height, width = graph.shape
    turns = graph.model.footprint.turns
    canon = (lambda h: h) if turns else (lambda h: 0)
    pose = (lambda p: p) if turns else (lambda p: p - p % 8)  # another agent's kind, its heading canonical
    node = lambda x, y: y * width + x  # noqa: E731
    forbid, forbid_ptr = _grouped(constraints.forbidden, window, lambda r: (node(r[1], r[2]), canon(r[3])))
    moves, moves_ptr = _grouped(constraints.forbidden_moves, window,
                                lambda r: (node(r[1], r[2]), node(r[3], r[4])))
    obstacles, ob_ptr = _grouped(constraints.obstacles, window, lambda r: (r[1], r[2], pose(r[3])))
    required = np.full(window + 2, -1, dtype=np.int64)
    for t, x, y, h in constraints.required:
        state = node(x, y) * 8 + canon(h)
        if required[t] not in (-1, state):
            return None  # two required states at one tick
        required[t] = state
    resting = np.array([(t, x, y, pose(p)) for t, x, y, p in constraints.resting], dtype=np.int64).reshape(-1, 4)
    h_static = completion_costs(graph, goal, ())
    h_final = completion_costs(graph, goal, tuple(sorted({(x, y, pose(p)) for _, x, y, p in constraints.resting})))
    static, table, _, _ = graph.compiled
    return Member(forbid, forbid_ptr, moves, moves_ptr, required, obstacles, ob_ptr, resting,
                  *_landmarks(graph, constraints.required, goal, window), *_rest_rules(constraints, canon, turns),
                  h_static, h_final, node(*start), canon(heading), node(*goal), static, table, 8 * graph.kind)


def timed_path(graph: MoveGraph, nodes, headings, heading: int, cost: float) -> TimedPath:
    """A compiled search's node ids and headings per tick as a path; a footprint that does not
    turn, searched without headings, gets them back from its moves."""
    width = graph.shape[1]
    cells = np.stack([nodes % width, nodes // width], axis=1)
    if not graph.model.footprint.turns:
        headings = headings_of_moves(cells, heading)
    return TimedPath(cells, np.asarray(headings, dtype=np.int64), float(cost), graph.kind)


def plan_timed(graph: MoveGraph, start: Cell, heading: int, goal: Cell, constraints: Constraints = Constraints(),
               tick_limit: int = 10_000, budget: int = 5_000_000,
               deadline: Deadline = NEVER) -> tuple[TimedPath | None, Status, int]:
    """The cheapest timed path under ``constraints``: (path or None, status, expansions). The
    search gives up with BUDGET after ``budget`` expansions, with TIMEOUT once ``deadline``
    passes."""
    window = constraints.window()
    member = _member(graph, start, heading, goal, constraints, window)
    if member is None:
        return None, Status.INFEASIBLE, 0
    static, table, reach, headings = graph.compiled
    status, nodes, hs, cost, expansions = _search(static, table, reach, graph.shape[1], headings,
                                                  graph.model.footprint.turns, window, tick_limit, member, budget,
                                                  float(deadline.at))
    if status != Status.SOLVED:
        return None, Status(status), expansions
    return timed_path(graph, nodes, hs, heading, cost), Status.SOLVED, expansions


def plan_pair(graphs: MoveGraph | Sequence[MoveGraph], starts, headings, goals, constraints, tick_limit: int = 10_000,
              budget: int = 5_000_000, deadline: Deadline = NEVER) -> tuple[list[TimedPath] | None, Status, int]:
    """Two agents planned together, conflict-free with each other, each under its constraints:
    (the two paths or None, status, expansions). Optimal for the sum of their costs. ``graphs``:
    the graph of both, or of each (two kinds of a mixed fleet). ``budget`` and ``deadline`` as
    in :func:`plan_timed`."""
    graphs = (graphs, graphs) if isinstance(graphs, MoveGraph) else tuple(graphs)
    window = max(c.window() for c in constraints)
    members = [_member(graph, s, h, g, c, window)
               for graph, s, h, g, c in zip(graphs, starts, headings, goals, constraints)]
    if any(m is None for m in members):
        return None, Status.INFEASIBLE, 0
    _, _, reach, moves = graphs[0].compiled
    status, n1, h1, n2, h2, cost, expansions = _search_pair(
        reach, graphs[0].shape[1], moves, graphs[0].model.footprint.turns, window, tick_limit, members[0], members[1],
        budget, float(deadline.at))
    if status != Status.SOLVED:
        return None, Status(status), expansions
    paths = [timed_path(graphs[0], n1, h1, headings[0], 0.0), timed_path(graphs[1], n2, h2, headings[1], 0.0)]
    paths = [TimedPath(p.cells, p.headings, path_cost(p.cells), p.kind) for p in paths]
    return paths, Status.SOLVED, expansions


@functools.cache
def load_compiled_code() -> None:
    """Compile (or load from numba's cache) both searches and their clock once per process, so
    that no solver's time limit pays for it (the solvers call this before they start the clock)."""
    graph = tiny_graph()
    plan_timed(graph, (0, 0), 0, (2, 2))
    plan_pair(graph, ((0, 0), (2, 0)), (0, 0), ((2, 2), (0, 2)), [Constraints()] * 2)
    now()  # its object-mode call is compiled on first use, not cached (about 40 ms)


def _rest_rules(constraints: Constraints, canon, turns: bool):
    """The no-rest rules as an array (t, h); the deadline to rest and its heading (-1: any); the
    first tick from which resting is possible at some heading (a lower bound on the arrival)."""
    no_rest = np.array([(t, canon(h)) for t, h in constraints.no_rest], dtype=np.int64).reshape(-1, 2)
    deadline, heading = NO_DEADLINE, -1
    for t, h in constraints.must_rest:
        deadline, heading = min(deadline, t), canon(h)
    if len({canon(h) for _, h in constraints.must_rest}) > 1:
        deadline = -1  # two headings to rest at: impossible
    banned = {}
    for t, h in no_rest.tolist():
        banned[h] = max(banned.get(h, -1), t)
    headings = range(8) if turns else (0,)
    rest_after = min(banned.get(h, -1) for h in headings) + 1
    return no_rest, deadline, heading, rest_after


def _landmarks(graph: MoveGraph, required, goal: Cell, window: int):
    """The required cells in time order as (node, tick), for each tick the index of the next one
    at or after it, the static distance to each, and a lower bound on the cost from each to the end."""
    height, width = graph.shape
    marks = sorted({(t, x, y) for t, x, y, _ in required})
    landmarks = np.array([(y * width + x, t) for t, x, y in marks], dtype=np.int64).reshape(-1, 2)
    times = landmarks[:, 1]
    following = np.searchsorted(times, np.arange(window + 2), side="left").astype(np.int64)
    dist = np.stack([cost_to_go(graph, (x, y)).ravel() for _, x, y in marks]) if marks \
        else np.zeros((0, height * width))
    rest = np.zeros(len(marks))
    goal_node = goal[1] * width + goal[0]
    for k in range(len(marks) - 1, -1, -1):
        node = landmarks[k, 0]
        if k == len(marks) - 1:
            rest[k] = cost_to_go(graph, goal)[node // width, node % width]
        else:
            step = dist[k + 1, node]
            if landmarks[k + 1, 0] != goal_node:
                step = max(step, float(times[k + 1] - times[k]))
            rest[k] = step + rest[k + 1]
    return landmarks, following, dist, rest


def headings_of_moves(cells: np.ndarray, start: int) -> np.ndarray:
    """Each tick's heading: the direction of the last move, the start heading before any."""
    out = np.empty(len(cells), dtype=np.int64)
    heading = start
    for k in range(len(cells)):
        if k and (cells[k] != cells[k - 1]).any():
            heading = heading_of(int(cells[k, 0] - cells[k - 1, 0]), int(cells[k, 1] - cells[k - 1, 1]))
        out[k] = heading
    return out


def path_cost(cells: np.ndarray) -> float:
    """Moves' length plus idle ticks up to the last state (Added + Waiting of a timed path)."""
    steps = np.diff(np.asarray(cells), axis=0)
    lengths = np.hypot(steps[:, 0], steps[:, 1])
    return float(lengths.sum() + np.count_nonzero(lengths == 0))
