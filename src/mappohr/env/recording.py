"""What an episode leaves behind: each agent's trajectory and the counters of its metrics.

The world's dynamics decide what happens; an :class:`AgentRecord` only writes it down, tick by
tick, for ``metrics`` (Added, Planning, Waiting) and the trajectories file (see docs/model.md,
"Metrics" and "File formats").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

Cell = tuple[int, int]


@dataclass
class AgentRecord:
    """One agent's trajectory and counters over an episode."""

    states: list[list[int]] = field(default_factory=list)  # [t, x, y, heading], one per tick from t = 0
    actions: list[str] = field(default_factory=list)       # executed from state t to state t + 1
    travelled: float = 0.0        # length of the cells moved through
    waiting: int = 0              # ticks before the final arrival without a change of cell
    arrival_tick: int | None = None
    replans: int = 0
    expansions: int = 0           # node expansions of every Replan
    replan_time: float = 0.0      # seconds spent replanning
    budget_hits: int = 0          # Replans that ran out of their expansion budget

    @classmethod
    def starting(cls, cell: Cell, heading: int, arrived: bool) -> "AgentRecord":
        """The record of an agent at its start (arrived when it starts on its goal)."""
        return cls(states=[[0, cell[0], cell[1], heading]], arrival_tick=0 if arrived else None)

    def tick(self, t: int, before: Cell, cell: Cell, heading: int, action: str, arrived_before: bool) -> None:
        """Write down tick ``t``'s outcome: where the agent is now and what it executed."""
        self.travelled += math.dist(before, cell)
        if not arrived_before and cell == before:
            self.waiting += 1
        self.states.append([t, cell[0], cell[1], heading])
        self.actions.append(action)

    def replanned(self, expansions: int, seconds: float, budget_hit: bool) -> None:
        """Count one Replan."""
        self.replans += 1
        self.expansions += expansions
        self.replan_time += seconds
        self.budget_hits += budget_hit
