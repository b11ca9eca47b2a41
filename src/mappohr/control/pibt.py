"""``pibt``: online control by footprint PIBT, one joint move of everybody every tick.

See docs/model.md#online-pibt.

Every tick the controller reads where the agents are (the world as it is, not as it was told
to be: an agent that did not move is simply where it stands) and asks
:func:`mappohr.planning.pibt.next_configuration` for everybody's next placement: agents in
priority order take the candidate (stay, or one valid move) nearest their goal on the static
cost-to-go of their own goal, ties by a seeded draw; whoever is in the way makes room. The
joint move collides with nobody and swaps with nobody by construction. It plays in grid mode:
each agent's action is the move of its new placement, or Wait.

Priorities are PIBT's (Okumura et al. 2022): at the start the distance left over the longest,
plus a seeded draw below any distance; every tick an agent is not at its goal its priority
grows by one, so the longest waiting goes first.

**Liveness.** PIBT's guarantee that the first in priority reaches its goal assumes agents of
one cell on graphs with room to step aside. Aircraft cannot reverse (turning round sweeps the
body into whoever is in front), so two that meet nose to nose on a one-lane taxiway are locked
for good. The controller looks ``foresight`` ticks ahead along everybody's way straight down
the cost-to-go; agents whose ways meet another's head-on are planned together, from where
they stand, with :func:`mappohr.planning.lacam.lacam` (first plan, within
``plan_time_limit`` seconds; the others are obstacles where they are), and their plan's next
placements are fixed in PIBT's step, so that the others make room. The plan is played for as
long as the world follows it: an agent found elsewhere than the plan says (it did not move
when told) ends it, and PIBT takes over again. When no agent has come closer to its goal for
``stall_ticks`` ticks, all the agents still moving are planned together; when that fails too,
the priorities are drawn afresh. After a planning that failed the next waits, longer after
each failure in a row. Agents one move from their goal do not park there while that
closes another's only way, and the agents whose way a parked aircraft blocks go round it.
Every tick's planning counts in its time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import HEADING_OF_STEP, STEP_COST
from ..planning import scenario_graphs, scenario_problem
from ..planning.graph import cost_to_go, distances_to, fleet_static, move_headings
from ..planning.cbs import QUICK, prioritized
from ..planning.lacam import lacam, load_compiled_code
from ..planning.pibt import TIE_BREAK, UNDECIDED, Grid, head_on, next_configuration, route_meets, ways_ahead
from ..planning.problem import COST_TOLERANCE, Status
from .base import Controller

TIE = 1e-3  # the weight of the seeded draw in a starting priority: it only breaks ties of distance

#: How the joint plannings call prioritized planning (``planner="pp"``): its settings for speed
#: (planning/cbs.py's ``QUICK``), and ``parks``: the world parks an aircraft where it first
#: reaches its goal. benchmarks/bench_pp.py measures the same settings.
PP_SETTINGS = dict(parks=True, **QUICK)


@dataclass(frozen=True)
class OnlinePibt:
    """The PIBT controller's settings: agents whose ways meet head-on within ``foresight`` ticks,
    and all of them after ``stall_ticks`` ticks in which none came closer to its goal, are
    planned together within ``plan_time_limit`` seconds."""

    stall_ticks: int = 8
    # Tuned on lax-16-train (16 aircraft; 3 s plannings): looking 30, 60, 90 and 150 ticks ahead
    # solved 3, 5, 7 and 6 of its 10 cases; 5 s plannings at 60 ticks, 6. A meeting must be seen
    # while there is still a bay between the two.
    foresight: int = 90
    plan_time_limit: float = 3.0
    # Cautious: no agent moves into space another occupies at the start of the tick, in PIBT's
    # step and in the joint plans, so that an aircraft that does not move as told (held by
    # ground control, delayed) is run into by nobody; a column of aircraft then closes up one
    # tick behind the one ahead, not in step with it.
    cautious: bool = False
    # The joint plannings' planner: "lacam" (its first plan) or "pp" (prioritized planning on SIPP).
    planner: str = "lacam"
    # Plan everybody at the first tick, and again whenever the world leaves the plan (an agent
    # did not move as told), instead of only those about to meet; PIBT moves the others.
    plan_ahead: bool = False

    def __post_init__(self):
        if self.stall_ticks < 1 or self.foresight < 1 or not self.plan_time_limit > 0:
            raise ValueError(f"pibt needs stall_ticks >= 1, foresight >= 1 and plan_time_limit > 0, got "
                             f"{self.stall_ticks}, {self.foresight} and {self.plan_time_limit:g}")
        if self.planner not in ("lacam", "pp") or (self.planner == "pp" and self.cautious):
            raise ValueError(f"pibt plans with 'lacam', or 'pp' when not cautious, got {self.planner!r}")


class PibtController(Controller):
    """Footprint PIBT over all moving agents every tick; a joint plan of those about to meet head-on."""

    def __init__(self, name: str = "pibt", settings: OnlinePibt = OnlinePibt()):
        self.name, self.pibt = name, settings

    def reset(self, env, seed):
        """The case's move graph and every agent's cost-to-go; priorities from a seeded draw."""
        load_compiled_code()  # PIBT and the plannings' searches, before the first tick's clock
        view = env.view()
        scenario = view.scenario
        self.graphs = graphs = scenario_graphs(scenario)  # one per kind (a mixed fleet: several)
        self.kinds = np.array(scenario.agent_kinds, np.int64)
        height, width = graphs[0].shape
        _, _, reach, headings = graphs[0].compiled
        self.turns = graphs[0].model.footprint.turns
        self.goals = tuple(a.goal for a in scenario.agents)
        self.grid = Grid(fleet_static(graphs), graphs[0].pose_table, reach, width, height, headings, self.turns,
                         8 * self.kinds, self.pibt.cautious)
        self.dist = np.stack([cost_to_go(graphs[k], g).ravel() for k, g in zip(self.kinds, self.goals)])  # cached per goal
        # Agents that can no longer move, obstacles for ever: who, where (x, y, pose), the
        # placements of each kind they block, and whose cost-to-go goes round all of them.
        self.parked = np.zeros(len(self.goals), bool)
        self.parked_at: tuple = ()
        self.parked_blocked = np.zeros((len(graphs), 8, height * width), bool)
        self.round_parked = np.zeros(len(self.goals), bool)
        self.moves_around: dict = {}   # (kind, obstacles) -> the valid moves around them
        self.around_parked: dict = {}  # (kind, goal, obstacles) -> cost-to-go around them
        self.goal_nodes = np.array([y * width + x for x, y in self.goals], np.int64)
        count = len(self.goals)
        self.rng = np.random.default_rng(seed or 0)
        start = self.dist[np.arange(count), self._nodes(view)]
        start = np.where(np.isfinite(start), start, 0.0)
        self.priority = (1 - TIE) * start / max(float(start.max(initial=0.0)), 1.0) + TIE * self.rng.random(count)
        self.closest = start.copy()
        self.since_progress = 0
        moves = move_headings(scenario.connectivity)
        self.action_of = np.full(8, -1, np.int64)
        self.action_of[list(moves)] = np.arange(len(moves))
        self.wait = len(moves)
        self.occ_here = np.full(width * height, -1, np.int64)
        self.occ_there = np.full(width * height, -1, np.int64)
        self.undo = np.full(count, -1, np.int64)
        self.plan: list | None = None  # a joint plan of some agents, the tick it starts at, and who
        self.planned_at = 0
        self.group = np.zeros(count, bool)
        self.next_planning = 0         # no planning before this tick ...
        self.failures = 0              # ... after this many failed in a row
        # For the trajectories file: stalls met, plannings tried and found, ticks PIBT found no joint move.
        self.report = {"stalls": 0, "plannings": 0, "plans": 0, "no_joint_move": 0}

    def _nodes(self, view) -> np.ndarray:
        return view.cells[:, 1] * self.grid.width + view.cells[:, 0]

    def act(self, env, observations, infos):
        """Every agent's move of this tick (Wait for the agents that can no longer move)."""
        view = env.view()
        nodes = self._nodes(view)
        here = nodes * 8 + (view.headings if self.turns else 0)
        # What only PIBT's own choices need (ways round parked aircraft, goals held back) is
        # skipped while a plan holds everybody: PIBT's step then only checks the plan.
        self._park(view, nodes, reroute=not self._planned_ahead(view))
        self._track_progress(view, nodes)
        self._follow_plan(view, here)
        if self.pibt.plan_ahead and not self._planned_ahead(view):
            self._plan(view, view.active.copy(), reshuffle=False)
        if not self._planned_ahead(view):  # else PIBT's step only checks the plan
            self._resolve_meetings_and_stalls(view, nodes)
        there = self._pibt(view, here)
        self._age(nodes)
        return self._actions(env, view, here, there)

    def _resolve_meetings_and_stalls(self, view, nodes) -> None:
        """Plan everybody after a stall, else those about to meet head-on."""
        if self.since_progress >= self.pibt.stall_ticks:
            self.report["stalls"] += 1
            self.since_progress = 0
            self._plan(view, view.active.copy(), reshuffle=True)
        else:
            meeting = self._head_on(view, nodes)
            if meeting.any() and not (meeting <= self.group).all():
                self._plan(view, meeting | self.group, reshuffle=False)

    def _park(self, view, nodes, reroute: bool = True) -> None:
        """Agents that stop for ever (arrived, collided, capped) are obstacles: an agent still
        moving whose way straight ahead runs into one takes the way around all of them. The
        test is made every tick (a way changes as the agent moves) for the agents whose
        cost-to-go does not yet go round every parked aircraft, unless not ``reroute``."""
        new = ~view.active & ~self.parked
        if new.any():
            self.parked |= new
            self.parked_at = self._obstacles(view, self.parked)
            for k, graph in enumerate(self.graphs):
                self.parked_blocked[k] |= graph.blocked_by(self._obstacles(view, new)).reshape(8, -1)
            self.round_parked[:] = False
        if not reroute:
            return
        g = self.grid
        for j in np.flatnonzero(view.active & ~self.round_parked).tolist():
            if route_meets(self.dist[j], g.static, g.headings, g.width, nodes[j], self.parked_blocked[self.kinds[j]],
                           g.kind8[j]):
                self.dist[j] = self._around(j, self.parked_at)
                self.round_parked[j] = True
                self.closest[j] = self.dist[j, nodes[j]]  # progress is measured on the new way

    def _around(self, j: int, obstacles) -> np.ndarray:
        """Agent j's cost-to-go around ``obstacles``; both it and the moves of its kind around
        them are computed once (a held agent asks again every tick)."""
        kind, goal = int(self.kinds[j]), self.goals[j]
        key = (kind, goal, obstacles)
        if key not in self.around_parked:
            graph = self.graphs[kind]
            if (kind, obstacles) not in self.moves_around:
                self.moves_around[kind, obstacles] = graph.edges(obstacles)
            self.around_parked[key] = distances_to(graph, self.moves_around[kind, obstacles], goal).ravel()
        return self.around_parked[key]

    def _obstacles(self, view, which) -> tuple:
        """The agents of ``which`` as obstacles: x, y and pose."""
        poses = view.headings + self.grid.kind8
        return tuple((x, y, p) for (x, y), p in zip(view.cells[which].tolist(), poses[which].tolist()))

    def _track_progress(self, view, nodes) -> None:
        """Ticks since some agent still moving came closer to its goal than ever before; none
        are counted while a joint plan is played, whose way round may lead away from the goals
        for a while (taking that for a stall replanned it every ``stall_ticks`` ticks)."""
        left = self.dist[np.arange(len(nodes)), nodes]
        closer = view.active & (left < self.closest - COST_TOLERANCE)
        self.closest = np.minimum(self.closest, left)
        playing = self.plan is not None
        self.since_progress = 0 if closer.any() or playing or not view.active.any() else self.since_progress + 1

    def _pibt(self, view, here) -> np.ndarray:
        """PIBT's joint move, none of it parking an aircraft on another's only way; everybody
        stays where PIBT finds none (agents that collided before may overlap, and the fixed
        placements then fail its check)."""
        there = np.where(view.active, UNDECIDED, here)
        if self.plan is not None:
            planned = self.group & view.active
            there[planned] = self._placements(view.tick - self.planned_at + 1)[planned]
        order = np.argsort(-self.priority, kind="stable")
        bias = self._bias(view)
        held = [] if self._planned_ahead(view) else self._goals_held(view, here >> 3)
        kept = self.dist[held, self.goal_nodes[held]]
        self.dist[held, self.goal_nodes[held]] = np.inf  # no way in, for this tick
        found = next_configuration(self.grid, self.dist, bias, here, there, order, self.occ_here, self.occ_there,
                                   self.undo)
        self.dist[held, self.goal_nodes[held]] = kept
        if found:
            return there
        if self.plan is not None:  # the plan's next placements and the others' cannot be reconciled
            self.plan, self.group = None, np.zeros_like(self.group)
            return self._pibt(view, here)
        self.report["no_joint_move"] += 1
        return here.copy()

    def _bias(self, view) -> np.ndarray:
        """(N, A + 1): what each agent adds to the cost-to-go of each of its candidates this
        tick (stay, then the moves of ``grid.headings``): here a seeded draw that only breaks
        ties; a shield's policy adds its preferences (:mod:`.shield`)."""
        return TIE_BREAK * self.rng.random((len(view.active), len(self.grid.headings) + 1))

    def _goals_held(self, view, nodes) -> list[int]:
        """The agents one move from their goal that must not take it yet: parked there, they
        would close the only way of an agent still moving."""
        width, static = self.grid.width, self.grid.static
        held = []
        near = view.active & (self.dist[np.arange(len(nodes)), nodes] <= STEP_COST.max() + COST_TOLERANCE)
        for i in np.flatnonzero(near).tolist():
            step = HEADING_OF_STEP[self.goal_nodes[i] % width - nodes[i] % width + 1,
                                   self.goal_nodes[i] // width - nodes[i] // width + 1]
            kind8 = self.grid.kind8
            if step < 0 or not static[nodes[i], kind8[i] + step]:
                continue
            parking = (*self.goals[i], int(kind8[i] + step))
            blocked = [graph.blocked_by([parking]).reshape(8, -1) for graph in self.graphs]
            others = [j for j in np.flatnonzero(view.active).tolist() if j != i and
                      route_meets(self.dist[j], static, self.grid.headings, width, nodes[j], blocked[self.kinds[j]],
                                  kind8[j])]
            if not others:
                continue
            obstacles = self.parked_at + (parking,)
            if any(not np.isfinite(self._around(j, obstacles)[nodes[j]]) for j in others):
                held.append(i)
        return held

    def _age(self, nodes) -> None:
        """PIBT's rule: a tick away from the goal adds one; at the goal, back to the draw."""
        at_goal = nodes == self.goal_nodes
        self.priority = np.where(at_goal, self.priority - np.floor(self.priority), self.priority + 1)

    def _head_on(self, view, nodes) -> np.ndarray:
        """(N,) bool: the moving agents whose ways straight ahead meet another's nose to nose
        within ``foresight`` ticks (an agent planned with others already counts as such)."""
        g = self.grid
        way, heading = ways_ahead(self.dist, g.static, g.headings, g.width, nodes, view.headings, view.active,
                                  self.pibt.foresight, g.kind8)
        pairs = head_on(way, heading, g.table, g.reach, g.width, g.height, self.turns, self.occ_here, g.kind8)
        meeting = np.zeros(len(nodes), bool)
        meeting[pairs.ravel()] = True
        return meeting

    def _plan(self, view, group: np.ndarray, reshuffle: bool) -> None:
        """Plan ``group`` (agents still moving) together from where they stand, the others
        obstacles where they are, and play it from this tick. After a planning that found
        nothing, none is tried for ``stall_ticks`` ticks, then twice as long after each further
        failure in a row, so that a hopeless case does not spend seconds every few ticks (after
        a stall, the priorities are also drawn afresh)."""
        group = group & view.active
        if view.tick < self.next_planning or not group.any():
            return
        problem = scenario_problem(view.scenario, view.cells.tolist(), view.headings.tolist(), self.goals,
                                   max(1, view.tick_limit - view.tick))
        seed = int(self.rng.integers(2**31))
        if self.pibt.planner == "pp":
            solution = prioritized(problem, self.pibt.plan_time_limit, seed, fixed=~group, **PP_SETTINGS)
        else:
            solution = lacam(problem, self.pibt.plan_time_limit, seed, fixed=~group, anytime=False,
                             cautious=self.pibt.cautious)
        self.report["plannings"] += 1
        if solution.status != Status.SOLVED or self._parks_early(solution.paths, group):
            self.next_planning = view.tick + self.pibt.stall_ticks * 2 ** self.failures
            self.failures += 1
            if reshuffle:
                self.priority = np.floor(self.priority) + self.rng.random(len(self.priority))
            return
        self.failures = 0
        self.report["plans"] += 1
        self.plan, self.planned_at, self.group = solution.paths, view.tick, group

    def _parks_early(self, paths, group: np.ndarray) -> bool:
        """Whether the plan brings an agent of ``group`` onto its goal before its final arrival:
        a plan may pass through a goal, but the world parks an aircraft there for good the
        first time it arrives, so that the rest of the plan could not be played."""
        for i in np.flatnonzero(group).tolist():
            path = paths[i]
            if (path.cells[:path.arrival] == self.goals[i]).all(axis=1).any():
                return True
        return False

    def _follow_plan(self, view, here) -> None:
        """Drop the joint plan when it has been played to its end, or when one of its agents is
        not where it says (it did not move as told)."""
        if self.plan is None:
            return
        step = view.tick - self.planned_at
        placed = self._placements(step)
        if step >= max(p.arrival for p in self.plan) or not np.array_equal(placed[self.group] >> 3,
                                                                             here[self.group] >> 3):
            self.plan, self.group = None, np.zeros_like(self.group)

    def _planned_ahead(self, view) -> bool:
        """Whether, planning ahead, a joint plan holds every agent still moving."""
        return self.pibt.plan_ahead and self.plan is not None and bool(self.group[view.active].all())

    def _placements(self, step: int) -> np.ndarray:
        """The joint plan's packed placements at ``step`` ticks from its start."""
        width = self.grid.width
        return np.array([(y * width + x) * 8 + (h if self.turns else 0) for x, y, h in
                         (p.state(step) for p in self.plan)], np.int64)

    def _actions(self, env, view, here, there) -> dict[str, int]:
        """Each agent's grid action: the heading of its move, or Wait."""
        width = self.grid.width
        src, dst = here >> 3, there >> 3
        dx, dy = dst % width - src % width, dst // width - src // width
        actions = np.where(src == dst, self.wait, self.action_of[HEADING_OF_STEP[dx + 1, dy + 1]])
        return {name: int(actions[i]) for i, name in enumerate(env.possible_agents) if name in env.agents}
