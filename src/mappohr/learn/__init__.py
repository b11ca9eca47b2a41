"""The learners: MAPPO with its variants (mappohr, mappoh, mappo, ppohr) and MADDPG."""

from __future__ import annotations

from pathlib import Path

ALGORITHMS = ("mappohr", "mappoh", "mappo", "ppohr", "maddpg")


def train_algo(algo: str, cases, out, preset: str = "fast", resume: bool = False, progress_bar: bool = True,
               **overrides) -> Path:
    """Train any of :data:`ALGORITHMS` with its preset and overrides (None leaves a default)."""
    overrides = {k: v for k, v in overrides.items() if v is not None}
    if algo == "maddpg":
        from dataclasses import fields, replace

        from .maddpg import MADDPGSettings, train_maddpg
        known = {f.name for f in fields(MADDPGSettings)}
        unknown = set(overrides) - known
        if unknown:
            raise ValueError(f"unknown MADDPG settings: {sorted(unknown)}")
        return train_maddpg(replace(MADDPGSettings(), **overrides), cases, out, resume, progress_bar)
    from .config import TrainSettings
    from .mappo import train
    return train(TrainSettings.preset_settings(preset, algo=algo, **overrides), cases, out, resume, progress_bar)
