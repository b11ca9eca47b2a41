"""The PettingZoo ``ParallelEnv`` of MAPPOHR (docs/model.md#the-episode).

>>> env = make_env("airport-train")                  # MAPPOHR's settings
>>> observations, infos = env.reset(seed=0, options={"case": 3})
>>> observations["agent_0"]["observation"].shape      # (71,) for two aircraft
>>> observations["agent_0"]["action_mask"]            # int8, Move Wait Back Replan
>>> actions = {a: 0 for a in env.agents}             # Move
>>> observations, rewards, terminations, truncations, infos = env.step(actions)

Conventions:

- the action mask lies inside the observation, as PettingZoo's API test expects; an action the
  mask forbids is replaced by Wait and flagged, ``infos[a]["forbidden"]``;
- ``infos[a]["decision"]`` says whether the new tick is a decision for ``a`` (its mask leaves
  two or more actions): only then is a policy consulted and a training sample made;
- ``infos[a]["stopped"]`` says why ``a`` no longer moves: ``"arrived"``, ``"collided"``,
  ``"capped"`` (its decisions are used up), ``"tick limit"``; None while it goes on;
- controllers read ``env.view()``, a read-only snapshot of the tick, never the world itself;
- the episode ends for all agents at once (every agent stays in the world until then):
  terminated when all are at their goals, truncated at the tick limit or when no unfinished
  agent can move; after that ``env.agents`` is empty;
- every agent receives the team reward (docs/model.md#rewards);
- ``reset(options={"case": i})`` picks case i, otherwise a case is drawn with the seeded
  generator; unknown options are ignored;
- ``state()`` is every observation in agent order; ``critic_observation(a)`` the critic input (docs/model.md#learning).
"""

from __future__ import annotations

import os
from typing import Iterable, Sequence

import gymnasium
import numpy as np
from pettingzoo import ParallelEnv

from ..scenario import Scenario, load_cases
from .observation import critic_observation, observation_layout, observe
from .rules import action_masks
from .settings import EnvSettings, RewardSettings
from .world import World, case_data


class MappohrEnv(ParallelEnv):
    """Several robots on one case at a time; see the module docstring."""

    metadata = {"name": "mappohr_v0", "render_modes": []}

    def __init__(self, cases: Sequence[Scenario], settings: EnvSettings | None = None):
        if not cases:
            raise ValueError("make_env needs at least one case")
        counts = {len(c.agents) for c in cases}
        if len(counts) > 1:
            raise ValueError(f"every case of one environment needs the same number of agents, got {sorted(counts)}")
        self.cases = list(cases)
        self.settings = settings or EnvSettings()
        self.possible_agents = [f"agent_{i}" for i in range(counts.pop())]
        self.agents: list[str] = []
        connectivity = {c.connectivity for c in self.cases}
        if self.settings.mode == "grid" and len(connectivity) > 1:
            raise ValueError("grid mode needs one connectivity across the cases (the action space depends on it)")
        self.n_actions = 4 if self.settings.mode == "guided" else (9 if connectivity.pop() == 8 else 5)
        self.layout = observation_layout(self.settings.mode, self.n_actions, self.settings.k_nearest,
                                         self.settings.lookahead)
        low, high = self.layout.bounds()
        observation = gymnasium.spaces.Dict({
            "observation": gymnasium.spaces.Box(low, high, dtype=np.float32),
            "action_mask": gymnasium.spaces.Box(0, 1, (self.n_actions,), dtype=np.int8)})
        self._observation_spaces = {a: observation for a in self.possible_agents}
        self._action_spaces = {a: gymnasium.spaces.Discrete(self.n_actions) for a in self.possible_agents}
        self.critic_size = self.layout.critic_size(len(self.possible_agents))
        self._rng = np.random.default_rng()
        self.world: World | None = None
        self.case_index = -1

    def observation_space(self, agent: str) -> gymnasium.spaces.Dict:
        """The same Dict space object on every call."""
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> gymnasium.spaces.Discrete:
        """Discrete(4) in guided mode, Discrete(9) (or 5) in grid mode."""
        return self._action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode on ``options["case"]``, or on a case drawn by the seeded generator."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        case = (options or {}).get("case")
        self.case_index = int(case) if case is not None else int(self._rng.integers(len(self.cases)))
        if not 0 <= self.case_index < len(self.cases):
            raise ValueError(f"case {self.case_index} is out of range: there are {len(self.cases)} cases")
        self.world = World(case_data(self.cases[self.case_index], self.settings.tick_limit), self.settings)
        self.agents = list(self.possible_agents)
        self._refresh()
        infos = {a: {"decision": decision, "forbidden": False, "case": self.case_index}
                 for a, decision in zip(self.agents, (self.masks.sum(axis=1) >= 2).tolist())}
        return self._observations(), infos

    def step(self, actions: dict):
        """One tick for every agent; a missing action counts as Wait."""
        if not self.agents:
            raise RuntimeError("the episode has ended: call reset()")
        wait = self.n_actions - 1 if self.settings.mode == "grid" else 1
        joint = np.array([int(actions.get(a, wait)) for a in self.agents], dtype=np.int64)
        result = self.world.step(joint, self.masks)
        terminated, truncated = self.world.status()
        self._refresh()
        agents = self.agents
        rewards = dict(zip(agents, result.rewards.tolist()))
        terminations = {a: terminated for a in agents}
        truncations = {a: truncated for a in agents}
        decisions = ((self.masks.sum(axis=1) >= 2) & (not (terminated or truncated))).tolist()
        components = result.components
        infos = {a: {"decision": decision, "forbidden": forbidden, "executed": executed, "stopped": stopped,
                     "reward_components": components}
                 for a, decision, forbidden, executed, stopped in zip(
                     agents, decisions, result.forbidden.tolist(), result.executed.tolist(),
                     self._stop_reasons(truncated))}
        observations = self._observations()
        if terminated or truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def view(self):
        """The read-only :class:`~mappohr.env.view.WorldView` of the current tick, for controllers."""
        return self.world.view()

    def set_guides(self, paths) -> None:
        """Replace guide paths, for a controller that plans and then plays its plan with Move
        and Wait: before the first tick every agent's (cells from start to goal); later, one
        entry per agent, None to keep it, a new one from the agent's current cell to its goal
        (see :meth:`World.set_guides`)."""
        self.world.set_guides(paths)
        self._refresh()

    def _stop_reasons(self, truncated: bool) -> list[str | None]:
        """Why each agent no longer moves: arrived, collided, capped, or (at a truncation while
        it still could) the tick limit; None while it goes on."""
        world, limit = self.world, "tick limit" if truncated else None
        return ["collided" if c else "arrived" if a else "capped" if p else limit
                for c, a, p in zip(world.collided.tolist(), world.arrived.tolist(), world.capped.tolist())]

    def _refresh(self) -> None:
        self.masks = action_masks(self.world)
        self.vectors = observe(self.world)

    def _observations(self) -> dict:
        return {a: {"observation": self.vectors[i], "action_mask": self.masks[i]}
                for i, a in enumerate(self.possible_agents)}

    def state(self) -> np.ndarray:
        """Every agent's observation, in agent order, as one vector."""
        return self.vectors.ravel().copy()

    def critic_observation(self, agent: str) -> np.ndarray:
        """The critic input for ``agent``."""
        return critic_observation(self.vectors, self.world, self.possible_agents.index(agent))

    def close(self) -> None:
        """Nothing to release."""


def make_env(cases: str | os.PathLike | Iterable[Scenario] | Scenario = "airport-train",
             settings: EnvSettings | None = None, agents: int | None = None, **fields) -> MappohrEnv:
    """The environment on a suite (name, folder, file, or a MovingAI ``.scen`` file with its
    first ``agents`` tasks) or on loaded scenarios.

    Settings are :class:`EnvSettings` fields by name (``mode="grid"``, ``rule_mask=False``,
    ``reward="metric"`` or a :class:`RewardSettings`); their defaults are MAPPOHR's.
    """
    if isinstance(cases, Scenario):
        scenarios = [cases]
    elif isinstance(cases, (str, os.PathLike)):
        scenarios = load_cases(cases, agents)
    else:
        scenarios = list(cases)
    if isinstance(fields.get("reward"), str):
        fields["reward"] = {"paper": RewardSettings.paper, "metric": RewardSettings.metric}[fields["reward"]]()
    if settings is None:
        settings = EnvSettings(**fields)
    elif fields:
        from dataclasses import replace
        settings = replace(settings, **fields)
    return MappohrEnv(scenarios, settings)
