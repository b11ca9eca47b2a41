"""The controller interface; the controllers by name are in :mod:`.registry`."""

from __future__ import annotations

from typing import Protocol

import numpy as np


class Controller(Protocol):
    """Chooses every agent's action, tick by tick."""

    name: str
    settings: dict  # the make_env fields this controller runs under (its registration's)

    def reset(self, env, seed: int | None) -> None:
        """Start of an episode."""

    def act(self, env, observations: dict, infos: dict) -> dict[str, int]:
        """One action per agent still in the episode."""


def decisions(env, observations: dict, infos: dict) -> tuple[dict[str, int], list[int]]:
    """What a policy played at decisions starts from: each agent's first allowed action (its
    only one, where the tick is no decision for it), and the indices of the agents whose tick
    is a decision, in agent order."""
    actions = {a: int(np.argmax(observations[a]["action_mask"])) for a in env.agents}
    deciding = [i for i, a in enumerate(env.possible_agents) if a in actions and infos[a]["decision"]]
    return actions, deciding
