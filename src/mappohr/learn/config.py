"""Training settings, presets and the paper's variants (``docs/model.md``, learning).

Variants differ in what the environment gives them and in the critic's input:

=========  ==========  =========  ============  ============  ==============================
variant    actions     rule mask  rule rewards  decision cap  critic input
=========  ==========  =========  ============  ============  ==============================
mappohr    guided      yes        yes           60            centralized
mappoh     guided      no         no            none          centralized
mappo      grid        no         no            none          centralized
ppohr      guided      yes        yes           60            own observation only
mappohr-n  guided      yes        yes           60            pooled: own, mean and max of
                                                              the others' (any N)
mappo-n    grid        no         no            none          pooled (any N)
=========  ==========  =========  ============  ============  ==============================

``mappohr-n`` and ``mappo-n`` observe K = 4 neighbours with the features for many agents
(docs/model.md#observation); their actors and critics do not depend on the number of agents,
so they train on cases of several agent counts at once. ``mappo-n`` is the policy for the
shield (``mappo-n-first``, ``mappo-n-shield``): it also sees what each grid move is worth on
the cost-to-go.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

from ..env.settings import DECISION_CAP
from ..env.view import PRIORITIES

REWARDS = ("paper", "metric")
MAX_ENVS = 64  # environments stepped together: each costs memory and a share of two CPU cores


class SettingError(ValueError):
    """One setting out of its range: ``field`` names it, the message says what is allowed."""

    def __init__(self, field: str, message: str):
        self.field, self.message = field, message
        super().__init__(f"{field}: {message}")


@dataclass(frozen=True)
class Bound:
    """The allowed values of a numeric setting: ``low <= x <= high`` (``low`` itself excluded
    when ``open_low``); always finite; integers for an int setting."""

    low: float
    high: float
    open_low: bool = False

    def text(self) -> str:
        """The range as a line says it: ``(0, 1]`` or ``[1, 64]``."""
        number = lambda x: f"{x:g}" if isinstance(x, float) else f"{x:,}".replace(",", "_")
        return f"{'(' if self.open_low else '['}{number(self.low)}, {number(self.high)}]"

    def problem(self, value, integer: bool) -> str | None:
        """What is wrong with ``value``, or None."""
        kind = "an integer" if integer else "a finite number"
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (integer and not isinstance(value, int)):
            return f"must be {kind} in {self.text()}, got {value!r}"
        if not math.isfinite(value) or value > self.high or value < self.low or (self.open_low and value == self.low):
            return f"must be {kind} in {self.text()}, got {value!r}"
        return None


def check_bounds(settings, bounds: dict[str, Bound]) -> None:
    """Every bounded field of a settings dataclass within its bound (None passes where the
    field's default is None): else :class:`SettingError` naming the field and its range."""
    for f in fields(settings):
        value = getattr(settings, f.name)
        if f.name not in bounds or (value is None and f.default is None):
            continue
        integer = f.type in ("int", "int | None", int)
        message = bounds[f.name].problem(value, integer)
        if message:
            raise SettingError(f.name, message)


def check_choice(field: str, value, choices: tuple) -> None:
    """``value`` is one of ``choices``, else :class:`SettingError`."""
    if value not in choices:
        raise SettingError(field, f"must be one of {', '.join(map(str, choices))}, got {value!r}")


# The ranges shared by both learners' settings.
COMMON_BOUNDS = {
    "steps": Bound(0, 10**10), "seed": Bound(0, 2**32 - 1), "num_envs": Bound(1, MAX_ENVS),
    "lr": Bound(0.0, 1.0, open_low=True), "gamma": Bound(0.0, 1.0, open_low=True),
    "hidden": Bound(1, 4096), "max_grad_norm": Bound(0.0, 1e6, open_low=True),
    "save_every": Bound(1, 10**9), "save_seconds": Bound(0.0, 86_400.0, open_low=True),
    "tick_limit": Bound(1, 10**6),
}


@dataclass(frozen=True)
class Variant:
    """What the environment gives a learner and what its critic sees: one row of the table above."""

    mode: str           # "guided": Move, Wait, Back, Replan; "grid": the moves and Wait
    rules: bool         # the rule mask, the rule rewards and the decision cap
    centralized: bool   # the critic sees every agent; else only its own agent's observation
    help: str           # one line for --help
    pooled: bool = False     # the critic sees the others pooled (mean, max), not one after the other
    k_nearest: int = 1       # K neighbours observed
    features: str = "paper"  # the observation's features ("scale": for many agents)

    def env_settings(self, reward: str = "paper", tick_limit: int | None = None) -> dict:
        """The ``make_env`` fields this variant trains and is evaluated under."""
        return {
            "mode": self.mode,
            "rule_mask": self.rules,
            "decision_cap": DECISION_CAP if self.rules else None,
            "reward": {"preset": reward, "rule_rewards": self.rules and reward == "paper"},
            "tick_limit": tick_limit,
            "k_nearest": self.k_nearest,
            "features": self.features,
        }


# MAPPO's variants: adding one here makes it a learner (mappohr train --algo) and a controller.
VARIANTS = {
    "mappohr": Variant("guided", True, True, "the paper's method: MAPPO on the guide path with the rule mask "
                                             "and rule rewards"),
    "mappoh": Variant("guided", False, True, "MAPPOHR without the rules: validity mask only, no rule rewards"),
    "mappo": Variant("grid", False, True, "plain MAPPO: grid moves, validity mask only, no guide path"),
    "ppohr": Variant("guided", True, False, "MAPPOHR with independent critics (each sees its own agent only)"),
    "mappohr-n": Variant("guided", True, True, "MAPPOHR for any number of agents: K = 4 neighbours, priority "
                                               "inputs, a pooled critic; trains across agent counts",
                         pooled=True, k_nearest=4, features="scale"),
    "mappo-n": Variant("grid", False, True, "plain MAPPO for any number of agents: grid moves, K = 4 neighbours, "
                                            "priority inputs and each move's worth, a pooled critic (the shield's "
                                            "policy)", pooled=True, k_nearest=4, features="scale"),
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
    save_seconds: float = 60.0      # a checkpoint after the first update this long after the last one
    imitation: float = 0.0          # DAgger: weight of the cross-entropy to D* Lite's actions at the start
    imitation_share: float = 0.5    # of the run over which that weight falls linearly to 0
    expert_priority: str = "index"  # who yields in the expert's pairs at risk (env.view.PRIORITIES)
    # The shield in the loop (grid learners): each agent's sampled action is its first choice,
    # pibt's step makes the joint move the world plays; PPO learns from what followed.
    shield: bool = False
    init: str | None = None         # a checkpoint whose actor starts the run (a clone: mappohr clone)
    critic_warmup: int = 0          # updates at the start in which only the critic learns
    workers: int = 1                # rollout processes (1: in this process); the updates run here
    cluster: str | None = None      # a Dask scheduler address: the rollouts run on its workers instead

    BOUNDS = {**COMMON_BOUNDS, "ticks_per_update": Bound(1, 10**7), "gae_lambda": Bound(0.0, 1.0),
              "clip": Bound(0.0, 1.0, open_low=True), "value_clip": Bound(0.0, 1e3, open_low=True),
              "epochs": Bound(1, 1000), "minibatches": Bound(1, 10**5), "chunk_length": Bound(1, 10**5),
              "entropy": Bound(0.0, 10.0), "huber_delta": Bound(0.0, 1e6, open_low=True),
              "imitation": Bound(0.0, 100.0), "imitation_share": Bound(0.0, 1.0), "workers": Bound(1, MAX_ENVS),
              "critic_warmup": Bound(0, 10**6)}

    def __post_init__(self):
        check_choice("algo", self.algo, ALGOS)
        check_choice("preset", self.preset, PRESETS)
        check_choice("optimizer", self.optimizer, ("adam", "rmsprop"))
        check_choice("reward", self.reward, REWARDS)
        check_choice("anneal", self.anneal, (False, True))
        check_choice("expert_priority", self.expert_priority, PRIORITIES)
        check_choice("shield", self.shield, (False, True))
        if self.shield and VARIANTS[self.algo].mode != "grid":
            raise SettingError("shield", f"{self.algo} acts along guide paths: the shield takes grid moves "
                                         f"({', '.join(n for n, v in VARIANTS.items() if v.mode == 'grid')})")
        check_bounds(self, self.BOUNDS)
        if self.workers > self.num_envs:
            raise SettingError("workers", f"at most num_envs ({self.num_envs}): each worker plays environments "
                                          f"of its own, got {self.workers}")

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
        check_known(TrainSettings, overrides)
        return replace(base, **{k: v for k, v in overrides.items() if v is not None})

    def env_settings(self) -> dict:
        """The environment settings of this variant (``make_env`` fields)."""
        return env_settings(self.algo, self.reward, self.tick_limit)

    @property
    def centralized(self) -> bool:
        """Whether the critic sees every agent (all but PPOHR)."""
        return VARIANTS[self.algo].centralized

    @property
    def pooled(self) -> bool:
        """Whether the critic sees the others pooled, for any number of agents (mappohr-n)."""
        return VARIANTS[self.algo].pooled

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
    save_seconds: float = 60.0   # a checkpoint at the first log row this long after the last one

    # The buffer's bound keeps it within a few gigabytes for a few agents.
    BOUNDS = {**COMMON_BOUNDS, "buffer": Bound(1, 2_000_000), "batch": Bound(1, 65_536),
              "tau": Bound(0.0, 1.0, open_low=True), "warmup": Bound(0, 10**9), "update_every": Bound(1, 10**6),
              "updates_per_round": Bound(1, 10_000), "temperature": Bound(0.0, 100.0, open_low=True),
              "logit_penalty": Bound(0.0, 100.0), "log_every": Bound(1, 10**9)}

    def __post_init__(self):
        check_choice("algo", self.algo, ("maddpg",))
        check_choice("preset", self.preset, ("fast",))
        check_choice("reward", self.reward, REWARDS)
        check_bounds(self, self.BOUNDS)

    @staticmethod
    def preset_settings(preset: str = "fast", **overrides) -> "MADDPGSettings":
        """The ``fast`` preset with ``overrides`` (None leaves a default)."""
        check_known(MADDPGSettings, overrides)
        return MADDPGSettings(preset=preset, **{k: v for k, v in overrides.items() if v is not None})

    def env_settings(self) -> dict:
        """Grid actions, validity only, no rule rewards."""
        return MADDPG_VARIANT.env_settings(self.reward, self.tick_limit)

    def to_dict(self) -> dict:
        """Plain data, for checkpoints."""
        return asdict(self)


@dataclass(frozen=True)
class CloneSettings:
    """Behaviour cloning's settings."""

    epochs: int = 30
    lr: float = 1e-3
    hidden: int = 128         # the actor's width (MAPPO's default)
    chunk_length: int = 16    # ticks per training sequence
    batch: int = 64           # sequences per gradient step
    held_out: float = 0.2     # share of the episodes kept for validation (at least one)
    seed: int = 0


def check_known(kind, overrides: dict) -> None:
    """Every override names a field of the settings dataclass ``kind``."""
    known = {f.name for f in fields(kind)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise SettingError(unknown[0], f"not a setting of {kind.__name__} (known: {', '.join(sorted(known))})")


def parse_value(kind, field: str, text: str):
    """The value of ``--set field=text`` for the settings dataclass ``kind``, by the field's type."""
    types = {f.name: f.type for f in fields(kind)}
    if field not in types:
        check_known(kind, {field: None})
    wanted = types[field]
    if wanted in ("int | None", "str | None") and text.lower() == "none":
        return None
    try:
        if wanted in ("int", "int | None"):
            return int(text)
        if wanted == "float":
            return float(text)
    except ValueError:
        raise SettingError(field, f"must be {'an integer' if 'int' in wanted else 'a number'}, got {text!r}") from None
    if wanted == "bool":
        if text.lower() not in ("true", "false", "1", "0"):
            raise SettingError(field, f"must be true or false, got {text!r}")
        return text.lower() in ("true", "1")
    return text
