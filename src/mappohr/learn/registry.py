"""The registry of learners: every algorithm ``mappohr train`` and ``compare`` know, by name.

A registration is a :class:`LearnerSpec`: its help line, the environment it trains in (a
:class:`~.config.Variant`), how to make its settings from a preset and overrides, how to train
it, and which family of policy it writes (the controller that plays it; see
:mod:`mappohr.control.registry`, where every learner is also a controller of the same name).
MAPPO's variants come from :data:`~.config.VARIANTS`; MADDPG is registered beside them.

Nothing here imports torch: the command line lists the learners without loading it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Callable

from ..registry import Registry
from .config import MADDPG_VARIANT, PRESETS, VARIANTS, MADDPGSettings, SettingError, TrainSettings, Variant

# Which kind of policy a learner writes; control/registry.py maps each to the controller that plays it.
FAMILIES = ("mappo", "maddpg")


@dataclass(frozen=True)
class LearnerSpec:
    """One learner: what ``mappohr train --algo NAME`` runs."""

    name: str
    help: str
    variant: Variant                    # the environment it trains and is evaluated in
    family: str                         # one of FAMILIES: the policy its checkpoints hold
    presets: tuple[str, ...]            # what --preset may name; the first is the default
    make_settings: Callable[..., object]  # (preset, **overrides) -> its settings dataclass
    train: Callable[..., Path]          # (settings, cases, out, resume, progress_bar, force, make_expert,
                                        #  make_shield) -> last checkpoint

    def __post_init__(self):
        if self.family not in FAMILIES:
            raise ValueError(f"learner {self.name!r}: family {self.family!r} is not one of {', '.join(FAMILIES)}")


LEARNERS: Registry[LearnerSpec] = Registry("algorithm")
register_learner = LEARNERS.register


def learner(name: str) -> LearnerSpec:
    """The registration of ``name``; an unknown name fails naming the known ones."""
    return LEARNERS[name]


def shipped_policy(name: str) -> Path:
    """The policy file shipped with the package for a learner (it may not exist)."""
    return Path(str(resources.files("mappohr") / "data" / "policies" / f"{name}.pt"))


def train_algo(algo: str, cases, out: str | os.PathLike, preset: str | None = None, resume: bool = False,
               progress_bar: bool = True, force: bool = False, make_expert=None, make_shield=None,
               **overrides) -> Path:
    """Train a registered learner with its preset (default: its first) and overrides (None
    leaves a default); returns the last checkpoint. A folder holding another run is refused
    unless ``resume`` continues it or ``force`` deletes its files first. ``make_expert``: the
    DAgger expert for a priority, which ``imitation`` > 0 needs (the command line passes
    :func:`mappohr.control.classic.dstar_expert`); ``make_shield`` the shield that ``shield``
    needs (:class:`mappohr.control.shield.PibtShield`)."""
    spec = learner(algo)
    preset = preset or spec.presets[0]
    if preset not in spec.presets:
        raise SettingError("preset", f"{algo} has the presets {', '.join(spec.presets)}, not {preset!r}")
    settings = spec.make_settings(preset, **{k: v for k, v in overrides.items() if v is not None})
    return spec.train(settings, cases, out, resume, progress_bar, force, make_expert, make_shield)


# --- the built-in learners --------------------------------------------------------------------

def _train_mappo(settings, cases, out, resume, progress_bar, force=False, make_expert=None, make_shield=None):
    from .mappo import train  # torch: only when training
    return train(settings, cases, out, resume, progress_bar, force, make_expert, make_shield)


def _train_maddpg(settings, cases, out, resume, progress_bar, force=False, make_expert=None, make_shield=None):
    from .maddpg import train_maddpg  # torch: only when training
    return train_maddpg(settings, cases, out, resume, progress_bar, force)


def _mappo_settings(algo: str) -> Callable[..., TrainSettings]:
    return lambda preset, **overrides: TrainSettings.preset_settings(preset, algo=algo, **overrides)


for _name, _variant in VARIANTS.items():
    register_learner(LearnerSpec(_name, _variant.help, _variant, "mappo", PRESETS, _mappo_settings(_name), _train_mappo))
register_learner(LearnerSpec("maddpg", MADDPG_VARIANT.help, MADDPG_VARIANT, "maddpg", ("fast",),
                             MADDPGSettings.preset_settings, _train_maddpg))
