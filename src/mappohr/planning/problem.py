"""The planning core: what every planner takes and returns, in one vocabulary.

- :class:`Status`: how a search or a solver ended (one enum for all: A*, D* Lite, space-time
  A*, SIPP, CBS, prioritized planning, LaCAM; ``evaluate``'s ``reason`` column uses its names);
- :class:`Deadline`: a point on the planning :func:`clock` (the thread's CPU seconds) that a
  search stops at; compiled searches read it every :data:`CLOCK_EVERY` expansions with :func:`now`;
- :class:`PlanResult`: one agent's path on the static map (A*, D* Lite);
- :class:`TimedPath`: one agent's state tick by tick (the space-time searches);
- :class:`Problem`, :class:`Solution` and the :class:`Planner` protocol of the offline solvers
  (``cbs``, ``pp``, ``lacam``, and the windowed planner of ``rhcr``).

Nothing here searches; the searches import this module, never each other's private names.
"""

from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass
from typing import Protocol

import numba
import numpy as np

from .graph import MoveGraph, cost_to_go

Cell = tuple[int, int]
State = tuple[int, int, int, int]  # t, x, y, heading

# Costs are sums of moves of length 1 and sqrt 2 and of idle ticks: two costs this close are
# the same cost summed in another order, not two costs.
COST_TOLERANCE = 1e-9
# The searches look at the clock every this many expansions: about 0.3 ms apart for one agent,
# a few ms for a pair, against a clock call of about 1 us.
CLOCK_EVERY = 256

# Time limits count the planning thread's CPU seconds, not the wall's: a search given 3 s does
# the same work whether the machine is idle or busy beside it (a benchmark's other workers, the
# test suite's), so that a seeded run decides (nearly) the same under load. On an idle machine
# the two clocks agree. What is reported as Planning stays wall seconds.
clock = time.thread_time


class Status(enum.IntEnum):
    """How a search or a solver ended. An IntEnum so that compiled searches return it; its
    text (``str``, f-strings, files) is the lower-case name."""

    SOLVED = 0      # a path, or a plan proved conflict-free
    INFEASIBLE = 1  # there is none (the goal cannot be reached, or every order failed)
    BUDGET = 2      # the node-expansion budget ran out first
    TIMEOUT = 3     # the deadline passed first

    def __str__(self) -> str:
        return self.name.lower()

    def __format__(self, spec: str) -> str:
        return format(str(self), spec)


# numba's cache of a caller (spacetime.py, sipp.py) does not notice a change here: change what
# ``now`` reads and touch their files too, or their cached code keeps reading the old clock.
@numba.njit(cache=True)
def now() -> float:
    """:func:`clock` from compiled code (an object-mode call, about 1 us)."""
    with numba.objmode(t="float64"):
        t = time.thread_time()
    return t


@dataclass(frozen=True)
class Deadline:
    """A point on the planning :func:`clock`; ``at`` is what compiled searches compare
    :func:`now` with, every :data:`CLOCK_EVERY` expansions."""

    at: float = math.inf

    @classmethod
    def after(cls, seconds: float) -> "Deadline":
        """The deadline ``seconds`` from now."""
        return cls(clock() + seconds)

    @classmethod
    def of(cls, limit: "Deadline | float | None") -> "Deadline":
        """A deadline as given, or ``limit`` seconds from now (None: never)."""
        if isinstance(limit, Deadline):
            return limit
        return cls() if limit is None else cls.after(float(limit))

    def passed(self) -> bool:
        """Whether the clock is past it."""
        return clock() > self.at

    def left(self) -> float:
        """Seconds until it (negative once passed)."""
        return self.at - clock()

    def share(self, fraction: float) -> "Deadline":
        """A deadline ``fraction`` of the time left from now, never later than this one."""
        return Deadline(min(self.at, clock() + max(self.left(), 0.0) * fraction))


NEVER = Deadline()


@dataclass(frozen=True)
class PlanResult:
    """One agent's path on the static map, or why there is none (``status``); ``path`` is
    empty unless solved. ``time_s`` is the search alone, not the set-up of the graph."""

    path: tuple[Cell, ...]
    length: float
    expansions: int
    time_s: float
    status: Status = Status.SOLVED

    @property
    def found(self) -> bool:
        """Whether a path was found."""
        return self.status == Status.SOLVED


@dataclass(frozen=True)
class TimedPath:
    """One state per tick from 0 to the final arrival; the agent rests at the last one."""

    cells: np.ndarray     # (L, 2) x, y
    headings: np.ndarray  # (L,)
    cost: float           # Added + Waiting, plus the guide length (moves' length + idle ticks)
    kind: int = 0         # the agent's kind in a mixed fleet (its graph's ``kind``)

    def poses(self) -> np.ndarray:
        """(L,) the states' poses, as other agents' searches read them (:mod:`.graph`)."""
        return self.headings + 8 * self.kind

    def posed(self, t: int) -> tuple[int, int, int]:
        """(x, y, pose) at the end of tick t, as other agents' searches read it (at rest after the arrival)."""
        x, y, h = self.state(t)
        return x, y, 8 * self.kind + h

    @property
    def arrival(self) -> int:
        """The tick of the final arrival."""
        return len(self.cells) - 1

    def state(self, t: int) -> tuple[int, int, int]:
        """(x, y, heading) at the end of tick t (at rest after the arrival)."""
        k = min(t, self.arrival)
        return int(self.cells[k, 0]), int(self.cells[k, 1]), int(self.headings[k])

    def moves(self) -> list[Cell]:
        """The cells visited, waits dropped: a guide path to follow."""
        keep = np.ones(len(self.cells), dtype=bool)
        keep[1:] = np.any(self.cells[1:] != self.cells[:-1], axis=1)
        return [(int(x), int(y)) for x, y in self.cells[keep]]


@dataclass(frozen=True)
class Problem:
    """The agents of one case: starts, start headings, goals, on one move graph. In a mixed
    fleet (docs/model.md#mixed-fleets) ``fleet`` holds the graph of each kind
    (:func:`.graph.fleet_graphs`) and ``kinds`` each agent's; ``graph`` is then the first
    kind's, for what every kind shares (the map's shape, the connectivity)."""

    graph: MoveGraph
    starts: tuple[Cell, ...]
    headings: tuple[int, ...]
    goals: tuple[Cell, ...]
    tick_limit: int = 10_000
    fleet: tuple[MoveGraph, ...] = ()  # one per kind; empty: every agent on ``graph``
    kinds: tuple[int, ...] = ()        # each agent's kind, an index into ``fleet``

    def graph_of(self, i: int) -> MoveGraph:
        """The move graph of agent i's kind."""
        return self.fleet[self.kinds[i]] if self.fleet else self.graph

    @property
    def graphs(self) -> tuple[MoveGraph, ...]:
        """The graph of each kind (one kind: ``graph``)."""
        return self.fleet or (self.graph,)

    def kind8(self, agents=None) -> np.ndarray:
        """(n,) 8 * the kind of each of ``agents`` (default: all), in that order: an agent's
        pose at heading h is this + h (:mod:`.graph`)."""
        agents = range(len(self.starts)) if agents is None else agents
        return np.array([8 * self.graph_of(i).kind for i in agents], np.int64)

    def standing(self, i: int) -> TimedPath:
        """Agent i where it starts, for ever (an agent the planners keep fixed)."""
        return TimedPath(np.array([self.starts[i]], np.int64), np.array([self.headings[i]], np.int64), 0.0,
                         self.graph_of(i).kind)

    def alone(self, i: int) -> float:
        """Agent i's cost alone: the static shortest distance from its start to its goal."""
        x, y = self.starts[i]
        return float(cost_to_go(self.graph_of(i), self.goals[i])[y, x])


@dataclass
class Solution:
    """What a solver returns; ``paths`` only when solved. ``proved_optimal`` and
    ``stopped_by`` say why an anytime solver stopped (LaCAM*: ``"optimal"``, ``"patience"``,
    ``"deadline"``, or ``"first"`` when it was asked for a first plan only)."""

    status: Status
    paths: list[TimedPath] | None
    seconds: float
    expansions: int  # low-level node expansions
    nodes: int = 0   # CBS nodes expanded (PP: orders tried; LaCAM: configurations explored)
    merged: tuple[tuple[int, int], ...] = ()  # CBS: the pairs planned jointly
    stopped_by: str | None = None

    @property
    def cost(self) -> float:
        """Sum of the paths' costs (inf unless solved)."""
        return sum(p.cost for p in self.paths) if self.paths else float("inf")


class Planner(Protocol):
    """An offline solver: every agent's timed path before the first tick, within a deadline.
    ``seed`` drives its draws (orders, tie-breaks); the same seed gives the same plan."""

    def __call__(self, problem: Problem, deadline: Deadline | float, seed: int = 0) -> Solution:
        """Solve ``problem`` by ``deadline`` (a :class:`Deadline`, or seconds from now)."""

