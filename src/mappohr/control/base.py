"""The controller interface; the controllers by name are in :mod:`.registry`."""

from __future__ import annotations

from types import MappingProxyType
from typing import TYPE_CHECKING, Mapping, Protocol

import numpy as np

from ..learn.layout import check_layout, env_layout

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


class PolicyController(Controller):
    """A recurrent actor played at each agent's decisions: ``policy`` (a checkpoint's
    :class:`~.learned.TorchPolicy` or an export's :class:`~.onnx.OnnxPolicy`), its ``layout``
    and ``path`` set by the subclass. Each agent's GRU state advances only at its decisions;
    between them it takes the only allowed action. Greedy: :meth:`choose` is where a subclass
    draws instead."""

    policy, layout, path, hidden = None, None, None, None

    def reset(self, env, seed):
        """Check that the policy fits the environment; fresh GRU states."""
        check_layout(self.layout, env_layout(env), self.path)
        self.hidden = self.policy.initial_hidden(len(env.possible_agents))

    def act(self, env, observations, infos):
        """The chosen allowed action at a decision (the most likely); the only allowed one otherwise."""
        actions, deciding = decisions(env, observations, infos)
        if deciding:
            agents = [env.possible_agents[i] for i in deciding]
            logits, greedy, self.hidden[deciding] = self.policy.step(
                np.stack([observations[a]["observation"] for a in agents]),
                np.stack([observations[a]["action_mask"] for a in agents]), self.hidden[deciding])
            actions.update(zip(agents, self.choose(logits, greedy).tolist()))
        return actions

    def choose(self, logits: np.ndarray, greedy: np.ndarray) -> np.ndarray:
        """Each deciding agent's action from its masked logits: the greedy one."""
        return greedy
