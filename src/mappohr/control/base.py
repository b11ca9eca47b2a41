"""The controller interface and the registry of controllers by name."""

from __future__ import annotations

from typing import Protocol


class Controller(Protocol):
    """Chooses every agent's action, tick by tick."""

    name: str
    settings: dict  # EnvSettings fields this controller runs under

    def reset(self, env, seed: int | None) -> None:
        """Start of an episode."""

    def act(self, env, observations: dict, infos: dict) -> dict[str, int]:
        """One action per agent still in the episode."""


def _registry() -> dict:
    from .classic import DStarController, FollowController, RandomController, RulesController
    return {c.name: c for c in (FollowController, DStarController, RulesController, RandomController)}


CLASSIC = ("follow", "dstar", "rules", "random")
OFFLINE = ("cbs", "pp")
LEARNED = ("mappohr", "mappoh", "mappo", "ppohr", "maddpg")
SAMPLEABLE = ("mappohr", "mappoh", "mappo", "ppohr")  # MAPPO's stochastic actors; MADDPG's are deterministic
CONTROLLERS = CLASSIC + OFFLINE + LEARNED


def make_controller(name: str, checkpoint: str | None = None, time_limit: float | None = None,
                    sample: bool = False) -> Controller:
    """A controller by name; a learned one loads ``checkpoint``, or the shipped policy, and acts
    greedily unless ``sample``; an offline one (``cbs``, ``pp``) plans within ``time_limit``
    seconds per case."""
    if time_limit is not None and name not in OFFLINE:
        raise ValueError(f"controller {name!r} takes no --time-limit (only {', '.join(OFFLINE)} do)")
    if sample and name not in SAMPLEABLE:
        raise ValueError(f"controller {name!r} takes no --sample (only {', '.join(SAMPLEABLE)} do)")
    if name in OFFLINE:
        from .offline import TIME_LIMIT, OfflineController
        if checkpoint is not None:
            raise ValueError(f"controller {name!r} takes no --checkpoint")
        return OfflineController(name, TIME_LIMIT if time_limit is None else time_limit)
    if name == "maddpg":
        from .learned import MADDPGController
        return MADDPGController(checkpoint)
    if name in LEARNED:
        from .learned import LearnedController
        return LearnedController(name, checkpoint, sample)
    registry = _registry()
    if name not in registry:
        raise ValueError(f"unknown controller {name!r}: expected one of {', '.join(CONTROLLERS)}")
    if checkpoint is not None:
        raise ValueError(f"controller {name!r} takes no --checkpoint")
    return registry[name]()
