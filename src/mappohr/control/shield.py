"""The shield: a grid-mode policy's preferences, made collision-free by PIBT.

See docs/model.md#the-shield.

A learned policy that picks every agent's move on its own collides, loops and jams as soon as
the traffic is dense. A *shield* lets it choose and keeps its choices safe (CS-PIBT, Veerapaneni
et al. 2024; SSIL, ICRA 2025): every tick the policy's preferences order each agent's
candidates (stay, or one of the grid moves) and footprint PIBT turns them into one joint move
that collides with nobody and swaps with nobody. The shield is the online ``pibt`` controller
(:mod:`.pibt`, its head-on and stall plannings included) with one change: where ``pibt`` orders
each agent's candidates by cost-to-go alone, here a candidate's key is its cost-to-go plus the
agent's *preference* for its action. Two ways of preferring, two controllers per grid learner:

- ``<learner>-first``: the policy's first choice (its most likely action, or with ``--sample``
  one drawn from it) comes first, then PIBT's own order (the cost-to-go). This is how the
  learner trains with the shield in the loop (``mappohr train --shield``), and what SSIL calls
  "greedy action + shield".
- ``<learner>-shield``: the policy's whole ranking, ``weight`` x (-log p(action)) added to the
  cost-to-go, so with the default weight the policy's order rules and the cost-to-go only
  breaks its ties.

With no preference (weight 0, no first choice) either is ``pibt`` exactly (same draws, same
moves): what a policy is measured against. The policy is a MAPPO actor of a grid-mode learner
(``mappo``, ``mappo-n``), a checkpoint or its export by ``mappohr export`` (``.onnx``: played by
onnxruntime, without torch); its GRU state advances once a tick for every agent still moving.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..learn.config import VARIANTS, env_settings
from ..learn.layout import check_layout, env_layout
from .pibt import PibtController

#: How far the policy's order outweighs the cost-to-go: a factor of e in probability is worth
#: this many cells of distance; candidates of one agent differ by at most a move's length in
#: cost-to-go, so the policy's order rules unless two actions are almost equally likely.
#: Measured once with the shipped policy on 30 validation cases (LAX 8 and 16, ATL 16): 20 and
#: 100 solved the same 29 at the same Totals (within 2%); 3, where the cost-to-go weighs more, 26.
WEIGHT = 100.0
#: Below this log-probability an action counts as impossible (its key stays finite, so that
#: PIBT may still take it when pushed; it is then the last of the agent's candidates).
FLOOR = -30.0
#: What a first choice takes off its key: more than any cost-to-go on a map, so it comes first.
FIRST = -1e7
CHOICES = ("first", "rank")


class PibtShield(PibtController):
    """``pibt`` whose candidates are ordered by per-agent preferences (:meth:`prefer`) before the
    cost-to-go: the joint move of the agents' choices that PIBT can make safe."""

    def __init__(self, name: str = "pibt-shield"):
        super().__init__(name)
        self.preference: np.ndarray | None = None

    def prefer(self, preference: np.ndarray | None) -> None:
        """(N, A): what each agent adds to the key of each of its actions (Wait last) at the
        next :meth:`act`; None: none, ``pibt``'s own order."""
        self.preference = preference

    def act_on(self, env, observations, infos, first: dict[int, int]) -> dict[str, int]:
        """The joint move in which each agent of ``first`` (index -> action) tries that action
        first, then PIBT's order: the training's shield (``mappohr train --shield``)."""
        preference = np.zeros((len(env.possible_agents), self.wait + 1))
        if first:
            agents = np.fromiter(first, np.int64, len(first))
            preference[agents, np.fromiter(first.values(), np.int64, len(first))] = FIRST
        self.prefer(preference)
        return self.act(env, observations, infos)

    def _bias(self, view) -> np.ndarray:
        """pibt's tie-breaking draw plus each candidate's preference."""
        bias = super()._bias(view)
        if self.preference is None:
            return bias
        actions = np.concatenate([[self.wait], self.action_of[self.grid.headings]])  # stay, then each move
        return bias + self.preference[:, actions]


class ShieldedController(PibtShield):
    """A grid-mode MAPPO policy prefers each agent's moves, PIBT's step makes them safe. The
    policy is a checkpoint (torch) or its export (``.onnx``, onnxruntime: no torch needed)."""

    def __init__(self, checkpoint: str | None, choice: str = "rank", weight: float = WEIGHT, sample: bool = False,
                 name: str | None = None):
        if choice not in CHOICES:
            raise ValueError(f"choice must be one of {', '.join(CHOICES)}, got {choice!r}")
        self.policy = load_policy(_needed(checkpoint, name or "the shield"))
        algo = self.policy.algo
        if algo not in grid_learners():
            raise InputError.one(checkpoint, "checkpoint", f"a {algo} checkpoint, whose actions are not grid "
                                 f"moves: the shield takes {', '.join(grid_learners())}")
        suffix = "-first" if choice == "first" else "-shield"
        super().__init__(name or f"{algo}{suffix}{'-sampled' if sample else ''}")
        self.path, self.choice, self.weight, self.sample = self.policy.path, choice, float(weight), sample
        self.settings = env_settings(algo)
        self.layout = self.policy.layout

    def reset(self, env, seed):
        """pibt's reset; the policy checked against the environment, fresh GRU states."""
        check_layout(self.layout, env_layout(env), self.path)
        super().reset(env, seed)
        self.hidden = self.policy.initial_hidden(len(env.possible_agents))
        self.draws = np.random.default_rng(seed or 0)

    def act(self, env, observations, infos):
        """The policy's preferences for every agent still moving, then pibt's tick."""
        moving = [i for i, a in enumerate(env.possible_agents) if a in observations and a in env.agents]
        preference = np.zeros((len(env.possible_agents), self.wait + 1))
        if moving:
            names = [env.possible_agents[i] for i in moving]
            logits, greedy, self.hidden[moving] = self.policy.step(
                np.stack([observations[a]["observation"] for a in names]),
                np.stack([observations[a]["action_mask"] for a in names]), self.hidden[moving])
            log_p = _log_softmax(logits)
            if self.choice == "rank":
                preference[moving] = -self.weight * np.maximum(log_p, FLOOR)
            if self.sample:  # one uniform draw per agent, through its cumulative distribution
                below = np.cumsum(np.exp(log_p), -1) < self.draws.random((len(moving), 1))
                chosen = np.minimum(below.sum(-1), log_p.shape[1] - 1)
            else:
                chosen = greedy if self.choice == "first" else None
            if chosen is not None:
                preference[moving, chosen] += FIRST
        self.prefer(preference)
        return super().act(env, observations, infos)


def _log_softmax(logits: np.ndarray) -> np.ndarray:
    """Each row's log-probabilities, in float64. (Not scipy's: it probes for torch arrays, and
    the shield of an exported policy must run where torch is not even importable.)"""
    shifted = logits.astype(np.float64) - logits.max(-1, keepdims=True)
    return shifted - np.log(np.exp(shifted).sum(-1, keepdims=True))


def load_policy(path: str | os.PathLike):
    """The actor of a checkpoint (``.pt``, played by torch) or of its export (``.onnx``, by
    onnxruntime), both with :class:`~mappohr.control.onnx.OnnxPolicy`'s interface."""
    if Path(path).suffix == ".onnx":
        from .onnx import OnnxPolicy
        return OnnxPolicy(path)
    from .learned import TorchPolicy  # torch: only for a checkpoint
    return TorchPolicy(path)


def _needed(checkpoint: str | None, name: str) -> str:
    if checkpoint is None:
        raise ValueError(f"{name} needs --checkpoint FILE: a checkpoint of a grid-mode learner "
                         f"({', '.join(grid_learners())}; see mappohr train and mappohr clone)")
    return checkpoint


def grid_learners() -> tuple[str, ...]:
    """The MAPPO variants whose actions are the grid moves and Wait."""
    return tuple(name for name, variant in VARIANTS.items() if variant.mode == "grid")
