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
- ``state()`` is every observation in agent order; ``critic_observation(a)`` the critic input (docs/model.md#learning);
- ``make_env(..., render_mode="rgb_array")``: ``render()`` returns the tick as an H x W x 3
  uint8 frame, drawn as the animations are; ``"human"`` shows it in a window (a display needed).
"""

from __future__ import annotations

import os
import sys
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

    metadata = {"name": "mappohr_v0", "render_modes": ["human", "rgb_array"], "render_fps": 12}

    def __init__(self, cases: Sequence[Scenario], settings: EnvSettings | None = None, render_mode: str | None = None):
        if not cases:
            raise ValueError("make_env needs at least one case")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        if render_mode == "human" and sys.platform.startswith("linux") and not (
                os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise ValueError("render_mode='human' needs a display, and DISPLAY is not set: use render_mode='rgb_array'")
        self.render_mode = render_mode
        self._stage = None  # the render's figure, for one case at a time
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
                                         self.settings.lookahead, self.settings.features)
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

    def render(self):
        """The current tick drawn as the animations draw it (map, footprints and safety zones,
        current guide paths, trails, goals, each agent's last action or status): with
        ``render_mode="rgb_array"`` an H x W x 3 uint8 array, with ``"human"`` in a window."""
        if self.render_mode is None:
            gymnasium.logger.warn("You are calling render method without specifying any render mode.")
            return None
        if self.world is None:
            raise RuntimeError("call reset() before render()")
        stage = self._stage_of_case()
        stage.draw(_snapshot(self.world))
        if self.render_mode == "rgb_array":
            return stage.rgb()
        import matplotlib.pyplot as plt

        plt.pause(1 / self.metadata["render_fps"])  # draws the window and lets it handle its events
        return None

    def _stage_of_case(self):
        """The figure of the current case, made at its first render."""
        from .. import plots  # matplotlib only when rendering

        if self._stage is not None and self._stage[0] == self.case_index:
            return self._stage[1]
        self.close()
        if self.render_mode == "human":
            _window_backend()
        scenario = self.world.scenario
        kinds = [plots.footprint_shapes(footprint.vertices, footprint.turns, d) for footprint, d in scenario.kinds]
        stage = plots.Stage(plots.terrain(scenario.map), [kinds[k] for k in scenario.agent_kinds], self.world.goals,
                            f"{scenario.name}: {len(scenario.agents)} agents, {self.settings.mode} mode")
        if self.render_mode == "human":
            stage.figure.show()
        self._stage = (self.case_index, stage)
        return stage

    def close(self) -> None:
        """Close the render's figure, if any."""
        if self._stage is not None:
            self._stage[1].close()
            self._stage = None


def _snapshot(world: World):
    """The world's current tick as the pictures draw it (a :class:`~mappohr.plots.Snapshot`)."""
    from ..plots import Snapshot

    names, tick = world._action_names, world.tick
    labels = [agent.stop_reason or ("tick limit" if tick >= world.data.tick_limit else
                                    names[agent.last_action] if agent.last_action >= 0 else "start")
              for agent in world.agents]
    trail = world.trail.cells[:tick + 1]
    states = np.column_stack([world.cells, world.headings])
    return Snapshot(tick, states, [world.path_cells[i, world.k[i]:world.path_len[i]] for i in range(len(labels))],
                    [trail[:, i] for i in range(len(labels))], labels)


def _window_backend() -> None:
    """Switch matplotlib to the first interactive backend that loads (Qt, then Tk, then macOS)."""
    import matplotlib.pyplot as plt

    for backend in ("QtAgg", "TkAgg", "MacOSX"):
        try:
            plt.switch_backend(backend)
            return
        except (ImportError, RuntimeError):
            continue
    raise RuntimeError("render_mode='human' needs a GUI backend for matplotlib (Qt or Tk); use render_mode='rgb_array'")


def make_env(cases: str | os.PathLike | Iterable[Scenario] | Scenario = "airport-train",
             settings: EnvSettings | None = None, agents: int | None = None, render_mode: str | None = None,
             **fields) -> MappohrEnv:
    """The environment on a suite (name, folder, file, or a MovingAI ``.scen`` file with its
    first ``agents`` tasks) or on loaded scenarios; ``render_mode`` ``"rgb_array"`` or
    ``"human"`` for :meth:`MappohrEnv.render`.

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
    return MappohrEnv(scenarios, settings, render_mode)
