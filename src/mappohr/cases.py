"""Case generation: scenarios whose guide paths conflict, at a chosen rate (the paper's 0.9).

A case *conflicts* when, every agent following its own guide path one cell per tick (and
staying at its goal after arrival), two agents collide at the end of some tick (the grid test
of docs/model.md#collision-model, at the headings of their last steps) or swap cells. Guide paths come from the same
A* as everywhere else, so the tie-breaking agrees with what the environment will follow.

Starts and goals are drawn where the footprint can move, pairwise clear of each other at
every heading (every start and goal against every other one), with guide paths of at least
``min_length`` cells. The start heading is written into each file: the direction of the
guide path's first step.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from .errors import InputError
from .geometry import DIRECTIONS, Footprint, heading_of
from .maps import GridMap
from .planning import guide_paths, scenario_graph, start_heading
from .planning.graph import MoveGraph, shifted
from .scenario import AgentSpec, Scenario, save_scenario

Cell = tuple[int, int]


@dataclass(frozen=True)
class Conflict:
    """The first conflict of guide-following: at the end of ``tick``, agents i and j."""

    tick: int
    i: int
    j: int
    kind: str  # "collision" or "swap"


def follow(path: Sequence[Cell], heading: int, tick: int) -> tuple[Cell, int]:
    """Cell and heading at ``tick`` of an agent that follows ``path`` one cell per tick."""
    if tick >= len(path):
        tick = len(path) - 1
    if tick == 0:
        return path[0], heading
    (x0, y0), (x1, y1) = path[tick - 1], path[tick]
    return path[tick], heading_of(x1 - x0, y1 - y0)


def first_conflict(scenario: Scenario, paths: Sequence[Sequence[Cell]]) -> Conflict | None:
    """The first conflict when every agent follows its path one cell per tick, or None."""
    model = scenario.collision
    headings = [start_heading(agent, path) for agent, path in zip(scenario.agents, paths)]
    horizon = max(len(p) for p in paths)
    previous = None
    for tick in range(horizon):
        now = [follow(p, h, tick) for p, h in zip(paths, headings)]
        for i in range(len(now)):
            for j in range(i + 1, len(now)):
                (a, ha), (b, hb) = now[i], now[j]
                if model.agents_collide(a, ha, b, hb):
                    return Conflict(tick, i, j, "collision")
                if previous and previous[i][0] == b and previous[j][0] == a and a != b:
                    return Conflict(tick, i, j, "swap")
        previous = now
    return None


def _movable_cells(graph: MoveGraph) -> np.ndarray:
    """Cells with at least one move out and one move in: candidates for starts and goals."""
    edges = graph.static_edges
    out_ok = edges.any(axis=2)
    in_ok = np.zeros_like(out_ok)
    for h, (dx, dy) in enumerate(DIRECTIONS):  # v has a move in along h when edges[v - step, h]
        in_ok |= shifted(edges[:, :, h], -dx, -dy)
    ys, xs = np.nonzero(out_ok & in_ok)
    return np.stack([xs, ys], axis=1)


def _endpoints_clear(scenario: Scenario) -> bool:
    """Every start and goal clear of every other agent's start and goal, at every fitting heading."""
    model = scenario.collision
    points = [(i, cell) for i, a in enumerate(scenario.agents) for cell in (a.start, a.goal)]
    fitting = {cell: [h for h in range(8) if model.admissible(*cell, h)] for _, cell in points}
    for m, (i, a) in enumerate(points):
        for j, b in points[m + 1:]:
            if i != j and any(model.agents_collide(a, ha, b, hb) for ha in fitting[a] for hb in fitting[b]):
                return False
    return True


def generate_cases(grid: GridMap, agents: int, count: int, conflict_rate: float, seed: int,
                   footprint: Footprint | None = None, safety_distance: float = 1.0, connectivity: int = 8,
                   min_length: int = 30, max_attempts: int | None = None) -> list[Scenario]:
    """``count`` scenarios of which ``round(conflict_rate * count)`` conflict, reproducibly by seed."""
    if not 0.0 <= conflict_rate <= 1.0:
        raise InputError.one("--conflict-rate", "", f"expected a fraction in [0, 1], got {conflict_rate}")
    if agents < 1 or count < 1:
        raise InputError.one("--agents/--count", "", "expected at least one agent and one case")
    footprint = footprint or Footprint.preset("aircraft")
    rng = np.random.default_rng(seed)
    wanted = {True: round(conflict_rate * count), False: count - round(conflict_rate * count)}
    digits = max(2, len(str(count - 1)))
    probe = Scenario("probe", grid, (AgentSpec((0, 0), (0, 0)),), footprint, safety_distance, connectivity)
    cells = _movable_cells(scenario_graph(probe))
    if len(cells) < 2 * agents:
        raise InputError.one(grid.path or grid.name, "map", "the footprint cannot move at enough cells for the agents")
    cases: list[Scenario] = []
    attempts, max_attempts = 0, max_attempts or 500 * count
    while len(cases) < count:
        attempts += 1
        if attempts > max_attempts:
            raise InputError.one("cases generate", "", f"made {len(cases)} of {count} cases in {max_attempts} attempts "
                                 f"(conflicting still wanted: {wanted[True]}, conflict-free: {wanted[False]}); "
                                 "try another rate, more room or fewer agents")
        picks = cells[rng.choice(len(cells), size=2 * agents, replace=False)]
        specs = tuple(AgentSpec(tuple(map(int, picks[2 * i])), tuple(map(int, picks[2 * i + 1]))) for i in range(agents))
        candidate = Scenario("candidate", grid, specs, footprint, safety_distance, connectivity)
        if not _endpoints_clear(candidate):
            continue
        guides = guide_paths(candidate)
        if not all(g.found and len(g.path) >= min_length for g in guides):
            continue
        conflicts = first_conflict(candidate, [g.path for g in guides]) is not None
        if wanted[conflicts] == 0:
            continue
        wanted[conflicts] -= 1
        with_headings = tuple(AgentSpec(a.start, a.goal, start_heading(a, g.path)) for a, g in zip(specs, guides))
        name = f"case-{len(cases):0{digits}d}"
        cases.append(Scenario(name, grid, with_headings, footprint, safety_distance, connectivity))
    return cases


def conflict_rate(scenarios: Sequence[Scenario]) -> float:
    """The measured fraction of scenarios whose guide paths conflict."""
    if not scenarios:
        return math.nan
    return sum(first_conflict(s, [g.path for g in guide_paths(s)]) is not None for s in scenarios) / len(scenarios)


def write_cases(scenarios: Sequence[Scenario], folder: str | os.PathLike) -> list[Path]:
    """Write each scenario as ``<name>.toml`` in ``folder`` (atomically, file by file)."""
    folder = Path(folder)
    return [save_scenario(s, folder / f"{s.name}.toml") for s in scenarios]
