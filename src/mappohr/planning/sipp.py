"""Safe Interval Path Planning over placements: one agent's cheapest timed path around the
reserved paths of others, the low level of prioritized planning.

**What SIPP is.** Space-time A* (:mod:`.spacetime`) searches states (cell, heading, tick): one
per tick an agent could be somewhere. SIPP (Phillips and Likhachev, ICRA 2011) groups the ticks
instead: for each *placement* (a cell and a heading) the ticks at which it collides with no
reserved agent form maximal runs, its *safe intervals*, and a search node is a placement with
one of its safe intervals. A placement has a handful of intervals where it has hundreds of
ticks, so the search is far smaller. An edge is *wait and go*: wait in the current placement
(safe through the whole interval), then make one move, arriving at the earliest tick the target
interval allows.

**Placements and the model.** One tick is one move along a valid edge of the directed move graph
(:mod:`.graph`; the heading becomes the move's direction) or a stay (heading kept); conflicts are
checked between end states only (docs/model.md#collision-model), so a placement's safety at tick
t is the offset-table test of (cell, heading) against every reserved state at the end of tick t,
plus the swap rule on edges. Footprints that do not turn collide the same at every heading, so,
as in :mod:`.spacetime`, the heading is dropped from the placement for them and given back to the
path afterwards.

**Reservations** (:class:`Reserved`, built by :func:`reserve` from the earlier agents' timed
paths; the same as :func:`.cbs.reservations`): each earlier agent's state at every tick before its
final arrival, its rest at its goal from its arrival on, for ever, and its moves, which I may not
swap with. They are indexed by cell (sorted by cell node, with a pointer array) and counted in a
summed-area table. A placement's safe intervals are computed lazily the first time the search
reaches it, and cached for that search: the reserved states in the (2 reach + 1)^2 window of
cells around it are looked up in the offset table (which holds the grid test both ways); a
moving state makes its tick unsafe, a resting one every tick from its arrival on. A window with
no reserved state at all (one look-up in the summed-area table) is safe for ever.

**Costs are not time, and the dominance that keeps it exact.** The cost of a path is its moves'
lengths plus one per idle tick up to the final arrival (Added + Waiting plus the guide length,
docs/model.md#metrics). Every tick costs 1 except a diagonal move, which costs sqrt 2, so a path
that arrives at tick t after D diagonal moves has cost ``g = t + (sqrt 2 - 1) D``. Arriving
earlier at a placement's interval therefore does not dominate arriving later: the early arrival
may have taken more diagonals. Each (placement, interval) keeps a set of labels (t, D), Pareto on
both: label (t1, D1) dominates (t2, D2) when t1 <= t2 and D1 <= D2, because the first can wait
in the (safe) interval until t2, at cost ``g1 + (t2 - t1) = t2 + (sqrt 2 - 1) D1 <= g2``, and from
there do whatever the second does. Past the *window* (the latest reserved tick, the last arrival
of the earlier agents) nothing depends on time any more, so there two labels of one interval
compare by cost alone (the cheaper one can replay the other's moves shifted in time). A wait and
go edge arrives at the earliest tick its target interval, the source interval, the tick limit
and the swap rule allow; any later arrival there has the same D, so it is dominated. Under these
dominances every feasible timed path is dominated, step by step, by some label the search keeps;
the search is A* on ``f = g + h`` with the static cost-to-go ``h`` (admissible) and stops when it
pops a label at the goal whose interval runs for ever (the agent may rest there: no reserved
agent collides with it there later). Hence the cost is exactly the optimum of
:func:`.spacetime.plan_timed` under ``reservations(paths)``; the tests check that on random cases.

**Earliest arrival only** (``exact=False``): classic SIPP, one label per interval, the earliest
arrival; a later one is dropped whatever its diagonals. Any timed path is still dominated in
time, so the search finds a path whenever the exact one does (within the same limits), but it
may cost up to the path's extra diagonals more than the optimum (the test case of a diagonal
that hides a straight way). Where an agent must wait for others, the exact Pareto sets hold
many labels per interval: on lax-32-train, planning everybody as pibt-pp does (32 aircraft),
this mode took 2.9-5.1 x less time (median 1.8 s against 8.0 s) for sums of costs 2.1% higher
(0.2% lower to 7.5% higher): ``python benchmarks/bench_pp.py --old pibt-pp-exact --new pibt-pp
--cases lax-32-train``, one run at abe6d41.

**Limits, as in space-time A*.** The tick limit binds as it does there: space-time A* generates
states up to ``tick_limit``, but a state one tick past the window is completed along static
distances whatever the limit, so a path is cut by the limit only when the limit comes before the
window ends (and then it must rest at its goal by the limit). SIPP applies the same rule: labels
arrive by ``tick_limit`` when ``tick_limit <= window``, and are not limited otherwise. The search
gives up with BUDGET after ``budget`` expansions and with TIMEOUT once its
:class:`~.problem.Deadline` passes, looked at every ``CLOCK_EVERY`` expansions from the
compiled code (:func:`.problem.now`).

**Cost of a search.** Safe intervals are computed for the placements the search reaches only;
the cache (one int per placement) and the labels live for one search. Memory grows with the
labels, a few tens of bytes each: a budget of 5 million expansions means some hundreds of MB.
"""

from __future__ import annotations

import functools
import heapq
import math
from typing import Iterable, NamedTuple

import numba
import numpy as np

from ..geometry import HEADING_OF_STEP, STEPS
from .graph import MoveGraph, cost_to_go, tiny_graph
from .problem import CLOCK_EVERY, COST_TOLERANCE, NEVER, Deadline, Status, TimedPath, now
from .spacetime import path_cost, timed_path

#: A tick no interval reaches: "for ever".
FOREVER = 1 << 40
DIAGONAL_EXTRA = math.sqrt(2.0) - 1.0


class Reserved(NamedTuple):
    """The earlier agents' reserved states, indexed by cell, as the compiled search reads them
    (a record passed whole, read by name)."""

    ptr: np.ndarray     # (H*W + 1,): the states at node n are ptr[n]:ptr[n + 1]
    xs: np.ndarray      # x of each state (sorted by node)
    ticks: np.ndarray   # its tick (for a resting state: its arrival)
    headings: np.ndarray  # its pose: heading (0 for footprints that do not turn) + 8 * kind (:mod:`.graph`)
    resting: np.ndarray   # bool: at rest from its tick on, for ever
    box: np.ndarray     # (H + 1, W + 1) summed-area table of the state counts per cell
    swaps: np.ndarray   # sorted keys (t * H*W + u) * 8 + k: the move out of node u along k is banned at tick t
    window: int         # the latest reserved tick (-1: none)


def reserve(graph: MoveGraph, paths: Iterable[TimedPath]) -> Reserved:
    """The reservations of ``paths`` (those of :func:`.cbs.reservations`): their states tick by
    tick before their final arrival, their rest at their goals from it on, their moves (no swaps)."""
    height, width = graph.shape
    size = height * width
    turns = graph.model.footprint.turns
    nodes, xs, ticks, headings, resting, swaps = [], [], [], [], [], []
    window = -1
    for p in paths:
        cells = np.asarray(p.cells, dtype=np.int64)
        hs = np.asarray(p.poses(), dtype=np.int64) if turns else np.full(len(cells), 8 * p.kind, dtype=np.int64)
        arrival = len(cells) - 1
        window = max(window, arrival)
        nodes.append(cells[:, 1] * width + cells[:, 0])
        xs.append(cells[:, 0])
        ticks.append(np.arange(arrival + 1, dtype=np.int64))
        headings.append(hs)
        rest = np.zeros(arrival + 1, dtype=bool)
        rest[-1] = True
        resting.append(rest)
        step = cells[:-1] - cells[1:]  # from where it ended a tick back to where it began it
        moved = np.flatnonzero(np.any(step != 0, axis=1))
        t = moved + 1
        k = HEADING_OF_STEP[step[moved, 0] + 1, step[moved, 1] + 1]
        swaps.append((t * size + nodes[-1][t]) * 8 + k)
    cat = lambda parts, dtype: np.concatenate(parts).astype(dtype) if parts else np.zeros(0, dtype)  # noqa: E731
    nodes, xs, ticks = cat(nodes, np.int64), cat(xs, np.int64), cat(ticks, np.int64)
    headings, resting = cat(headings, np.int64), cat(resting, bool)
    order = np.argsort(nodes, kind="stable")
    counts = np.bincount(nodes, minlength=size) if len(nodes) else np.zeros(size, dtype=np.int64)
    ptr = np.zeros(size + 1, dtype=np.int64)
    np.cumsum(counts, out=ptr[1:])
    box = np.zeros((height + 1, width + 1), dtype=np.int64)
    box[1:, 1:] = counts.reshape(height, width).cumsum(axis=0).cumsum(axis=1)
    return Reserved(ptr, xs[order], ticks[order], headings[order], resting[order], box,
                    np.sort(cat(swaps, np.int64)), window)


@numba.njit(cache=True)
def _intervals(key, turns, width, height, table, reach, reserved, buffer, starts, ends, heads):
    """Append the safe intervals of placement ``key`` to starts/ends (and an empty label list to
    heads for each); return how many."""
    ptr, xs, ticks, headings, resting, box = (reserved.ptr, reserved.xs, reserved.ticks, reserved.headings,
                                              reserved.resting, reserved.box)
    if turns:
        c, h = key // 8, key % 8
    else:
        c, h = key, 0
    x, y = c % width, c // width
    x0, x1, y0, y1 = max(0, x - reach), min(width - 1, x + reach), max(0, y - reach), min(height - 1, y + reach)
    found = 0
    forever = FOREVER
    if box[y1 + 1, x1 + 1] - box[y0, x1 + 1] - box[y1 + 1, x0] + box[y0, x0] > 0:
        for oy in range(y0, y1 + 1):
            row = oy * width
            for e in range(ptr[row + x0], ptr[row + x1 + 1]):
                if table[h, headings[e], oy - y + reach, xs[e] - x + reach]:
                    if resting[e]:
                        forever = min(forever, ticks[e])
                    else:
                        buffer[found] = ticks[e]
                        found += 1
    unsafe = np.sort(buffer[:found])
    count = 0
    begin = 0
    for k in range(found):
        tick = unsafe[k]
        if tick >= forever:
            break
        if tick > begin:
            starts.append(begin)
            ends.append(tick - 1)
            heads.append(-1)
            count += 1
        begin = max(begin, tick + 1)
    if begin < forever:
        starts.append(begin)
        ends.append(forever - 1 if forever < FOREVER else FOREVER)
        heads.append(-1)
        count += 1
    return count


@numba.njit(cache=True, inline="always")
def _banned(swaps, key):
    k = np.searchsorted(swaps, key)
    return k < swaps.shape[0] and swaps[k] == key


@numba.njit(cache=True)
def _search(static, table, reach, width, height, headings, turns, task, reserved, limit, budget, stop_at):
    """SIPP for one agent, ``task`` = (start node, start heading, goal node, static distance to
    the goal, whether the agent stops for good where it first reaches its goal, whether labels
    are Pareto on (tick, diagonals) or the earliest arrival only). Returns
    (status, node per tick, heading per tick, expansions); TIMEOUT once the planning clock
    (:func:`.problem.now`) passes ``stop_at`` (a Deadline's ``at``)."""
    start, h0, goal, h_static, parks, exact = task
    swaps, window = reserved.swaps, reserved.window
    empty = np.zeros(0, dtype=np.int64)
    size = static.shape[0]
    keys = size * 8 if turns else size
    first = np.full(keys, -1, dtype=np.int64)   # the placement's first interval id (-1: not computed)
    number = np.zeros(keys, dtype=np.int32)     # how many intervals it has
    buffer = np.empty(max(1, reserved.ticks.shape[0]), dtype=np.int64)
    # Intervals (id 0 is a dummy, so that the lists' types are known) and their label lists.
    starts, ends, heads = [0], [0], [-1]
    # Labels: placement key, interval id, tick, diagonals, parent, alive, next label of the interval.
    lkey, lint, lt, ld, lpar, alive, lnext = [0], [0], [0], [0], [0], [False], [0]
    extra = DIAGONAL_EXTRA

    k0 = start * 8 + h0 if turns else start
    first[k0] = len(starts)
    number[k0] = _intervals(k0, turns, width, height, table, reach, reserved, buffer, starts, ends, heads)
    j0 = first[k0]
    if number[k0] == 0 or starts[j0] > 0 or not np.isfinite(h_static[start]):
        return Status.INFEASIBLE, empty, empty, 0
    lkey.append(k0)
    lint.append(j0)
    lt.append(0)
    ld.append(0)
    lpar.append(-1)
    alive.append(True)
    lnext.append(-1)
    heads[j0] = 1
    heap = [(np.floor(h_static[start] * 1e9 + 0.5), 0.0, 1)]
    expansions = 0
    while heap:
        _, _, n = heapq.heappop(heap)
        if not alive[n]:
            continue  # dominated after it was queued
        key, j, t, dg = lkey[n], lint[n], lt[n], ld[n]
        c = key // 8 if turns else key
        if c == goal and ends[j] >= FOREVER:  # it may rest here for ever: done
            count = t + 1
            out_c = np.empty(count, dtype=np.int64)
            out_h = np.empty(count, dtype=np.int64)
            m, upto = n, count - 1
            while m >= 0:
                mc = lkey[m] // 8 if turns else lkey[m]
                mh = lkey[m] % 8 if turns else 0
                for s in range(lt[m], upto + 1):
                    out_c[s], out_h[s] = mc, mh
                upto = lt[m] - 1
                m = lpar[m]
            return Status.SOLVED, out_c, out_h, expansions
        if c == goal and parks:
            continue  # it would stop here, inside an interval that ends: a dead end
        expansions += 1
        if expansions > budget:
            return Status.BUDGET, empty, empty, expansions
        if expansions % CLOCK_EVERY == 0 and now() > stop_at:
            return Status.TIMEOUT, empty, empty, expansions
        leave_by = min(ends[j] + 1, limit)  # the latest tick it can arrive elsewhere
        if t + 1 > leave_by:
            continue
        for k in range(headings.shape[0]):
            d = headings[k]
            if not static[c, d]:
                continue
            v = c + STEPS[d, 1] * width + STEPS[d, 0]
            h_v = h_static[v]
            if not np.isfinite(h_v):
                continue
            q = v * 8 + d if turns else v
            if first[q] < 0:
                first[q] = len(starts)
                number[q] = _intervals(q, turns, width, height, table, reach, reserved, buffer, starts, ends, heads)
            d1 = dg + (1 if STEPS[d, 0] != 0 and STEPS[d, 1] != 0 else 0)
            for jj in range(first[q], first[q] + number[q]):
                if starts[jj] > leave_by:
                    break
                if ends[jj] < t + 1:
                    continue
                arrive = max(t + 1, starts[jj])
                last = min(leave_by, ends[jj])
                while arrive <= last and arrive <= window and _banned(swaps, (arrive * size + c) * 8 + d):
                    arrive += 1
                if arrive > last:
                    continue
                g1 = arrive + extra * d1
                # Dominance against the labels of this interval (see the module docstring).
                past = arrive > window
                dominated = False
                prev, e = -1, heads[jj]
                while e >= 0:
                    following = lnext[e]
                    if alive[e]:
                        te, de = lt[e], ld[e]
                        ge, timeless = te + extra * de, past and te > window
                        if (te <= arrive and (de <= d1 or not exact)) or (timeless and ge <= g1 + COST_TOLERANCE):
                            dominated = True
                            break
                        if (arrive <= te and (d1 <= de or not exact)) or (timeless and g1 <= ge + COST_TOLERANCE):
                            alive[e] = False
                    if not alive[e]:  # unlink it
                        if prev < 0:
                            heads[jj] = following
                        else:
                            lnext[prev] = following
                    else:
                        prev = e
                    e = following
                if dominated:
                    continue
                lkey.append(q)
                lint.append(jj)
                lt.append(arrive)
                ld.append(d1)
                lpar.append(n)
                alive.append(True)
                lnext.append(heads[jj])
                heads[jj] = len(lkey) - 1
                # f rounded to 1e-9, so that equal costs summed in another order tie and the
                # tie-break (deeper first) decides, not floating-point noise.
                heapq.heappush(heap, (np.floor((g1 + h_v) * 1e9 + 0.5), -g1, len(lkey) - 1))
    return Status.INFEASIBLE, empty, empty, expansions


def plan_sipp(graph: MoveGraph, start, heading: int, goal, reserved: Reserved, tick_limit: int = 10_000,
              budget: int = 5_000_000, deadline: Deadline = NEVER, parks: bool = False, exact: bool = True
              ) -> tuple[TimedPath | None, Status, int]:
    """The cheapest timed path around ``reserved`` (:func:`reserve`): (path or None, status,
    expansions); the same cost as ``plan_timed(graph, start, heading, goal, reservations(paths))``.
    ``tick_limit``, ``budget`` and ``deadline`` as in :func:`.spacetime.plan_timed`. ``parks``:
    the path does not reach the goal before its final arrival, for an agent that stops for good
    where it first reaches its goal (the world's grid mode, docs/model.md#the-episode).
    ``exact=False``: the earliest arrival per safe interval only, faster, not always the
    cheapest (module docstring)."""
    height, width = graph.shape
    turns = graph.model.footprint.turns
    static, table, reach, headings = graph.compiled
    window = reserved.window
    limit = tick_limit if tick_limit < window + 1 else FOREVER  # as in space-time A* (module docstring)
    h_static = cost_to_go(graph, tuple(goal)).ravel()
    task = (start[1] * width + start[0], heading if turns else 0, goal[1] * width + goal[0], h_static, parks, exact)
    status, nodes, hs, expansions = _search(static, table, reach, width, height, headings, turns, task, reserved,
                                            limit, budget, float(deadline.at))
    if status != Status.SOLVED:
        return None, Status(status), expansions
    path = timed_path(graph, nodes, hs, heading, 0.0)
    return TimedPath(path.cells, path.headings, path_cost(path.cells), graph.kind), Status.SOLVED, expansions


@functools.cache
def load_compiled_code() -> None:
    """Compile (or load from numba's cache) the search once per process, before any clock starts."""
    graph = tiny_graph()
    plan_sipp(graph, (0, 0), 0, (2, 2), reserve(graph, []))
    now()
