"""What an episode leaves behind: each agent's trajectory and the counters of its metrics.

The world's dynamics decide what happens and write it down tick by tick in arrays over the
agents (:meth:`World._record`); :attr:`World.records` turns them into one :class:`AgentRecord`
per agent for ``metrics`` (Added, Planning, Waiting) and the trajectories file (see
docs/model.md, "Metrics" and "File formats").
"""

from __future__ import annotations

from dataclasses import dataclass, field

ARRIVED = "arrived"  # the action recorded for an agent at its goal, from its arrival on


@dataclass
class AgentRecord:
    """One agent's trajectory and counters over an episode."""

    states: list[list[int]] = field(default_factory=list)  # [t, x, y, heading], one per tick from t = 0
    actions: list[str] = field(default_factory=list)       # executed from state t to state t + 1 (ARRIVED after)
    travelled: float = 0.0        # length of the cells moved through
    waiting: int = 0              # ticks before the final arrival without a change of cell
    arrival_tick: int | None = None
    replans: int = 0
    expansions: int = 0           # node expansions of every Replan
    replan_time: float = 0.0      # seconds spent replanning
    budget_hits: int = 0          # Replans that ran out of their expansion budget
