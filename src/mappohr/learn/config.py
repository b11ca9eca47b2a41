"""Training settings, presets and the paper's variants (``docs/model.md``, learning).

Variants differ in what the environment gives them and in the critic's input:

=========  ==========  =========  ============  ============  =======================
variant    actions     rule mask  rule rewards  decision cap  critic input
=========  ==========  =========  ============  ============  =======================
mappohr    guided      yes        yes           60            centralized
mappoh     guided      no         no            none          centralized
mappo      grid        no         no            none          centralized
ppohr      guided      yes        yes           60            own observation only
=========  ==========  =========  ============  ============  =======================
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace

DECISION_CAP = 60  # the paper's cap on an agent's decisions, with the rule mask only


@dataclass(frozen=True)
class Variant:
    """What the environment gives a learner and what its critic sees: one row of the table above."""

    mode: str           # "guided": Move, Wait, Back, Replan; "grid": the moves and Wait
    rules: bool         # the rule mask, the rule rewards and the decision cap
    centralized: bool   # the critic sees every agent; else only its own agent's observation
    help: str           # one line for --help

    def env_settings(self, reward: str = "paper", tick_limit: int | None = None) -> dict:
        """The ``make_env`` fields this variant trains and is evaluated under."""
        return {
            "mode": self.mode,
            "rule_mask": self.rules,
            "decision_cap": DECISION_CAP if self.rules else None,
            "reward": {"preset": reward, "rule_rewards": self.rules and reward == "paper"},
            "tick_limit": tick_limit,
        }


# MAPPO's variants: adding one here makes it a learner (mappohr train --algo) and a controller.
VARIANTS = {
    "mappohr": Variant("guided", True, True, "the paper's method: MAPPO on the guide path with the rule mask "
                                             "and rule rewards"),
    "mappoh": Variant("guided", False, True, "MAPPOHR without the rules: validity mask only, no rule rewards"),
    "mappo": Variant("grid", False, True, "plain MAPPO: grid moves, validity mask only, no guide path"),
    "ppohr": Variant("guided", True, False, "MAPPOHR with independent critics (each sees its own agent only)"),
}
ALGOS = tuple(VARIANTS)
PRESETS = ("fast", "paper")  # the first is the default
# MADDPG's environment: grid moves and Wait, validity only (the paper's comparison learner).
MADDPG_VARIANT = Variant("grid", False, True, "MADDPG (Lowe et al. 2017): grid moves, Gumbel-softmax actors, "
                                              "centralized critics")


@dataclass(frozen=True)
class TrainSettings:
    """Every hyper-parameter of the learner; defaults are the ``fast`` preset's."""

    algo: str = "mappohr"
    preset: str = "fast"
    steps: int = 300_000            # environment ticks, summed over the environments
    seed: int = 0
    num_envs: int = 8               # environments stepped together, batched inference
    ticks_per_update: int = 4096    # whole episodes are collected until at least this many ticks
    optimizer: str = "adam"         # "adam" or "rmsprop"
    lr: float = 5e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip: float = 0.2               # PPO ratio clip
    value_clip: float = 0.2
    epochs: int = 5
    minibatches: int = 2
    chunk_length: int = 10          # recurrent training chunks, in decisions
    entropy: float = 0.01
    anneal: bool = False            # learning rate and entropy bonus fall linearly to 0 over the run
    huber_delta: float = 10.0
    max_grad_norm: float = 10.0
    hidden: int = 128
    save_every: int = 10            # updates between checkpoints
    tick_limit: int | None = None   # None: the environment's default
    reward: str = "paper"           # "paper" or "metric" (docs/model.md#rewards)

    def __post_init__(self):
        if self.algo not in ALGOS:
            raise ValueError(f"unknown algorithm {self.algo!r}: expected one of {', '.join(ALGOS)}")
        if self.preset not in PRESETS:
            raise ValueError(f"unknown preset {self.preset!r}: expected one of {', '.join(PRESETS)}")
        if self.optimizer not in ("adam", "rmsprop"):
            raise ValueError(f"optimizer must be adam or rmsprop, got {self.optimizer!r}")
        if self.chunk_length < 1 or self.minibatches < 1 or self.num_envs < 1:
            raise ValueError("chunk_length, minibatches and num_envs must be at least 1")

    @staticmethod
    def preset_settings(preset: str, **overrides) -> "TrainSettings":
        """``paper``: the paper's values (clip 0.1, RMSprop, lr 1e-5, 1e5 ticks); ``fast``:
        what learns on two CPU cores (Adam, lr 5e-4, clip 0.2, 3e5 ticks, 8 environments)."""
        if preset == "paper":
            base = TrainSettings(preset="paper", steps=100_000, optimizer="rmsprop", lr=1e-5, clip=0.1,
                                 num_envs=1, ticks_per_update=2048, epochs=15, minibatches=1)
        elif preset == "fast":
            base = TrainSettings(preset="fast")
        else:
            raise ValueError(f"unknown preset {preset!r}: expected one of {', '.join(PRESETS)}")
        known = {f.name for f in fields(TrainSettings)}
        unknown = set(overrides) - known
        if unknown:
            raise ValueError(f"unknown training settings: {sorted(unknown)}")
        return replace(base, **{k: v for k, v in overrides.items() if v is not None})

    def env_settings(self) -> dict:
        """The environment settings of this variant (``make_env`` fields)."""
        return env_settings(self.algo, self.reward, self.tick_limit)

    @property
    def centralized(self) -> bool:
        """Whether the critic sees every agent (all but PPOHR)."""
        return VARIANTS[self.algo].centralized

    def to_dict(self) -> dict:
        """Plain data, for checkpoints."""
        return asdict(self)


def env_settings(algo: str, reward: str = "paper", tick_limit: int | None = None) -> dict:
    """The environment a MAPPO variant trains and is evaluated in."""
    return VARIANTS[algo].env_settings(reward, tick_limit)


@dataclass(frozen=True)
class MADDPGSettings:
    """The hyper-parameters of MADDPG (Lowe et al.'s values where they apply); one preset, ``fast``."""

    algo: str = "maddpg"
    preset: str = "fast"
    steps: int = 300_000
    seed: int = 0
    num_envs: int = 4
    buffer: int = 200_000
    batch: int = 512
    lr: float = 1e-3
    gamma: float = 0.99
    tau: float = 0.01
    hidden: int = 128
    warmup: int = 2_000          # uniformly random actions for the first ticks; learning waits for this many transitions
    update_every: int = 64       # ticks between two rounds of updates
    updates_per_round: int = 4
    temperature: float = 1.0     # Gumbel-softmax
    logit_penalty: float = 1e-3  # keeps the actor's logits small, as in the original
    max_grad_norm: float = 0.5
    log_every: int = 4096        # ticks between two log rows
    save_every: int = 10         # log rows between two checkpoints
    reward: str = "paper"
    tick_limit: int | None = None

    def __post_init__(self):
        if self.algo != "maddpg":
            raise ValueError(f"MADDPGSettings are for maddpg, not {self.algo!r}")
        if self.preset != "fast":
            raise ValueError(f"maddpg has one preset, fast (not {self.preset!r})")
        if min(self.num_envs, self.batch, self.buffer, self.update_every, self.updates_per_round) < 1:
            raise ValueError("num_envs, batch, buffer, update_every and updates_per_round must be at least 1")

    @staticmethod
    def preset_settings(preset: str = "fast", **overrides) -> "MADDPGSettings":
        """The ``fast`` preset with ``overrides`` (None leaves a default)."""
        known = {f.name for f in fields(MADDPGSettings)}
        unknown = set(overrides) - known
        if unknown:
            raise ValueError(f"unknown MADDPG settings: {sorted(unknown)}")
        return MADDPGSettings(preset=preset, **{k: v for k, v in overrides.items() if v is not None})

    def env_settings(self) -> dict:
        """Grid actions, validity only, no rule rewards."""
        return MADDPG_VARIANT.env_settings(self.reward, self.tick_limit)

    def to_dict(self) -> dict:
        """Plain data, for checkpoints."""
        return asdict(self)
