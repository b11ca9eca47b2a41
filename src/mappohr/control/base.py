"""The controller interface; the controllers by name are in :mod:`.registry`."""

from __future__ import annotations

from typing import Protocol


class Controller(Protocol):
    """Chooses every agent's action, tick by tick."""

    name: str
    settings: dict  # the make_env fields this controller runs under (its registration's)

    def reset(self, env, seed: int | None) -> None:
        """Start of an episode."""

    def act(self, env, observations: dict, infos: dict) -> dict[str, int]:
        """One action per agent still in the episode."""
