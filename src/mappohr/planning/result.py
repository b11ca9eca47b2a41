"""What a search returns."""

from __future__ import annotations

from dataclasses import dataclass

Cell = tuple[int, int]

OK, NO_PATH, BUDGET = "ok", "no path", "budget"


@dataclass(frozen=True)
class PlanResult:
    """A planned path, or why there is none.

    ``status`` is ``"ok"``, ``"no path"`` (the goal cannot be reached) or ``"budget"`` (the
    node-expansion budget ran out first); ``path`` is empty unless ok. ``time_s`` is the
    search alone, not the set-up of the graph.
    """

    path: tuple[Cell, ...]
    length: float
    expansions: int
    time_s: float
    status: str = OK

    @property
    def found(self) -> bool:
        """Whether a path was found."""
        return self.status == OK
