"""Checkpoints: PyTorch files of weights and plain data, ``torch.load(weights_only=True)``.

The format is described in docs/model.md#file-formats.

A training checkpoint holds the actor, the critic, both optimisers, the value normalisation,
the settings, the policy layout (what the actor reads and writes), the number of agents,
versions, the counters and the random states, so that ``--resume`` continues the same run;
MADDPG's the same with its actors, critics, their targets and optimisers. This module knows
no learner: each passes its own state by name and picks it up again.
A shipped policy keeps only what evaluation needs: the actor, its layout, the settings, the digest.
Files are written to a temporary name and renamed, so a crash never leaves half a file.

Every file is verified when it is read: it must be a dict of the expected parts, every float
tensor finite, and its tensors must match the sha256 ``digest`` stored beside them (files of
older versions have none and are checked for finiteness only). A file that fails says so in
one line, ``FILE: checkpoint: what is wrong``, as an :class:`~mappohr.errors.InputError`.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..errors import InputError
from ..files import atomic_write
from .layout import WHOLE_KEYS, check_layout, env_layout

PREFIX = "checkpoint-"
# What a shipped policy keeps: the actor (MAPPO's, shared) or the actors (MADDPG's, one per agent).
POLICY_KEYS = ("actor", "actors", "layout", "settings", "versions", "progress")


def policy_layout(env, settings) -> dict:
    """The environment's layout, the algorithm, the hidden size and the number of agents the
    run trained with (MADDPG's actors are one per agent)."""
    agents = "any" if getattr(settings, "pooled", False) else len(env.possible_agents)  # MADDPG's have no pooling
    return {**env_layout(env), "algo": settings.algo, "hidden": settings.hidden, "agents": agents}


def _atomic_save(data: dict, path: Path) -> Path:
    return atomic_write(path, lambda tmp: torch.save(data, tmp))


# --- verification: digest, finiteness, shapes ---------------------------------------------------

DIGEST = "digest"  # the key of the sha256 of every other tensor in the file


def tensors(value, name: str = ""):
    """``(name, tensor)`` for every tensor in nested dicts and lists, in a fixed order (dict keys
    sorted by their text, list items in order), so that the same content gives the same order."""
    if isinstance(value, torch.Tensor):
        yield name, value
    elif isinstance(value, dict):
        for key in sorted(value, key=str):
            if not (name == "" and key == DIGEST):
                yield from tensors(value[key], f"{name}/{key}" if name else str(key))
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            yield from tensors(item, f"{name}/{i}")


def digest(data: dict) -> str:
    """sha256 over the tensors' names, dtypes, shapes and bytes (the ``digest`` key left out)."""
    sha = hashlib.sha256()
    for name, tensor in tensors(data):
        flat = tensor.detach().cpu().contiguous().reshape(-1)
        sha.update(f"{name}|{flat.dtype}|{tuple(tensor.shape)}|".encode())
        sha.update(flat.view(torch.uint8).numpy().tobytes() if flat.numel() else b"")
    return sha.hexdigest()


def non_finite(data) -> list[str]:
    """The names of the float tensors that hold a NaN or an infinity."""
    return [name for name, t in tensors(data) if t.is_floating_point() and not bool(torch.isfinite(t).all())]


def _problem(path, message: str) -> InputError:
    return InputError.one(path, "checkpoint", message)


def verify(data, path) -> dict:
    """``data`` as read from ``path``, checked: a dict with settings and a layout, tensors that
    match their digest (where the file has one) and finite weights. Returns it."""
    if not isinstance(data, dict):
        raise _problem(path, f"not a mappohr checkpoint (it holds a {type(data).__name__}, not a dict)")
    missing = [k for k in ("settings", "layout") if not isinstance(data.get(k), dict)]
    if missing:
        raise _problem(path, f"not a mappohr checkpoint (no {' and no '.join(missing)})")
    if not isinstance(data["settings"].get("algo"), str):
        raise _problem(path, "not a mappohr checkpoint (its settings name no algorithm)")
    if DIGEST in data and data[DIGEST] != digest(data):
        raise _problem(path, "its tensors do not match their digest (the file is damaged)")
    bad = non_finite(data)
    if bad:
        more = f" and {len(bad) - 1} more" if len(bad) > 1 else ""
        raise _problem(path, f"{bad[0]}{more} hold NaN or infinite values (a diverged run or a damaged file)")
    return data


def _load_error(err: Exception) -> str:
    """One line for what torch.load raised (its own messages run to paragraphs)."""
    text = str(err)
    if "Unsupported global" in text:  # a pickle of classes: weights_only refuses to run their code
        words = text.split("Unsupported global:", 1)[1].split()  # "GLOBAL pathlib.PosixPath was not ..."
        name = words[1] if len(words) > 1 and words[0] == "GLOBAL" else ""
        return ("it holds objects other than weights and plain data" + (f" ({name})" if name else "")
                + " (refused: loading them could run code)")
    if "WeightsUnpickler error:" in text:  # a pickle torch cannot read: keep its reason, not its advice
        reason = text.split("WeightsUnpickler error:", 1)[1].strip().splitlines()[0][:120]
        return f"not a mappohr checkpoint, or a damaged one ({reason})"
    first = text.strip().splitlines()[0].split(". ")[0][:120] if text.strip() else ""
    return f"not a mappohr checkpoint, or a damaged one ({type(err).__name__}{': ' + first if first else ''})"


def read(path: str | os.PathLike) -> dict:
    """Load a checkpoint file safely (weights and plain data only) and :func:`verify` it."""
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise InputError.one(path, "", "no such checkpoint") from None
    except IsADirectoryError:
        raise InputError.one(path, "", "a folder, not a checkpoint file") from None
    except Exception as err:  # a truncated or foreign file: say so in one line
        raise _problem(path, _load_error(err)) from None
    return verify(data, path)


def _is_weights(value) -> bool:
    """A module's state dict: names to tensors."""
    return isinstance(value, dict) and bool(value) and all(isinstance(v, torch.Tensor) for v in value.values())


def check_weights(expected: dict, data: dict, path, explain: str = "") -> None:
    """Every module state in ``expected`` (name -> a fresh module's state dict) is in ``data``
    with the same tensor names and shapes; else one line saying what differs (``explain``: the
    layout the shapes follow from)."""
    for name, fresh in expected.items():
        saved = data.get(name)
        if not isinstance(saved, dict):
            raise _problem(path, f"it holds no {name}")
        missing, extra = sorted(set(fresh) - set(saved)), sorted(set(saved) - set(fresh))
        if missing or extra:
            what = "; ".join(part for part in (missing and f"missing {', '.join(missing[:3])}",
                                                extra and f"unexpected {', '.join(extra[:3])}") if part)
            raise _problem(path, f"{name}: not the network mappohr builds ({what})")
        for key, tensor in fresh.items():
            if not isinstance(saved[key], torch.Tensor) or saved[key].shape != tensor.shape:
                shape = tuple(saved[key].shape) if isinstance(saved[key], torch.Tensor) else type(saved[key]).__name__
                raise _problem(path, f"{name}: {key} has shape {shape}, {explain or 'this network'} needs "
                                     f"{tuple(tensor.shape)}")


def module_states(state: dict) -> dict:
    """The module state dicts of a learner's state (weights, not optimisers or plain data)."""
    return {k: v for k, v in state.items() if _is_weights(v)}


def layout_sizes(data: dict, path, keys: tuple[str, ...] = ("observation", "actions", "hidden")) -> dict:
    """The sizes a network is built from, from a checkpoint's layout: positive integers."""
    layout = data["layout"]
    bad = [k for k in keys if not isinstance(layout.get(k), int) or isinstance(layout.get(k), bool)
           or not 0 < layout[k] <= 1_000_000]
    if bad:
        raise _problem(path, f"its layout has no valid {', '.join(bad)}")
    return layout


def describe(layout: dict) -> str:
    """The sizes of a layout, for a message on shapes."""
    return "its layout (" + ", ".join(f"{k} {layout[k]}" for k in ("observation", "actions", "hidden", "agents")
                                      if k in layout) + ")"


# What save_checkpoint writes beside the learner's own state; a learner may not use these names.
RESERVED = ("settings", "layout", "agents", "progress", "random", "versions", DIGEST)


def save_checkpoint(out: Path, state: dict, settings, layout: dict, progress: dict, rng: np.random.Generator,
                    generator: torch.Generator) -> Path:
    """``out/checkpoint-<ticks, 10 digits>.pt`` with everything a resume needs: the learner's
    ``state`` (its weights and optimiser states, by name), the settings, the layout, the counters
    ``progress`` (``ticks`` among them), versions, every random state (numpy's generator, the
    run's torch generator and torch's global one) and the digest of its tensors.
    Non-finite weights are never written: :class:`NonFiniteWeights` instead."""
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
    bad = non_finite(data)
    if bad:
        raise NonFiniteWeights(f"{bad[0]} holds NaN or infinite values")
    data[DIGEST] = digest(data)
    return _atomic_save(data, Path(out) / f"{PREFIX}{progress['ticks']:010d}.pt")


class NonFiniteWeights(RuntimeError):
    """A learner's weights or losses are no longer finite: training cannot go on."""


@dataclass
class Restored:
    """What a resume takes back from a checkpoint (torch's global random state is already set)."""

    state: dict                 # the whole checkpoint: the learner picks its weights from it
    progress: dict              # the counters
    rng: np.random.Generator
    generator: torch.Generator


# Settings a resume must share with the checkpoint: they shape the networks and optimiser states.
RESUME_KEYS = ("algo", "preset", "optimizer", "hidden")


def check_resume_settings(saved: dict, settings, path) -> None:
    """A resume with another algorithm, preset, optimiser or hidden size fails, naming them."""
    wanted = settings.to_dict()
    differ = [k for k in RESUME_KEYS if k in wanted and saved.get(k) != wanted[k]]
    if differ:
        had = ", ".join(f"{k} {saved.get(k)}" for k in differ)
        asked = ", ".join(f"{k} {wanted[k]}" for k in differ)
        raise _problem(path, f"trained with {had}; this run has {asked} (resume with the same settings)")


def load_checkpoint(path: str | os.PathLike, layout: dict, settings, expected: dict | None = None) -> Restored:
    """Read a training checkpoint to resume from: it must fit ``layout`` (agents included), have
    been trained with the same :data:`RESUME_KEYS` of ``settings`` and, given ``expected`` (a
    fresh learner's state), hold module states of the same shapes. Sets torch's global random
    state; returns the rest for the learner to restore."""
    data = read(path)
    check_resume_settings(data["settings"], settings, path)
    check_layout(data["layout"], layout, path, WHOLE_KEYS)  # its layout holds the agent count
    if expected is not None:
        weights = data["learner"] if isinstance(data.get("learner"), dict) else data  # older MADDPG files
        check_weights(module_states(expected), weights, path, describe(data["layout"]))
    try:
        rng = np.random.default_rng()
        rng.bit_generator.state = data["random"]["numpy"]
        generator = torch.Generator()
        generator.set_state(data["random"]["torch"])
        if "torch_global" in data["random"]:  # older MADDPG checkpoints lack it
            torch.set_rng_state(data["random"]["torch_global"])
        progress = {k: int(data["progress"][k]) for k in ("ticks", "decisions", "episodes", "updates")}
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        raise _problem(path, f"not a training checkpoint: its counters or random states are missing ({err!r})") \
            from None
    return Restored(data, progress, rng, generator)


def restore_learner(load, data: dict, path) -> None:
    """``load(data)`` (a learner's :meth:`load`), with what it raises on a file that does not
    fit said in one line."""
    try:
        load(data)
    except (KeyError, TypeError, ValueError, RuntimeError, IndexError) as err:
        raise _problem(path, f"its optimiser states do not fit this run ({type(err).__name__}: {err})") from None


def _plain(value):
    """numpy's generator state as plain ints and strings (weights_only loads it)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return int(value) if isinstance(value, (np.integer, int)) and not isinstance(value, bool) else value


def checkpoints(out: Path) -> list[Path]:
    """Every checkpoint in ``out``, fewest ticks first."""
    return sorted(p for p in Path(out).glob(f"{PREFIX}*.pt") if p.stem[len(PREFIX):].isdigit())


def latest_checkpoint(out: Path) -> Path | None:
    """The checkpoint with the most ticks in ``out``, if any."""
    found = checkpoints(out)
    return found[-1] if found else None


def export_policy(checkpoint: str | os.PathLike, path: str | os.PathLike) -> Path:
    """A small file with only what evaluation needs: the actor, its layout, the settings, and
    the digest of its tensors."""
    data = read(checkpoint)
    keep = {k: data[k] for k in POLICY_KEYS if k in data}
    if "learner" in data:  # an older MADDPG checkpoint kept its weights one level down
        keep["actors"] = data["learner"]["actors"]
    keep[DIGEST] = digest(keep)
    return _atomic_save(keep, Path(path))
