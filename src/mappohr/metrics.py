"""The metrics (docs/model.md#metrics), per case and summed over its agents.

- Added: travelled length minus the global guide length; for an agent that did not arrive,
  travelled length plus the static shortest distance from where it stopped, minus the guide
  length (never negative).
- Planning: replanning seconds times the speed v (cells per second, default 1).
- Waiting: ticks before the final arrival on which the agent did not change cell, whatever
  the action; for an agent that did not arrive, every tick up to the tick limit that it did
  not move on: a failure is never cheaper than a success.
- Total = Added + Planning + Waiting; Success: every agent at its goal, no collision.
- Offline solvers (CBS, PP) put their solving time in Planning and leave it out of Total.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from .env.world import World

COLUMNS = ("case", "controller", "added", "planning", "waiting", "total", "success", "expansions", "ticks", "decisions")


@dataclass(frozen=True)
class CaseMetrics:
    """One row of results.csv."""

    case: str
    controller: str
    added: float
    planning: float
    waiting: float
    total: float
    success: int
    expansions: int
    ticks: int
    decisions: int

    def row(self) -> dict:
        """The row as a dict in column order."""
        return asdict(self)


def case_metrics(world: World, controller: str, offline: tuple[float, int] | None = None) -> CaseMetrics:
    """The metrics of a finished episode. An offline solver gives ``offline`` = (its seconds, its
    node expansions): the seconds fill the planning column (times v) and stay out of Total, which
    is then Added + Waiting."""
    costs = agent_costs(world)
    added, waiting = sum(a for a, _ in costs), float(sum(w for _, w in costs))
    success = all(a.arrived and not a.collided for a in world.agents)
    expansions = sum(r.expansions for r in world.records)
    if offline is None:
        planning = sum(r.replan_time for r in world.records) * world.settings.speed
        total = added + planning + waiting
    else:
        planning, total, expansions = offline[0] * world.settings.speed, added + waiting, offline[1]
    return CaseMetrics(world.scenario.name, controller, added, planning, waiting, total, int(success),
                       expansions, world.tick, sum(a.decisions for a in world.agents))


def agent_costs(world: World) -> list[tuple[float, int]]:
    """Each agent's (Added, Waiting): what :func:`case_metrics` sums over the agents."""
    costs = []
    for i, (agent, record) in enumerate(zip(world.agents, world.records)):
        guide = world.data.guide_lengths[i]
        if agent.arrived and not agent.collided:
            costs.append((record.travelled - guide, record.waiting))
        else:
            costs.append((max(0.0, record.travelled + _distance_left(world, i) - guide),
                          record.waiting + max(0, world.data.tick_limit - world.tick)))
    return costs


def _distance_left(world: World, i: int) -> float:
    """The static shortest distance to the goal; the octile distance where the directed graph
    offers no way back (a one-way move behind the agent), as a lower bound."""
    agent = world.agents[i]
    left = float(world.data.cost_to_go[i][agent.cell[1], agent.cell[0]])
    return left if math.isfinite(left) else world.graph.heuristic(agent.cell, agent.goal)
