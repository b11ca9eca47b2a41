"""MADDPG (Lowe et al. 2017), as Shang et al. (2022) use it for multi-robot paths: the paper's
comparison learner, readable top to bottom.

- Grid actions: the eight move directions and Wait (docs/model.md#learning), validity mask only.
- A deterministic actor per agent, its discrete action drawn through Gumbel-softmax (a
  straight-through one-hot, so that the critic's gradient reaches the actor); forbidden actions
  masked out of the logits.
- A centralized critic per agent over every observation and every agent's action.
- A replay buffer of joint transitions, one per tick; target actors and critics with soft
  updates (tau); the time limit is bootstrapped, a real end of the episode is not.
- MLPs of two ReLU layers (hidden 128), as in the original; Adam.

Training steps count environment ticks, as for MAPPO; the same progress bar, log columns,
TensorBoard scalars and checkpoints (through :mod:`.checkpoint`: every network, optimiser,
counter and random state, torch's global one included).

What a resume cannot restore: the replay buffer (not saved: full, it holds hundreds of
megabytes) and the episodes in progress (every environment starts a new one). So a resumed
run is not the uninterrupted run's continuation, tick for tick; it continues from the same
networks, optimisers, counters and random states, and learns again once its new buffer holds
``warmup`` transitions (updates on a nearly empty buffer would overfit a handful of ticks).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..env import make_env
from ..metrics import case_metrics
from ..scenario import Scenario
from .checkpoint import NonFiniteWeights, latest_checkpoint, load_checkpoint, policy_layout, restore_learner, \
    save_checkpoint
from .config import MADDPGSettings
from .networks import masked_logits
from .runfolder import RunFolder, Saver
from .runlog import RunLog, interruptible, log_row, stopped


def mlp(inputs: int, outputs: int, hidden: int) -> nn.Sequential:
    """Two ReLU layers and a linear head."""
    return nn.Sequential(nn.Linear(inputs, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
                         nn.Linear(hidden, outputs))


def gumbel_one_hot(logits: torch.Tensor, temperature: float, generator: torch.Generator | None = None) -> torch.Tensor:
    """A straight-through one-hot sample: hard forward, soft (Gumbel-softmax) gradient."""
    uniform = torch.rand(logits.shape, generator=generator).clamp(1e-10, 1 - 1e-10)
    soft = torch.softmax((logits - torch.log(-torch.log(uniform))) / temperature, -1)
    hard = torch.nn.functional.one_hot(soft.argmax(-1), logits.shape[-1]).float()
    return hard + soft - soft.detach()


class ReplayBuffer:
    """Joint transitions in preallocated arrays, overwritten oldest first."""

    def __init__(self, capacity: int, agents: int, observation: int, actions: int):
        self.capacity, self.size, self.next = capacity, 0, 0
        self.obs = np.zeros((capacity, agents, observation), np.float32)
        self.masks = np.zeros((capacity, agents, actions), np.float32)
        self.actions = np.zeros((capacity, agents), np.int64)
        self.rewards = np.zeros(capacity, np.float32)
        self.next_obs = np.zeros_like(self.obs)
        self.next_masks = np.zeros_like(self.masks)
        self.done = np.zeros(capacity, np.float32)

    def add(self, obs, masks, actions, reward, next_obs, next_masks, done) -> None:
        """One joint transition."""
        i = self.next
        self.obs[i], self.masks[i], self.actions[i], self.rewards[i] = obs, masks, actions, reward
        self.next_obs[i], self.next_masks[i], self.done[i] = next_obs, next_masks, done
        self.next = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, count: int, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        """A uniform minibatch."""
        index = rng.integers(self.size, size=count)
        return {k: torch.from_numpy(getattr(self, k)[index])
                for k in ("obs", "masks", "actions", "rewards", "next_obs", "next_masks", "done")}


class MADDPG:
    """Actors, critics, their targets and optimisers for N agents."""

    def __init__(self, settings: MADDPGSettings, agents: int, observation: int, actions: int):
        self.settings, self.agents, self.n_actions = settings, agents, actions
        joint = agents * (observation + actions)
        self.actors = nn.ModuleList(mlp(observation, actions, settings.hidden) for _ in range(agents))
        self.critics = nn.ModuleList(mlp(joint, 1, settings.hidden) for _ in range(agents))
        self.target_actors = nn.ModuleList(mlp(observation, actions, settings.hidden) for _ in range(agents))
        self.target_critics = nn.ModuleList(mlp(joint, 1, settings.hidden) for _ in range(agents))
        self.target_actors.load_state_dict(self.actors.state_dict())
        self.target_critics.load_state_dict(self.critics.state_dict())
        self.actor_optimizers = [torch.optim.Adam(a.parameters(), lr=settings.lr) for a in self.actors]
        self.critic_optimizers = [torch.optim.Adam(c.parameters(), lr=settings.lr) for c in self.critics]

    @torch.no_grad()
    def act(self, obs: np.ndarray, masks: np.ndarray, explore: bool, generator: torch.Generator) -> np.ndarray:
        """(N,) actions: Gumbel-softmax samples while exploring, else the most likely allowed action."""
        chosen = []
        for i, actor in enumerate(self.actors):
            logits = masked_logits(actor(torch.from_numpy(obs[i])), torch.from_numpy(masks[i]))
            pick = gumbel_one_hot(logits, self.settings.temperature, generator) if explore else \
                torch.nn.functional.one_hot(logits.argmax(-1), self.n_actions)
            chosen.append(int(pick.argmax(-1)))
        return np.array(chosen)

    def _joint(self, obs: torch.Tensor, one_hots: list[torch.Tensor]) -> torch.Tensor:
        return torch.cat([obs.flatten(1)] + one_hots, -1)

    def update(self, batch: dict[str, torch.Tensor], generator: torch.Generator) -> dict[str, float]:
        """One gradient step of every critic and actor, then soft target updates."""
        s, n = self.settings, self.agents
        obs, masks, next_obs, next_masks = batch["obs"], batch["masks"], batch["next_obs"], batch["next_masks"]
        taken = [torch.nn.functional.one_hot(batch["actions"][:, i], self.n_actions).float() for i in range(n)]
        with torch.no_grad():
            next_actions = [torch.nn.functional.one_hot(
                masked_logits(self.target_actors[i](next_obs[:, i]), next_masks[:, i]).argmax(-1), self.n_actions).float()
                for i in range(n)]
        stats = {"policy_loss": 0.0, "value_loss": 0.0, "entropy": 0.0}
        for i in range(n):
            with torch.no_grad():
                target = batch["rewards"] + s.gamma * (1 - batch["done"]) * \
                    self.target_critics[i](self._joint(next_obs, next_actions)).squeeze(-1)
            value = self.critics[i](self._joint(obs, taken)).squeeze(-1)
            critic_loss = nn.functional.mse_loss(value, target)
            self._step(self.critic_optimizers[i], critic_loss, self.critics[i])

            logits = masked_logits(self.actors[i](obs[:, i]), masks[:, i])
            mine = gumbel_one_hot(logits, s.temperature, generator)
            actions = [mine if k == i else taken[k] for k in range(n)]
            raw = self.actors[i](obs[:, i])
            actor_loss = -self.critics[i](self._joint(obs, actions)).mean() + s.logit_penalty * (raw ** 2).mean()
            self._step(self.actor_optimizers[i], actor_loss, self.actors[i])
            probabilities = torch.softmax(logits, -1)
            entropy = -(probabilities * torch.log(probabilities.clamp(min=1e-12))).sum(-1).mean()
            stats["policy_loss"] += actor_loss.item() / n
            stats["value_loss"] += critic_loss.item() / n
            stats["entropy"] += entropy.item() / n
        with torch.no_grad():
            for net, target in ((self.actors, self.target_actors), (self.critics, self.target_critics)):
                for p, q in zip(net.parameters(), target.parameters()):
                    q.mul_(1 - s.tau).add_(s.tau * p)
        return stats

    def _step(self, optimizer, loss, net) -> None:
        if not bool(torch.isfinite(loss)):  # a step on it would spoil every weight
            raise NonFiniteWeights(f"a loss is {loss.item()}")
        optimizer.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(net.parameters(), self.settings.max_grad_norm)
        optimizer.step()

    def state(self) -> dict:
        """Weights and optimiser states (plain data for weights_only)."""
        return {"actors": self.actors.state_dict(), "critics": self.critics.state_dict(),
                "target_actors": self.target_actors.state_dict(), "target_critics": self.target_critics.state_dict(),
                "actor_optimizers": [o.state_dict() for o in self.actor_optimizers],
                "critic_optimizers": [o.state_dict() for o in self.critic_optimizers]}

    def load(self, data: dict) -> None:
        """The inverse of :meth:`state` (``data`` may hold more: a whole checkpoint)."""
        data = data.get("learner", data)  # older checkpoints kept the state one level down
        for key in ("actors", "critics", "target_actors", "target_critics"):
            getattr(self, key).load_state_dict(data[key])
        for optimizer, state in zip(self.actor_optimizers + self.critic_optimizers,
                                    data["actor_optimizers"] + data["critic_optimizers"]):
            optimizer.load_state_dict(state)


def train_maddpg(settings: MADDPGSettings, cases: list[Scenario], out: str | os.PathLike, resume: bool = False,
                 progress_bar: bool = True, force: bool = False) -> Path:
    """Train MADDPG; the same files and run folder rules as MAPPO's ``train``. Returns the last
    checkpoint."""
    out = Path(out)
    with RunFolder(out, resume, force):
        return _train_maddpg(settings, cases, out, resume, progress_bar)


def _train_maddpg(settings: MADDPGSettings, cases: list[Scenario], out: Path, resume: bool,
                  progress_bar: bool) -> Path:
    from .mappo import check_finite, diverged

    torch.set_num_threads(1)
    torch.manual_seed(settings.seed)
    envs = [make_env(cases, **settings.env_settings()) for _ in range(settings.num_envs)]
    probe = envs[0]
    agents, actions = len(probe.possible_agents), probe.n_actions
    observation = probe.observation_space(probe.possible_agents[0])["observation"].shape[0]
    learner = MADDPG(settings, agents, observation, actions)
    layout = policy_layout(probe, settings)
    counters, rng, generator = restore(out, learner, layout, settings, resume)
    buffer = ReplayBuffer(settings.buffer, agents, observation, actions)
    saver = Saver(lambda: save_checkpoint(out, learner.state(), settings, layout, counters, rng, generator),
                  settings.save_every, settings.save_seconds)
    saver.last = latest_checkpoint(out) if resume else None  # the last good one until this run writes one
    states = [_reset(env, rng) for env in envs]
    returns, components = [0.0] * len(envs), [{} for _ in envs]
    finished, stats, rows, began, ticks_at = [], {}, 0, time.perf_counter(), counters["ticks"]
    with RunLog(out, settings.steps, counters["ticks"], "maddpg", resume, progress_bar) as log, \
            interruptible() as interrupt:
        while counters["ticks"] < settings.steps and not interrupt["stop"]:
            # The last round steps only the environments the budget has ticks left for: --steps exactly.
            for e, env in enumerate(envs[:settings.steps - counters["ticks"]]):
                obs, masks = states[e]
                if counters["ticks"] < settings.warmup:
                    chosen = np.array([rng.choice(np.flatnonzero(m)) for m in masks])
                else:
                    chosen = learner.act(obs, masks, True, generator)
                counters["decisions"] += int((masks.sum(1) >= 2).sum())
                _, rewards, _, _, infos = env.step(dict(zip(env.possible_agents, chosen.tolist())))
                reward = next(iter(rewards.values()))
                returns[e] += reward
                for key, value in next(iter(infos.values()))["reward_components"].items():
                    components[e][key] = components[e].get(key, 0.0) + value
                next_state = (env.vectors.copy(), env.masks.astype(np.float32))
                ended = not env.agents
                # The tick limit is bootstrapped; the end of the episode (all arrived, or nobody can move) is not.
                done = float(ended and env.world.tick < env.world.data.tick_limit)
                buffer.add(obs, masks, chosen, reward, next_state[0], next_state[1], done)
                counters["ticks"] += 1
                if ended:
                    metrics = case_metrics(env.world, "maddpg")
                    finished.append({"return": returns[e], "success": metrics.success, "total": metrics.total,
                                     "components": components[e]})
                    counters["episodes"] += 1
                    returns[e], components[e] = 0.0, {}
                    next_state = _reset(env, rng)
                states[e] = next_state
            # The buffer's size, not the tick count: a resumed run's buffer starts empty again.
            learning = buffer.size >= min(settings.warmup, settings.buffer)
            if learning and counters["ticks"] % settings.update_every < len(envs):
                try:
                    for _ in range(settings.updates_per_round):
                        stats = learner.update(buffer.sample(settings.batch, rng), generator)
                        counters["updates"] += 1
                    check_finite(learner.actors, learner.critics)
                except NonFiniteWeights as err:
                    raise diverged(err, counters["ticks"], saver.last) from None
            if counters["ticks"] - ticks_at >= settings.log_every or counters["ticks"] >= settings.steps:
                rate = (counters["ticks"] - ticks_at) / (time.perf_counter() - began)
                log.write(log_row(counters, finished, stats, rate))
                finished, rows, began, ticks_at = [], rows + 1, time.perf_counter(), counters["ticks"]
                saver.maybe(rows)
        checkpoint = saver.now()
    if interrupt["stop"]:
        raise stopped(interrupt, checkpoint, counters["ticks"])
    return checkpoint


def restore(out: Path, learner: MADDPG, layout: dict, settings: MADDPGSettings,
            resume: bool) -> tuple[dict, np.random.Generator, torch.Generator]:
    """The counters and generators a run starts from: fresh from the seed; or, resuming, those of
    the last checkpoint in ``out``, whose weights and optimiser states go into ``learner`` and
    whose global torch random state is set."""
    if resume and (last := latest_checkpoint(out)) is not None:
        restored = load_checkpoint(last, layout, settings, learner.state())
        restore_learner(learner.load, restored.state, last)
        return restored.progress, restored.rng, restored.generator
    counters = {"ticks": 0, "decisions": 0, "episodes": 0, "updates": 0}
    return counters, np.random.default_rng(settings.seed), torch.Generator().manual_seed(settings.seed)


def _reset(env, rng) -> tuple[np.ndarray, np.ndarray]:
    env.reset(seed=int(rng.integers(2**31)))
    return env.vectors.copy(), env.masks.astype(np.float32)
