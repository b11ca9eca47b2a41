"""Global guide paths: each agent's shortest path on the static map, ignoring the others.

See docs/model.md#the-two-planning-layers.
"""

from __future__ import annotations

from ..geometry import heading_of
from ..scenario import AgentSpec, Scenario
from .astar import astar
from .dstar_lite import DStarLite
from .graph import MoveGraph, fleet_graphs
from .problem import PlanResult, Problem

PLANNERS = ("astar", "dstar")


def scenario_graph(scenario: Scenario) -> MoveGraph:
    """The (cached) move graph of a scenario's footprint, safety distance and connectivity (in
    a mixed fleet, the first kind's: :func:`scenario_graphs` has each kind's)."""
    return scenario_graphs(scenario)[0]


def scenario_graphs(scenario: Scenario) -> tuple[MoveGraph, ...]:
    """The (cached) move graph of each kind of agent of a scenario (docs/model.md#mixed-fleets)."""
    return fleet_graphs(scenario.models, scenario.connectivity)


def agent_graphs(scenario: Scenario) -> list[MoveGraph]:
    """Each agent's move graph: its kind's."""
    graphs = scenario_graphs(scenario)
    return [graphs[k] for k in scenario.agent_kinds]


def scenario_problem(scenario: Scenario, starts, headings, goals, tick_limit: int = 10_000) -> Problem:
    """A planning problem of the scenario's agents at ``starts`` (cells), ``headings``, going to
    ``goals``, each on its kind's graph."""
    graphs = scenario_graphs(scenario)
    fleet = dict(fleet=graphs, kinds=scenario.agent_kinds) if scenario.mixed else {}
    return Problem(graphs[0], tuple(map(tuple, starts)), tuple(headings), tuple(map(tuple, goals)), tick_limit, **fleet)


def plan_guide(graph: MoveGraph, agent: AgentSpec, planner: str = "astar", budget: int | None = None) -> PlanResult:
    """One agent's guide path by A* or D* Lite (the same length; ties may differ)."""
    if planner == "astar":
        return astar(graph, agent.start, agent.goal, budget=budget)
    if planner == "dstar":
        return DStarLite(graph, agent.start, agent.goal, budget=budget).plan()
    raise ValueError(f"unknown planner {planner!r}: expected one of {', '.join(PLANNERS)}")


def guide_paths(scenario: Scenario, planner: str = "astar", budget: int | None = None) -> list[PlanResult]:
    """Every agent's guide path, planned one agent at a time on the static map."""
    return [plan_guide(graph, agent, planner, budget) for graph, agent in zip(agent_graphs(scenario), scenario.agents)]


def unreachable_goals(scenario: Scenario) -> list[str]:
    """One problem line per agent whose goal cannot be reached from its start on the static map
    (no controller could solve such a case)."""
    source = scenario.source or scenario.name
    return [f"{source}: agents[{i}]: its goal {agent.goal} cannot be reached from its start {agent.start} "
            f"by the footprint on this map" for i, (agent, guide) in enumerate(zip(scenario.agents, guide_paths(scenario)))
            if not guide.found]


def start_heading(agent: AgentSpec, path) -> int:
    """The scenario's start heading, else the direction of the guide path's first step (else east)."""
    if agent.heading is not None:
        return agent.heading
    if len(path) >= 2:
        return heading_of(path[1][0] - path[0][0], path[1][1] - path[0][1])
    return 0


def guide_report(scenario: Scenario, planner: str = "astar", budget: int | None = None) -> dict:
    """A scenario's guide paths as plain data (what ``mappohr plan --json`` prints): per agent
    its start, goal, status, length (None when not found), path, expansions and seconds."""
    results = guide_paths(scenario, planner, budget)
    return {"name": scenario.name, "agents": [
        {"id": i, "start": list(a.start), "goal": list(a.goal), "status": str(r.status),
         "length": r.length if r.found else None, "path": [list(c) for c in r.path],
         "expansions": r.expansions, "time_s": r.time_s}
        for i, (a, r) in enumerate(zip(scenario.agents, results))]}
