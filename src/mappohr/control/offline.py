"""Offline controllers: plan every agent's timed path before the first tick, then play the plan.

One class plays any solver ``solve(problem, deadline, seed) -> Solution`` (a :class:`~mappohr.planning.problem.Planner`) (the registry of
:mod:`.registry` names them): ``cbs`` is the optimum (the lower bound of docs/model.md#metrics for every run
without Back), ``pp`` prioritized planning, a fast suboptimal classical baseline; both are in
:mod:`mappohr.planning.cbs`. They run without the rule mask, with the tick limit only: the
environment checks the plan's collisions like anyone else's. Each agent's guide path becomes
its plan's cells and the controller chooses Move when the plan moves on this tick, Wait when it
stays. The solver's seconds are reported apart (``solution.seconds``), not in Total. When the
solver fails (its time limit, or no solution), every agent waits until the tick limit: a failure
with a failure's cost, never a plan that was not proved conflict-free.
"""

from __future__ import annotations

from ..env.actions import MOVE, WAIT
from ..planning import scenario_problem
from ..planning.problem import Planner, Solution, Status
from .base import Controller


class OfflineController(Controller):
    """Solve at reset with ``solve`` within ``time_limit`` seconds, then Move or Wait by the plan."""

    def __init__(self, name: str, solve: Planner, time_limit: float):
        self.name, self.solve, self.time_limit = name, solve, time_limit
        self.solution: Solution | None = None

    def reset(self, env, seed):
        """Solve the case; on success, every agent's guide path becomes its plan's cells."""
        view = env.view()
        agents = view.scenario.agents
        problem = scenario_problem(view.scenario, [a.start for a in agents], view.start_headings,
                                   [a.goal for a in agents], view.tick_limit)
        self.solution = self.solve(problem, self.time_limit, seed)
        if self.solution.status == Status.SOLVED:
            env.set_guides([p.moves() for p in self.solution.paths])

    def act(self, env, observations, infos):
        """Move where the plan moves on this tick, else Wait."""
        if self.solution is None or self.solution.status != Status.SOLVED:
            return {a: WAIT for a in env.agents}
        t = env.view().tick
        actions = {}
        for name, path in zip(env.agents, self.solution.paths):
            moves = t < path.arrival and (path.cells[t + 1] != path.cells[t]).any()
            actions[name] = MOVE if moves else WAIT
        return actions
