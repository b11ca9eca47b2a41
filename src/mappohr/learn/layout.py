"""A policy's layout (what its actor reads and writes) against an environment's, without torch:
the checkpoints, the learned controllers and the ONNX runner (:mod:`mappohr.control.onnx`)
share it, and the last must run where torch is not installed."""

from __future__ import annotations

from ..errors import InputError


def env_layout(env) -> dict:
    """What a learner reads and writes in this environment: the observation layout (size, mode,
    actions, K, n) and the number of agents."""
    return {**env.layout.to_dict(), "agents": len(env.possible_agents)}


ACTOR_KEYS = ("observation", "actions", "mode", "k_nearest", "lookahead", "features")  # a shared actor: any N
WHOLE_KEYS = ACTOR_KEYS + ("agents",)  # the critics' inputs (resuming) and MADDPG's actors, one per agent


def check_layout(saved: dict, wanted: dict, source, keys: tuple[str, ...] = ACTOR_KEYS) -> None:
    """A checkpoint that does not fit the environment fails, saying what differs in ``keys``."""
    differences = [f"{k}: checkpoint {saved.get(k)!r}, environment {wanted.get(k)!r}"
                   for k in keys if saved.get(k) != wanted.get(k)]
    if differences:
        raise InputError.one(source, "checkpoint", f"it does not fit the environment ({'; '.join(differences)})")
