"""Offline solvers with full knowledge of every agent: CBS (optimal) and prioritized planning.

Both plan timed paths (:mod:`.spacetime`, :mod:`.sipp`) whose conflicts are those of the collision model: at
the end of a tick two agents collide by the grid test, or they swapped cells. An agent that has
arrived rests at its goal for ever and is still an obstacle. The cost of a solution is the sum
over agents of moves' lengths and idle ticks before the final arrival, i.e. Added + Waiting
(docs/model.md#metrics) plus the guide lengths: the lowest Added + Waiting any controller can reach without Back.

- :func:`cbs`: Conflict-Based Search (Sharon et al. 2015) with disjoint splitting (Li et al.
  2019): at the earliest conflict, one child requires agent i to be in its state at that tick
  (so every other agent must keep clear of i's whole footprint there, a constraint on a region
  as large agents need, Li et al. AAAI 2019), the other forbids that state to i; the two split
  the solutions in two, so none is explored twice. When one of the two rests at its goal, the
  split is on whether it rests there by that tick (then it is an obstacle there for ever) or
  not (target reasoning, Li et al. 2020). Swaps split the classic way. Two agents that keep
  conflicting are merged and planned by a joint search (MA-CBS; pairs at most, see
  :func:`cbs`). Nodes are taken cheapest first (ties: fewer conflicts), so the first
  conflict-free node is optimal for the sum of costs.
- :func:`prioritized`: each agent in turn, cheapest around the reserved paths of those before
  it (and their rest at their goals); orders after the first are drawn from a seeded generator
  until one succeeds or the time runs out. Its low level is SIPP over placements
  (:mod:`.sipp`), which returns the same optimal cost per agent as space-time A* around
  :func:`reservations` in a fraction of the time; ``low_level="spacetime"`` keeps the old one,
  the reference of the tests and of ``benchmarks/bench_pp.py``.

Both stop at a wall-clock limit and then report failure (``timeout``), never a solution they
have not proved conflict-free. The limit is looked at between CBS nodes and inside every
low-level search (every few hundred expansions, :mod:`.spacetime`), so that it holds to a few
milliseconds plus the set-up of one search; a node budget per search bounds memory too.
"""

from __future__ import annotations

import collections
import heapq
import itertools
import time
from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np

from .graph import MoveGraph
from .problem import Cell, Deadline, Problem, Solution, Status, TimedPath
from .sipp import load_compiled_code as load_sipp_code
from .sipp import plan_sipp, reserve
from .spacetime import Constraints, load_compiled_code, plan_pair, plan_timed


def plan_group(problem: Problem, group: tuple[int, ...], constraints: Sequence[Constraints], budget: int,
               deadline: Deadline) -> tuple[list[TimedPath] | None, int]:
    """The cheapest timed paths of one agent, or of two together (a meta-agent), each under
    its constraints (``constraints[i]`` for agent i): (paths or None, expansions). Raises
    :class:`OutOfBudget` when the search spends ``budget`` expansions without an answer, or
    ``deadline`` passes first."""
    pick = lambda values: tuple(values[i] for i in group)  # noqa: E731
    if len(group) == 1:
        path, status, expansions = plan_timed(problem.graph_of(group[0]), *pick(problem.starts),
                                              *pick(problem.headings), *pick(problem.goals), *pick(constraints),
                                              problem.tick_limit, budget, deadline)
        paths = [path]
    else:
        paths, status, expansions = plan_pair([problem.graph_of(i) for i in group], pick(problem.starts),
                                              pick(problem.headings), pick(problem.goals), pick(constraints),
                                              problem.tick_limit, budget, deadline)
    if status in (Status.BUDGET, Status.TIMEOUT):
        raise OutOfBudget(expansions)
    return (paths if status == Status.SOLVED else None), expansions


class OutOfBudget(Exception):
    """A low-level search spent its whole budget or ran out of time: the solver stops, undecided."""


@dataclass(frozen=True)
class Conflict:
    """Agents i and j conflict at the end of tick t: a collision, or a swap (``swap=True``)."""

    t: int
    i: int
    j: int
    swap: bool = False


def conflicts(graph: MoveGraph, paths: Sequence[TimedPath]) -> list[Conflict]:
    """Every conflicting (tick, pair), by tick then pair."""
    horizon = max(p.arrival for p in paths) + 1
    states = [np.array([p.posed(t) for t in range(horizon)]) for p in paths]  # x, y, pose
    reach, table = graph.reach, graph.pose_table
    found = []
    for i, j in itertools.combinations(range(len(paths)), 2):
        a, b = states[i], states[j]
        dx, dy = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
        near = (np.abs(dx) <= reach) & (np.abs(dy) <= reach)
        hit = np.zeros(horizon, dtype=bool)
        hit[near] = table[a[near, 2], b[near, 2], dy[near] + reach, dx[near] + reach]
        swap = np.zeros(horizon, dtype=bool)
        swap[1:] = (np.all(a[1:, :2] == b[:-1, :2], axis=1) & np.all(b[1:, :2] == a[:-1, :2], axis=1)
                    & np.any(a[1:, :2] != b[1:, :2], axis=1))
        found += [Conflict(int(t), i, j, swap=bool(swap[t] and not hit[t])) for t in np.flatnonzero(hit | swap)]
    return sorted(found, key=lambda c: (c.t, c.i, c.j))


@dataclass(order=True)
class _Node:
    cost: float
    conflicts: int  # how many: fewer first among equal costs
    order: int
    constraints: tuple[Constraints, ...] = field(compare=False)
    paths: tuple[TimedPath, ...] = field(compare=False)
    found: list[Conflict] = field(compare=False)  # the conflicts themselves, earliest first


def _node(order: int, constraints, paths, graph: MoveGraph) -> _Node:
    """A CBS node; its conflicts are found once, here."""
    found = conflicts(graph, paths)
    return _Node(sum(p.cost for p in paths), len(found), order, tuple(constraints), tuple(paths), found)


def cbs(problem: Problem, deadline: Deadline | float = 60.0, budget: int = 5_000_000,
        merge_after: int = 64) -> Solution:
    """Optimal (sum of costs) conflict-free paths by CBS with disjoint splitting; see the module.
    ``deadline``: a :class:`~.problem.Deadline`, or seconds from when the search starts.

    Two agents that have conflicted ``merge_after`` times are merged into a meta-agent, planned
    by a joint search of the pair, and the search restarts from the root (MA-CBS with merge
    and restart, Sharon et al. 2012, Boyarski et al. 2015): splitting state by state is hopeless
    when two large agents graze each other over many ticks, and a joint search is not.

    Agents are merged in pairs at most. A conflict that involves an agent already in a pair
    is counted but never merges: a merged pair and a third agent (or two pairs) keep being
    split by plain CBS constraints, which stays optimal, only slower. Groups of three would
    need a joint search of N agents (about 1,000 joint moves per state for three, against 100
    for a pair), which is not built. ``Solution.merged`` lists the pairs merged on the way.
    """
    load_compiled_code()  # once per process, before the clock starts
    started, deadline = time.perf_counter(), Deadline.of(deadline)
    groups = tuple((i,) for i in range(len(problem.starts)))
    tally = _Tally()
    while True:
        outcome = _search(problem, groups, started, deadline, budget, merge_after, tally)
        if isinstance(outcome, Solution):
            outcome.expansions, outcome.nodes = tally.expansions, tally.nodes
            outcome.merged = tuple(g for g in groups if len(g) > 1)
            return outcome
        a, b = outcome  # merge and restart
        groups = tuple(g for g in groups if a not in g and b not in g) + ((a, b),)


@dataclass
class _Tally:
    """Work done across restarts, kept up to date so that a timeout reports it too."""

    expansions: int = 0  # low-level
    nodes: int = 0       # CBS nodes expanded


def _search(problem: Problem, groups, started: float, deadline: Deadline, budget: int, merge_after: int,
            tally: _Tally):
    """One CBS over ``groups``: a Solution, or a pair of agents to merge."""
    count = len(problem.starts)
    unconstrained = tuple(Constraints() for _ in range(count))
    finished = lambda status, paths=None: Solution(status, paths, time.perf_counter() - started, 0)  # noqa: E731
    try:
        root = _replanned(problem, groups, [None] * count, unconstrained, range(count), budget, deadline, tally)
        if root is None:
            return finished(Status.INFEASIBLE)
        counter = itertools.count()
        frontier = [_node(next(counter), unconstrained, root, problem.graph)]
        together = collections.Counter()
        while frontier:
            if deadline.passed():
                return finished(Status.TIMEOUT)
            node = heapq.heappop(frontier)
            if not node.found:
                return finished(Status.SOLVED, list(node.paths))
            tally.nodes += 1
            conflict = node.found[0]
            pair = (conflict.i, conflict.j)
            together[pair] += 1
            if together[pair] >= merge_after and (conflict.i,) in groups and (conflict.j,) in groups:
                return pair
            for constraints, replan in _split(problem, node, conflict):
                paths = _replanned(problem, groups, node.paths, constraints, replan, budget, deadline, tally)
                if paths is not None:
                    heapq.heappush(frontier, _node(next(counter), constraints, paths, problem.graph))
    except OutOfBudget:
        return finished(Status.TIMEOUT)
    return finished(Status.INFEASIBLE)


def _replanned(problem: Problem, groups, paths, constraints, agents, budget: int, deadline: Deadline,
               tally: _Tally):
    """``paths`` with the groups of ``agents`` replanned under ``constraints`` (None: one has no
    path). Raises :class:`OutOfBudget` past ``deadline`` or when a search spends ``budget``."""
    paths = list(paths)
    for group in (g for g in groups if any(a in g for a in agents)):
        if deadline.passed():  # the searches look too, but only once they run
            raise OutOfBudget(0)
        try:
            planned, expansions = plan_group(problem, group, constraints, budget, deadline)
        except OutOfBudget as stop:
            tally.expansions += stop.args[0]
            raise
        tally.expansions += expansions
        if planned is None:
            return None
        for a, path in zip(group, planned):
            paths[a] = path
    return paths


def _split(problem: Problem, node: _Node, conflict: Conflict):
    """The two children of a conflict: (constraints per agent, agents to replan) each."""
    t, i, j = conflict.t, conflict.i, conflict.j
    cons = node.constraints
    if conflict.swap:
        for a in (i, j):
            (ux, uy), (vx, vy) = node.paths[a].state(t - 1)[:2], node.paths[a].state(t)[:2]
            child = list(cons)
            child[a] = replace(cons[a], forbidden_moves=cons[a].forbidden_moves + ((t, ux, uy, vx, vy),))
            yield tuple(child), (a,)
        return
    resting = [a for a in (i, j) if t >= node.paths[a].arrival]
    if resting:
        yield from _split_target(problem, node, t, resting[0])
        return
    state = (t, *node.paths[i].state(t))
    # i must be in its state at t: every other agent keeps clear of it then.
    x, y, h = state[1:]
    graph = problem.graph_of(i)
    child = [replace(c, obstacles=c.obstacles + ((t, *node.paths[i].posed(t)),)) for c in cons]
    child[i] = replace(cons[i], required=cons[i].required + (state,))
    hit = tuple(b for b in range(len(cons)) if b != i and graph.collides((x, y), h, *_place(node.paths[b], t)))
    yield tuple(child), hit
    # i must not be in it.
    child = list(cons)
    child[i] = replace(cons[i], forbidden=cons[i].forbidden + (state,))
    yield tuple(child), (i,)


def _split_target(problem: Problem, node: _Node, t: int, a: int):
    """Agent a rests at its goal during the conflict: either it rests there at that heading from
    t or earlier, and then it is an obstacle there for ever; or it does not (Li et al. 2020)."""
    cons = node.constraints
    x, y, h = node.paths[a].state(t)
    graph = problem.graph_of(a)
    child = [replace(c, resting=c.resting + ((t, *node.paths[a].posed(t)),)) for c in cons]
    child[a] = replace(cons[a], must_rest=cons[a].must_rest + ((t, h),))
    hit = tuple(b for b in range(len(cons)) if b != a and any(
        graph.collides((x, y), h, *_place(node.paths[b], s))
        for s in range(t, max(t, node.paths[b].arrival) + 1)))
    yield tuple(child), hit
    child = list(cons)
    child[a] = replace(cons[a], no_rest=cons[a].no_rest + ((t, h),))
    yield tuple(child), (a,)


def _place(path: TimedPath, t: int) -> tuple[Cell, int]:
    x, y, pose = path.posed(t)
    return (x, y), pose


#: :func:`prioritized`'s settings for a first plan fast with many large agents (lacam's first
#: plan, pibt-pp's plannings): the shortest ways first (see below by how much); earliest
#: arrivals only (``exact=False``: on lax-32-train's first plans 4.5 x faster for sums of costs
#: 2.1% higher, planning/sipp.py); the agent that found no path first in the next order (at 48
#: aircraft, on generated validation cases, one whose start the earlier ones run over: drawn
#: orders ran out of time there).
QUICK = dict(first="shortest", exact=False, reorder="promote")


def prioritized(problem: Problem, deadline: Deadline | float = 60.0, seed: int = 0, budget: int = 5_000_000,
                orders: int = 20, low_level: str = "sipp", fixed: Sequence[bool] | None = None,
                parks: bool = False, first: str = "index", exact: bool = True, reorder: str = "random"
                ) -> Solution:
    """Prioritized planning: agents in index order (``first="shortest"``: by their static
    distance to go, shortest first, ties by index), then seeded random orders (``reorder=
    "promote"``: the last order with the agent that found no path moved to the front, a drawn
    one where that order was tried), until one works or ``orders`` were tried or ``deadline`` (a
    :class:`~.problem.Deadline`, or seconds from the start) passes.
    ``fixed[i]``: agent i stays where it is, an obstacle for ever, planned around by all.
    ``parks``: no path reaches its goal before its final arrival; ``exact=False``: SIPP keeps
    the earliest arrival per safe interval only, faster, each path not always the cheapest
    (both SIPP only; see :func:`.sipp.plan_sipp`).

    Each agent gets its cheapest path around the reserved paths of those before it (their states
    tick by tick, their rest at their goals, no swaps with their moves); an order fails at the
    first agent that has none, or none that arrives by the tick limit. ``low_level`` picks the
    single-agent search: ``"sipp"`` (default), Safe Interval Path Planning over placements
    (:mod:`.sipp`); ``"spacetime"``, the time-expanded A* of :mod:`.spacetime` around
    :func:`reservations`, kept as the reference the tests and ``benchmarks/bench_pp.py`` compare
    with. Both return the optimal cost for each agent (SIPP when ``exact``), so the two differ
    only in speed (and in which of equally cheap paths they pick)."""
    if low_level not in ("sipp", "spacetime"):
        raise ValueError(f"low_level must be 'sipp' or 'spacetime', got {low_level!r}")
    if first not in ("index", "shortest"):
        raise ValueError(f"first must be 'index' or 'shortest', got {first!r}")
    if reorder not in ("random", "promote"):
        raise ValueError(f"reorder must be 'random' or 'promote', got {reorder!r}")
    if low_level == "spacetime" and (parks or not exact):
        raise ValueError("parks and exact=False need low_level='sipp'")
    load_compiled_code()  # once per process, before the clock starts
    load_sipp_code()
    started, deadline = time.perf_counter(), Deadline.of(deadline)
    count = len(problem.starts)
    standing = {i: problem.standing(i) for i in range(count) if fixed is not None and fixed[i]}
    free = [i for i in range(count) if i not in standing]
    if first == "shortest":
        # On lax-24-train (pibt-pp's first plans, parks=True) 1.7 x faster than the index order
        # and 5% cheaper: the short ones are out of the way before the long ones plan round them.
        free.sort(key=problem.alone)
    rng = np.random.default_rng(seed)
    expansions, order, tried, failed = 0, free, set(), None
    for attempt in range(orders):
        if attempt > 0:
            order = _next_order(order, failed, reorder, tried, lambda: [free[k] for k in rng.permutation(len(free))])
        tried.add(tuple(order))
        paths: dict[int, TimedPath] = dict(standing)
        for a in order:
            if deadline.passed():
                return Solution(Status.TIMEOUT, None, time.perf_counter() - started, expansions, attempt + 1)
            if low_level == "sipp":
                planned, status, spent = plan_sipp(problem.graph_of(a), problem.starts[a], problem.headings[a],
                                                   problem.goals[a], reserve(problem.graph, paths.values()),
                                                   problem.tick_limit, budget, deadline, parks, exact)
                if status in (Status.BUDGET, Status.TIMEOUT):
                    return Solution(Status.TIMEOUT, None, time.perf_counter() - started, expansions + spent,
                                    attempt + 1)
                planned = [planned] if planned is not None else None
            else:
                try:
                    planned, spent = plan_group(problem, (a,), {a: reservations(paths.values())}, budget, deadline)
                except OutOfBudget as stop:
                    return Solution(Status.TIMEOUT, None, time.perf_counter() - started, expansions + stop.args[0],
                                    attempt + 1)
            expansions += spent
            if planned is not None and planned[0].arrival > problem.tick_limit:
                planned = None  # the searches bind the limit inside the window only (.sipp)
            if planned is None:
                failed = a
                break
            paths[a] = planned[0]
        else:
            return Solution(Status.SOLVED, [paths[a] for a in range(count)], time.perf_counter() - started,
                            expansions, attempt + 1)
    return Solution(Status.INFEASIBLE, None, time.perf_counter() - started, expansions, orders)


def _next_order(order: list[int], failed: int, reorder: str, tried: set, drawn) -> list[int]:
    """The order after ``order`` failed at agent ``failed``: a drawn one (``drawn()``), or with
    ``reorder="promote"`` the same with the agent that failed first, unless that was tried."""
    if reorder == "promote":
        promoted = [failed, *(b for b in order if b != failed)]
        if tuple(promoted) not in tried:
            return promoted
    return drawn()


def reservations(paths) -> Constraints:
    """Constraints that keep an agent clear of ``paths``: their states tick by tick (at their
    poses), their rest at their goals from the arrival on, and the swaps with their moves."""
    obstacles, resting, moves = [], [], []
    for p in paths:
        for t in range(p.arrival):
            obstacles.append((t, *p.posed(t)))
        resting.append((p.arrival, *p.posed(p.arrival)))
        for t in range(1, p.arrival + 1):
            (ux, uy), (vx, vy) = p.cells[t - 1], p.cells[t]
            if (ux, uy) != (vx, vy):
                moves.append((t, int(vx), int(vy), int(ux), int(uy)))
    return Constraints(obstacles=tuple(obstacles), resting=tuple(resting), forbidden_moves=tuple(moves))
