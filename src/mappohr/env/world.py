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
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..geometry import DIRECTIONS, HEADING_NAMES
from ..planning import DStarLite, guide_paths, scenario_graph, start_heading
from ..planning.graph import cost_to_go
from ..planning.result import BUDGET
from ..scenario import Scenario
from .actions import BACK, GUIDED_ACTIONS, MOVE, REPLAN, WAIT
from .recording import AgentRecord
from .rewards import base_rewards, rule_rewards
from .risk import collisions, probe_all
from .settings import EnvSettings
from .view import WorldView

REPLAN_CHUNK = 100_000  # expansions between two looks at the wall clock
LENGTH_TOLERANCE = 1e-9  # a guide path this much longer than the shortest way is the shortest way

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
    graph = scenario_graph(scenario)
    guides = tuple(r.path for r in results)
    lengths = tuple(r.length for r in results)
    limit = tick_limit if tick_limit is not None else int(math.ceil(3 * max(lengths) + 100))
    return CaseData(
        scenario, guides, lengths,
        tuple(start_heading(a, p) for a, p in zip(scenario.agents, guides)),
        tuple(cost_to_go(graph, a.goal) for a in scenario.agents), limit)


def path_arrays(cells) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A guide path's cells (L, 2), the heading of the step into each node (-1 at the first),
    and the cumulative Euclidean length at each node."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    steps = np.diff(cells, axis=0)
    headings = np.concatenate([[-1], _HEADING_OF_STEP[steps[:, 1] + 1, steps[:, 0] + 1]]).astype(np.int64)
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


RAYS = np.array([[(k * dx, k * dy) for k in range(1, 257)] for dx, dy in DIRECTIONS], dtype=np.int64)
STEP_OF = np.array(DIRECTIONS, dtype=np.int64)  # (8, 2): the unit step of each heading
_HEADING_OF_STEP = np.full((3, 3), -1, dtype=np.int64)  # [dy + 1, dx + 1] -> heading
for _h, (_dx, _dy) in enumerate(DIRECTIONS):
    _HEADING_OF_STEP[_dy + 1, _dx + 1] = _h


class AgentState:
    """Agent i of a world, read through: node ``k`` of ``path`` is its current cell on the guide
    path. The world keeps every agent's state in arrays over the agents (one numpy operation per
    tick instead of a Python loop per agent); this is the per-agent view of them."""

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


@dataclass(frozen=True)
class Team:
    """How many agents there are, have arrived, can move, and can move but Waited last tick."""

    size: int
    arrived: int
    active: int
    active_waited: int

    def others_arrived(self, agent: AgentState) -> bool:
        """Every agent but ``agent`` is at its goal."""
        return self.arrived - agent.arrived == self.size - 1

    def others_all_waited(self, agent: AgentState) -> bool:
        """Some other agent can move, and every such one Waited on the previous tick."""
        movers = self.active - agent.active
        return movers > 0 and self.active_waited - (agent.active and agent.last_action == WAIT) == movers


@dataclass
class TickResult:
    """What happened in one tick."""

    rewards: np.ndarray        # (N,) the team reward, the same for every agent
    executed: np.ndarray       # (N,) the actions executed
    forbidden: np.ndarray      # (N,) the given action was masked and replaced by Wait
    components: dict           # reward components summed over the agents, for logs


class World:
    """One case in play: ``reset()``, then ``step(actions)`` with actions already masked or not.

    The state of the N agents is held in arrays over the agents (``cells`` (N, 2), ``headings``,
    ``arrived``, ``k``, the guide paths as padded rows ``path_cells`` (N, L, 2), ...), so that a
    tick is a few numpy operations and compiled calls whatever N; ``agents[i]`` reads agent i.
    """

    def __init__(self, data: CaseData, settings: EnvSettings):
        self.data, self.settings = data, settings
        self.scenario = data.scenario
        self.model = self.scenario.collision
        self.graph = scenario_graph(self.scenario)
        self.grid_moves = range(8) if self.scenario.connectivity == 8 else (0, 2, 4, 6)
        self.n_actions = 4 if settings.mode == "guided" else len(self.grid_moves) + 1
        self.guided = settings.mode == "guided"
        self._grid_headings = np.array(self.grid_moves, dtype=np.int64)
        self._action_names = GUIDED_ACTIONS if self.guided else \
            tuple(HEADING_NAMES[h] for h in self.grid_moves) + ("Wait",)
        self.reset()

    # --- state -----------------------------------------------------------------------------

    def reset(self) -> None:
        """Every agent at its start, on its global guide path."""
        count = self.data.agents
        self.tick = 0
        self.cells = np.array([a.start for a in self.scenario.agents], np.int64).reshape(-1, 2)
        self.goals = np.array([a.goal for a in self.scenario.agents], np.int64).reshape(-1, 2)
        self.headings = np.array(self.data.headings, np.int64)
        self.k = np.zeros(count, np.int64)
        self.decisions = np.zeros(count, np.int64)
        self.last_action = np.full(count, -1, np.int64)
        self.arrived = (self.cells == self.goals).all(axis=1)
        self.collided, self.capped = np.zeros(count, bool), np.zeros(count, bool)
        self.replanned_alone, self.replan_failed = np.zeros(count, bool), np.zeros(count, bool)
        self.history_cells, self.history_len = np.zeros((count, 16, 2), np.int64), np.zeros(count, np.int64)
        self.planners: list[DStarLite | None] = [None] * count
        self._set_paths(self.data.guides)
        self.agents = [AgentState(self, i) for i in range(count)]
        self._start_records()
        self.probe()

    @property
    def active(self) -> np.ndarray:
        """(N,) bool: still able to move (not arrived, collided or capped)."""
        return ~(self.arrived | self.collided | self.capped)

    def _set_paths(self, paths) -> None:
        """Every agent's guide path as the rows of padded arrays."""
        count, longest = self.data.agents, max(len(p) for p in paths)
        self.path_cells = np.zeros((count, longest, 2), np.int64)
        self.path_headings = np.full((count, longest), -1, np.int64)
        self.path_cumulative = np.zeros((count, longest), np.float64)
        self.path_len = np.zeros(count, np.int64)
        for i, cells in enumerate(paths):
            self._set_path(i, cells)

    def _set_path(self, i: int, cells) -> None:
        """Agent i's guide path := ``cells``, at its node 0 (the rows grow when it is longer)."""
        cells, headings, cumulative = path_arrays(cells)
        size = len(cells)
        if size > self.path_cells.shape[1]:
            grow = max(size, 2 * self.path_cells.shape[1]) - self.path_cells.shape[1]
            self.path_cells = np.pad(self.path_cells, ((0, 0), (0, grow), (0, 0)))
            self.path_headings = np.pad(self.path_headings, ((0, 0), (0, grow)), constant_values=-1)
            self.path_cumulative = np.pad(self.path_cumulative, ((0, 0), (0, grow)))
        self.path_cells[i, :size], self.path_headings[i, :size], self.path_cumulative[i, :size] = \
            cells, headings, cumulative
        self.path_len[i], self.k[i] = size, 0

    def _push_history(self, movers: np.ndarray) -> None:
        """The movers' current cells onto their history stacks."""
        if not len(movers):
            return
        depth = self.history_len[movers]
        if depth.max() + 1 > self.history_cells.shape[1]:
            self.history_cells = np.pad(self.history_cells, ((0, 0), (0, self.history_cells.shape[1]), (0, 0)))
        self.history_cells[movers, depth] = self.cells[movers]
        self.history_len[movers] = depth + 1

    def _start_records(self) -> None:
        """The trajectories start: one state per agent, counters at zero."""
        count = self.data.agents
        self._trail = [(self.cells.copy(), self.headings.copy())]
        self._trail_actions: list[np.ndarray] = []
        self.travelled, self.waiting = np.zeros(count), np.zeros(count, np.int64)
        self.arrival_tick = np.where(self.arrived, 0, -1)
        self._replans = [[0, 0, 0.0, 0] for _ in range(count)]  # replans, expansions, seconds, budget hits
        self._records: tuple[int, list[AgentRecord]] | None = None

    @property
    def records(self) -> list[AgentRecord]:
        """Each agent's trajectory and metric counters so far (built from the world's arrays)."""
        if self._records is None or self._records[0] != self.tick:
            cells = np.stack([c for c, _ in self._trail], axis=1)  # (N, T + 1, 2)
            headings = np.stack([h for _, h in self._trail], axis=1)
            ticks = np.broadcast_to(np.arange(cells.shape[1]), headings.shape)
            states = np.concatenate([ticks[..., None], cells, headings[..., None]], axis=2).tolist()
            actions = np.stack(self._trail_actions, axis=1).tolist() if self._trail_actions else [[]] * len(states)
            names = self._action_names
            self._records = (self.tick, [
                AgentRecord(states[i], [names[a] for a in actions[i]], float(self.travelled[i]), int(self.waiting[i]),
                            None if self.arrival_tick[i] < 0 else int(self.arrival_tick[i]),
                            replans, expansions, seconds, hits)
                for i, (replans, expansions, seconds, hits) in enumerate(self._replans)])
        return self._records[1]

    def probe(self) -> None:
        """Recompute every risk probe for the current state (one compiled call)."""
        n, count = self.settings.lookahead, self.data.agents
        if not hasattr(self, "_probe_in"):  # buffers, reused every tick
            self._probe_in = (np.zeros((count, 2), np.int64), np.zeros(count, np.int64), np.zeros((count, 3), np.int64),
                              np.zeros(count, bool), np.zeros((count, n, 3), np.int64), np.zeros(count, np.int64),
                              np.zeros((count, 3), np.int64), np.zeros(count, bool))
            self.at_cell, self.at_next = np.zeros((count, count), np.uint64), np.zeros((count, count), np.uint64)
            self.guide_risk, self.updown = np.zeros((count, n), bool), np.zeros((count, 2 * n), bool)
            self.back_risk = np.zeros(count, bool)
        pos, head, nxt, has_next, probes, counts, back, has_back = self._probe_in
        pos[:], head[:] = self.cells, self.headings
        rows = np.arange(count)
        if self.guided:
            counts[:] = np.minimum(n, self.path_len - 1 - self.k)
            nodes = np.minimum(self.k[:, None] + 1 + np.arange(n), self.path_len[:, None] - 1)
            probes[:, :, :2] = self.path_cells[rows[:, None], nodes]
            probes[:, :, 2] = self.path_headings[rows[:, None], nodes]
            has_next[:] = (counts > 0) & self.active
            nxt[:] = probes[:, 0]
        else:
            counts[:] = 0  # grid mode: no guide path, so no guide probes
            has_next[:] = False
        has_back[:] = self.history_len > 0
        back[:, :2] = self.history_cells[rows, np.maximum(self.history_len - 1, 0)]
        back[:, 2] = self.headings
        probe_all(self.model.offset_table, self.model.reach, self.model.cspace, pos, head, nxt, has_next,
                  probes, counts, back, has_back, n, self.at_cell, self.at_next, self.guide_risk, self.updown,
                  self.back_risk)
        # Agent i's next step (if it can take one) meets j at j's cell or next node.
        self.pair_risk = has_next[:, None] & (((self.at_cell | self.at_next) & np.uint64(1)) != 0)

    def next_placements(self) -> tuple[np.ndarray, np.ndarray]:
        """(N, 2) cells and (N,) headings: each agent at its next guide node if it can move
        there (active, not at the end of its path), else where it stands."""
        pos, head, nxt, has_next = self._probe_in[:4]
        return np.where(has_next[:, None], nxt[:, :2], pos), np.where(has_next, nxt[:, 2], head)

    def view(self) -> WorldView:
        """The read-only snapshot of this tick that controllers read."""
        return WorldView(
            self.tick, self.data.tick_limit, self.scenario, self.data.headings, self.cells.copy(),
            self.headings.copy(), self.active, self.replan_failed.copy(), self.settings.lookahead,
            self.at_cell.copy(), self.at_next.copy())

    def risk(self, i: int, k: int = 1) -> bool:
        """``risk(i, k)`` for k = 1..n (docs/model.md#collision-risk)."""
        return bool(self.guide_risk[i, k - 1])

    def at_risk_of_each_other(self, i: int, j: int) -> bool:
        """Agent i's next step risks agent j, or j's risks i."""
        return bool(self.pair_risk[i, j] or self.pair_risk[j, i])

    def distance_left(self, i: int) -> float:
        """The reward's L: guided, the guide path still ahead; grid, the static cost-to-go."""
        return float(self.distances_left()[i])

    def distances_left(self) -> np.ndarray:
        """(N,) every agent's :meth:`distance_left`."""
        rows = np.arange(self.data.agents)
        if self.guided:
            return self.path_cumulative[rows, self.path_len - 1] - self.path_cumulative[rows, self.k]
        left = self.data.cost_stack[rows, self.cells[:, 1], self.cells[:, 0]]
        return np.where(np.isfinite(left), left, 1.0)  # no way home: every tick costs the most

    def team(self) -> "Team":
        """Counts over all agents that the rules compare each agent against (O(N), once a tick)."""
        active = self.active
        return Team(self.data.agents, int(self.arrived.sum()), int(active.sum()),
                    int((active & (self.last_action == WAIT)).sum()))

    def alone_off_the_shortest_way(self, i: int, team: "Team | None" = None) -> bool:
        """Rule 2's condition: every other agent is at its goal, my guide path is longer than the
        static shortest way from my cell, and I have not yet replanned for this reason."""
        return bool(self.alone_off_the_shortest_ways(team)[i])

    def alone_off_the_shortest_ways(self, team: "Team | None" = None) -> np.ndarray:
        """(N,) bool: :meth:`alone_off_the_shortest_way` of every agent."""
        team = team or self.team()
        others_arrived = team.arrived - self.arrived == team.size - 1
        candidates = ~self.replanned_alone & self.active & others_arrived
        if not candidates.any():
            return candidates
        rows = np.arange(self.data.agents)
        shortest = self.data.cost_stack[rows, self.cells[:, 1], self.cells[:, 0]]
        remaining = self.path_cumulative[rows, self.path_len - 1] - self.path_cumulative[rows, self.k]
        return candidates & (remaining > shortest + LENGTH_TOLERANCE)

    def back_valid(self, i: int) -> bool:
        """Back is possible: history, the move exactly opposite the heading, valid as a move."""
        return bool(self.backs_valid()[i])

    def backs_valid(self) -> np.ndarray:
        """(N,) bool: :meth:`back_valid` of every agent."""
        target = self.history_cells[np.arange(self.data.agents), np.maximum(self.history_len - 1, 0)]
        reverse = (target - self.cells == -STEP_OF[self.headings]).all(axis=1)
        # Reversing from v to u at heading h covers the cells of the forward move u -> v along h.
        return (self.history_len > 0) & reverse & self.graph.static_edges[target[:, 1], target[:, 0], self.headings]

    def grid_move_valid(self, i: int, move: int) -> bool:
        """Whether grid action ``move`` (an index into the move headings) is a valid move."""
        x, y = self.agents[i].cell
        return bool(self.graph.static_edges[y, x, self.grid_moves[move]])

    def grid_moves_valid(self) -> np.ndarray:
        """(N, moves) bool: :meth:`grid_move_valid` of every agent and grid move."""
        return self.graph.static_edges[self.cells[:, 1], self.cells[:, 0]][:, self._grid_headings]

    # --- a tick ----------------------------------------------------------------------------

    def step(self, actions, masks: np.ndarray) -> TickResult:
        """Execute one tick: forbidden actions become Wait, then moves, collisions, arrivals."""
        count = self.data.agents
        wait = WAIT if self.guided else self.n_actions - 1
        actions = np.array([int(a) for a in actions], np.int64) if not isinstance(actions, np.ndarray) else \
            actions.astype(np.int64).reshape(count)
        in_range = (actions >= 0) & (actions < self.n_actions)
        forbidden = ~in_range
        forbidden[in_range] = masks[np.flatnonzero(in_range), actions[in_range]] == 0
        executed = np.where(forbidden, wait, actions)
        before, arrived_before, left = self.cells.copy(), self.arrived.copy(), self.distances_left()
        rule_terms = rule_rewards(self.settings.reward, executed, self.active, self.pair_risk) \
            if self.settings.reward.rule_rewards and self.guided else {}
        if self.settings.rule_mask and self.guided:
            # An agent that Replans under rule 2's condition has replanned for that reason, once.
            self.replanned_alone |= (executed == REPLAN) & self.alone_off_the_shortest_ways()
        self.decisions += np.asarray(masks).sum(axis=1) >= 2
        self._execute(executed)
        self.tick += 1
        collided_now = self._collisions(before)
        at_end = (self.cells == self.goals).all(axis=1)
        if self.guided:  # an offline plan may pass through the goal and leave it again
            at_end &= self.k == self.path_len - 1
        arrived_now = at_end & ~self.arrived & ~self.collided
        self.arrived |= arrived_now
        self.arrival_tick[arrived_now] = self.tick
        # The cap's last decision is executed; from the next tick on the agent only Waits.
        if self.settings.cap is not None:
            self.capped |= self.active & (self.decisions >= self.settings.cap)
        self.last_action = executed
        self._record(before, arrived_before, executed)
        base, components = base_rewards(self.settings.reward, before, arrived_before, left, self.cells,
                                        collided_now, arrived_now)
        components.update(rule_terms)
        team = sum(base.tolist()) / count + sum(rule_terms.values())
        self.probe()
        return TickResult(np.full(count, team, dtype=np.float32), executed, forbidden, components)

    def _execute(self, executed: np.ndarray) -> None:
        """Every agent's action; Replans first, each seeing the others where they stood when the
        actions were chosen."""
        if not self.guided:
            movers = np.flatnonzero(executed < self.n_actions - 1)
            headings = self._grid_headings[executed[movers]]
            self._push_history(movers)
            self.cells[movers] += STEP_OF[headings]
            self.headings[movers], self.replan_failed[movers] = headings, False
            return
        for i in np.flatnonzero(executed == REPLAN).tolist():
            self.replan(i)
        movers = np.flatnonzero(executed == MOVE)
        self._push_history(movers)
        nodes = self.k[movers] + 1
        self.cells[movers], self.headings[movers] = self.path_cells[movers, nodes], self.path_headings[movers, nodes]
        self.k[movers], self.replan_failed[movers] = nodes, False
        for i in np.flatnonzero(executed == BACK).tolist():
            self._back(i)

    def _back(self, i: int) -> None:
        """Pop the history and reverse into that cell, keeping the heading; the cell left goes
        back on the front of the guide path."""
        self.history_len[i] -= 1
        target = self.history_cells[i, self.history_len[i]].copy()
        self.replan_failed[i] = False
        self.cells[i] = target  # the heading stays: the vehicle reverses
        k = self.k[i]
        if k > 0 and (self.path_cells[i, k - 1] == target).all():
            self.k[i] = k - 1
        else:
            self._set_path(i, np.concatenate([target[None], self.path_cells[i, k:self.path_len[i]]]))

    def _record(self, before: np.ndarray, arrived_before: np.ndarray, executed: np.ndarray) -> None:
        """Write down the tick for the trajectories and the metrics."""
        step = self.cells - before
        self.travelled += np.sqrt((step * step).sum(axis=1))
        self.waiting += ~arrived_before & ~step.any(axis=1)
        self._trail.append((self.cells.copy(), self.headings.copy()))
        self._trail_actions.append(executed)

    def set_guides(self, paths) -> None:
        """Replace every agent's guide path before the first tick (an offline plan to follow)."""
        if self.tick:
            raise RuntimeError("guide paths can only be replaced before the first tick")
        paths = list(paths)
        if len(paths) != self.data.agents:
            raise ValueError("set_guides needs one guide path per agent")
        for i, cells in enumerate(paths):
            if tuple(cells[0]) != self.agents[i].cell or tuple(cells[-1]) != self.agents[i].goal:
                raise ValueError("a guide path must run from the agent's start to its goal")
        self._set_paths(paths)
        self.arrived = self.path_len == 1
        self._start_records()
        self.probe()

    def replan(self, i: int) -> None:
        """D* Lite from the current cell, the other agents at their cells as obstacles."""
        agent = self.agents[i]
        others = [(x, y, h) for j, (x, y, h) in enumerate(np.column_stack([self.cells, self.headings]).tolist())
                  if j != i]
        budget = self.settings.replan_budget
        chunk = REPLAN_CHUNK if budget is None else min(budget, REPLAN_CHUNK)
        planner = self.planners[i]
        if planner is None:
            planner = self.planners[i] = DStarLite(self.graph, agent.cell, agent.goal, others, budget=chunk)
            result = planner.plan()
        else:
            planner.budget = chunk
            result = planner.replan(agent.cell, others)
        spent, took = result.expansions, result.time_s
        while result.status == BUDGET and took < self.settings.replan_time_cap and (budget is None or spent < budget):
            planner.budget = chunk if budget is None else min(chunk, budget - spent)
            result = planner.plan()
            spent, took = spent + result.expansions, took + result.time_s
        counters = self._replans[i]
        counters[0] += 1
        counters[1] += spent
        counters[2] += took
        counters[3] += result.status == BUDGET
        self.replan_failed[i] = not result.found
        if result.found:
            self._set_path(i, result.path)

    def _collisions(self, before: np.ndarray) -> np.ndarray:
        """(N,) bool: the agents that collide for the first time at the end of this tick (grid
        test, or a swap); they are flagged collided."""
        hit = np.zeros(self.data.agents, bool)
        collisions(self.model.offset_table, self.model.reach, self.cells, self.headings, before, hit)
        new = hit & ~self.collided
        self.collided |= new
        return new

    # --- the end ---------------------------------------------------------------------------

    def status(self) -> tuple[bool, bool]:
        """(terminated, truncated) for the episode as a whole (docs/model.md#the-episode)."""
        if (self.arrived & ~self.collided).all():
            return True, False
        if self.settings.collision == "end" and self.collided.any():
            return True, False
        if self.tick >= self.data.tick_limit or not self.active.any():
            return False, True
        return False, False
