"""Checkpoints: PyTorch files of weights and plain data, ``torch.load(weights_only=True)``.

The format is described in docs/model.md#file-formats.

A training checkpoint holds the actor, the critic, both optimisers, the value normalisation,
the settings, the policy layout (what the actor reads and writes), the number of agents,
versions, the counters and the random states, so that ``--resume`` continues the same run;
MADDPG's the same with its actors, critics, their targets and optimisers. This module knows
no learner: each passes its own state by name and picks it up again.
A shipped policy keeps only what evaluation needs: the actor, its layout and the settings.
Files are written to a temporary name and renamed, so a crash never leaves half a file.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..files import atomic_write

PREFIX = "checkpoint-"
# What a shipped policy keeps: the actor (MAPPO's, shared) or the actors (MADDPG's, one per agent).
POLICY_KEYS = ("actor", "actors", "layout", "settings", "versions", "progress")


def env_layout(env) -> dict:
    """What a learner reads and writes in this environment: the observation layout (size, mode,
    actions, K, n) and the number of agents."""
    return {**env.layout.to_dict(), "agents": len(env.possible_agents)}


def policy_layout(env, settings) -> dict:
    """The environment's layout, the algorithm, the hidden size and the number of agents the
    run trained with (MADDPG's actors are one per agent)."""
    return {**env_layout(env), "algo": settings.algo, "hidden": settings.hidden, "agents": len(env.possible_agents)}


ACTOR_KEYS = ("observation", "actions", "mode", "k_nearest", "lookahead")  # a shared actor: any number of agents
WHOLE_KEYS = ACTOR_KEYS + ("agents",)  # the critics' inputs (resuming) and MADDPG's actors, one per agent


def check_layout(saved: dict, wanted: dict, source, keys: tuple[str, ...] = ACTOR_KEYS) -> None:
    """A checkpoint that does not fit the environment fails, saying what differs in ``keys``."""
    differences = [f"{k}: checkpoint {saved.get(k)!r}, environment {wanted.get(k)!r}"
                   for k in keys if saved.get(k) != wanted.get(k)]
    if differences:
        raise ValueError(f"{source}: the checkpoint does not fit the environment ({'; '.join(differences)})")


def _atomic_save(data: dict, path: Path) -> Path:
    return atomic_write(path, lambda tmp: torch.save(data, tmp))


# What save_checkpoint writes beside the learner's own state; a learner may not use these names.
RESERVED = ("settings", "layout", "agents", "progress", "random", "versions")


def save_checkpoint(out: Path, state: dict, settings, layout: dict, progress: dict, rng: np.random.Generator,
                    generator: torch.Generator) -> Path:
    """``out/checkpoint-<ticks, 10 digits>.pt`` with everything a resume needs: the learner's
    ``state`` (its weights and optimiser states, by name), the settings, the layout, the counters
    ``progress`` (``ticks`` among them), versions and every random state (numpy's generator, the
    run's torch generator and torch's global one)."""
    from .. import __version__

    clash = set(state) & set(RESERVED)
    if clash:
        raise ValueError(f"a learner's state may not use the names {sorted(clash)}")
    data = {
        **state,
        "settings": settings.to_dict(), "layout": layout, "agents": layout["agents"],
        "progress": dict(progress),
        "random": {"numpy": _plain(rng.bit_generator.state), "torch": generator.get_state(),
                   "torch_global": torch.get_rng_state()},
        "versions": {"mappohr": __version__, "torch": str(torch.__version__)},
    }
    return _atomic_save(data, Path(out) / f"{PREFIX}{progress['ticks']:010d}.pt")


@dataclass
class Restored:
    """What a resume takes back from a checkpoint (torch's global random state is already set)."""

    state: dict                 # the whole checkpoint: the learner picks its weights from it
    progress: dict              # the counters
    rng: np.random.Generator
    generator: torch.Generator


def load_checkpoint(path: str | os.PathLike, layout: dict, algo: str) -> Restored:
    """Read a training checkpoint to resume from: it must fit ``layout`` and have been trained as
    ``algo``. Sets torch's global random state; returns the rest for the learner to restore."""
    data = read(path)
    check_layout(data["layout"], layout, path, WHOLE_KEYS)  # its layout holds the agent count
    if data["settings"]["algo"] != algo:
        raise ValueError(f"{path}: trained as {data['settings']['algo']}, not {algo}")
    rng = np.random.default_rng()
    rng.bit_generator.state = data["random"]["numpy"]
    generator = torch.Generator()
    generator.set_state(data["random"]["torch"])
    if "torch_global" in data["random"]:  # older MADDPG checkpoints lack it
        torch.set_rng_state(data["random"]["torch_global"])
    return Restored(data, dict(data["progress"]), rng, generator)


def _plain(value):
    """numpy's generator state as plain ints and strings (weights_only loads it)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return int(value) if isinstance(value, (np.integer, int)) and not isinstance(value, bool) else value


def latest_checkpoint(out: Path) -> Path | None:
    """The checkpoint with the most ticks in ``out``, if any."""
    found = sorted(Path(out).glob(f"{PREFIX}*.pt"))
    return found[-1] if found else None


def read(path: str | os.PathLike) -> dict:
    """Load a checkpoint file safely (weights and plain data only)."""
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise ValueError(f"{path}: no such checkpoint") from None
    except Exception as err:  # a truncated or foreign file: say so in one line
        raise ValueError(f"{path}: not a mappohr checkpoint ({type(err).__name__}: {err})") from None


def export_policy(checkpoint: str | os.PathLike, path: str | os.PathLike) -> Path:
    """A small file with only what evaluation needs: the actor, its layout, the settings."""
    data = read(checkpoint)
    keep = {k: data[k] for k in POLICY_KEYS if k in data}
    if "learner" in data:  # an older MADDPG checkpoint kept its weights one level down
        keep["actors"] = data["learner"]["actors"]
    return _atomic_save(keep, Path(path))
