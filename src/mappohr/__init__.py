"""mappohr: multi-robot path planning for large convex robots (MAPPOHR).

A heuristic planner gives each robot a global guide path; a real-time planner decides at
every tick whether to Move along it, Wait, Back off or Replan. The public entry points:

- :func:`load_map` — MovingAI ``.map`` files and built-in maps (``"airport"``);
- :class:`Footprint` — convex robot shapes, their rasters and presets;
- :func:`load_scenario`, :func:`load_cases` — TOML scenarios and suites;
- :func:`make_env` — the PettingZoo ParallelEnv.

See ``mappohr --help`` for the command line. Importing the package prints nothing.
"""

from .env import EnvSettings, RewardSettings, make_env
from .errors import InputError
from .geometry import CollisionModel, Footprint, collision_model
from .maps import GridMap, load_map, save_map
from .scenario import AgentSpec, Scenario, load_cases, load_movingai_scen, load_scenario, save_scenario

__all__ = [
    "AgentSpec", "CollisionModel", "EnvSettings", "Footprint", "GridMap", "InputError", "RewardSettings", "Scenario",
    "collision_model", "load_cases", "load_map", "load_movingai_scen", "load_scenario", "make_env", "save_map",
    "save_scenario",
]
__version__ = "0.1.0"
