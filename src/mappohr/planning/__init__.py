"""Searches over the admissible-move graph: A* for guide paths, D* Lite for repairs."""

from .astar import astar
from .dstar_lite import DStarLite
from .graph import MoveGraph, move_graph, path_length
from .result import PlanResult

__all__ = ["DStarLite", "MoveGraph", "PlanResult", "astar", "move_graph", "path_length"]
