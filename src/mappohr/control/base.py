"""The controller interface; the controllers by name are in :mod:`.registry`."""

from __future__ import annotations

from types import MappingProxyType
from typing import TYPE_CHECKING, Mapping, Protocol

import numpy as np

if TYPE_CHECKING:
    from ..planning.problem import Solution


class Controller(Protocol):
    """Chooses every agent's action, tick by tick; everything :func:`mappohr.evaluate.run_case`
    reads of a controller is here. Subclass it to take the defaults."""

    name: str
    # The make_env fields it runs under: written once, in its registration, which sets them on
    # the controller it builds (a learned policy's follow from its file's algorithm).
    settings: Mapping[str, object] | None = None
    # An offline solver's plan of the last case (status, seconds, expansions); None online.
    solution: Solution | None = None
    # What an online planner says of its last episode (counts for the trajectories file).
    report: Mapping[str, object] = MappingProxyType({})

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
