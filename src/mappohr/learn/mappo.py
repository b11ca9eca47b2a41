"""MAPPO for MAPPOHR and its ablations, readable top to bottom (docs/model.md#learning).

One actor shared by every agent; one critic, also shared, fed each agent's own critic input
(all observations, the agent's index, its distances to the others; PPOHR: its own observation
only). Both recurrent (a GRU), both advancing only at the agent's decision ticks.

Semi-Markov samples. The environment advances one tick at a time; an agent makes a sample only
when the tick is a decision for it (its mask leaves two or more actions). The sample's reward is
the discounted sum ``sum_k gamma^k r_k`` of the team rewards until its next decision, and its
discount ``gamma^dt``. An episode's last samples are closed at its end: terminated (every
agent arrived, or nobody can move any more) with no bootstrap; truncated at the tick limit
bootstrapped with the critic's value of the final state, not treated as terminal.

GAE runs over each agent's sequence of samples with ``gamma^dt`` in place of ``gamma`` and
``lambda`` per decision. The update is PPO on recurrent chunks of ``chunk_length`` decisions
whose GRU states start from the states stored during the rollout: clipped ratios, masked
logits, entropy bonus, advantages normalised, Huber value loss with value clipping on
normalised targets (running ValueNorm), gradient-norm clipping. Padding is masked out of every
loss; agents that stopped (arrived, collided, capped) make no samples, so they are out too.

Two options change where the episodes come from, not the algorithm: with the shield in the
loop (``shield``, grid learners) each sampled action is its agent's first choice for PIBT's
step, whose joint move the world plays (the samples keep the draws); with ``workers`` the
episodes of each update are played in worker processes (the section "rollouts in worker
processes" below).
"""

from __future__ import annotations

import os
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

import numpy as np
import torch
from torch import nn

from ..env import make_env
from ..env.observation import pooled_critic_inputs
from ..executors import Execution, Workers
from ..metrics import case_metrics
from ..scenario import Scenario
from .checkpoint import NonFiniteWeights, check_weights, describe, latest_checkpoint, load_checkpoint, \
    policy_layout, read, restore_learner, save_checkpoint
from .config import SettingError, TrainSettings
from .layout import ACTOR_KEYS, check_layout
from .networks import RecurrentMLP, ValueNorm, masked_logits

# The DAgger expert (``imitation`` > 0): a function of an environment giving every agent's
# action there, made for a priority (``expert_priority``). It is passed in, not imported: the
# expert is a controller (mappohr.control.classic.dstar_expert), and the control package is
# built on this one.
Expert = Callable[..., np.ndarray]
MakeExpert = Callable[[str], Expert]
# The shield in the loop (``shield``): made once per environment, it is reset with the episode
# and turns each agent's sampled action, its first choice, into one collision-free joint move
# (``act_on(env, observations, infos, first)``; mappohr.control.shield.PibtShield). Passed in
# for the same reason as the expert.
MakeShield = Callable[[], object]
from .runfolder import RunFolder, Saver
from .runlog import RunLog, interruptible, log_row, stopped

# --- the learner's parts --------------------------------------------------------------------

@dataclass
class Sample:
    """One decision of one agent and what followed until its next decision."""

    obs: np.ndarray
    critic: np.ndarray
    mask: np.ndarray
    action: int
    logprob: float
    value: float                 # denormalised
    actor_h: np.ndarray          # GRU states before this decision
    critic_h: np.ndarray
    reward: float = 0.0          # sum_k gamma^k r_k until the next decision
    discount: float = 1.0        # gamma^dt
    last: bool = False           # the last sample of its episode
    bootstrap: float = 0.0       # value after the last sample: 0 if terminated
    expert: int = -1             # the expert's action here (imitation), -1: none or not allowed


@dataclass
class Learner:
    """Networks, optimisers and value normalisation of one run."""

    actor: RecurrentMLP
    critic: RecurrentMLP
    value_norm: ValueNorm
    actor_optimizer: torch.optim.Optimizer
    critic_optimizer: torch.optim.Optimizer

    @staticmethod
    def build(settings: TrainSettings, observation: int, critic_input: int, actions: int) -> "Learner":
        """Fresh networks for these sizes, with the settings' optimiser."""
        actor = RecurrentMLP(observation, actions, settings.hidden, head_gain=0.01)
        critic = RecurrentMLP(critic_input, 1, settings.hidden, head_gain=1.0)
        make = (lambda p: torch.optim.Adam(p, lr=settings.lr, eps=1e-5)) if settings.optimizer == "adam" else \
            (lambda p: torch.optim.RMSprop(p, lr=settings.lr, eps=1e-5, alpha=0.99))
        return Learner(actor, critic, ValueNorm(), make(actor.parameters()), make(critic.parameters()))

    def state(self) -> dict:
        """Weights, value normalisation and optimiser states, by their checkpoint names."""
        return {"actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
                "value_norm": self.value_norm.state_dict(), "actor_optimizer": self.actor_optimizer.state_dict(),
                "critic_optimizer": self.critic_optimizer.state_dict(), "critic_input": self.critic.inputs}

    def load(self, data: dict) -> None:
        """The inverse of :meth:`state` (``data`` may hold more: a whole checkpoint)."""
        self.actor.load_state_dict(data["actor"])
        self.critic.load_state_dict(data["critic"])
        self.value_norm.load_state_dict(data["value_norm"])
        self.actor_optimizer.load_state_dict(data["actor_optimizer"])
        self.critic_optimizer.load_state_dict(data["critic_optimizer"])


@dataclass
class Progress:
    """Counters that survive a resume."""

    ticks: int = 0
    decisions: int = 0
    episodes: int = 0
    updates: int = 0


@dataclass
class EnvSlot:
    """One of the environments stepped together, with its agents' recurrent state."""

    env: object
    observations: dict = field(default_factory=dict)
    infos: dict = field(default_factory=dict)
    actor_h: np.ndarray | None = None
    critic_h: np.ndarray | None = None
    open: dict = field(default_factory=dict)      # agent index -> its sample awaiting the next decision
    sequences: dict = field(default_factory=dict)  # agent index -> this episode's samples
    episode_return: float = 0.0
    components: dict = field(default_factory=dict)
    pending_actions: dict = field(default_factory=dict)  # what every agent does this tick
    shield: object | None = None  # with the shield in the loop: it makes the joint move


def critic_inputs(slot: EnvSlot, settings: TrainSettings) -> np.ndarray:
    """(N, C): every agent's critic input (PPOHR: its own observation; pooled: its own and the
    others' pooled, whatever N)."""
    env = slot.env
    if settings.pooled:
        return pooled_critic_inputs(env.vectors)
    if settings.centralized:
        return np.stack([env.critic_observation(a) for a in env.possible_agents])
    return env.vectors.copy()


def critic_size(env, settings: TrainSettings) -> int:
    """The length of a critic input in ``env``."""
    observation = env.layout.size
    return 3 * observation if settings.pooled else env.critic_size if settings.centralized else observation


def training_envs(cases: list[Scenario], settings: TrainSettings, indices: Iterable[int] | None = None) -> list:
    """``settings.num_envs`` environments over ``cases`` (or those of ``indices`` only): with a
    critic of any N, one per agent count in turn (so a run trains across counts); else one
    count only."""
    by_count: dict[int, list[Scenario]] = {}
    for case in cases:
        by_count.setdefault(len(case.agents), []).append(case)
    if len(by_count) > 1 and settings.centralized and not settings.pooled:
        raise SettingError("cases", f"{settings.algo}'s critic reads a fixed number of agents, and these cases have "
                                    f"{', '.join(map(str, sorted(by_count)))}: train mappohr-n across agent counts")
    groups = [by_count[n] for n in sorted(by_count)]
    indices = range(settings.num_envs) if indices is None else indices
    return [make_env(groups[k % len(groups)], **settings.env_settings()) for k in indices]


# --- rollout --------------------------------------------------------------------------------

def collect(slots: list[EnvSlot], learner: Learner, settings: TrainSettings, rng: np.random.Generator,
            progress: Progress, generator: torch.Generator, limit: int | None = None,
            expert: Expert | None = None) -> tuple[list[list[Sample]], list[dict]]:
    """Run whole episodes in every slot until ``ticks_per_update`` ticks; returns the agents'
    sample sequences and one summary per finished episode. With ``limit``, never more ticks
    than that: the episodes still running then are cut there, as truncations (bootstrapped with
    the critic's value), and left out of the summaries (they did not finish). With ``expert``,
    each sample holds its label (DAgger: the learner acts, the expert labels what it reaches)."""
    sequences, episodes = [], []
    ticks_here = 0
    for slot in slots:
        _start_episode(slot, settings, rng)
    running = list(slots)
    while running:
        if limit is not None and ticks_here + len(running) > limit:
            for slot in running[limit - ticks_here:]:
                sequences.extend(_cut(slot, learner, settings))
            running = running[:limit - ticks_here]
            if not running:
                break
        _decide(running, learner, settings, generator, progress, expert)
        still = []
        for slot in running:
            ticks_here += 1
            ended = _advance(slot, settings)
            if ended is None:
                still.append(slot)
                continue
            episodes.append(ended)
            sequences.extend(s for s in slot.sequences.values() if s)
            _close_truncated(slot, learner, ended, settings)
            if ticks_here < settings.ticks_per_update:
                _start_episode(slot, settings, rng)
                still.append(slot)
        running = still
    progress.ticks += ticks_here
    progress.episodes += len(episodes)
    return sequences, episodes


def _start_episode(slot: EnvSlot, settings: TrainSettings, rng: np.random.Generator) -> None:
    env = slot.env
    seed = int(rng.integers(2**31))
    slot.observations, slot.infos = env.reset(seed=seed)
    if slot.shield is not None:
        slot.shield.reset(env, seed)
    count = len(env.possible_agents)
    slot.actor_h = np.zeros((count, settings.hidden), dtype=np.float32)
    slot.critic_h = np.zeros((count, settings.hidden), dtype=np.float32)
    slot.open, slot.sequences = {}, {i: [] for i in range(count)}
    slot.episode_return, slot.components = 0.0, {}


@torch.no_grad()
def _decide(slots: list[EnvSlot], learner: Learner, settings: TrainSettings, generator: torch.Generator,
            progress: Progress, expert: Expert | None) -> None:
    """Batched inference for every agent whose tick is a decision; the others take their only action."""
    batch = [(slot, i) for slot in slots for i, a in enumerate(slot.env.possible_agents) if slot.infos[a]["decision"]]
    slot_actions = {id(slot): {} for slot in slots}
    if batch:
        deciding_slots = {id(slot): slot for slot, _ in batch}.values()
        critic_by_slot = {id(slot): critic_inputs(slot, settings) for slot in deciding_slots}
        obs = np.stack([slot.env.vectors[i] for slot, i in batch])
        masks = np.stack([slot.env.masks[i] for slot, i in batch]).astype(np.float32)
        critic = np.stack([critic_by_slot[id(slot)][i] for slot, i in batch])
        actor_h = np.stack([slot.actor_h[i] for slot, i in batch])
        critic_h = np.stack([slot.critic_h[i] for slot, i in batch])
        logits, new_actor_h = learner.actor.step(torch.from_numpy(obs), torch.from_numpy(actor_h))
        values, new_critic_h = learner.critic.step(torch.from_numpy(critic), torch.from_numpy(critic_h))
        logits = masked_logits(logits, torch.from_numpy(masks))
        actions = torch.multinomial(torch.softmax(logits, -1), 1, generator=generator).squeeze(1)
        logprobs = torch.log_softmax(logits, -1).gather(1, actions[:, None]).squeeze(1)
        values = learner.value_norm.denormalize(values.squeeze(1))
        labels = {id(slot): expert(slot.env) for slot in deciding_slots} if expert else {}
        for b, (slot, i) in enumerate(batch):
            label = int(labels[id(slot)][i]) if labels and masks[b][labels[id(slot)][i]] else -1
            sample = Sample(obs[b], critic[b], masks[b], int(actions[b]), float(logprobs[b]), float(values[b]),
                            actor_h[b], critic_h[b], expert=label)
            slot.open[i] = sample
            slot.sequences[i].append(sample)
            slot.actor_h[i], slot.critic_h[i] = new_actor_h[b].numpy(), new_critic_h[b].numpy()
            slot_actions[id(slot)][i] = int(actions[b])
        progress.decisions += len(batch)
    for slot in slots:
        chosen = slot_actions[id(slot)]
        slot.pending_actions = {a: chosen.get(i, int(np.argmax(slot.env.masks[i])))
                                for i, a in enumerate(slot.env.possible_agents)}
        if slot.shield is not None:  # the samples keep the policy's choices; the world gets the shield's
            slot.pending_actions.update(slot.shield.act_on(slot.env, slot.observations, slot.infos, chosen))


def _advance(slot: EnvSlot, settings: TrainSettings) -> dict | None:
    """Step the environment; credit the reward to every open sample. Returns the episode's
    summary when it ends."""
    env = slot.env
    slot.observations, rewards, terminations, truncations, slot.infos = env.step(slot.pending_actions)
    reward = next(iter(rewards.values()))
    slot.episode_return += reward
    for key, value in next(iter(slot.infos.values()))["reward_components"].items():
        slot.components[key] = slot.components.get(key, 0.0) + value
    for sample in slot.open.values():
        sample.reward += sample.discount * reward
        sample.discount *= settings.gamma
    if env.agents:
        return None
    # Only the tick limit is a truncation to bootstrap: when nobody can move any more (all
    # collided or out of decisions) nothing can follow, so the episode is over for learning.
    terminated = all(terminations.values()) or env.world.tick < env.world.data.tick_limit
    for sample in slot.open.values():
        sample.last = True
    metrics = case_metrics(env.world, settings.algo)
    return {"return": slot.episode_return, "success": metrics.success, "total": metrics.total,
            "terminated": terminated, "components": dict(slot.components)}


def _cut(slot: EnvSlot, learner: Learner, settings: TrainSettings) -> list[list[Sample]]:
    """An episode stopped at the budget of ticks: its open samples end here, bootstrapped."""
    for sample in slot.open.values():
        sample.last = True
    _close_truncated(slot, learner, {"terminated": False}, settings)
    return [s for s in slot.sequences.values() if s]


@torch.no_grad()
def _close_truncated(slot: EnvSlot, learner: Learner, ended: dict, settings: TrainSettings) -> None:
    """Truncated episodes are bootstrapped with the critic's value of the final state."""
    if ended["terminated"] or not slot.open:
        return
    agents = sorted(slot.open)
    critic = critic_inputs(slot, settings)
    values, _ = learner.critic.step(torch.from_numpy(critic[agents]), torch.from_numpy(slot.critic_h[agents]))
    values = learner.value_norm.denormalize(values.squeeze(1))
    for i, value in zip(agents, values.tolist()):
        slot.open[i].bootstrap = value


# --- advantages and the update --------------------------------------------------------------

def advantages(sequence: list[Sample], gae_lambda: float) -> tuple[np.ndarray, np.ndarray]:
    """GAE over one agent's samples: (advantages, returns), with gamma^dt per sample."""
    count = len(sequence)
    adv = np.zeros(count, dtype=np.float32)
    following = 0.0
    for k in reversed(range(count)):
        s = sequence[k]
        next_value = s.bootstrap if s.last else sequence[k + 1].value
        delta = s.reward + s.discount * next_value - s.value
        following = delta + (0.0 if s.last else s.discount * gae_lambda * following)
        adv[k] = following
    returns = adv + np.array([s.value for s in sequence], dtype=np.float32)
    return adv, returns


def chunked(sequences: list[list[Sample]], settings: TrainSettings) -> dict[str, torch.Tensor]:
    """Cut every sequence into chunks of ``chunk_length`` (the last one padded)."""
    length = settings.chunk_length
    fields_ = {k: [] for k in ("obs", "critic", "mask", "action", "logprob", "value", "adv", "ret", "valid",
                               "actor_h", "critic_h", "expert")}
    for sequence in sequences:
        adv, ret = advantages(sequence, settings.gae_lambda)
        for start in range(0, len(sequence), length):
            part = sequence[start:start + length]
            pad = length - len(part)
            stack = lambda xs, like: np.concatenate([np.stack(xs), np.zeros((pad,) + like.shape, like.dtype)])
            fields_["obs"].append(stack([s.obs for s in part], part[0].obs))
            fields_["critic"].append(stack([s.critic for s in part], part[0].critic))
            fields_["mask"].append(stack([s.mask for s in part], part[0].mask))
            fields_["action"].append(np.pad([s.action for s in part], (0, pad)))
            fields_["logprob"].append(np.pad([s.logprob for s in part], (0, pad)))
            fields_["value"].append(np.pad([s.value for s in part], (0, pad)))
            fields_["adv"].append(np.pad(adv[start:start + length], (0, pad)))
            fields_["ret"].append(np.pad(ret[start:start + length], (0, pad)))
            fields_["valid"].append(np.pad(np.ones(len(part)), (0, pad)))
            fields_["expert"].append(np.pad([s.expert for s in part], (0, pad), constant_values=-1))
            fields_["actor_h"].append(part[0].actor_h)
            fields_["critic_h"].append(part[0].critic_h)
    out = {k: torch.as_tensor(np.stack(v)) for k, v in fields_.items()}
    out["mask"][out["valid"] == 0] = 1.0  # padded rows: any mask, they are out of the losses
    assert out["obs"].shape[1] == length, "every chunk holds exactly chunk_length decisions"
    return out


def update(learner: Learner, batch: dict[str, torch.Tensor], settings: TrainSettings,
           generator: torch.Generator, entropy_coef: float | None = None,
           imitation_coef: float = 0.0, actor_learns: bool = True) -> dict[str, float]:
    """PPO epochs over shuffled minibatches of chunks; with ``imitation_coef``, plus that much
    of the cross-entropy to the expert's actions where it labelled one; unless ``actor_learns``,
    only the critic learns (its losses are reported all the same)."""
    entropy_coef = settings.entropy if entropy_coef is None else entropy_coef
    count = batch["obs"].shape[0]
    valid = batch["valid"].float()
    adv = batch["adv"].float()
    mean = (adv * valid).sum() / valid.sum()
    std = (((adv - mean) ** 2 * valid).sum() / valid.sum()).sqrt()
    adv = (adv - mean) / (std + 1e-8)
    learner.value_norm.update(batch["ret"][valid > 0].float())
    targets = learner.value_norm.normalize(batch["ret"].float())
    old_values = learner.value_norm.normalize(batch["value"].float())
    stats = {"policy_loss": 0.0, "value_loss": 0.0, "entropy": 0.0}
    minibatches = min(settings.minibatches, count)
    for _ in range(settings.epochs):
        for index in torch.randperm(count, generator=generator).chunk(minibatches):
            v = valid[index]
            logits, _ = learner.actor(batch["obs"][index].float(), batch["actor_h"][index].float())
            logits = masked_logits(logits, batch["mask"][index])
            logp_all = torch.log_softmax(logits, -1)
            logp = logp_all.gather(-1, batch["action"][index].long().unsqueeze(-1)).squeeze(-1)
            ratio = torch.exp(logp - batch["logprob"][index].float())
            a = adv[index]
            surrogate = torch.min(ratio * a, ratio.clamp(1 - settings.clip, 1 + settings.clip) * a)
            entropy = -(logp_all.exp() * logp_all).sum(-1)
            policy_loss = -((surrogate + entropy_coef * entropy) * v).sum() / v.sum()
            if imitation_coef > 0:
                labelled = (batch["expert"][index] >= 0).float() * v
                expert = batch["expert"][index].clamp(min=0).long().unsqueeze(-1)
                imitation = -(logp_all.gather(-1, expert).squeeze(-1) * labelled).sum() / labelled.sum().clamp(min=1.0)
                policy_loss = policy_loss + imitation_coef * imitation

            values, _ = learner.critic(batch["critic"][index].float(), batch["critic_h"][index].float())
            values = values.squeeze(-1)
            old = old_values[index]
            clipped = old + (values - old).clamp(-settings.value_clip, settings.value_clip)
            huber = lambda e: nn.functional.huber_loss(e, torch.zeros_like(e), reduction="none", delta=settings.huber_delta)
            value_loss = (torch.max(huber(targets[index] - values), huber(targets[index] - clipped)) * v).sum() / v.sum()

            for optimizer, loss, net in ((learner.actor_optimizer, policy_loss, learner.actor),
                                         (learner.critic_optimizer, value_loss, learner.critic)):
                if net is learner.actor and not actor_learns:
                    continue
                finite(loss, "the policy loss" if net is learner.actor else "the value loss")
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(net.parameters(), settings.max_grad_norm)
                optimizer.step()
            share = 1.0 / (settings.epochs * minibatches)
            stats["policy_loss"] += policy_loss.item() * share
            stats["value_loss"] += value_loss.item() * share
            stats["entropy"] += ((entropy * v).sum() / v.sum()).item() * share
    return stats


def finite(loss: torch.Tensor, what: str) -> None:
    """A NaN or infinite loss stops the training (the step would spoil every weight)."""
    if not bool(torch.isfinite(loss)):
        raise NonFiniteWeights(f"{what} is {loss.item()}")


def check_finite(*nets: nn.Module) -> None:
    """Every weight still finite after an update, else :class:`NonFiniteWeights`."""
    for net in nets:
        for name, parameter in net.named_parameters():
            if not bool(torch.isfinite(parameter).all()):
                raise NonFiniteWeights(f"{name} holds NaN or infinite values after the update")


def diverged(err: NonFiniteWeights, ticks: int, last: Path | None) -> NonFiniteWeights:
    """The one line a training stops with when its numbers are no longer finite."""
    kept = f"the last good checkpoint is {last}" if last else "no checkpoint was written"
    return NonFiniteWeights(f"training stopped at tick {ticks}: {err} (try a smaller --lr); {kept}")


# --- the training loop ----------------------------------------------------------------------

def train(settings: TrainSettings, cases: list[Scenario], out: str | os.PathLike, resume: bool = False,
          progress_bar: bool = True, force: bool = False, make_expert: MakeExpert | None = None,
          make_shield: MakeShield | None = None) -> Path:
    """Train, log and checkpoint into ``out``; returns the last checkpoint's path. The run
    folder is locked while it runs (:class:`~.runfolder.RunFolder`): a new run refuses a
    folder holding another run unless ``resume`` continues it or ``force`` deletes it.
    ``make_expert`` makes the DAgger expert, which ``imitation`` > 0 needs; ``make_shield``
    the shield, which ``shield`` needs."""
    if settings.imitation > 0 and make_expert is None:
        raise SettingError("imitation", "imitation needs an expert: pass make_expert "
                           "(mappohr.control.classic.dstar_expert)")
    if settings.shield and make_shield is None:
        raise SettingError("shield", "the shield in the loop needs make_shield (mappohr.control.shield.PibtShield)")
    expert = make_expert(settings.expert_priority) if settings.imitation > 0 else None
    out = Path(out)
    with RunFolder(out, resume, force):
        return _train(settings, cases, out, resume, progress_bar, expert, make_shield if settings.shield else None)


def _train(settings: TrainSettings, cases: list[Scenario], out: Path, resume: bool, progress_bar: bool,
           expert: Expert | None, make_shield: MakeShield | None) -> Path:
    torch.set_num_threads(1)
    parallel = settings.workers > 1 or settings.cluster is not None
    # Rolling out in workers, this process needs one environment only, for the sizes.
    slots = make_slots(cases, settings, make_shield, [0] if parallel else None)
    probe = slots[0].env
    observation = probe.observation_space(probe.possible_agents[0])["observation"].shape[0]
    critic_input = critic_size(probe, settings)
    torch.manual_seed(settings.seed)  # before the networks: their initialisation is seeded too
    learner = Learner.build(settings, observation, critic_input, probe.n_actions)
    layout = policy_layout(probe, settings)
    state = Progress()
    rng, generator = np.random.default_rng(settings.seed), torch.Generator().manual_seed(settings.seed)
    last = latest_checkpoint(out) if resume else None
    if last is not None:
        restored = load_checkpoint(last, layout, settings, learner.state())
        restore_learner(learner.load, restored.state, last)
        state, rng, generator = Progress(**restored.progress), restored.rng, restored.generator
    elif settings.init:
        start_actor_from(learner.actor, settings.init, layout)
    saver = Saver(lambda: save_checkpoint(out, learner.state(), settings, layout, vars(state), rng, generator),
                  settings.save_every, settings.save_seconds)
    saver.last = last  # the last good checkpoint until this run writes one
    common = Rollouts(cases, settings, make_shield, expert)
    execution = Execution(settings.workers, settings.cluster)
    with RunLog(out, settings.steps, state.ticks, settings.algo, resume, progress_bar) as log, \
            interruptible() as interrupt, Workers(execution, common) as workers:
        gather = (lambda limit: rollout_in(workers, learner, settings, rng, state, limit)) if parallel else \
            (lambda limit: collect(slots, learner, settings, rng, state, generator, limit, expert))
        while state.ticks < settings.steps and not interrupt["stop"]:
            try:
                _one_update(gather, learner, settings, state, generator, log)
            except NonFiniteWeights as err:
                raise diverged(err, state.ticks, saver.last) from None
            saver.maybe(state.updates)
        checkpoint = saver.now()
    if interrupt["stop"]:
        raise stopped(interrupt, checkpoint, state.ticks)
    return checkpoint


def start_actor_from(actor: RecurrentMLP, path: str, layout: dict) -> None:
    """The actor's weights from another checkpoint of the same actor (a cloned one: ``mappohr
    clone``): its layout must fit this run's environment and width; the critic starts fresh."""
    data = read(path)
    check_layout(data["layout"], layout, path, ACTOR_KEYS + ("hidden",))
    check_weights({"actor": actor.state_dict()}, data, path, describe(data["layout"]))
    actor.load_state_dict(data["actor"])


def make_slots(cases: list[Scenario], settings: TrainSettings, make_shield: MakeShield | None,
               indices: Iterable[int] | None = None) -> list[EnvSlot]:
    """The run's environments (those of ``indices`` only), each with its shield if it has one."""
    return [EnvSlot(env, shield=make_shield() if make_shield else None)
            for env in training_envs(cases, settings, indices)]


# --- rollouts in worker processes -----------------------------------------------------------
#
# With ``workers`` > 1 (or a Dask ``cluster``) each update's episodes are played in workers, the
# same execution layer as the benchmark's (mappohr.executors): worker w plays the environments
# w, w + W, w + 2W, ... with the current weights, for its share of ``ticks_per_update``, and
# returns its samples; the update runs here. Each worker's draws come from a seed this process
# draws from the run's generator, so a run is the same whichever worker plays which share, and
# a resumed run goes on as the uninterrupted one would.

@dataclass(frozen=True)
class Rollouts:
    """What every rollout worker gets once: the cases, the settings, the shield, the expert."""

    cases: list
    settings: TrainSettings
    make_shield: MakeShield | None
    expert: Expert | None
    run: str = field(default_factory=lambda: uuid.uuid4().hex)  # a worker keeps this run's environments by it


@dataclass(frozen=True)
class RolloutJob:
    """One worker's share of an update: the weights, its environments, its seed, its ticks."""

    weights: dict
    envs: tuple[int, ...]
    seed: int
    ticks: int


_WORKER_SLOTS: dict = {}  # a worker's environments, by (run, index): built once, reused by later updates


def rollout(common: Rollouts, job: RolloutJob) -> tuple[list[list[Sample]], list[dict], Progress]:
    """Play one share in this worker: its samples, its finished episodes and its counters."""
    torch.set_num_threads(1)
    settings = common.settings
    missing = [k for k in job.envs if (common.run, k) not in _WORKER_SLOTS]
    for k, slot in zip(missing, make_slots(common.cases, settings, common.make_shield, missing)):
        _WORKER_SLOTS[common.run, k] = slot
    slots = [_WORKER_SLOTS[common.run, k] for k in job.envs]
    probe = slots[0].env
    learner = Learner.build(settings, probe.layout.size, critic_size(probe, settings), probe.n_actions)
    learner.actor.load_state_dict(job.weights["actor"])
    learner.critic.load_state_dict(job.weights["critic"])
    learner.value_norm.load_state_dict(job.weights["value_norm"])
    progress = Progress()
    share = TrainSettings(**{**settings.to_dict(), "ticks_per_update": job.ticks})
    sequences, episodes = collect(slots, learner, share, np.random.default_rng(job.seed), progress,
                                  torch.Generator().manual_seed(job.seed), job.ticks, common.expert)
    return sequences, episodes, progress


def rollout_in(workers: Workers, learner: Learner, settings: TrainSettings, rng: np.random.Generator,
               progress: Progress, limit: int) -> tuple[list[list[Sample]], list[dict]]:
    """One update's episodes, played by the workers: ``collect``'s answer, the shares in worker order."""
    count = settings.num_envs if settings.cluster else settings.workers  # a cluster: one share per environment
    weights = {"actor": learner.actor.state_dict(), "critic": learner.critic.state_dict(),
               "value_norm": learner.value_norm.state_dict()}
    ticks = min(settings.ticks_per_update, limit)
    jobs = [RolloutJob(weights, tuple(range(w, settings.num_envs, count)), int(rng.integers(2**31)),
                       ticks // count + (w < ticks % count)) for w in range(count)]
    shares = dict(workers.run(rollout, [job for job in jobs if job.ticks > 0]))
    sequences, episodes = [], []
    for w in sorted(shares):
        part, ended, counted = shares[w]
        sequences += part
        episodes += ended
        for name in ("ticks", "decisions", "episodes"):
            setattr(progress, name, getattr(progress, name) + getattr(counted, name))
    return sequences, episodes


def _one_update(gather: Callable[[int], tuple[list[list[Sample]], list[dict]]], learner: Learner,
                settings: TrainSettings, state: Progress, generator: torch.Generator, log: RunLog) -> None:
    """Collect (never past ``settings.steps`` ticks), update, log one row."""
    began, ticks_before = time.perf_counter(), state.ticks
    sequences, episodes = gather(settings.steps - state.ticks)
    left = max(0.0, 1.0 - state.ticks / settings.steps) if settings.anneal else 1.0
    for optimizer in (learner.actor_optimizer, learner.critic_optimizer):
        for group in optimizer.param_groups:
            group["lr"] = settings.lr * left
    # The imitation term falls linearly to 0 over its share of the run, then PPO alone goes on.
    share = settings.imitation_share * settings.steps
    imitation = settings.imitation * max(0.0, 1.0 - state.ticks / share) if share > 0 else 0.0
    # A fresh critic beside a trained actor (--init) first learns what the actor's play is worth.
    stats = update(learner, chunked(sequences, settings), settings, generator, settings.entropy * left, imitation,
                   actor_learns=state.updates >= settings.critic_warmup) if sequences else {}
    check_finite(learner.actor, learner.critic)
    state.updates += 1
    rate = (state.ticks - ticks_before) / max(time.perf_counter() - began, 1e-9)
    log.write(log_row(vars(state), episodes, stats, rate))
