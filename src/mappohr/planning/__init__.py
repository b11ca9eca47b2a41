"""Searches over the admissible-move graph: A* for guide paths, D* Lite for repairs, and the
offline solvers (CBS, prioritized planning on SIPP, LaCAM*); :mod:`.problem` is the vocabulary
they share."""

from .astar import astar
from .dstar_lite import DStarLite
from .graph import MoveGraph, move_graph
from .guides import agent_graphs, guide_paths, plan_guide, scenario_graph, scenario_graphs, scenario_problem, start_heading
from .problem import Deadline, PlanResult, Problem, Solution, Status

__all__ = [
    "DStarLite", "Deadline", "MoveGraph", "PlanResult", "Problem", "Solution", "Status", "agent_graphs", "astar",
    "guide_paths", "move_graph", "plan_guide", "scenario_graph", "scenario_graphs", "scenario_problem", "start_heading",
]
