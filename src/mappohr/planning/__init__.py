"""Searches over the admissible-move graph: A* for guide paths, D* Lite for repairs."""

from .astar import astar
from .dstar_lite import DStarLite
from .graph import MoveGraph, move_graph
from .guides import guide_paths, plan_guide, scenario_graph, start_heading
from .result import PlanResult

__all__ = [
    "DStarLite", "MoveGraph", "PlanResult", "astar", "guide_paths", "move_graph", "plan_guide",
    "scenario_graph", "start_heading",
]
