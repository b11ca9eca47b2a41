"""What a controller may read of the world: a read-only snapshot of one tick.

Controllers decide from their observations and, where a classical planner needs more (the
D* Lite baseline's risk tests, an offline solver's problem), from this view; never from the
world's internals, so that the world can change inside without breaking them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scenario import Scenario

# Who yields in a pair at risk: "index", the higher index (the paper's fixed priority); "progress",
# the one nearer its goal, a tie to the higher index (PIBT's kind, read from progress_rank, which
# mappohr-n observes, so that an expert with it labels what the learner can tell apart).
PRIORITIES = ("index", "progress")


@dataclass(frozen=True)
class WorldView:
    """One tick of the world, as read-only arrays over the N agents in agent order."""

    tick: int
    tick_limit: int
    scenario: Scenario               # the case: map, footprint, connectivity, starts and goals
    start_headings: tuple[int, ...]
    cells: np.ndarray                # (N, 2) x, y
    headings: np.ndarray             # (N,)
    active: np.ndarray               # (N,) bool: still able to move
    replan_failed: np.ndarray        # (N,) bool: the last Replan found no path, no move since
    lookahead: int                   # n: guide nodes the risk probes cover
    at_cell: np.ndarray              # (N, N) uint64: bit k-1 set when i's guide node k meets j's cell
    at_next: np.ndarray              # (N, N) uint64: ... meets j's next guide node (j able to move)
    progress_rank: np.ndarray        # (N,) rank by distance left of the moving agents, 0 the farthest

    def __post_init__(self):
        for value in vars(self).values():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
