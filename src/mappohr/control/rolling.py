"""``rhcr``: Rolling-Horizon Collision Resolution (Li et al. 2021), the way a ground controller works.

See docs/model.md#rolling-horizon-control.

Every ``replan_every`` ticks (h) the controller plans, from where the agents are now, a window
of ``window`` ticks (w >= h) for all of them at once, conflict-free within the window (beyond
it nobody's path is checked against anybody's). The planner is the windowed
:func:`mappohr.planning.lacam.lacam`: independence detection over the agents, each alone by
space-time A*, conflicting groups together by LaCAM. Agents that can no longer move (arrived,
collided, capped) are obstacles where they stand.

The environment plays the plan as it plays an offline one: each agent's guide path becomes its
planned cells over the window followed by its shortest path from the window's end to its
goal, and the controller chooses Move when the plan moves on a tick and Wait when it stays.
Collisions are checked as for anyone. When a planning fails (its time limit), everybody Waits
that tick and the controller plans again on the next.

Planning time counts in the tick's time (the benchmark's ``tick_ms``): a rolling-horizon
controller is online.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..env.actions import MOVE, WAIT
from ..geometry import STEP_COST, STEPS
from ..planning import agent_graphs, scenario_problem
from ..planning.graph import cost_to_go
from ..planning.lacam import lacam
from ..planning.problem import COST_TOLERANCE, Status
from .base import Controller


@dataclass(frozen=True)
class RollingHorizon:
    """RHCR's settings: plan every ``replan_every`` ticks a window of ``window`` ticks, each
    planning within ``time_limit`` seconds. h = 5 and w = 20 are within the ranges the RHCR
    paper uses (h <= w).

    A window can lead into a deadlock: every agent waits, each window's best being to wait
    for the others to go first (the RHCR paper's own caveat). When a window's plan brings no
    agent closer to its goal, the controller plans the whole way instead (no window, within
    ``escalation_time_limit`` seconds) and plays that plan to its end."""

    replan_every: int = 5
    window: int = 20
    time_limit: float = 1.0
    escalation_time_limit: float = 10.0

    def __post_init__(self):
        if not 1 <= self.replan_every <= self.window:
            raise ValueError(f"rhcr needs 1 <= replan_every <= window, got {self.replan_every} and {self.window}")


class RollingHorizonController(Controller):
    """Plan a window for everyone every few ticks, then Move or Wait by the plan."""

    def __init__(self, name: str = "rhcr", horizon: RollingHorizon = RollingHorizon()):
        self.name, self.horizon = name, horizon
        self.reset(None, 0)

    def reset(self, env, seed):
        """Forget the plan; the seed drives the planner's draws."""
        self.plan: list | None = None
        self.planned_at = 0      # the tick the plan starts at
        self.next_plan = 0       # the tick to plan again at
        self.next_escalation = 0  # no plan of the whole way before this tick (one failed before)
        self.whole_way = False   # playing a plan of the whole way, after a window led nowhere
        self.seed = seed or 0
        # For the trajectories file: plannings, failed ones, plans of the whole way tried, and
        # the tick from which one was played (None: never).
        self.report = {"plans": 0, "failed": 0, "whole_way_tried": 0, "whole_way_from": None}

    def act(self, env, observations, infos):
        """Plan every h ticks (unless playing a plan of the whole way), then Move where the plan moves."""
        view = env.view()
        if view.tick >= self.next_plan and not self.whole_way:
            self._plan(env, view)
        step = view.tick - self.planned_at
        actions = {}
        for name, path in zip(env.agents, self.plan or ()):
            moves = step < path.arrival and (path.cells[step + 1] != path.cells[step]).any()
            actions[name] = MOVE if moves else WAIT
        return actions if self.plan else {a: WAIT for a in env.agents}

    def _plan(self, env, view) -> None:
        """A window for everyone; the whole way when the window brings nobody closer (at most
        once a window's length of ticks, so that a hard case does not cost 10 s every tick)."""
        horizon, tick = self.horizon, view.tick
        scenario = view.scenario
        graphs = agent_graphs(scenario)
        goals = tuple(a.goal for a in scenario.agents)
        problem = scenario_problem(scenario, view.cells.tolist(), view.headings.tolist(), goals,
                                   max(1, view.tick_limit - tick))
        seed, fixed = self.seed + tick, ~view.active
        self.next_plan = tick + horizon.replan_every
        solution = lacam(problem, horizon.time_limit, seed, fixed=fixed, window=horizon.window, anytime=False)
        if tick >= self.next_escalation and (solution.status != Status.SOLVED or not _progress(graphs, goals, view,
                                                                                         solution.paths)):
            whole = lacam(problem, horizon.escalation_time_limit, seed, fixed=fixed, anytime=False)
            self.next_escalation = tick + horizon.window
            self.report["whole_way_tried"] += 1
            if whole.status == Status.SOLVED:
                solution, self.whole_way, self.report["whole_way_from"] = whole, True, tick
        self.report["plans"] += 1
        self.report["failed"] += solution.status != Status.SOLVED
        self.plan = solution.paths if solution.status == Status.SOLVED else None
        self.planned_at = tick
        if self.plan:
            env.set_guides([_guide(graph, path, goal) if active else None
                            for graph, path, goal, active in zip(graphs, self.plan, goals, view.active.tolist())])


def _progress(graphs, goals, view, paths) -> bool:
    """Whether the plan brings some agent that can still move closer to its goal (``graphs``:
    each agent's)."""
    for (x, y), graph, goal, path, active in zip(view.cells.tolist(), graphs, goals, paths, view.active.tolist()):
        dist = cost_to_go(graph, goal)
        ex, ey = path.cells[-1]
        if active and dist[ey, ex] < dist[y, x] - COST_TOLERANCE:
            return True
    return False


def _guide(graph, path, goal) -> list[tuple[int, int]]:
    """The window's cells (waits dropped), then down the static distance to the goal."""
    cells = path.moves()
    dist = cost_to_go(graph, goal)
    x, y = cells[-1]
    static = graph.static_edges
    while (x, y) != goal:
        here = dist[y, x]
        for d in graph.headings:
            if static[y, x, d]:
                vx, vy = x + int(STEPS[d, 0]), y + int(STEPS[d, 1])
                if abs(here - STEP_COST[d] - dist[vy, vx]) < COST_TOLERANCE:
                    x, y = vx, vy
                    break
        else:
            raise RuntimeError(f"no way from {cells[-1]} to the goal {goal}")  # the planner keeps to reachable cells
        cells.append((x, y))
    return cells

