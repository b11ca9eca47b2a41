"""mappohr: multi-robot path planning for large convex robots (MAPPOHR).

A heuristic planner gives each robot a global guide path; a real-time planner decides at
every tick whether to Move along it, Wait, Back off or Replan. The public entry points:

- :func:`load_map` — MovingAI ``.map`` files and built-in maps (``"airport"``);
- :class:`Footprint` — convex robot shapes, their rasters and presets;
- :func:`load_scenario`, :func:`load_cases` — TOML scenarios and suites;
- :func:`make_env` — the PettingZoo ParallelEnv.

See ``mappohr --help`` for the command line. Importing the package prints nothing.
"""

import os
import tempfile
from pathlib import Path


def numba_cache_dir(package: Path, environ: dict, writable=os.access) -> str | None:
    """Where numba should keep its compiled code: beside the sources as usual; unless they are
    read-only (a system-wide install), in the user's cache folder; if that cannot be written
    either (a home that is not one's own), in a folder of one's own under the temporary
    directory. None to leave numba's own choice (or the user's NUMBA_CACHE_DIR) be."""
    if "NUMBA_CACHE_DIR" in environ or writable(package, os.W_OK):
        return None
    user = Path(environ.get("XDG_CACHE_HOME") or Path(environ.get("HOME", "/nonexistent")) / ".cache")
    for folder in (user / "mappohr" / "numba",
                   Path(tempfile.gettempdir()) / f"mappohr-numba-{getattr(os, 'getuid', lambda: 0)()}"):
        if _can_hold(folder, writable):
            return str(folder)
    return tempfile.mkdtemp(prefix="mappohr-numba-")  # this process's own: compiled again next time


def _can_hold(folder: Path, writable) -> bool:
    """Whether ``folder`` exists or can be made, and can be written."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return writable(folder, os.W_OK)


# Before anything of ours imports numba, which reads the setting once.
_cache = numba_cache_dir(Path(__file__).parent, dict(os.environ))
if _cache:
    os.environ["NUMBA_CACHE_DIR"] = _cache

from .env import EnvSettings, RewardSettings, make_env  # noqa: E402
from .errors import InputError  # noqa: E402
from .geometry import CollisionModel, Footprint, collision_model  # noqa: E402
from .maps import GridMap, load_map, save_map  # noqa: E402
from .scenario import AgentSpec, Scenario, load_cases, load_movingai_scen, load_scenario, save_scenario  # noqa: E402

__all__ = [
    "AgentSpec", "CollisionModel", "EnvSettings", "Footprint", "GridMap", "InputError", "RewardSettings", "Scenario",
    "collision_model", "load_cases", "load_map", "load_movingai_scen", "load_scenario", "make_env", "save_map",
    "save_scenario",
]
__version__ = "0.2.0"
