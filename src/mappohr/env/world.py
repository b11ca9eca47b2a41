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
from dataclasses import dataclass, field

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


class GuidePath:
    """A guide path as arrays: cells, the heading of the step into each node, cumulative length."""

    __slots__ = ("cells", "headings", "cumulative")

    def __init__(self, cells):
        self.cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        steps = np.diff(self.cells, axis=0)
        self.headings = np.concatenate([[-1], _HEADING_OF_STEP[steps[:, 1] + 1, steps[:, 0] + 1]]).astype(np.int64)
        self.cumulative = np.concatenate([[0.0], np.cumsum(np.hypot(steps[:, 0], steps[:, 1]))])

    def __len__(self) -> int:
        return len(self.cells)

    def cell(self, k: int) -> Cell:
        """Node k as an (x, y) tuple."""
        return int(self.cells[k, 0]), int(self.cells[k, 1])


RAYS = np.array([[(k * dx, k * dy) for k in range(1, 257)] for dx, dy in DIRECTIONS], dtype=np.int64)
_HEADING_OF_STEP = np.full((3, 3), -1, dtype=np.int64)  # [dy + 1, dx + 1] -> heading
for _h, (_dx, _dy) in enumerate(DIRECTIONS):
    _HEADING_OF_STEP[_dy + 1, _dx + 1] = _h


@dataclass
class AgentState:
    """One agent during an episode; node ``k`` of ``path`` is its current cell on the guide path."""

    cell: Cell
    heading: int
    goal: Cell
    path: GuidePath
    k: int = 0
    history: list[Cell] = field(default_factory=list)
    arrived: bool = False
    collided: bool = False
    capped: bool = False
    decisions: int = 0
    last_action: int = -1           # executed; -1 before the first tick
    replanned_alone: bool = False   # rule 2 has made it replan
    replan_failed: bool = False     # its last Replan found no path, and it has not moved since
    planner: DStarLite | None = None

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
        return self.path.cell(self.k + 1) if self.k + 1 < len(self.path) else None

    def remaining_length(self) -> float:
        """Euclidean length of the guide path still ahead."""
        return float(self.path.cumulative[-1] - self.path.cumulative[self.k])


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
    """One case in play: ``reset()``, then ``step(actions)`` with actions already masked or not."""

    def __init__(self, data: CaseData, settings: EnvSettings):
        self.data, self.settings = data, settings
        self.scenario = data.scenario
        self.model = self.scenario.collision
        self.graph = scenario_graph(self.scenario)
        self.grid_moves = range(8) if self.scenario.connectivity == 8 else (0, 2, 4, 6)
        self.n_actions = 4 if settings.mode == "guided" else len(self.grid_moves) + 1
        self.reset()

    # --- state -----------------------------------------------------------------------------

    def reset(self) -> None:
        """Every agent at its start, on its global guide path."""
        self.tick = 0
        self.agents = [
            AgentState(cell=a.start, heading=h, goal=a.goal, path=GuidePath(guide))
            for a, guide, h in zip(self.scenario.agents, self.data.guides, self.data.headings)]
        for agent in self.agents:
            agent.arrived = agent.cell == agent.goal
        self.records = [AgentRecord.starting(a.cell, a.heading, a.arrived) for a in self.agents]
        self.probe()

    def probe(self) -> None:
        """Recompute every risk probe for the current state (one compiled call)."""
        n, count = self.settings.lookahead, len(self.agents)
        if not hasattr(self, "_probe_in"):  # buffers, reused every tick
            self._probe_in = (np.zeros((count, 2), np.int64), np.zeros(count, np.int64), np.zeros((count, 3), np.int64),
                              np.zeros(count, bool), np.zeros((count, n, 3), np.int64), np.zeros(count, np.int64),
                              np.zeros((count, 3), np.int64), np.zeros(count, bool))
            self.at_cell, self.at_next = np.zeros((count, count), np.uint64), np.zeros((count, count), np.uint64)
            self.guide_risk, self.updown = np.zeros((count, n), bool), np.zeros((count, 2 * n), bool)
            self.back_risk = np.zeros(count, bool)
        pos, head, nxt, has_next, probes, counts, back, has_back = self._probe_in
        has_next[:] = has_back[:] = False
        guided = self.settings.mode == "guided"
        for i, agent in enumerate(self.agents):
            pos[i] = agent.cell
            head[i] = agent.heading
            counts[i] = 0  # grid mode: no guide path, so no guide probes
            if guided:
                path, k = agent.path, agent.k
                counts[i] = c = min(n, len(path) - 1 - k)
                probes[i, :c, :2] = path.cells[k + 1:k + 1 + c]
                probes[i, :c, 2] = path.headings[k + 1:k + 1 + c]
                if c and agent.active:
                    nxt[i], has_next[i] = probes[i, 0], True
            if agent.history:
                back[i], has_back[i] = (*agent.history[-1], agent.heading), True
        probe_all(self.model.offset_table, self.model.reach, self.model.cspace, pos, head, nxt, has_next,
                  probes, counts, back, has_back, n, self.at_cell, self.at_next, self.guide_risk, self.updown,
                  self.back_risk)
        # Agent i's next step (if it can take one) meets j at j's cell or next node.
        self.pair_risk = has_next[:, None] & (((self.at_cell | self.at_next) & np.uint64(1)) != 0)

    def view(self) -> WorldView:
        """The read-only snapshot of this tick that controllers read."""
        agents = self.agents
        return WorldView(
            self.tick, self.data.tick_limit, self.scenario, self.data.headings,
            np.array([a.cell for a in agents]).reshape(-1, 2), np.array([a.heading for a in agents]),
            np.array([a.active for a in agents]), np.array([a.replan_failed for a in agents]),
            self.settings.lookahead, self.at_cell.copy(), self.at_next.copy())

    def risk(self, i: int, k: int = 1) -> bool:
        """``risk(i, k)`` for k = 1..n (docs/model.md#collision-risk)."""
        return bool(self.guide_risk[i, k - 1])

    def at_risk_of_each_other(self, i: int, j: int) -> bool:
        """Agent i's next step risks agent j, or j's risks i."""
        return bool(self.pair_risk[i, j] or self.pair_risk[j, i])

    def distance_left(self, i: int) -> float:
        """The reward's L: guided, the guide path still ahead; grid, the static cost-to-go."""
        agent = self.agents[i]
        if self.settings.mode == "guided":
            return agent.remaining_length()
        left = float(self.data.cost_to_go[i][agent.cell[1], agent.cell[0]])
        return left if math.isfinite(left) else 1.0  # no way home: every tick costs the most

    def team(self) -> "Team":
        """Counts over all agents that the rules compare each agent against (O(N), once a tick)."""
        arrived = active = waited = 0
        for a in self.agents:
            arrived += a.arrived
            if a.active:
                active += 1
                waited += a.last_action == WAIT
        return Team(len(self.agents), arrived, active, waited)

    def alone_off_the_shortest_way(self, i: int, team: "Team | None" = None) -> bool:
        """Rule 2's condition: every other agent is at its goal, my guide path is longer than the
        static shortest way from my cell, and I have not yet replanned for this reason."""
        agent = self.agents[i]
        if agent.replanned_alone or not agent.active or not (team or self.team()).others_arrived(agent):
            return False
        shortest = self.data.cost_to_go[i][agent.cell[1], agent.cell[0]]
        return agent.remaining_length() > shortest + LENGTH_TOLERANCE

    def back_valid(self, i: int) -> bool:
        """Back is possible: history, the move exactly opposite the heading, valid as a move."""
        agent = self.agents[i]
        if not agent.history:
            return False
        target = agent.history[-1]
        dx, dy = DIRECTIONS[agent.heading]
        if (target[0] - agent.cell[0], target[1] - agent.cell[1]) != (-dx, -dy):
            return False
        # Reversing from v to u at heading h covers the cells of the forward move u -> v along h.
        return bool(self.graph.static_edges[target[1], target[0], agent.heading])

    def grid_move_valid(self, i: int, move: int) -> bool:
        """Whether grid action ``move`` (an index into the move headings) is a valid move."""
        x, y = self.agents[i].cell
        return bool(self.graph.static_edges[y, x, self.grid_moves[move]])

    # --- a tick ----------------------------------------------------------------------------

    def step(self, actions, masks: np.ndarray) -> TickResult:
        """Execute one tick: forbidden actions become Wait, then moves, collisions, arrivals."""
        count = len(self.agents)
        guided = self.settings.mode == "guided"
        wait = WAIT if guided else self.n_actions - 1
        allowed = masks.tolist()
        forbidden = [not (0 <= int(a) < self.n_actions and allowed[i][int(a)]) for i, a in enumerate(actions)]
        executed = [wait if bad else int(a) for a, bad in zip(actions, forbidden)]
        before = [(a.cell, a.arrived, self.distance_left(i)) for i, a in enumerate(self.agents)]
        rule_terms = rule_rewards(self.settings.reward, executed, np.array([a.active for a in self.agents]),
                                  self.pair_risk) if self.settings.reward.rule_rewards and guided else {}
        self._remember_rule_two(executed)
        for i, agent in enumerate(self.agents):
            if sum(allowed[i]) >= 2:
                agent.decisions += 1
        # Replans first: each sees the others where they stood when the actions were chosen.
        for i in sorted(range(count), key=lambda i: executed[i] != REPLAN or not guided):
            self._execute(i, executed[i])
        self.tick += 1
        collided_now = self._collisions([b[0] for b in before])
        arrived_now = []
        for i, agent in enumerate(self.agents):
            if not agent.arrived and not agent.collided and self._at_end(agent):
                agent.arrived, self.records[i].arrival_tick = True, self.tick
                arrived_now.append(i)
            # The cap's last decision is executed; from the next tick on the agent only Waits.
            cap = self.settings.cap
            if cap is not None and agent.active and agent.decisions >= cap:
                agent.capped = True
            agent.last_action = executed[i]
            self.records[i].tick(self.tick, before[i][0], agent.cell, agent.heading,
                                 self._action_name(executed[i]), before[i][1])
        base, components = base_rewards(self.settings.reward, before, [a.cell for a in self.agents],
                                        collided_now, arrived_now)
        components.update(rule_terms)
        team = sum(base) / count + sum(rule_terms.values())
        self.probe()
        return TickResult(np.full(count, team, dtype=np.float32), np.array(executed), np.array(forbidden), components)

    def _remember_rule_two(self, executed: list[int]) -> None:
        """An agent that Replans under rule 2's condition has replanned for that reason, once."""
        if self.settings.rule_mask and self.settings.mode == "guided":
            team = self.team()
            for i, agent in enumerate(self.agents):
                if executed[i] == REPLAN and self.alone_off_the_shortest_way(i, team):
                    agent.replanned_alone = True

    def _at_end(self, agent: AgentState) -> bool:
        """Arrived for good: at the goal and, in guided mode, at the end of the guide path (an
        offline plan may pass through the goal and leave it again)."""
        return agent.cell == agent.goal and (self.settings.mode == "grid" or agent.k == len(agent.path) - 1)

    def set_guides(self, paths) -> None:
        """Replace every agent's guide path before the first tick (an offline plan to follow)."""
        if self.tick:
            raise RuntimeError("guide paths can only be replaced before the first tick")
        for agent, cells in zip(self.agents, paths, strict=True):
            if tuple(cells[0]) != agent.cell or tuple(cells[-1]) != agent.goal:
                raise ValueError("a guide path must run from the agent's start to its goal")
            agent.path, agent.k = GuidePath(cells), 0
            agent.arrived = len(cells) == 1
        self.records = [AgentRecord.starting(a.cell, a.heading, a.arrived) for a in self.agents]
        self.probe()

    def _action_name(self, action: int) -> str:
        if self.settings.mode == "guided":
            return GUIDED_ACTIONS[action]
        return "Wait" if action == self.n_actions - 1 else HEADING_NAMES[self.grid_moves[action]]

    def _execute(self, i: int, action: int) -> None:
        agent = self.agents[i]
        if self.settings.mode == "grid":
            if action < self.n_actions - 1:
                h = self.grid_moves[action]
                self._move_to(agent, (agent.cell[0] + DIRECTIONS[h][0], agent.cell[1] + DIRECTIONS[h][1]), h)
            return
        if action == MOVE:
            self._move_to(agent, agent.path.cell(agent.k + 1), int(agent.path.headings[agent.k + 1]))
            agent.k += 1
        elif action == BACK:
            target = agent.history.pop()
            agent.replan_failed = False
            agent.cell = target  # the heading stays: the vehicle reverses
            if agent.k > 0 and agent.path.cell(agent.k - 1) == target:
                agent.k -= 1
            else:
                agent.path, agent.k = GuidePath([target] + agent.path.cells[agent.k:].tolist()), 0
        elif action == REPLAN:
            self.replan(i)

    @staticmethod
    def _move_to(agent: AgentState, target: Cell, heading: int) -> None:
        agent.replan_failed = False
        agent.history.append(agent.cell)
        agent.cell, agent.heading = target, heading

    def replan(self, i: int) -> None:
        """D* Lite from the current cell, the other agents at their cells as obstacles."""
        agent = self.agents[i]
        others = [(*a.cell, a.heading) for j, a in enumerate(self.agents) if j != i]
        budget = self.settings.replan_budget
        chunk = REPLAN_CHUNK if budget is None else min(budget, REPLAN_CHUNK)
        if agent.planner is None:
            agent.planner = DStarLite(self.graph, agent.cell, agent.goal, others, budget=chunk)
            result = agent.planner.plan()
        else:
            agent.planner.budget = chunk
            result = agent.planner.replan(agent.cell, others)
        spent, took = result.expansions, result.time_s
        while result.status == BUDGET and took < self.settings.replan_time_cap and (budget is None or spent < budget):
            agent.planner.budget = chunk if budget is None else min(chunk, budget - spent)
            result = agent.planner.plan()
            spent, took = spent + result.expansions, took + result.time_s
        self.records[i].replanned(spent, took, result.status == BUDGET)
        agent.replan_failed = not result.found
        if result.found:
            agent.path, agent.k = GuidePath(result.path), 0

    def _collisions(self, before: list[Cell]) -> list[int]:
        """Flag the agents that collide at the end of this tick (grid test, or a swap)."""
        pos, head = self._probe_in[0], self._probe_in[1]
        for i, agent in enumerate(self.agents):
            pos[i], head[i] = agent.cell, agent.heading
        hit = np.zeros(len(self.agents), bool)
        collisions(self.model.offset_table, self.model.reach, pos, head, np.array(before, np.int64).reshape(-1, 2), hit)
        new = [i for i in np.flatnonzero(hit).tolist() if not self.agents[i].collided]
        for i in new:
            self.agents[i].collided = True
        return new

    # --- the end ---------------------------------------------------------------------------

    def status(self) -> tuple[bool, bool]:
        """(terminated, truncated) for the episode as a whole (docs/model.md#the-episode)."""
        if all(a.arrived and not a.collided for a in self.agents):
            return True, False
        if self.settings.collision == "end" and any(a.collided for a in self.agents):
            return True, False
        if self.tick >= self.data.tick_limit or not any(a.active for a in self.agents):
            return False, True
        return False, False
