"""``mappo-shield``: a grid-mode policy's preferences, made collision-free by PIBT.

See docs/model.md#the-shield.

A learned policy that picks every agent's move on its own collides, loops and jams as soon as
the traffic is dense. A *shield* lets it choose and keeps its choices safe (CS-PIBT, Veerapaneni
et al. 2024; SSIL, ICRA 2025): every tick the policy's action probabilities rank each agent's
candidates (stay, or one of the grid moves) and footprint PIBT turns the ranked choices into
one joint move that collides with nobody and swaps with nobody. The controller is the online
``pibt`` controller (:mod:`.pibt`, its head-on and stall plannings included) with one change:
where ``pibt`` orders each agent's candidates by cost-to-go alone, here a candidate's key is

    cost-to-go + ``weight`` x (-log p(its action)),

so with the default weight the policy's order rules and the cost-to-go only breaks its ties;
with ``weight = 0`` it is ``pibt`` exactly (same draws, same moves), which is what the policy is
measured against.

The policy is a MAPPO actor of a grid-mode variant (``mappo``: the eight moves and Wait,
validity mask only); its GRU state advances once a tick for every agent still moving.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ..errors import InputError
from ..learn.checkpoint import read
from ..learn.config import VARIANTS, env_settings
from ..learn.layout import check_layout, env_layout
from ..learn.networks import masked_logits
from .learned import recurrent_actor
from .pibt import PibtController

#: How far the policy's order outweighs the cost-to-go: a factor of e in probability is worth
#: this many cells of distance; candidates of one agent differ by at most a move's length in
#: cost-to-go, so the policy's order rules unless two actions are almost equally likely.
WEIGHT = 100.0
#: Below this log-probability an action counts as impossible (its key stays finite, so that
#: PIBT may still take it when pushed; it is then the last of the agent's candidates).
FLOOR = -30.0


class ShieldedController(PibtController):
    """A grid-mode MAPPO policy ranks each agent's moves, PIBT's step makes them safe."""

    def __init__(self, checkpoint: str | None, weight: float = WEIGHT, name: str = "mappo-shield"):
        super().__init__(name)
        if checkpoint is None:
            raise ValueError(f"{name} needs --checkpoint FILE: a checkpoint of a grid-mode learner "
                             f"({', '.join(grid_learners())}; see mappohr train)")
        self.path, self.weight = Path(checkpoint), float(weight)
        data = read(self.path)
        algo = data["settings"]["algo"]
        if algo not in grid_learners():
            raise InputError.one(self.path, "checkpoint", f"a {algo} checkpoint, whose actions are not grid moves: "
                                 f"{name} takes {', '.join(grid_learners())}")
        self.settings = env_settings(algo)
        self.actor, self.layout = recurrent_actor(data, self.path)

    def reset(self, env, seed):
        """pibt's reset; the policy checked against the environment, fresh GRU states."""
        check_layout(self.layout, env_layout(env), self.path)
        super().reset(env, seed)
        self.hidden = torch.zeros((len(env.possible_agents), self.layout["hidden"]))
        self.log_p = np.zeros((len(env.possible_agents), self.wait + 1))

    @torch.no_grad()
    def act(self, env, observations, infos):
        """The policy's log-probabilities for every agent still moving, then pibt's tick."""
        moving = [i for i, a in enumerate(env.possible_agents) if a in observations and a in env.agents]
        if moving:
            names = [env.possible_agents[i] for i in moving]
            obs = torch.from_numpy(np.stack([observations[a]["observation"] for a in names]))
            masks = torch.from_numpy(np.stack([observations[a]["action_mask"] for a in names]))
            logits, self.hidden[moving] = self.actor.step(obs, self.hidden[moving])
            self.log_p[moving] = torch.log_softmax(masked_logits(logits, masks), -1).clamp(min=FLOOR).numpy()
        return super().act(env, observations, infos)

    def _bias(self, view) -> np.ndarray:
        """pibt's tie-breaking draw plus ``weight`` x -log p of each candidate's action."""
        actions = np.concatenate([[self.wait], self.action_of[self.grid.headings]])  # stay, then each move
        return super()._bias(view) - self.weight * self.log_p[:, actions]


def grid_learners() -> tuple[str, ...]:
    """The MAPPO variants whose actions are the grid moves and Wait."""
    return tuple(name for name, variant in VARIANTS.items() if variant.mode == "grid")
