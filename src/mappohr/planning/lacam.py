"""LaCAM* for large agents: a search over configurations, PIBT proposing each next one.

See docs/model.md#lacam-for-large-agents.

LaCAM (Okumura, AAAI 2023) searches the space of *configurations*, every agent's placement
(cell and heading) at one tick, depth first. A configuration's successors are generated
lazily: each high-level node keeps a queue of *constraints* ("agent i goes to placement v",
built one agent at a time, breadth first, in the node's priority order), and each time the
node is visited the next constraint is handed to PIBT (:mod:`.pibt`), which completes it
into a whole next configuration or fails. Because every combination of moves is eventually
tried as a constraint, the search is complete on a finite graph: it finds a solution when one
exists and reports ``infeasible`` when the whole space is exhausted.

LaCAM* (Okumura, IJCAI 2023) makes it anytime and eventually optimal: the search goes on
after the first solution, a configuration reached again by a cheaper way is rewired with its
descendants (a Dijkstra update over the edges seen), and nodes that cannot beat the best
solution are dropped. The cost minimized is the *sum of loss*: each tick, every agent pays its
move's length (1 or sqrt 2), or 1 when it stays anywhere but at its goal. That equals Added +
Waiting (docs/model.md#metrics) except when an agent rests at its goal and leaves it later
(sum of loss does not charge those ticks at the goal, the metric does); the paths returned
are costed by the metric itself.

Priorities are PIBT's: an agent's grows by one each tick it is not at its goal and drops back
below one when it arrives; they start at the agent's distance to its goal over the largest
one, so that far agents go first, with a seeded draw for ties. Every random draw (the order
of candidate placements, PIBT's ties) comes from one generator seeded by ``seed``.

How :func:`lacam` makes a plan:

1. LaCAM over all agents at once, for a tenth of the time limit (``WHOLE_SHARE``): where
   LaCAM is at home, one-cell agents, that is all it takes.
2. When step 1 found no plan, prioritized planning (:func:`.cbs.prioritized`, shortest ways
   first, earliest arrivals, the agent that found no path first in the next order) until
   nine tenths of the time limit (``PRIORITIZED_SHARE``): with large agents, where step 1
   rarely finds a plan, it is what finds one at 32 and 48 aircraft.
3. When neither found a plan (or, when the plan is to be improved, after LaCAM's first plan,
   often far from the best, within half the time limit, the cheaper kept): independence
   detection (:class:`_Decomposition`, Standley 2010): agents alone
   on their shortest timed paths; a group whose paths conflict with another's is planned
   again around everybody else (one agent by SIPP, :mod:`.sipp`; several by LaCAM around
   the others' timed paths), groups that keep conflicting are merged.
4. Improvement: large-neighbourhood search (a few agents at a time replanned around the
   others, kept when cheaper) while it finds better plans, then LaCAM* over all agents,
   seeded with the plan as a known solution, until the time limit.

It stops before the time limit when it has proved its plan optimal (the plan costs what the
agents' shortest paths cost alone, or, for two agents, CBS or their joint search has found
their optimum), or
when LaCAM* has generated ``patience`` configurations without a cheaper plan; the
:class:`~.problem.Solution` says which (``stopped_by``). Patience is counted in
configurations, not seconds, so that the plan does not depend on the machine's speed.

Agents may be *fixed* (``fixed[i]``): they stay where they are, obstacles for the others. With
a ``window`` only conflicts up to that tick count (rolling-horizon planning, step 3 alone):
the rolling-horizon controller (:mod:`mappohr.control.rolling`) uses both.
"""

from __future__ import annotations

import collections
import functools
import math
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..geometry import STEPS
from . import sipp, spacetime
from .cbs import QUICK, cbs, prioritized, reservations
from .graph import cost_to_go, fleet_static, tiny_graph
from .pibt import TIE_BREAK, UNDECIDED, Grid, next_configuration
from .problem import COST_TOLERANCE, Deadline, Problem, Solution, Status, TimedPath, clock
from .sipp import plan_sipp, reserve
from .spacetime import Constraints, headings_of_moves, path_cost, plan_pair, plan_timed

#: Configurations LaCAM* may generate without finding a cheaper plan before it stops.
PATIENCE = 20_000

# The low-level constraints a node queues: who is constrained so far and where each goes.
_Constraint = tuple[tuple[int, ...], tuple[int, ...]]


@dataclass(eq=False)
class _Node:
    """A high-level node: one configuration and how it was reached."""

    config: np.ndarray           # (N,) packed placements
    priority: np.ndarray         # (N,) PIBT priorities
    order: np.ndarray            # agents by priority, highest first
    parent: "_Node | None"
    g: float                     # cost from the start (sum of loss)
    h: float                     # sum of the agents' distances to their goals
    depth: int                   # ticks from the start along ``parent``
    constraints: collections.deque = field(default_factory=lambda: collections.deque([((), ())]))
    neighbours: dict = field(default_factory=dict)  # id -> (successor seen, edge cost): LaCAM*'s rewiring

    @property
    def f(self) -> float:
        return self.g + self.h


class _Search:
    """One LaCAM* search over the agents of ``group``, around the timed paths ``around`` of
    others (obstacles that move as those paths say, then rest at their ends).

    A configuration holds the group's placements, then the others'. Until the last of the
    others rests (``horizon``), configurations are told apart by their tick too."""

    def __init__(self, problem: Problem, group, around, seed: int, window: int | None = None,
                 cautious: bool = False):
        graph = problem.graph
        self.problem, self.group = problem, list(group)
        self.rng = np.random.default_rng(seed)
        height, width = graph.shape
        self.width, self.height, self.turns = width, height, graph.model.footprint.turns
        _, _, self.reach, self.headings = graph.compiled
        self.static = fleet_static(problem.graphs)  # (V, 8K): kind k's moves in columns 8k..8k+7
        self.kind8 = np.concatenate([problem.kind8(self.group), np.array([8 * p.kind for p in around], np.int64)])
        self.grid = Grid(self.static, graph.pose_table, self.reach, width, height, self.headings, self.turns,
                         self.kind8, cautious)
        self.count, others = len(self.group), len(around)
        self.goals = np.array([problem.goals[i][1] * width + problem.goals[i][0] for i in self.group], np.int64)
        self.rows = np.arange(self.count)
        dist = [cost_to_go(problem.graph_of(i), problem.goals[i]).ravel() for i in self.group]
        self.dist = np.stack(dist + [np.zeros(height * width)] * others) if dist or others \
            else np.zeros((0, height * width))
        self.horizon = max((p.arrival for p in around), default=0)
        self.window = window
        canon = (lambda h: h) if self.turns else (lambda h: 0)
        # The others' placements tick by tick, resting after their arrival.
        self.moving = np.array([[(y * width + x) * 8 + canon(h) for x, y, h in (p.state(t) for p in around)]
                                for t in range(self.horizon + 1)], np.int64).reshape(self.horizon + 1, others)
        self.occ_here = np.full(height * width, -1, np.int64)
        self.occ_there = np.full(height * width, -1, np.int64)
        self.undo = np.full(self.count + others, -1, np.int64)
        self.first = np.concatenate([np.array([(problem.starts[i][1] * width + problem.starts[i][0]) * 8
                                               + canon(problem.headings[i]) for i in self.group], np.int64),
                                     self.moving[0]])

    def others_at(self, depth: int) -> np.ndarray:
        return self.moving[min(depth, self.horizon)]

    def key(self, config: np.ndarray, depth: int) -> bytes:
        """Configurations are the same node when the group's placements are, and (while the
        others still move, or within a window, where waiting is a way to the window's end) the
        tick."""
        mine = config[:self.count].tobytes()
        until = self.horizon if self.window is None else max(self.horizon, self.window)
        return mine + depth.to_bytes(4, "little") if depth < until else mine

    def h_value(self, config: np.ndarray) -> float:
        return float(self.dist[self.rows, config[:self.count] >> 3].sum())

    def done(self, node: _Node) -> bool:
        """A solution: the group at its goals with nobody moving any more, or the window's end."""
        if self.window is not None and node.depth >= self.window:
            return True
        return node.depth >= self.horizon and np.array_equal(node.config[:self.count] >> 3, self.goals)

    def root(self) -> _Node:
        far = self.dist[self.rows, self.first[:self.count] >> 3]
        far = np.where(np.isfinite(far), far, 0.0)  # an unreachable goal: the search will say so
        top = far.max() if self.count and far.max() > 0 else 1.0
        priority = far / top + 1e-3 * self.rng.random(self.count)
        return self.node(self.first, priority, None, 0.0)

    def node(self, config, priority, parent: _Node | None, g: float) -> _Node:
        order = np.argsort(-priority, kind="stable")
        return _Node(config, priority, order, parent, g, self.h_value(config), 0 if parent is None else parent.depth + 1)

    def child(self, parent: _Node, config: np.ndarray) -> _Node:
        arrived = (config[:self.count] >> 3) == self.goals
        priority = np.where(arrived, parent.priority - np.floor(parent.priority), parent.priority + 1)
        return self.node(config, priority, parent, parent.g + self.edge_cost(parent.config, config))

    def edge_cost(self, a: np.ndarray, b: np.ndarray) -> float:
        """Sum of loss of the group over one tick from configuration a to b."""
        na, nb = a[:self.count] >> 3, b[:self.count] >> 3
        moved = na != nb
        diagonal = moved & ((na % self.width) != (nb % self.width)) & ((na // self.width) != (nb // self.width))
        idle = ~moved & (na != self.goals)
        return float(np.count_nonzero(moved) + (math.sqrt(2) - 1) * np.count_nonzero(diagonal) + np.count_nonzero(idle))

    def placements_from(self, i: int, here: int) -> list[int]:
        """Agent i's stay, then its valid moves out of a packed placement (heading := the move's)
        towards cells from which its goal can be reached."""
        node = here >> 3
        out = [here]
        for d in self.headings.tolist():
            if self.static[node, self.kind8[i] + d]:
                v = node + STEPS[d, 1] * self.width + STEPS[d, 0]
                if np.isfinite(self.dist[i, v]):
                    out.append(v * 8 + (d if self.turns else 0))
        return out

    def generate(self, node: _Node, constraint: _Constraint) -> np.ndarray | None:
        """PIBT's next configuration under ``constraint`` (None: none)."""
        there = np.full(len(node.config), UNDECIDED, np.int64)
        there[self.count:] = self.others_at(node.depth + 1)
        who, where = constraint
        there[list(who)] = where
        ties = TIE_BREAK * self.rng.random((len(node.config), len(self.headings) + 1))
        ok = next_configuration(self.grid, self.dist, ties, node.config, there, node.order, self.occ_here,
                                self.occ_there, self.undo)
        return there if ok else None

    def seed_with(self, paths: Sequence[TimedPath], explored: dict) -> _Node:
        """Enter a known solution of the group as a chain of nodes; returns its last node."""
        canon = (lambda h: h) if self.turns else (lambda h: 0)
        end = max(max(p.arrival for p in paths), self.horizon)
        node = explored[self.key(self.first, 0)]
        for t in range(1, end + 1):
            config = np.concatenate([np.array([(y * self.width + x) * 8 + canon(h) for x, y, h in
                                               (p.state(t) for p in paths)], np.int64), self.others_at(t)])
            key = self.key(config, t)
            known = explored.get(key)
            if known is None:
                known = explored[key] = self.child(node, config)
            self.link(node, known)
            node = known
        return node

    def link(self, node: _Node, successor: _Node) -> None:
        """Remember an edge of the search (once), with its cost."""
        if id(successor) not in node.neighbours:
            node.neighbours[id(successor)] = (successor, self.edge_cost(node.config, successor.config))

    def search(self, deadline: Deadline, anytime: bool, known: Sequence[TimedPath] | None = None,
               patience: int | None = None):
        """LaCAM* until ``deadline``, or (anytime) until ``patience`` configurations in a row
        bring no cheaper plan: (best goal node or None, whether the space was exhausted, nodes
        explored, configurations generated, whether patience ran out)."""
        root = self.root()
        explored = {self.key(root.config, 0): root}
        best = self.seed_with(known, explored) if known is not None else None
        stack = [root]
        generated, best_g, since = 0, (best.g if best is not None else math.inf), 0
        while stack:
            if deadline.passed():
                break
            if best is not None and best.g < best_g - COST_TOLERANCE:
                best_g, since = best.g, 0
            elif patience is not None and since >= patience:
                return best, False, len(explored), generated, True
            since += 1
            node = stack[-1]
            if best is None and self.done(node):
                best = node
                if not anytime:
                    break
            if (best is not None and best.g <= node.f + COST_TOLERANCE) or not node.constraints \
                    or node.depth >= self.problem.tick_limit or (self.window is not None and node.depth >= self.window):
                stack.pop()
                continue
            who, where = constraint = node.constraints.popleft()
            if len(who) < self.count:
                i = int(node.order[len(who)])
                options = self.placements_from(i, int(node.config[i]))
                self.rng.shuffle(options)
                node.constraints.extend((who + (i,), where + (v,)) for v in options)
            generated += 1
            config = self.generate(node, constraint)
            if config is None:
                continue
            key = self.key(config, node.depth + 1)
            known_node = explored.get(key)
            if known_node is not None:
                stack.append(known_node)
                if anytime:  # costs matter once solutions are compared
                    self.link(node, known_node)
                    _rewire(node, best, stack)
                continue
            child = self.child(node, config)
            if anytime:
                self.link(node, child)
            explored[key] = child
            stack.append(child)
        return best, not stack, len(explored), generated, False

    def paths(self, goal: _Node) -> list[TimedPath]:
        """Each agent's timed path along the solution, cut at its final arrival (at the window's
        end, when the search had one)."""
        configs = []
        node: _Node | None = goal
        while node is not None:
            configs.append(node.config[:self.count])
            node = node.parent
        configs = np.stack(configs[::-1])  # (T, group)
        nodes, width = configs >> 3, self.width
        out = []
        for k, i in enumerate(self.group):
            away = np.flatnonzero(nodes[:, k] != self.goals[k])
            arrival = len(nodes) - 1 if self.window is not None else (int(away[-1]) + 1 if len(away) else 0)
            cells = np.stack([nodes[:arrival + 1, k] % width, nodes[:arrival + 1, k] // width], axis=1)
            headings = configs[:arrival + 1, k] & 7 if self.turns \
                else headings_of_moves(cells, self.problem.headings[i])
            out.append(TimedPath(cells, np.asarray(headings, np.int64), path_cost(cells), self.problem.graph_of(i).kind))
        return out


def _rewire(start: _Node, best: _Node | None, stack) -> None:
    """LaCAM*'s Dijkstra update: propagate a cheaper cost through the successors seen."""
    queue = collections.deque([start])
    while queue:
        node = queue.popleft()
        for child, cost in node.neighbours.values():
            g = node.g + cost
            if g < child.g - COST_TOLERANCE:
                child.g, child.parent, child.depth = g, node, node.depth + 1
                queue.append(child)
                if best is not None and child.f < best.g:
                    stack.append(child)


@functools.cache
def load_compiled_code() -> None:
    """Compile (or load from numba's cache) PIBT and the single-agent searches once per
    process, before any clock starts."""
    sipp.load_compiled_code()
    spacetime.load_compiled_code()
    search = _Search(Problem(tiny_graph(), ((0, 0), (2, 0)), (0, 0), ((2, 2), (0, 2))), (0, 1), (), 0)
    search.generate(search.root(), ((), ()))


#: The share of the time limit that LaCAM over all the agents at once gets before the
#: decomposition takes over: it is at home with one-cell agents (400 of them on
#: random-32-32-10 in a few hundredths of a second), while with large agents it rarely
#: finds anything, so it must not take much of their time.
WHOLE_SHARE = 0.1
#: When LaCAM over all the agents found a plan, the decomposition may take up to this share of
#: the time limit (from the start) for a cheaper first plan.
DECOMPOSITION_SHARE = 0.5
#: When LaCAM over all the agents found none, prioritized planning may take up to this share of
#: the time limit (from the start) for the first plan. On the -train suites of 32 aircraft at
#: 20 s, the decomposition tried after it as well found a cheaper plan for none of 20 cases
#: (the time went to the improvement instead); at 48, prioritized planning within half the
#: limit found 6 plans of 10 on lax-48-train, within nine tenths 10.
PRIORITIZED_SHARE = 0.9


def _cost(paths: dict[int, TimedPath]) -> float:
    return sum(p.cost for p in paths.values())


def lacam(problem: Problem, deadline: Deadline | float = 60.0, seed: int = 0, fixed: Sequence[bool] | None = None,
          window: int | None = None, anytime: bool = True, patience: int | None = PATIENCE,
          cautious: bool = False) -> Solution:
    """A plan for every agent: the first by LaCAM over all agents (for a tenth of the time),
    else by prioritized planning, else (or, when ``anytime`` and LaCAM found it, also) over
    independent subproblems, the cheaper kept; then, when ``anytime``, improved by
    large-neighbourhood search and LaCAM* over all agents until ``deadline`` (a
    :class:`~.problem.Deadline`, or seconds from the start), a proof of optimality, or
    ``patience`` configurations without a cheaper plan (None: no patience)
    (docs/model.md#lacam-for-large-agents).

    ``fixed[i]``: agent i stays where it is, an obstacle for ever. ``window``: only conflicts
    up to that tick are resolved (rolling-horizon planning). ``cautious``: no agent moves into
    space another occupies at the start of the tick (:class:`~.pibt.Grid`); such a plan comes
    from LaCAM over all the free agents alone, for the whole time limit (the decomposition and
    the improvement plan agents one at a time, which may follow one another closely), and is
    the first found."""
    load_compiled_code()
    if cautious:
        return _cautious(problem, Deadline.of(deadline), seed, fixed, window)
    started, deadline = time.perf_counter(), Deadline.of(deadline)
    begun, limit = clock(), max(deadline.left(), 0.0)  # the deadline's clock, not the reported one
    subproblems = _Decomposition(problem, seed, fixed, window, deadline)
    free, resting = subproblems.free, list(subproblems.resting.values())
    paths, explored, generated, by_lacam = None, 0, 0, True
    finished = lambda status, stopped_by=None: Solution(  # noqa: E731
        status, None if paths is None else [paths[i] for i in range(len(problem.starts))],
        time.perf_counter() - started, generated, explored, stopped_by=stopped_by)
    if window is None and len(free) > 1:
        whole = _Search(problem, free, resting, subproblems.seed(), None)
        best, exhausted, explored, generated, _ = whole.search(Deadline(begun + WHOLE_SHARE * limit), False)
        if best is not None:
            paths = {**subproblems.paths, **dict(zip(free, whole.paths(best)))}
        elif exhausted:
            return finished(Status.INFEASIBLE)
        else:
            quick = prioritized(problem, Deadline(min(deadline.at, begun + PRIORITIZED_SHARE * limit)),
                                subproblems.seed(), fixed=fixed, **QUICK)
            generated += quick.expansions
            if quick.status == Status.SOLVED:
                paths, by_lacam = dict(enumerate(quick.paths)), False
    if paths is None or (anytime and by_lacam):  # LaCAM's first plan is often far from the best
        if paths is not None:
            subproblems.deadline = Deadline(min(deadline.at, begun + DECOMPOSITION_SHARE * limit))
        decomposed = subproblems.solve()
        explored, generated = explored + subproblems.explored, generated + subproblems.generated
        if decomposed is not None and (paths is None or _cost(decomposed) < _cost(paths)):
            paths = decomposed
    if paths is None:
        return finished(Status.INFEASIBLE if subproblems.exhausted else Status.TIMEOUT)
    if not anytime or window is not None:
        return finished(Status.SOLVED, "first")
    if len(free) < 2 or _optimal(problem, paths, free):  # one agent: SIPP's path, optimal around the fixed ones
        return finished(Status.SOLVED, "optimal")
    if len(free) == 2 and not subproblems.fixed:
        # Two agents: CBS proves their optimum, often far sooner than their joint search (on
        # airport-test case 02, 10 s where the joint search had not ended after 59 s).
        optimum = cbs(problem, deadline)
        generated += optimum.expansions
        if optimum.status == Status.SOLVED:
            if optimum.cost < _cost(paths) - COST_TOLERANCE:
                paths = dict(enumerate(optimum.paths))
            return finished(Status.SOLVED, "optimal")
    spent, proved = _improve_by_neighbourhoods(problem, paths, free, deadline, np.random.default_rng(subproblems.seed()))
    generated += spent
    if proved or _optimal(problem, paths, free):
        return finished(Status.SOLVED, "optimal")
    stopped_by = "deadline"
    if not deadline.passed():
        search = _Search(problem, free, resting, subproblems.seed(), None)
        best, exhausted, more, tried, bored = search.search(deadline, True, [paths[i] for i in free], patience)
        better = search.paths(best)
        if sum(p.cost for p in better) < sum(paths[i].cost for i in free) - COST_TOLERANCE:
            paths.update(zip(free, better))
        explored, generated = explored + more, generated + tried
        stopped_by = "patience" if bored else "exhausted" if exhausted else "deadline"
    return finished(Status.SOLVED, stopped_by)


def _cautious(problem: Problem, deadline: Deadline, seed: int, fixed, window: int | None) -> Solution:
    """:func:`lacam`'s cautious plan: LaCAM over all the free agents, the first plan."""
    started = time.perf_counter()
    subproblems = _Decomposition(problem, seed, fixed, window, deadline)
    free = subproblems.free
    whole = _Search(problem, free, list(subproblems.resting.values()), subproblems.seed(), window, cautious=True)
    best, exhausted, explored, generated, _ = whole.search(deadline, False)
    paths = None if best is None else {**subproblems.paths, **dict(zip(free, whole.paths(best)))}
    status = Status.SOLVED if paths else Status.INFEASIBLE if exhausted else Status.TIMEOUT
    return Solution(status, None if paths is None else [paths[i] for i in range(len(problem.starts))],
                    time.perf_counter() - started, generated, explored, stopped_by="first" if paths else None)


def _plan_alone(problem: Problem, i: int, around, deadline: Deadline) -> tuple[TimedPath | None, Status, int]:
    """Agent i's cheapest path around the timed paths ``around`` (SIPP), None when there is none
    that arrives by the tick limit (SIPP binds the limit only within the others' paths)."""
    graph = problem.graph_of(i)
    path, status, spent = plan_sipp(graph, problem.starts[i], problem.headings[i], problem.goals[i],
                                    reserve(graph, list(around)), problem.tick_limit, deadline=deadline)
    if path is not None and path.arrival > problem.tick_limit:
        return None, Status.INFEASIBLE, spent
    return path, status, spent


def _optimal(problem: Problem, paths: dict[int, TimedPath], free) -> bool:
    """Whether the plan is proved optimal by the simplest bound: each free agent costs what its
    shortest path alone costs (the fixed ones cost nothing whatever the plan)."""
    alone = sum(problem.alone(i) for i in free)
    return sum(paths[i].cost for i in free) <= alone + COST_TOLERANCE


#: Agents in a large neighbourhood (MAPF-LNS uses 8 to 32; small ones suit large agents, whose
#: plans interact over few others).
NEIGHBOURHOOD = 8
PAIR_SHARE = 0.125  # of the time left, for one pair's joint search among more agents


def _improve_by_neighbourhoods(problem: Problem, paths: dict[int, TimedPath], free, deadline: Deadline,
                               rng: np.random.Generator) -> tuple[int, bool]:
    """Large-neighbourhood search (MAPF-LNS, Li et al. 2021): a few agents at a time planned
    again around everybody else's paths and kept when cheaper, round after round until a round
    improves nothing or ``deadline``. A round tries every delayed agent alone (SIPP, optimal
    around the others), every pair with a delayed agent when there are at most four agents
    (the pair search of CBS, optimal for the two: with two agents the plan is then optimal),
    and (with three agents or more) as many neighbourhoods of up to ``NEIGHBOURHOOD`` agents
    as there are agents: a delayed agent and those nearest its path, planned one after the
    other in a seeded random order (prioritized planning by SIPP). Returns the expansions spent
    and whether the plan is proved optimal (two free agents, their joint search finished);
    ``paths`` is improved in place."""
    spent, proved = 0, False

    def delay(i: int) -> float:
        return paths[i].cost - problem.alone(i)

    def others(group) -> list[TimedPath]:
        return [p for j, p in paths.items() if j not in group]

    def replan_in_turn(group) -> int:
        """The group one after the other around the rest; kept when cheaper in total."""
        planned, used = {}, 0
        for i in group:
            around = others(group) + list(planned.values())
            path, _, expansions = _plan_alone(problem, i, around, deadline)
            used += expansions
            if path is None:
                return used
            planned[i] = path
        if sum(p.cost for p in planned.values()) < sum(paths[i].cost for i in group) - COST_TOLERANCE:
            paths.update(planned)
            nonlocal improved
            improved = True
        return used

    improved = True
    while improved and not proved and not deadline.passed():
        improved = False
        delayed = sorted((i for i in free if delay(i) > COST_TOLERANCE), key=delay, reverse=True)
        for i in delayed:
            spent += replan_in_turn((i,))
        if len(free) <= 4:
            for pair in ((i, j) for i in free for j in free if i < j and (i in delayed or j in delayed)):
                if deadline.passed():
                    break
                constraints = reservations(others(pair))
                # With others about, a share of the time left: the joint search of a pair that
                # must swap around them can take it all, where the neighbourhoods below often
                # settle it. Two agents alone get all of it: the pair search makes them optimal.
                alone = len(free) == 2
                planned, _, expansions = plan_pair([problem.graph_of(i) for i in pair], [problem.starts[i] for i in pair],
                                                   [problem.headings[i] for i in pair],
                                                   [problem.goals[i] for i in pair], [constraints, constraints],
                                                   problem.tick_limit, deadline=deadline.share(1.0 if alone else PAIR_SHARE))
                spent += expansions
                if planned is not None and max(p.arrival for p in planned) > problem.tick_limit:
                    planned = None  # the pair search binds the limit only within the others' paths, as SIPP
                if planned is not None and sum(p.cost for p in planned) < sum(paths[i].cost for i in pair) - COST_TOLERANCE:
                    paths.update(zip(pair, planned))
                    improved = True
                proved |= alone and planned is not None  # the joint optimum of the only two: the plan's now
        if delayed and len(free) > 2:
            for _ in range(len(free)):
                if deadline.passed():
                    break
                spent += replan_in_turn(_neighbourhood(paths, free, delayed, rng))
    return spent, proved


def _neighbourhood(paths: dict[int, TimedPath], free, delayed, rng: np.random.Generator) -> list[int]:
    """A delayed agent (drawn, the more delayed the likelier) and the free agents whose paths
    come nearest its own, in a random order."""
    centre = delayed[min(int(rng.exponential(len(delayed) / 3)), len(delayed) - 1)]
    mine = paths[centre].cells
    distance = {j: min(np.abs(paths[j].cells[:, None, :] - mine[None, :, :]).max(axis=2).min(), 1 << 30)
                for j in free if j != centre}
    near = sorted(distance, key=distance.get)[:NEIGHBOURHOOD - 1]
    group = [centre, *near]
    rng.shuffle(group)
    return group


class _Decomposition:
    """Independence detection (Standley 2010) with LaCAM as the group solver.

    Every agent starts in a group of its own with its shortest timed path. While two groups'
    paths conflict, one of them is planned again around everybody else's paths (an agent alone
    by SIPP, a group by LaCAM around the others' timed paths); two groups that
    conflicted before, or that neither can be planned around the rest, are merged and planned
    together. Each group search gets a share of the time left, so that one hard group does not
    take it all."""

    def __init__(self, problem: Problem, seed: int, fixed, window: int | None, deadline: Deadline):
        count = len(problem.starts)
        fixed = [False] * count if fixed is None else list(fixed)
        self.problem, self.window, self.deadline = problem, window, deadline
        self.free = [i for i in range(count) if not fixed[i]]
        self.fixed = {i for i in range(count) if fixed[i]}
        self.paths: dict[int, TimedPath] = {i: problem.standing(i) for i in sorted(self.fixed)}
        self.resting = {i: self.paths[i] for i in sorted(self.fixed)}
        self.seeds = np.random.SeedSequence(seed)
        self.generated = self.explored = 0
        self.exhausted = False

    def seed(self) -> int:
        return int(self.seeds.spawn(1)[0].generate_state(1)[0])

    def solve(self) -> dict[int, TimedPath] | None:
        groups = {i: (i,) for i in self.free}  # agent -> its group
        for i in self.free:
            if not self.plan((i,), self.resting):
                return None
        met: set[tuple[tuple[int, ...], tuple[int, ...]]] = set()
        while True:
            conflict = self.first_conflict()
            if conflict is None:
                return self.paths
            a, b = groups[conflict[0]], groups[conflict[1]]
            pair = (min(a, b), max(a, b))
            if pair not in met:
                met.add(pair)
                if any(self.plan(g, self.around(g)) for g in (a, b)):
                    continue
            merged = tuple(sorted(a + b))
            for i in merged:
                groups[i] = merged
            if not (self.plan(merged, self.around(merged)) or self.plan(merged, self.resting)):
                return None

    def around(self, group) -> dict[int, TimedPath]:
        """Everybody's current paths but the group's."""
        return {i: p for i, p in self.paths.items() if i not in group}

    def plan(self, group, around: dict[int, TimedPath]) -> bool:
        """Plan ``group`` around ``around``; on success its paths replace the old ones."""
        left = self.deadline.left()
        self.exhausted = False  # the last failed search says whether there is no plan at all
        if left <= 0:
            return False
        if len(group) == 1:
            (i,) = group
            if self.window is None:
                path, status, spent = _plan_alone(self.problem, i, around.values(), self.deadline)
            else:  # a window: space-time A*, whose constraints say what holds up to the window's end
                where = (self.problem.graph_of(i), self.problem.starts[i], self.problem.headings[i], self.problem.goals[i])
                path, status, spent = plan_timed(*where, self.windowed(i, around), self.problem.tick_limit,
                                                 deadline=self.deadline)
            self.generated += spent
            if path is None:
                self.exhausted = status == Status.INFEASIBLE
                return False
            self.paths[i] = path
            return True
        search = _Search(self.problem, group, list(around.values()), self.seed(), self.window)
        share = left if len(group) == len(self.free) else max(min(left, 1.0), left / 4)
        best, exhausted, explored, generated, _ = search.search(Deadline.after(share), False)
        self.explored += explored
        self.generated += generated
        if best is None:
            self.exhausted = exhausted
            return False
        self.paths.update(zip(group, search.paths(best)))
        return True

    def windowed(self, i: int, around: dict[int, TimedPath]) -> Constraints:
        """Agent i's constraints in rolling-horizon planning: clear of the others' states up to
        the window's end; clear for ever of those at rest by then (the environment keeps an
        arrived agent where it is); and no rest at its goal within the window when another's
        path, followed beyond it, passes there later."""
        window, graph = self.window, self.problem.graph_of(i)
        goal = self.problem.goals[i]
        obstacles, resting, moves, no_rest = [], [], [], []
        headings = range(8) if graph.model.footprint.turns else (0,)
        for j, p in around.items():
            end = min(p.arrival, window + 1)
            obstacles += [(t, *p.posed(t)) for t in range(end)]
            moves += [(t, int(p.cells[t, 0]), int(p.cells[t, 1]), int(p.cells[t - 1, 0]), int(p.cells[t - 1, 1]))
                      for t in range(1, end) if (p.cells[t] != p.cells[t - 1]).any()]
            if j in self.fixed or (p.arrival <= window and tuple(p.cells[-1]) == self.problem.goals[j]):
                resting.append((p.arrival, *p.posed(p.arrival)))
            elif p.arrival > window:
                for h in headings:
                    hits = np.flatnonzero(graph.collisions_with(p.cells, p.poses(), goal, h))
                    if len(hits):  # clamped to the window's end: a later tick would stretch the search
                        no_rest.append((min(int(hits[-1]), window + 1), h))
        return Constraints(obstacles=tuple(obstacles), resting=tuple(resting), forbidden_moves=tuple(moves),
                           no_rest=tuple(no_rest))

    def first_conflict(self) -> tuple[int, int] | None:
        """The agents of the earliest conflict between free agents' paths (or with a fixed one)."""
        agents = sorted(self.paths)
        paths = [self.paths[i] for i in agents]
        # Two fixed agents may overlap (they collided before): nothing to resolve between them.
        found = first_conflict(self.problem.graph, paths, self.window, [i in self.fixed for i in agents])
        return None if found is None else (agents[found[0]], agents[found[1]])


def first_conflict(graph, paths: Sequence[TimedPath], window: int | None = None,
                   fixed: Sequence[bool] | None = None) -> tuple[int, int] | None:
    """The pair (i, j), i < j, of the earliest conflict among timed paths (a collision by the
    grid test, or a swap; the first pair in order within a tick), up to tick ``window`` if
    given, leaving out pairs of which both are ``fixed``; None when there is none. Tick by
    tick, the pairs near enough to meet come from a k-d tree (scipy's), so that hundreds of
    agents cost no N x N array."""
    from scipy.spatial import cKDTree

    horizon = max(p.arrival for p in paths) + 1
    if window is not None:
        horizon = min(horizon, window + 1)
    reach, table = graph.reach, graph.pose_table
    fixed = None if fixed is None else np.asarray(fixed, bool)
    states = np.empty((horizon, len(paths), 3), np.int64)  # x, y, pose
    for k, p in enumerate(paths):
        end = min(p.arrival + 1, horizon)
        states[:end, k, :2], states[:end, k, 2] = p.cells[:end], p.poses()[:end]
        states[end:, k] = states[end - 1, k]
    for t in range(horizon):
        cells = states[t, :, :2]
        pairs = cKDTree(cells).query_pairs(r=max(reach, 1), p=np.inf, output_type="ndarray")
        if not len(pairs):
            continue
        i, j = pairs[:, 0], pairs[:, 1]
        offset = cells[j] - cells[i]
        near = (np.abs(offset) <= reach).all(axis=1)
        hit = np.zeros(len(pairs), bool)
        hit[near] = table[states[t, i[near], 2], states[t, j[near], 2], offset[near, 1] + reach, offset[near, 0] + reach]
        if t:
            before = states[t - 1, :, :2]
            hit |= ((cells[i] == before[j]).all(axis=1) & (cells[j] == before[i]).all(axis=1)
                    & (cells[i] != cells[j]).any(axis=1))
        if fixed is not None:
            hit &= ~(fixed[i] & fixed[j])
        if hit.any():
            first = np.lexsort((j[hit], i[hit]))[0]
            return int(i[hit][first]), int(j[hit][first])
    return None

