"""Behaviour cloning: a MAPPO actor taught to take an expert's actions from demonstrations
(:mod:`mappohr.demonstrations`), written as a checkpoint that the learned controllers play.

Each agent's rows of one episode, in tick order, are one sequence; sequences are cut into
chunks of ``chunk_length`` ticks, each started from a zero GRU state (as the policy starts an
episode; a chunk in mid-episode misses what came before, the price of batching). The loss is
the cross-entropy of the masked logits to the expert's action. A share of the episodes is
held out, never trained on, and its accuracy reported after every epoch, beside the share of
rows where the expert took its most common action (what a policy that ignores its inputs
would score).
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from .checkpoint import save_checkpoint
from .config import VARIANTS, CloneSettings, TrainSettings
from .networks import RecurrentMLP, masked_logits


@dataclass(frozen=True)
class Epoch:
    """One epoch's figures: the training loss, and the held-out episodes' accuracy."""

    epoch: int
    loss: float
    accuracy: float


def _chunks(demos, rows: np.ndarray, length: int) -> list[np.ndarray]:
    """The row indices of each (episode, agent) sequence, tick order, cut into ``length``-tick chunks."""
    key = demos.episodes[rows].astype(np.int64) * (int(demos.agents.max()) + 1) + demos.agents[rows]
    sort = np.lexsort((demos.ticks[rows], key))
    order, key = rows[sort], key[sort]
    pieces = []
    for sequence in np.split(order, np.flatnonzero(np.diff(key)) + 1):
        pieces += [sequence[k:k + length] for k in range(0, len(sequence), length)]
    return pieces


def _batch(demos, pieces: list[np.ndarray]):
    """Padded tensors of a list of chunks: observations, masks, actions, and which steps are real."""
    length = max(len(p) for p in pieces)
    index = np.zeros((len(pieces), length), np.int64)
    real = np.zeros((len(pieces), length), bool)
    for b, p in enumerate(pieces):
        index[b, :len(p)], real[b, :len(p)] = p, True
    return (torch.from_numpy(demos.observations[index]), torch.from_numpy(demos.masks[index]),
            torch.from_numpy(demos.actions[index].astype(np.int64)), torch.from_numpy(real))


def clone(demos, out: str | os.PathLike, settings: CloneSettings = CloneSettings()) -> tuple[Path, list[Epoch], float]:
    """Train an actor on ``demos`` (a :class:`mappohr.demonstrations.Demonstrations`) and write
    it to ``out`` as a checkpoint of the demonstrations' learner. Returns the checkpoint, each
    epoch's figures, and the held-out rows' share of the expert's most common action."""
    learner, layout = demos.meta["learner"], demos.meta["layout"]
    if learner not in VARIANTS:
        raise ValueError(f"demonstrations for {learner!r}, which is not a MAPPO variant")
    rng = np.random.default_rng(settings.seed)
    generator = torch.Generator().manual_seed(settings.seed)
    torch.manual_seed(settings.seed)
    episodes = np.unique(demos.episodes)
    if len(episodes) < 2:
        raise ValueError("behaviour cloning needs at least two episodes (one is held out)")
    held = rng.permutation(episodes)[:max(1, int(round(settings.held_out * len(episodes))))]
    is_held = np.isin(demos.episodes, held)
    train_pieces = _chunks(demos, np.flatnonzero(~is_held), settings.chunk_length)
    check = _batch(demos, _chunks(demos, np.flatnonzero(is_held), settings.chunk_length))
    baseline = float(np.mean(demos.actions[is_held] == np.bincount(demos.actions[~is_held]).argmax()))
    actor = RecurrentMLP(layout["observation"], layout["actions"], settings.hidden)
    optimizer = torch.optim.Adam(actor.parameters(), lr=settings.lr)
    history = []
    for epoch in range(settings.epochs):
        losses, shuffled = [], [train_pieces[k] for k in rng.permutation(len(train_pieces))]
        for start in range(0, len(shuffled), settings.batch):
            obs, masks, actions, real = _batch(demos, shuffled[start:start + settings.batch])
            logits, _ = actor(obs, torch.zeros(len(obs), settings.hidden))
            loss = nn.functional.cross_entropy(masked_logits(logits, masks)[real], actions[real])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(loss.item())
        with torch.no_grad():
            obs, masks, actions, real = check
            logits, _ = actor(obs, torch.zeros(len(obs), settings.hidden))
            accuracy = float((masked_logits(logits, masks).argmax(-1) == actions)[real].float().mean())
        history.append(Epoch(epoch + 1, float(np.mean(losses)), accuracy))
    train_settings = TrainSettings(algo=learner, steps=0, seed=settings.seed, hidden=settings.hidden)
    progress = {"ticks": 0, "clone": {**asdict(settings), "expert": demos.meta["expert"],
                                      "accuracy": history[-1].accuracy, "baseline": baseline}}
    path = save_checkpoint(Path(out), {"actor": actor.state_dict()}, train_settings,
                           {**layout, "algo": learner, "hidden": settings.hidden, "agents": "any"},
                           progress, rng, generator)
    return path, history, baseline
