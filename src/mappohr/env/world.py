"""The world: agents moving tick by tick on one case, and the one place that decides collisions.

Each tick every agent executes one action (docs/model.md#actions):

- guided mode: ``Move`` to the next node of its guide path (heading := direction of motion),
  ``Wait``, ``Back`` (pop the history stack and reverse into that cell, keeping the heading;
  the cell left is put back at the front of the guide path), ``Replan`` (stay; D* Lite repairs
  the guide path from the current cell with the other agents at their cells as obstacles; no
  path found keeps the old one);
- grid mode: one of the 8 (or 4) moves, heading := its direction, or ``Wait``.

At the end of the tick two agents collide when the grid test fails or they swapped cells. With
``collision = "freeze"`` the colliders keep only Wait and stay as obstacles; an arrival at the
goal is final. The world holds the dynamics only: the tick's rewards come from
:mod:`.rewards`, and what metrics and trajectories need is written down by :mod:`.recording`.
Controllers read :meth:`World.view`, never the world itself.

The state of every agent lives in arrays over the agents, grouped in the named records of
:mod:`.state`, and a tick is two compiled calls (:mod:`.tick`) with no Python loop over agents
or pairs, except for the Replans (D* Lite): the same world for training, evaluation and tests,
at 2 agents or at 64 (benchmarks/bench_scale.py).
"""

from __future__ import annotations

import functools
import math
import operator
from dataclasses import dataclass

import numpy as np

from ..geometry import HEADING_NAMES, HEADING_OF_STEP
from ..planning import DStarLite, agent_graphs, guide_paths, scenario_graph, scenario_graphs, start_heading
from ..planning.graph import cost_to_go, fleet_static
from ..planning.problem import COST_TOLERANCE, Status
from ..scenario import Scenario
from .actions import BACK, GUIDED_ACTIONS, MOVE, REPLAN, WAIT  # noqa: F401 (re-exported)
from .recording import ARRIVED, AgentRecord
from .rewards import components
from .risk import probe_world
from .settings import EnvSettings
from .state import (Agents, Guides, History, Rules, Tables, Trail, WorldArrays, empty_risks, tick_buffers,
                    world_arrays)
from .tick import begin_tick, finish_tick
from .view import WorldView

REPLAN_CHUNK = 100_000  # expansions between two looks at the wall clock

Cell = tuple[int, int]


@dataclass(frozen=True, eq=False)
class CaseData:
    """What a case needs before its first tick, computed once and cached per scenario."""

    scenario: Scenario
    guides: tuple[tuple[Cell, ...], ...]   # global guide paths (A*)
    guide_lengths: tuple[float, ...]
    headings: tuple[int, ...]              # start headings
    cost_to_go: tuple[np.ndarray, ...]     # (H, W) static distance to each agent's goal
    tick_limit: int

    @property
    def agents(self) -> int:
        """Number of agents."""
        return len(self.scenario.agents)

    @functools.cached_property
    def cost_stack(self) -> np.ndarray:
        """(N, H, W): the cost-to-go fields stacked, for look-ups of every agent at once."""
        return np.stack(self.cost_to_go)

    @functools.cached_property
    def guide_length_array(self) -> np.ndarray:
        """(N,): the guide lengths as an array."""
        return np.array(self.guide_lengths, np.float64)

    @functools.cached_property
    def start_costs(self) -> np.ndarray:
        """(N,): each agent's static cost-to-go from its start."""
        starts = np.array([a.start for a in self.scenario.agents], np.int64).reshape(-1, 2)
        return self.cost_stack[np.arange(len(starts)), starts[:, 1], starts[:, 0]]


@functools.lru_cache(maxsize=256)
def case_data(scenario: Scenario, tick_limit: int | None = None) -> CaseData:
    """Guide paths, start headings, cost-to-go fields and the tick limit of a scenario."""
    results = guide_paths(scenario)
    missing = [i for i, r in enumerate(results) if not r.found]
    if missing:
        raise ValueError(f"{scenario.name}: agents {missing} cannot reach their goals on the static map")
    guides = tuple(r.path for r in results)
    lengths = tuple(r.length for r in results)
    limit = tick_limit if tick_limit is not None else int(math.ceil(3 * max(lengths) + 100))
    return CaseData(
        scenario, guides, lengths,
        tuple(start_heading(a, p) for a, p in zip(scenario.agents, guides)),
        tuple(cost_to_go(graph, a.goal) for graph, a in zip(agent_graphs(scenario), scenario.agents)), limit)


def path_arrays(cells) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A guide path's cells (L, 2), the heading of the step into each node (-1 at the first),
    and the cumulative Euclidean length at each node."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    steps = np.diff(cells, axis=0)
    headings = np.concatenate([[-1], HEADING_OF_STEP[steps[:, 0] + 1, steps[:, 1] + 1]]).astype(np.int64)
    return cells, headings, np.concatenate([[0.0], np.cumsum(np.hypot(steps[:, 0], steps[:, 1]))])


class GuidePath:
    """A guide path as arrays: cells, the heading of the step into each node, cumulative length."""

    __slots__ = ("cells", "headings", "cumulative")

    def __init__(self, cells):
        self.cells, self.headings, self.cumulative = path_arrays(cells)

    def __len__(self) -> int:
        return len(self.cells)

    def cell(self, k: int) -> Cell:
        """Node k as an (x, y) tuple."""
        return int(self.cells[k, 0]), int(self.cells[k, 1])


class AgentState:
    """Agent i of a world, read through: node ``k`` of ``path`` is its current cell on the guide
    path. The world keeps every agent's state in arrays over the agents (compiled calls per
    tick instead of Python loops over the agents); this is the per-agent view of them, read-only."""

    __slots__ = ("_world", "_i")

    def __init__(self, world: "World", i: int):
        self._world, self._i = world, i

    cell = property(lambda self: (int(self._world.cells[self._i, 0]), int(self._world.cells[self._i, 1])))
    heading = property(lambda self: int(self._world.headings[self._i]))
    goal = property(lambda self: (int(self._world.goals[self._i, 0]), int(self._world.goals[self._i, 1])))
    k = property(lambda self: int(self._world.k[self._i]))
    arrived = property(lambda self: bool(self._world.arrived[self._i]))
    collided = property(lambda self: bool(self._world.collided[self._i]))
    capped = property(lambda self: bool(self._world.capped[self._i]))
    decisions = property(lambda self: int(self._world.decisions[self._i]))
    last_action = property(lambda self: int(self._world.last_action[self._i]), doc="executed; -1 before the first tick")
    replanned_alone = property(lambda self: bool(self._world.replanned_alone[self._i]), doc="rule 2 made it replan")
    replan_failed = property(lambda self: bool(self._world.replan_failed[self._i]),
                             doc="its last Replan found no path, and it has not moved since")
    planner = property(lambda self: self._world.planners[self._i])

    @property
    def path(self) -> GuidePath:
        """The guide path (a copy of the world's row)."""
        return GuidePath(self._world.path_cells[self._i, :self._world.path_len[self._i]])

    @property
    def history(self) -> list[Cell]:
        """The cells moved out of, oldest first; Back pops the last."""
        w, i = self._world, self._i
        return [tuple(c) for c in w.history_cells[i, :w.history_len[i]].tolist()]

    @property
    def active(self) -> bool:
        """Still able to move: not arrived, not collided, not capped."""
        return not (self.arrived or self.collided or self.capped)

    @property
    def stop_reason(self) -> str | None:
        """Why it can no longer move (``arrived``, ``collided``, ``capped``), or None."""
        return "collided" if self.collided else "arrived" if self.arrived else "capped" if self.capped else None

    @property
    def next_node(self) -> Cell | None:
        """The next node of the guide path (None at its end)."""
        w, i = self._world, self._i
        k = int(w.k[i])
        return (int(w.path_cells[i, k + 1, 0]), int(w.path_cells[i, k + 1, 1])) if k + 1 < w.path_len[i] else None

    def remaining_length(self) -> float:
        """Euclidean length of the guide path still ahead."""
        w, i = self._world, self._i
        return float(w.path_cumulative[i, w.path_len[i] - 1] - w.path_cumulative[i, w.k[i]])

    @property
    def __dict__(self) -> dict:
        # vars(agent): its state as plain data, as the dataclass it once was gave it.
        return {name: getattr(self, name) for name in (
            "cell", "heading", "goal", "k", "history", "arrived", "collided", "capped", "decisions",
            "last_action", "replanned_alone", "replan_failed")}


@dataclass
class TickResult:
    """What happened in one tick."""

    rewards: np.ndarray        # (N,) the team reward, the same for every agent
    executed: np.ndarray       # (N,) the actions executed
    forbidden: np.ndarray      # (N,) the given action was masked and replaced by Wait
    components: dict           # reward components summed over the agents, for logs


def _field(record: str, name: str) -> property:
    """A world attribute that reads field ``name`` of its record ``record`` (read-only: the
    compiled calls hold the records, so an array is changed in place or its record replaced)."""
    return property(operator.attrgetter(f"{record}.{name}"), doc=f"``{record}.{name}``")


class World:
    """One case in play: ``reset()``, then ``step(actions)`` with actions already masked or not.

    The state of the N agents is held in arrays over the agents, in the records of :mod:`.state`
    (``agent_arrays``: ``cells`` (N, 2), ``headings``, ``arrived``, ``k``, ...; ``guides``: the
    guide paths as padded rows (N, L, 2), ...), so that a tick is a few compiled calls whatever
    N; the arrays are also read as the world's attributes (``world.cells``, ``world.path_cells``);
    ``agents[i]`` reads agent i.
    """

    # The records' arrays under the world's own names, read-only.
    cells, headings, goals, k = _field("agent_arrays", "cells"), _field("agent_arrays", "headings"), \
        _field("agent_arrays", "goals"), _field("agent_arrays", "k")
    arrived, collided, capped, active = _field("agent_arrays", "arrived"), _field("agent_arrays", "collided"), \
        _field("agent_arrays", "capped"), _field("agent_arrays", "active")
    replanned_alone, replan_failed = _field("agent_arrays", "replanned_alone"), _field("agent_arrays", "replan_failed")
    decisions, last_action = _field("agent_arrays", "decisions"), _field("agent_arrays", "last_action")
    history_cells, history_len = _field("history", "cells"), _field("history", "length")
    path_cells, path_headings = _field("guides", "cells"), _field("guides", "headings")
    path_cumulative, path_len = _field("guides", "cumulative"), _field("guides", "length")
    at_cell, at_next, guide_risk = _field("risks", "at_cell"), _field("risks", "at_next"), _field("risks", "guide_risk")
    updown, back_risk, pair_risk = _field("risks", "updown"), _field("risks", "back_risk"), _field("risks", "pair_risk")
    arrival_tick, travelled, waiting = _field("trail", "arrival_tick"), _field("trail", "travelled"), \
        _field("trail", "waiting")

    def __init__(self, data: CaseData, settings: EnvSettings):
        self.data, self.settings = data, settings
        self.scenario = data.scenario
        self.model = self.scenario.collision  # the first kind's; a mixed fleet's: scenario.models
        self.graph = scenario_graph(self.scenario)
        self.agent_graphs = agent_graphs(self.scenario)
        kinds = scenario_graphs(self.scenario)
        self.grid_moves = range(8) if self.scenario.connectivity == 8 else (0, 2, 4, 6)
        self.n_actions = 4 if settings.mode == "guided" else len(self.grid_moves) + 1
        self.guided = settings.mode == "guided"
        self._action_names = GUIDED_ACTIONS if self.guided else \
            tuple(HEADING_NAMES[h] for h in self.grid_moves) + ("Wait",)
        reward, cap = settings.reward, settings.cap
        self.rules = Rules(
            guided=self.guided, n_actions=self.n_actions, wait=WAIT if self.guided else self.n_actions - 1,
            rule_mask=bool(settings.rule_mask), lookahead=int(settings.lookahead), cap=-1 if cap is None else int(cap),
            paper_rewards=reward.preset == "paper", collision_reward=float(reward.collision),
            arrival_reward=float(reward.arrival))
        self.tables = Tables(
            table=self.graph.pose_table, reach=int(self.graph.reach),
            cspace=kinds[0].model.cspace if len(kinds) == 1 else np.concatenate([g.model.cspace for g in kinds]),
            static_edges=fleet_static(kinds).reshape(*self.graph.shape, -1),  # (H, W, 8K), as the searches share it
            kind8=8 * np.array(self.scenario.agent_kinds, np.int64), grid_headings=np.array(self.grid_moves, np.int64),
            costs=data.cost_stack, start_costs=data.start_costs, guide_lengths=data.guide_length_array,
            width=int(self.scenario.map.width), height=int(self.scenario.map.height))
        self.reset()

    # --- state -----------------------------------------------------------------------------

    def reset(self) -> None:
        """Every agent at its start, on its global guide path."""
        count = self.data.agents
        self.tick = 0
        cells = np.array([a.start for a in self.scenario.agents], np.int64).reshape(-1, 2)
        goals = np.array([a.goal for a in self.scenario.agents], np.int64).reshape(-1, 2)
        arrived = (cells == goals).all(axis=1)
        self._replace(
            agent_arrays=Agents(
                cells=cells, headings=np.array(self.data.headings, np.int64), goals=goals, k=np.zeros(count, np.int64),
                arrived=arrived, collided=np.zeros(count, bool), capped=np.zeros(count, bool), active=~arrived,
                replanned_alone=np.zeros(count, bool), replan_failed=np.zeros(count, bool),
                decisions=np.zeros(count, np.int64), last_action=np.full(count, -1, np.int64)),
            history=History(cells=np.zeros((count, 16, 2), np.int64), length=np.zeros(count, np.int64)),
            risks=empty_risks(count, self.settings.lookahead), buffers=tick_buffers(count))
        self.stop_tick = np.full(count, -1, np.int64)  # the state at which it collided or was capped
        self.distance_left = self.data.cost_stack[np.arange(count), self.cells[:, 1], self.cells[:, 0]]
        self.closest = self.distance_left.copy()  # the least distance left so far
        self.stalled = np.zeros(count, np.int64)  # ticks since it last came closer than ever to its goal
        self.planners: list[DStarLite | None] = [None] * count
        self._set_paths(self.data.guides)
        self.agents = [AgentState(self, i) for i in range(count)]
        self._start_records()
        self._summarize()
        self.probe()

    def _replace(self, **records) -> None:
        """Put in new records (``agent_arrays=...``, ``guides=...``); the compiled calls' bundle
        of them, :attr:`arrays`, is made again when next needed."""
        self.__dict__.update(records)
        self._arrays = None

    @property
    def arrays(self) -> WorldArrays:
        """Every record, as the one argument of the compiled calls."""
        if self._arrays is None:
            self._arrays = world_arrays(self.rules, self.tables, self.agent_arrays, self.history, self.guides,
                                        self.risks, self.trail, self.buffers)
        return self._arrays

    def _summarize(self) -> None:
        """``active`` and the counts :meth:`status` reads, from the flags (finish_tick keeps them after a tick)."""
        self.active[:] = ~(self.arrived | self.collided | self.capped)
        self.buffers.summary[:] = [(self.arrived & ~self.collided).sum(), self.collided.sum(), self.active.sum()]

    def _set_paths(self, paths) -> None:
        """Every agent's guide path as the rows of padded arrays (a fresh guide log from tick 0)."""
        count, longest = self.data.agents, max(len(p) for p in paths)
        self.guide_log: list[list[tuple[int, np.ndarray]]] = [[] for _ in range(count)]
        self._replace(guides=Guides(cells=np.zeros((count, longest, 2), np.int64),
                                    headings=np.full((count, longest), -1, np.int64),
                                    cumulative=np.zeros((count, longest), np.float64),
                                    length=np.zeros(count, np.int64)))
        for i, cells in enumerate(paths):
            self._set_path(i, cells)

    def _set_path(self, i: int, cells, since: int | None = None) -> None:
        """Agent i's guide path := ``cells``, at its node 0 (the rows grow when it is longer), in
        force from state ``since`` (default: the current tick) on, as the guide log records."""
        cells, headings, cumulative = path_arrays(cells)
        self.guide_log[i].append((self.tick if since is None else since, cells))
        size = len(cells)
        if size + 1 > self.path_cells.shape[1]:  # + 1: room for the node a Back puts in front
            grow = max(size + 1, 2 * self.path_cells.shape[1]) - self.path_cells.shape[1]
            self._replace(guides=self.guides._replace(
                cells=np.pad(self.path_cells, ((0, 0), (0, grow), (0, 0))),
                headings=np.pad(self.path_headings, ((0, 0), (0, grow)), constant_values=-1),
                cumulative=np.pad(self.path_cumulative, ((0, 0), (0, grow)))))
        self.path_cells[i, :size], self.path_headings[i, :size], self.path_cumulative[i, :size] = \
            cells, headings, cumulative
        self.path_len[i], self.k[i] = size, 0

    def _start_records(self) -> None:
        """The trajectories start: one state per agent, counters at zero."""
        count = self.data.agents
        rows = self.data.tick_limit + 1
        self._replace(trail=Trail(cells=np.zeros((rows, count, 2), np.int64),
                                  headings=np.zeros((rows, count), np.int64),
                                  actions=np.zeros((rows, count), np.int64),  # row t: executed from state t to t + 1
                                  arrival_tick=np.where(self.arrived, 0, -1), travelled=np.zeros(count),
                                  waiting=np.zeros(count, np.int64)))
        self.trail.cells[0], self.trail.headings[0] = self.cells, self.headings
        self._replans = [[0, 0, 0.0, 0] for _ in range(count)]  # replans, expansions, seconds, budget hits
        self._records: tuple[int, list[AgentRecord]] | None = None

    def _make_room(self) -> None:
        """Room for one more tick in the record and on every history stack (at most one push a tick)."""
        trail = self.trail
        if self.tick + 1 >= len(trail.cells):
            rows = len(trail.cells)
            self._replace(trail=trail._replace(cells=np.pad(trail.cells, ((0, rows), (0, 0), (0, 0))),
                                               headings=np.pad(trail.headings, ((0, rows), (0, 0))),
                                               actions=np.pad(trail.actions, ((0, rows), (0, 0)))))
        if self.tick + 1 >= self.history_cells.shape[1]:
            self._replace(history=self.history._replace(
                cells=np.pad(self.history_cells, ((0, 0), (0, self.history_cells.shape[1]), (0, 0)))))

    @property
    def records(self) -> list[AgentRecord]:
        """Each agent's trajectory and metric counters so far (built from the world's arrays)."""
        if self._records is None or self._records[0] != self.tick:
            ticks = self.tick + 1
            cells = self.trail.cells[:ticks].transpose(1, 0, 2)  # (N, T + 1, 2)
            headings = self.trail.headings[:ticks].T
            times = np.broadcast_to(np.arange(ticks), headings.shape)
            states = np.concatenate([times[..., None], cells, headings[..., None]], axis=2).tolist()
            actions = self.trail.actions[:ticks - 1].T.tolist()
            names = self._action_names
            self._records = (self.tick, [
                AgentRecord(states[i], _named(actions[i], names, int(self.arrival_tick[i])), float(self.travelled[i]),
                            int(self.waiting[i]),
                            None if self.arrival_tick[i] < 0 else int(self.arrival_tick[i]),
                            replans, expansions, seconds, hits)
                for i, (replans, expansions, seconds, hits) in enumerate(self._replans)])
        return self._records[1]

    @property
    def replan_seconds(self) -> float:
        """Seconds every agent's Replans have taken so far (the planning of guided controllers)."""
        return sum(counters[2] for counters in self._replans)

    def probe(self) -> None:
        """Recompute every risk probe for the current state (one compiled call; a tick makes its own)."""
        probe_world(self.arrays)

    def view(self) -> WorldView:
        """The read-only snapshot of this tick that controllers read."""
        return WorldView(
            self.tick, self.data.tick_limit, self.scenario, self.data.headings, self.cells.copy(),
            self.headings.copy(), self.active.copy(), self.replan_failed.copy(), self.settings.lookahead,
            self.at_cell.copy(), self.at_next.copy(), self.progress_rank())

    def progress_rank(self) -> np.ndarray:
        """(N,) each agent's rank by distance left among those still moving: 0 the farthest, a
        tie to the lower index first; the stopped ones after them (PIBT's kind of priority)."""
        count = len(self.agents)
        left = np.where(self.active, self.distance_left, -np.inf)
        rank = np.empty(count, np.int64)
        rank[np.lexsort((np.arange(count), -left))] = np.arange(count)
        return rank

    def risk(self, i: int, k: int = 1) -> bool:
        """``risk(i, k)`` for k = 1..n (docs/model.md#collision-risk)."""
        return bool(self.guide_risk[i, k - 1])

    def at_risk_of_each_other(self, i: int, j: int) -> bool:
        """Agent i's next step risks agent j, or j's risks i."""
        return bool(self.pair_risk[i, j] or self.pair_risk[j, i])

    # --- a tick ----------------------------------------------------------------------------

    def step(self, actions, masks: np.ndarray) -> TickResult:
        """Execute one tick: forbidden actions become Wait, then moves, collisions, arrivals, and
        the risk probes of the new state."""
        count, guided, reward = self.data.agents, self.guided, self.settings.reward
        actions = np.asarray(actions if isinstance(actions, np.ndarray) else [int(a) for a in actions], np.int64)
        masks = np.asarray(masks)
        b = self.buffers
        begin_tick(self.arrays, actions, masks)
        executed, counts = b.executed.copy(), b.counts.tolist()
        rule_terms = {"all_wait": reward.all_wait if counts[0] else 0.0,
                      "all_replan": reward.all_replan if counts[1] else 0.0,
                      "replan_against_move": reward.replan_against_move * counts[2] if counts[2] else 0.0} \
            if reward.rule_rewards and guided else {}
        if guided and counts[5]:
            # Replans first: each sees the others where they stood when the actions were chosen.
            for i in np.flatnonzero(executed == REPLAN).tolist():
                self.replan(i)
        self._make_room()
        self.tick += 1
        finish_tick(self.arrays, self.tick)
        self.stop_tick[(self.stop_tick < 0) & (self.collided | self.capped)] = self.tick
        self.distance_left = self.data.cost_stack[np.arange(count), self.cells[:, 1], self.cells[:, 0]]
        closer = self.distance_left < self.closest - COST_TOLERANCE
        self.closest = np.minimum(self.closest, self.distance_left)
        self.stalled = np.where(closer, 0, self.stalled + 1)
        parts = components(reward, b.terms, *b.counts[3:5].tolist())
        parts.update(rule_terms)
        team = sum(b.base.tolist()) / count + sum(rule_terms.values())
        return TickResult(np.full(count, team, dtype=np.float32), executed, b.forbidden.copy(), parts)

    def set_guides(self, paths) -> None:
        """Replace guide paths, for a controller that plans and then plays its plan with Move and
        Wait. Before the first tick: one path per agent from its start to its goal. Later (a
        rolling-horizon plan): one entry per agent, None to keep its guide; a new one must run
        from the agent's current cell to its goal, and only an agent that can still move gets
        one. An agent given a one-cell path (it stands at its goal) has arrived."""
        paths = list(paths)
        if len(paths) != self.data.agents:
            raise ValueError("set_guides needs one entry per agent")
        if not self.tick:
            if any(cells is None for cells in paths):
                raise ValueError("before the first tick set_guides needs a guide path for every agent")
            for i, cells in enumerate(paths):
                if tuple(cells[0]) != self.agents[i].cell or tuple(cells[-1]) != self.agents[i].goal:
                    raise ValueError("a guide path must run from the agent's start to its goal")
            self._set_paths(paths)
            self.arrived[:] = self.path_len == 1
            self._start_records()
        else:
            for i, cells in enumerate(paths):
                if cells is None:
                    continue
                if not self.active[i]:
                    raise ValueError(f"agent {i} can no longer move: its guide path cannot be replaced")
                if tuple(cells[0]) != self.agents[i].cell or tuple(cells[-1]) != self.agents[i].goal:
                    raise ValueError("a guide path must run from the agent's current cell to its goal")
                self._set_path(i, cells)
                if len(cells) == 1:
                    self.arrived[i], self.arrival_tick[i] = True, self.tick
        self._summarize()
        self.probe()

    def replan(self, i: int) -> None:
        """D* Lite from the current cell, the other agents at their cells as obstacles."""
        agent = self.agents[i]
        poses = self.headings + self.tables.kind8
        others = [(x, y, p) for j, (x, y, p) in enumerate(np.column_stack([self.cells, poses]).tolist()) if j != i]
        budget = self.settings.replan_budget
        chunk = REPLAN_CHUNK if budget is None else min(budget, REPLAN_CHUNK)
        planner = self.planners[i]
        if planner is None:
            planner = self.planners[i] = DStarLite(self.agent_graphs[i], agent.cell, agent.goal, others, budget=chunk)
            result = planner.plan()
        else:
            planner.budget = chunk
            result = planner.replan(agent.cell, others)
        spent, took = result.expansions, result.time_s
        while result.status == Status.BUDGET and took < self.settings.replan_time_cap and (budget is None or spent < budget):
            planner.budget = chunk if budget is None else min(chunk, budget - spent)
            result = planner.plan()
            spent, took = spent + result.expansions, took + result.time_s
        counters = self._replans[i]
        counters[0] += 1
        counters[1] += spent
        counters[2] += took
        counters[3] += result.status == Status.BUDGET
        self.replan_failed[i] = not result.found
        if result.found:
            self._set_path(i, result.path, since=self.tick + 1)  # a Replan at tick t moves from state t + 1

    # --- the end ---------------------------------------------------------------------------

    def status(self) -> tuple[bool, bool]:
        """(terminated, truncated) for the episode as a whole (docs/model.md#the-episode)."""
        arrived_clear, collided, active = self.buffers.summary.tolist()
        if arrived_clear == self.data.agents:
            return True, False
        if self.settings.collision == "end" and collided:
            return True, False
        if self.tick >= self.data.tick_limit or not active:
            return False, True
        return False, False


def _named(actions: list[int], names: tuple[str, ...], arrival_tick: int) -> list[str]:
    """The actions by name; from its arrival on, an agent's entries say ``arrived`` (it stays
    at its goal, whatever the controller chose for it)."""
    named = [names[a] for a in actions]
    if arrival_tick >= 0:
        named[arrival_tick:] = [ARRIVED] * (len(named) - arrival_tick)
    return named
