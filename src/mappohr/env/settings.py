"""Settings of the environment, with the paper's defaults (docs/model.md#controllers-and-their-settings).

Every value is a field; presets are constructors. ``EnvSettings()`` is MAPPOHR's setting:
guided actions, the full rule mask, the 60-decision cap, K = 1 and n = 20 (71 features for two
aircraft), the paper's rewards, collisions freeze the colliders.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

MODES = ("guided", "grid")
COLLISIONS = ("freeze", "end")
FEATURES = ("paper", "scale")  # the observation's: the paper's, or with what matters at scale
MAX_LOOKAHEAD = 64  # the risk probes of one pair of agents are the bits of one 64-bit word


@dataclass(frozen=True)
class RewardSettings:
    """Per-agent reward terms (docs/model.md#rewards); the team reward is their mean over the agents."""

    preset: str = "paper"        # "paper": -1/L per tick before arrival; "metric": -(Added + Waiting)
    arrival: float = 200.0       # R1, once on arrival
    collision: float = -100.0    # P2, once on a collision
    all_wait: float = -1.0       # rule reward: every unfinished agent Waits
    all_replan: float = -1.0     # rule reward: every unfinished agent Replans
    replan_against_move: float = -1.0  # rule reward: of two agents at risk, one Moves/Backs, the other Replans
    rule_rewards: bool = True    # MAPPOH and the grid variants train without them

    @staticmethod
    def paper() -> "RewardSettings":
        """The paper's rewards."""
        return RewardSettings()

    @staticmethod
    def metric() -> "RewardSettings":
        """Pays the negative of Added + Waiting, plus R1 and P2 (no rule rewards)."""
        return RewardSettings(preset="metric", rule_rewards=False)


DECISION_CAP = 60  # the paper's cap on an agent's decisions, with the rule mask only


@dataclass(frozen=True)
class EnvSettings:
    """Everything that shapes an episode; ``make_env(cases, **fields)`` sets them by name."""

    mode: str = "guided"            # "guided": Move, Wait, Back, Replan; "grid": 8 (or 4) moves and Wait
    rule_mask: bool = True          # rule steps 1 to 6 on top of validity (step 0, always on)
    decision_cap: int | None = DECISION_CAP  # per agent, only with the rule mask (None: no cap)
    k_nearest: int = 1              # K other agents in the observation
    features: str = "paper"         # "scale": priority inputs, guides that cross or moves' worth (docs/model.md#observation)
    lookahead: int = 20             # n steps along the guide path, and up and down
    reward: RewardSettings = field(default_factory=RewardSettings)
    collision: str = "freeze"       # "freeze": colliders stay as obstacles; "end": the episode stops
    tick_limit: int | None = None   # None: 3 x the longest guide path + 100
    replan_budget: int | None = None  # node expansions per Replan (None: no limit short of the graph)
    replan_time_cap: float = 3.0    # seconds: the paper's cap, a safety net only
    speed: float = 1.0              # v, cells per second: Planning = replanning seconds x v

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        if self.collision not in COLLISIONS:
            raise ValueError(f"collision must be one of {COLLISIONS}, got {self.collision!r}")
        if self.features not in FEATURES:
            raise ValueError(f"features must be one of {FEATURES}, got {self.features!r}")
        if self.k_nearest < 0 or not 1 <= self.lookahead <= MAX_LOOKAHEAD:
            raise ValueError(f"k_nearest must be >= 0 and lookahead from 1 to {MAX_LOOKAHEAD}")
        if isinstance(self.reward, dict):
            object.__setattr__(self, "reward", RewardSettings(**self.reward))

    @property
    def cap(self) -> int | None:
        """The decision cap in force: only with the rule mask."""
        return self.decision_cap if self.rule_mask else None

    def to_dict(self) -> dict:
        """Plain data, for checkpoints and results."""
        return asdict(self)
