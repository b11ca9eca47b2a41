"""Training settings, presets and the paper's variants (SPEC 8).

Variants differ in what the environment gives them and in the critic's input:

=========  ==========  =========  ============  ============  =======================
variant    actions     rule mask  rule rewards  decision cap  critic input
=========  ==========  =========  ============  ============  =======================
mappohr    guided      yes        yes           60            centralized (SPEC 8)
mappoh     guided      no         no            none          centralized
mappo      grid        no         no            none          centralized
ppohr      guided      yes        yes           60            own observation only
=========  ==========  =========  ============  ============  =======================
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace

ALGOS = ("mappohr", "mappoh", "mappo", "ppohr")
PRESETS = ("paper", "fast")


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
    reward: str = "paper"           # "paper" or "metric" (SPEC 7)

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
        return self.algo != "ppohr"

    def to_dict(self) -> dict:
        """Plain data, for checkpoints."""
        return asdict(self)


def env_settings(algo: str, reward: str = "paper", tick_limit: int | None = None) -> dict:
    """The environment each variant trains and is evaluated in (SPEC 6's table)."""
    rules = algo in ("mappohr", "ppohr")
    return {
        "mode": "grid" if algo == "mappo" else "guided",
        "rule_mask": rules,
        "decision_cap": 60 if rules else None,
        "reward": {"preset": reward, "rule_rewards": rules and reward == "paper"},
        "tick_limit": tick_limit,
    }
