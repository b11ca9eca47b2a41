"""Learned controllers: a trained actor acting greedily at each agent's decisions."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

from ..errors import InputError
from .base import Controller, PolicyController
from ..learn.checkpoint import check_weights, describe, layout_sizes, read
from ..learn.layout import WHOLE_KEYS, check_layout, env_layout
from ..learn.config import ALGOS, MADDPG_VARIANT, env_settings
from ..learn.networks import RecurrentMLP, masked_logits
from ..learn.registry import shipped_policy


def recurrent_actor(data: dict, path) -> tuple[RecurrentMLP, dict]:
    """The shared actor of a MAPPO checkpoint ``data`` read from ``path``, in eval mode, and its
    layout; weights of other shapes than the layout's fail in one line."""
    layout = layout_sizes(data, path)
    actor = RecurrentMLP(layout["observation"], layout["actions"], layout["hidden"])
    # The shapes are checked first: load_state_dict's own message is a paragraph per tensor.
    check_weights({"actor": actor.state_dict()}, data, path, describe(layout))
    actor.load_state_dict(data["actor"])
    return actor.eval(), layout


class TorchPolicy:
    """A MAPPO checkpoint's actor with the interface of an exported one
    (:class:`~mappohr.control.onnx.OnnxPolicy`): ``layout``, :meth:`initial_hidden` and
    :meth:`step` on numpy batches, so that a controller plays either file the same way."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        data = read(self.path)
        self.algo = data["settings"]["algo"]
        self.actor, self.layout = recurrent_actor(data, self.path)

    def initial_hidden(self, agents: int) -> np.ndarray:
        """The GRU states of ``agents`` agents at the start of an episode: zeros."""
        return np.zeros((agents, self.layout["hidden"]), dtype=np.float32)

    @torch.no_grad()
    def step(self, observation, action_mask, hidden) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(B, D) observations, (B, A) masks, (B, H) GRU states -> masked logits (B, A), greedy
        actions (B,), the next GRU states (B, H)."""
        logits, hidden_out = self.actor.step(torch.from_numpy(observation), torch.from_numpy(hidden))
        logits = masked_logits(logits, torch.from_numpy(action_mask))
        return logits.numpy(), logits.argmax(-1).numpy(), hidden_out.numpy()


class LearnedController(PolicyController):
    """The shared actor, its GRU state advancing only at the agent's decisions. Greedy, as docs/model.md#learning
    evaluates; with ``sample`` it draws each decision from the policy instead, seeded by the
    episode's seed (named ``<name>-sampled`` in results)."""

    def __init__(self, name: str, checkpoint: str | None = None, sample: bool = False):
        if name not in ALGOS:
            raise ValueError(f"{name!r} is not a learned controller ({', '.join(ALGOS)})")
        path = Path(checkpoint) if checkpoint else shipped_policy(name)
        if checkpoint is None and not path.exists():
            raise ValueError(f"no shipped policy for {name!r}: give --checkpoint FILE (see mappohr train)")
        self.policy = TorchPolicy(path)
        if self.policy.algo != name:
            raise InputError.one(path, "checkpoint", f"a {self.policy.algo} checkpoint, not {name}: "
                                                     f"use --controller {self.policy.algo}")
        self.name, self.path, self.sample = (f"{name}-sampled" if sample else name), path, sample
        self.settings = env_settings(name)
        self.actor, self.layout = self.policy.actor, self.policy.layout

    def reset(self, env, seed):
        """Check that the policy fits the environment; fresh GRU states; the episode's seed for sampling."""
        super().reset(env, seed)
        self.generator = torch.Generator().manual_seed(seed)

    def choose(self, logits, greedy):
        """The most likely allowed action, or with ``sample`` one drawn from the policy."""
        if not self.sample:
            return greedy
        probabilities = torch.softmax(torch.from_numpy(logits), -1)
        return torch.multinomial(probabilities, 1, generator=self.generator).squeeze(1).numpy()


class MADDPGController(Controller):
    """MADDPG's actors, one per agent, greedy over the allowed grid actions."""

    name = "maddpg"

    def __init__(self, checkpoint: str | None = None):
        from ..learn.maddpg import mlp

        path = Path(checkpoint) if checkpoint else shipped_policy("maddpg")
        if checkpoint is None and not path.exists():
            raise ValueError("no shipped policy for 'maddpg': give --checkpoint FILE (see mappohr train --algo maddpg)")
        data = read(path)
        if data["settings"]["algo"] != "maddpg":
            raise InputError.one(path, "checkpoint", f"a {data['settings']['algo']} checkpoint, not maddpg")
        self.path = path
        self.layout = layout_sizes(data, path, ("observation", "actions", "hidden", "agents"))
        self.settings = MADDPG_VARIANT.env_settings()
        self.actors = torch.nn.ModuleList(mlp(self.layout["observation"], self.layout["actions"], self.layout["hidden"])
                                          for _ in range(self.layout["agents"]))
        if "actors" not in data and isinstance(data.get("learner"), dict):  # older files kept them one level down
            data = data["learner"]
        check_weights({"actors": self.actors.state_dict()}, data, path, describe(self.layout))
        self.actors.load_state_dict(data["actors"])

    def reset(self, env, seed):
        """One actor per agent: the agent count must match too."""
        check_layout(self.layout, env_layout(env), self.path, WHOLE_KEYS)

    @torch.no_grad()
    def act(self, env, observations, infos):
        """The most likely allowed action of each agent's own actor."""
        actions = {}
        for i, agent in enumerate(env.possible_agents):
            if agent in env.agents:
                logits = self.actors[i](torch.from_numpy(observations[agent]["observation"]))
                mask = torch.from_numpy(observations[agent]["action_mask"])
                actions[agent] = int(masked_logits(logits, mask).argmax())
        return actions
