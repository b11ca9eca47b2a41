"""The multi-robot environment: world, risk, rules, observation, rewards, PettingZoo wrapper."""

from .parallel import MappohrEnv, make_env
from .settings import EnvSettings, RewardSettings
from .world import BACK, GUIDED_ACTIONS, MOVE, REPLAN, WAIT, World, case_data

__all__ = ["BACK", "GUIDED_ACTIONS", "MOVE", "REPLAN", "WAIT", "EnvSettings", "MappohrEnv", "RewardSettings",
           "World", "case_data", "make_env"]
