"""Demonstrations: an expert controller's actions, seen as a learner would see them, written
once to disk for behaviour cloning.

An expert (by default ``pibt-pp``: prioritized planning of everybody, played through PIBT's
step, 90 of 90 cases at 16 to 32 aircraft on the real airports) plays each case in the
environment of a learner (by default ``mappo``'s: the eight grid moves and Wait). Every tick,
every agent still moving gives one row: the observation the learner would have had, its
action mask, and the action the expert took. The expert must act in the learner's action
space, so it is an online controller of that mode: an offline plan (``lacam``, ``pp``) may
pass through a goal and leave it, which the grid mode's world does not allow (it parks an
aircraft where it first reaches its goal), and is played in the guided mode instead.

**States the learner reaches** (DAgger, Ross et al. 2011; MAPF-GPT-DDG, 2025): a policy cloned
from the expert's own episodes meets states the expert never showed it (its mistakes compound).
:func:`reached_states` plays each case with another controller (the learner under its shield)
and takes the world every few ticks as a case of its own, from which the expert plays on, so
that the rows show what the expert does where the learner goes. ``solved_only`` keeps the
rows of the episodes the expert solved: from a state it cannot resolve either, its actions
teach nothing worth copying.

The file is one compressed ``.npz`` (written atomically): the arrays of :class:`Demonstrations`
and ``meta``, a JSON text saying who made it, how, and on which cases (each case's name, its
source, its seed and whether the expert solved it), with the observation's layout, so that a
training can check that it fits its environment and a reader can tell what the rows are.
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Sequence

import numpy as np
from tqdm import tqdm

from . import __version__
from .control import make_controller
from .env import make_env
from .errors import InputError
from .evaluate import run_episode
from .files import atomic_write
from .learn.config import VARIANTS
from .learn.layout import env_layout
from .metrics import case_metrics
from .scenario import AgentSpec, Scenario

ARRAYS = ("observations", "masks", "actions", "episodes", "agents", "ticks")


@dataclass
class Demonstrations:
    """Rows of (observation, action mask, expert action), one per agent still moving per tick."""

    observations: np.ndarray  # (R, F) float32
    masks: np.ndarray         # (R, A) int8: the actions allowed
    actions: np.ndarray       # (R,) int16: the expert's
    episodes: np.ndarray      # (R,) int32: the row's episode, the cases in order
    agents: np.ndarray        # (R,) int32: the agent's index in its case
    ticks: np.ndarray         # (R,) int32
    meta: dict                # expert, learner, environment settings, seed, cases, version

    def save(self, path: str | os.PathLike) -> Path:
        """Write the file atomically (temporary file, then rename)."""
        arrays = {name: getattr(self, name) for name in ARRAYS}

        def write(tmp: str) -> None:
            with open(tmp, "wb") as handle:
                np.savez_compressed(handle, meta=np.array(json.dumps(self.meta)), **arrays)

        return atomic_write(path, write)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Demonstrations":
        """Read a file of :meth:`save`; a file that is not one fails in one line naming it."""
        try:
            with np.load(path, allow_pickle=False) as data:
                missing = [k for k in ("meta", *ARRAYS) if k not in data.files]
                if missing:
                    raise InputError.one(path, missing[0], "missing: not a demonstrations file of mappohr")
                loaded = cls(*(data[name] for name in ARRAYS), json.loads(str(data["meta"])))
        except (OSError, ValueError, zipfile.BadZipFile) as err:
            raise InputError.one(path, "file", f"cannot read it as demonstrations: {err}") from None
        rows = len(loaded.actions)
        if any(len(getattr(loaded, name)) != rows for name in ARRAYS):
            raise InputError.one(path, "arrays", "not one row each: the file is damaged")
        return loaded


def combined(files: Sequence[str | os.PathLike]) -> Demonstrations:
    """The rows of several demonstrations files as one (DAgger's aggregate: a first expert's
    episodes, then the rows of the states a learner reached): the episodes renumbered after
    one another, ``meta`` the first file's with every file's cases and a ``parts`` list (each
    file's path and expert). The files must be of one learner, environment and layout; one
    that is not fails in one line naming it."""
    parts = [Demonstrations.load(path) for path in files]
    first = parts[0].meta
    for path, part in zip(files, parts):
        for key in ("learner", "environment", "layout"):
            if part.meta[key] != first[key]:
                raise InputError.one(path, key, f"{part.meta[key]} is not {files[0]}'s {first[key]}: "
                                                f"demonstrations of one learner's environment only combine")
    offsets = np.cumsum([0] + [len(part.meta["cases"]) for part in parts[:-1]])
    arrays = {name: np.concatenate([getattr(part, name) + (offset if name == "episodes" else 0)
                                    for part, offset in zip(parts, offsets)]).astype(getattr(parts[0], name).dtype)
              for name in ARRAYS}
    meta = {**first, "cases": [case for part in parts for case in part.meta["cases"]],
            "parts": [{"file": str(path), "expert": part.meta["expert"], "cases": len(part.meta["cases"])}
                      for path, part in zip(files, parts)]}
    return Demonstrations(**arrays, meta=meta)


def reached_states(cases: Sequence[Scenario], controller, every: int, seed: int = 0,
                   progress: bool = False) -> list[Scenario]:
    """The states ``controller`` (built by :func:`~mappohr.control.make_controller`) leads the
    cases to, as cases of their own: in its episode of case i (seed ``seed + i``), every
    ``every`` ticks while an agent still moves, each agent's cell and heading as its start (an
    agent that has arrived starts on its goal, parked), named ``<case>@<tick>``."""
    if every < 1:
        raise ValueError(f"every must be a number of ticks >= 1, got {every}")
    states: list[Scenario] = []
    for e, case in enumerate(tqdm(cases, desc=f"{controller.name} states", disable=not progress, leave=False)):
        def take(env, observations, actions, case=case):
            world = env.world
            if world.tick > 0 and world.tick % every == 0 and world.active.any():
                agents = tuple(AgentSpec((x, y), spec.goal, h) for (x, y), h, spec in
                               zip(world.cells.tolist(), world.headings.tolist(), case.agents))
                states.append(replace(case, name=f"{case.name}@{world.tick}", agents=agents, source=None))

        run_episode(make_env([case], **controller.settings), controller, 0, seed + e, watch=take)
    return states


def record_demonstrations(cases: Sequence[Scenario], expert: str = "pibt-pp", learner: str = "mappo",
                          seed: int = 0, time_limit: float | None = None, progress: bool = False,
                          solved_only: bool = False) -> Demonstrations:
    """Play ``expert`` on every case (case i with seed ``seed + i``) in ``learner``'s
    environment and keep every agent's observation, mask and expert action at every tick (of
    the episodes it solved only, with ``solved_only``)."""
    if not cases:
        raise ValueError("no cases to record")
    if learner not in VARIANTS:
        raise ValueError(f"unknown learner {learner!r}: expected one of {', '.join(VARIANTS)}")
    settings = VARIANTS[learner].env_settings()
    controller = make_controller(expert, time_limit=time_limit)
    if controller.settings["mode"] != settings["mode"]:
        raise ValueError(f"{expert} acts in the {controller.settings['mode']} mode, {learner} learns in the "
                         f"{settings['mode']} mode: the expert must act in the learner's actions")
    columns: dict[str, list] = {name: [] for name in ARRAYS}
    played, layout = [], None
    for e, case in enumerate(tqdm(cases, desc=f"{expert} demonstrations", disable=not progress, leave=False)):
        env = make_env([case], **settings)
        here = {**env_layout(env), "agents": "any"}  # the actor's: one for the whole file
        if layout is not None and here != layout:
            raise ValueError(f"case {case.name}: its observations are not the first case's "
                             f"({here} against {layout}; a connectivity of its own?)")
        layout = here

        def keep(env, observations, actions, e=e):
            moving = [(i, a) for i, a in enumerate(env.possible_agents) if a in actions]
            columns["observations"].append(np.stack([observations[a]["observation"] for _, a in moving]))
            columns["masks"].append(np.stack([observations[a]["action_mask"] for _, a in moving]))
            columns["actions"].append(np.array([actions[a] for _, a in moving]))
            columns["agents"].append(np.array([i for i, _ in moving]))
            columns["episodes"].append(np.full(len(moving), e))
            columns["ticks"].append(np.full(len(moving), env.view().tick))

        solved = case_metrics(run_episode(env, controller, 0, seed + e, watch=keep), expert).success
        played.append({"name": case.name, "source": str(case.source) if case.source else None,
                       "agents": len(case.agents), "seed": seed + e, "solved": bool(solved)})
    types = {"observations": np.float32, "masks": np.int8, "actions": np.int16, "episodes": np.int32,
             "agents": np.int32, "ticks": np.int32}
    arrays = {name: np.concatenate(columns[name]).astype(types[name]) for name in ARRAYS}
    if solved_only:
        kept = np.array([case["solved"] for case in played])[arrays["episodes"]]
        arrays = {name: column[kept] for name, column in arrays.items()}
    meta = {"expert": expert, "learner": learner, "environment": settings, "layout": layout, "seed": seed,
            "cases": played, "solved_only": solved_only, "mappohr": __version__}
    return Demonstrations(**arrays, meta=meta)
