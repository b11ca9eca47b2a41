"""Case generation: many agents placed one at a time, well-formed, with a chosen rate of
conflicting guide paths (the paper's 0.9) or, in dense mode, as many conflicts as come.

A case *conflicts* when, every agent following its own guide path one cell per tick (and
staying at its goal after arrival), two agents collide at the end of some tick (the grid test
of docs/model.md#collision-model, at the headings of their last steps) or swap cells. Guide paths come from the same
A* as everywhere else, so the tie-breaking agrees with what the environment will follow.

Agents are placed one at a time, each from what the earlier ones leave free, so that 16 or 32
aircraft fit where drawing all 2N endpoints at once almost never succeeds:

- a goal, then a start, each where the footprint can move and clear of every earlier agent's
  start and goal at every heading that fits there (both ends of the grid test);
- a start at least ``min_length`` moves from the goal, so every guide path has at least that
  many cells;
- *well-formed* (the default, as real airports are): an agent parks at its goal for good, so
  every agent must keep a path from its start to its goal around every other agent's goal,
  parked at any heading that fits there. On one-lane taxiway networks a goal on a bridge of
  the network would otherwise make a case unsolvable. Starts are not obstacles: the agents
  there leave.

A case is the first attempt in which all agents found a place; an agent that finds none
within ``tries`` draws ends the attempt. With many agents almost every case conflicts, so
``conflict_rate=None`` (dense mode) keeps every case; otherwise a case is kept only while its
kind (conflicting or not) is still wanted. The start heading is written into each file: the
direction of the guide path's first step.

A mixed fleet (``fleet``: each agent's footprint and safety distance) is placed as if every
agent were of its largest kind (the most cells at heading 0 with its distance), which leaves
room for the smaller ones; each case is then checked with every agent's own kind (where it
stands at its places, its guide path, the placement checks), and an attempt that fails them is
drawn again.
"""

from __future__ import annotations

import functools
import math
import os
from collections import Counter
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Sequence

import numba
import numpy as np

from .errors import InputError
from .files import replace_together
from .geometry import DIRECTIONS, STEPS, Footprint, collision_model, heading_of, pair_collisions
from .maps import GridMap
from .maps.places import load_places, places_path
from .planning import guide_paths, scenario_graph, start_heading
from .planning.graph import MoveGraph, move_edges, shifted
from .scenario import AgentSpec, Scenario, standing_cell

Cell = tuple[int, int]
MOVEMENTS = ("departures", "arrivals")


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
    """The first conflict when every agent follows its path one cell per tick, or None.
    Ties within a tick go to the first pair (i, j) in order, a collision before a swap."""
    table = scenario.pair_table()
    kind8 = 8 * np.array(scenario.agent_kinds, np.int64)
    headings = [start_heading(agent, path) for agent, path in zip(scenario.agents, paths)]
    upper = np.triu(np.ones((len(paths), len(paths)), bool), k=1)
    previous = None
    for tick in range(max(len(p) for p in paths)):
        now = [follow(p, h, tick) for p, h in zip(paths, headings)]
        cells = np.array([c for c, _ in now])
        collide = pair_collisions(table, cells, kind8 + np.array([h for _, h in now])) & upper
        swap = np.zeros_like(collide)
        if previous is not None:  # i is where j was and j where i was, and they moved
            swap = ((cells[:, None] == previous[None, :]).all(-1) & (previous[:, None] == cells[None, :]).all(-1)
                    & ~(cells[:, None] == cells[None, :]).all(-1) & upper)
        if (collide | swap).any():
            i, j = np.argwhere(collide | swap)[0]
            return Conflict(tick, int(i), int(j), "collision" if collide[i, j] else "swap")
        previous = cells
    return None


@numba.njit(cache=True)
def _breadth_first(edges, width, source, target, reverse):
    """Hop counts (-1: unreached) and parents of a breadth-first search over ``edges``
    (node-major (H*W, 8)), from ``source`` along the moves or against them (``reverse``);
    it stops once ``target`` is reached (-1: search everything)."""
    nodes = edges.shape[0]
    height = nodes // width
    hops = np.full(nodes, -1, np.int64)
    parent = np.full(nodes, -1, np.int64)
    queue = np.empty(nodes, np.int64)
    queue[0], hops[source], head, tail = source, 0, 0, 1
    while head < tail:
        u = queue[head]
        head += 1
        if u == target:
            break
        x, y = u % width, u // width
        for k in range(8):
            dx, dy = STEPS[k, 0], STEPS[k, 1]
            if reverse:
                px, py = x - dx, y - dy
                if not (0 <= px < width and 0 <= py < height):
                    continue
                v = py * width + px
                if not edges[v, k]:
                    continue
            else:
                if not edges[u, k]:
                    continue
                v = (y + dy) * width + x + dx
            if hops[v] < 0:
                hops[v], parent[v] = hops[u] + 1, u
                queue[tail] = v
                tail += 1
    return hops, parent


@dataclass
class GenerationReport:
    """What :func:`generate_cases` made and why it stopped."""

    wanted: int
    agents: int
    made: int = 0
    attempts: int = 0
    best: int = 0  # most agents placed in one attempt
    failures: Counter = field(default_factory=Counter)  # why attempts ended

    def describe(self) -> str:
        """What was made, in one line."""
        text = f"made {self.made} of {self.wanted} cases of {self.agents} agents in {self.attempts} attempts"
        if self.failures:
            why = ", ".join(f"{n} {reason}" for reason, n in self.failures.most_common())
            text += f"; attempts that failed: {why}"
        if self.best < self.agents:
            text += f"; at most {self.best} agents placed in one attempt"
        return text


class _Placement:
    """The agents placed so far in one attempt, and what they leave free.

    ``regions[j][h]`` is where a footprint at heading h collides with agent j's goal parked at
    any heading that fits there; ``taken[h]`` the same for every earlier start and goal."""

    def __init__(self, graph: MoveGraph, movable: np.ndarray, fits: np.ndarray):
        self.graph, self.movable, self.fits = graph, movable, fits
        self.taken = np.zeros_like(fits)
        self.goal_cover = np.zeros(fits.shape, np.int16)
        self.agents: list[tuple[Cell, Cell]] = []
        self.regions: list[np.ndarray] = []
        self.witnesses: list[np.ndarray] = []  # per agent, a path (node list) around the others' goals
        self._regions: dict[Cell, np.ndarray] = {}

    def region(self, cell: Cell) -> np.ndarray:
        """(8, H, W): where a footprint at each heading collides with one parked at ``cell``."""
        if cell not in self._regions:
            x, y = cell
            self._regions[cell] = self.graph.blocked_by([(x, y, h) for h in range(8) if self.fits[h, y, x]])
        return self._regions[cell]

    def free(self, allowed: np.ndarray | None = None) -> np.ndarray:
        """(H, W): cells where an endpoint may go (movable, or ``allowed``), clear of the earlier
        ones at every fitting heading."""
        return (self.movable if allowed is None else allowed) & ~(self.taken & self.fits).any(axis=0)

    def path_around(self, start: Cell, goal: Cell, blocked: np.ndarray) -> np.ndarray | None:
        """A path (nodes y * W + x) from start to goal with ``blocked`` (8, H, W) as obstacles, or None."""
        height, width = self.graph.shape
        edges = move_edges(self.fits & ~blocked, self.graph.connectivity).reshape(-1, 8)
        edges.flags.writeable = False  # read-only like the graph's own edges: one compiled _breadth_first
        source, target = start[1] * width + start[0], goal[1] * width + goal[0]
        hops, parent = _breadth_first(edges, width, source, target, False)
        if hops[target] < 0:
            return None
        path = [target]
        while path[-1] != source:
            path.append(parent[path[-1]])
        return np.array(path[::-1], np.int64)

    def crosses(self, path: np.ndarray, region: np.ndarray) -> bool:
        """Whether a move of ``path`` touches ``region`` at its heading (the move rule's cells)."""
        width = self.graph.shape[1]
        xs, ys = path % width, path // width
        dx, dy = np.diff(xs), np.diff(ys)
        h = np.array([heading_of(int(a), int(b)) for a, b in zip(dx, dy)], np.int64)
        x0, y0 = xs[:-1], ys[:-1]
        return bool(region[h, y0, x0].any() or region[h, y0 + dy, x0 + dx].any()
                    or region[h, y0, x0 + dx].any() or region[h, y0 + dy, x0].any())

    def add(self, start: Cell, goal: Cell, well_formed: bool) -> str | None:
        """Place an agent, or say why not (nothing changes then)."""
        region = self.region(goal)
        own, repaired = np.empty(0, np.int64), {}
        if well_formed:
            own = self.path_around(start, goal, self.goal_cover > 0)
            if own is None:
                return "cut off by an earlier goal"
            for j, ((s, g), path) in enumerate(zip(self.agents, self.witnesses)):
                if self.crosses(path, region):  # its path so far runs through the new goal: find another
                    repaired[j] = self.path_around(s, g, (self.goal_cover - self.regions[j] + region) > 0)
                    if repaired[j] is None:
                        return "its goal cuts an earlier agent off"
        self.witnesses = [repaired.get(j, path) for j, path in enumerate(self.witnesses)]
        self._commit(start, goal, region, own)
        return None

    def _commit(self, start: Cell, goal: Cell, region: np.ndarray, witness: np.ndarray) -> None:
        self.agents.append((start, goal))
        self.regions.append(region)
        self.witnesses.append(witness)
        self.goal_cover += region
        self.taken |= region | self.region(start)


@dataclass
class Movements:
    """Where the agents of departures (a gate or stand to a runway entry) or arrivals (a runway
    exit to a gate or stand) start and end: cells of the map's places at which the footprint
    stands, each with its place's name (and a start's heading)."""

    kind: str
    starts: dict[Cell, tuple[str, int | None]]
    goals: dict[Cell, str]
    shape: tuple[int, int]

    def _mask(self, cells) -> np.ndarray:
        mask = np.zeros(self.shape, bool)
        for x, y in cells:
            mask[y, x] = True
        return mask

    # Cached: every draw of every agent of every attempt asks for them.
    @functools.cached_property
    def start_mask(self) -> np.ndarray:
        """(H, W): where a start may be."""
        return self._mask(self.starts)

    @functools.cached_property
    def goal_mask(self) -> np.ndarray:
        """(H, W): where a goal may be."""
        return self._mask(self.goals)


def movements_of(kind: str, places, model) -> Movements:
    """Departures or arrivals among ``places`` (:class:`~mappohr.maps.places.Places`) for the
    footprint of ``model``: every gate, stand and runway place at which it stands."""
    if kind not in MOVEMENTS:
        raise ValueError(f"movements are {' or '.join(MOVEMENTS)}, got {kind!r}")
    stands, runway = {}, {}
    for names, found in (((*places.names("gate"), *places.names("stand")), stands), (places.names("runway"), runway)):
        for name in names:
            try:
                place = places.resolve(name)
            except ValueError:
                continue  # a name OSM gives twice: reachable by its element, not drawn here
            cell = standing_cell(model, place)
            if cell is not None:
                found.setdefault(cell, (name, place.heading))
    starts, goals = (stands, runway) if kind == "departures" else (runway, stands)
    return Movements(kind, starts, {cell: name for cell, (name, _) in goals.items()}, model.cspace.shape[1:])


def _movable(graph: MoveGraph) -> np.ndarray:
    """(H, W): cells with at least one move out and one move in: candidates for starts and goals."""
    edges = graph.static_edges
    out_ok = edges.any(axis=2)
    in_ok = np.zeros_like(out_ok)
    for h, (dx, dy) in enumerate(DIRECTIONS):  # v has a move in along h when edges[v - step, h]
        in_ok |= shifted(edges[:, :, h], -dx, -dy)
    return out_ok & in_ok


def _pick(rng: np.random.Generator, mask: np.ndarray) -> Cell | None:
    ys, xs = np.nonzero(mask)
    if len(xs) == 0:
        return None
    k = rng.integers(len(xs))
    return int(xs[k]), int(ys[k])


def _place_agent(placement: _Placement, rng: np.random.Generator, min_length: int, tries: int,
                 well_formed: bool, movements: "Movements | None" = None) -> str | None:
    """Draw one agent's goal and start (up to ``tries`` goals); None when placed, else why not."""
    graph = placement.graph
    width = graph.shape[1]
    static = graph.static_edges.reshape(-1, 8)
    why = "no room left for another agent"
    for _ in range(tries):
        free = placement.free(None if movements is None else movements.goal_mask)
        goal = _pick(rng, free)
        if goal is None:
            return "no room left for another agent"
        hops, _ = _breadth_first(static, width, goal[1] * width + goal[0], -1, True)
        starts = free if movements is None else placement.free(movements.start_mask)
        far = starts & (hops.reshape(graph.shape) >= min_length - 1)  # a path of >= min_length cells
        far &= ~(placement.region(goal) & placement.fits).any(axis=0)  # not on its own goal
        start = _pick(rng, far)
        if start is None:
            why = f"no start {min_length} cells from a goal"
            continue
        why = placement.add(start, goal, well_formed)
        if why is None:
            return None
    return why


def generate_cases(grid: GridMap, agents: int, count: int, conflict_rate: float | None, seed: int,
                   footprint: Footprint | None = None, safety_distance: float = 1.0, connectivity: int = 8,
                   min_length: int = 30, max_attempts: int | None = None, well_formed: bool = True,
                   tries: int = 30, report: GenerationReport | None = None, movements: str | None = None,
                   cell_m: float | None = None, fleet: Sequence[tuple[Footprint, float]] | None = None
                   ) -> list[Scenario]:
    """``count`` scenarios of ``agents`` agents, reproducibly by seed; ``round(conflict_rate *
    count)`` of them conflict, or any number with ``conflict_rate=None`` (dense mode).
    ``movements`` ("departures" or "arrivals") draws starts and goals among the map's places
    (its places file), written by their names; ``cell_m`` is written with an aircraft type's
    footprint. ``fleet``: a mixed fleet, each agent's footprint and safety distance (the
    module docstring; ``footprint`` and ``safety_distance`` are then the scenarios' default,
    the first agent's). Raises :class:`InputError` saying what was made and why not more;
    ``report`` is filled in."""
    if conflict_rate is not None and not 0.0 <= conflict_rate <= 1.0:
        raise InputError.one("--conflict-rate", "", f"expected a fraction in [0, 1], got {conflict_rate}")
    if agents < 1 or count < 1:
        raise InputError.one("--agents/--count", "", "expected at least one agent and one case")
    footprint = footprint or Footprint.preset("aircraft")
    if fleet is not None:
        if len(fleet) != agents:
            raise InputError.one("--fleet", "", f"expected one type per agent ({agents}), got {len(fleet)}")
        footprint, safety_distance = fleet[0]
    placed_as = (footprint, safety_distance) if fleet is None else \
        max(fleet, key=lambda kind: len(kind[0].cells(0, kind[1])))  # the largest kind, for the placement
    report = report if report is not None else GenerationReport(count, agents)
    report.wanted, report.agents = count, agents
    rng = np.random.default_rng(seed)
    wanted = None if conflict_rate is None else {True: round(conflict_rate * count),
                                                 False: count - round(conflict_rate * count)}
    probe = Scenario("probe", grid, (AgentSpec((0, 0), (0, 0)),), *placed_as, connectivity)
    graph = scenario_graph(probe)
    movable, fits = _movable(graph), ~probe.collision.cspace
    if movable.sum() < 2 * agents:
        raise InputError.one(grid.path or grid.name, "map", "the footprint cannot move at enough cells for the agents")
    places = None if movements is None else _places_of(grid)
    chosen = None if movements is None else movements_of(movements, places, probe.collision)
    if chosen is not None and min(len(chosen.starts), len(chosen.goals)) < agents:
        raise InputError.one(places.path, "places", f"the footprint stands at {len(chosen.starts)} places a "
                             f"{movements[:-1]} may start at and {len(chosen.goals)} it may end at: fewer than "
                             f"{agents} agents need")
    digits = max(2, len(str(count - 1)))
    cases: list[Scenario] = []
    max_attempts = max_attempts or 20 * count
    while len(cases) < count:
        if report.attempts >= max_attempts:
            raise InputError.one("cases generate", "", report.describe() + _advice(report, wanted))
        report.attempts += 1
        placement = _Placement(graph, movable, fits)
        for _ in range(agents):
            why = _place_agent(placement, rng, min_length, tries, well_formed, chosen)
            if why is not None:
                report.failures[why] += 1
                break
        report.best = max(report.best, len(placement.agents))
        if len(placement.agents) < agents:
            continue
        specs = tuple(AgentSpec(s, g) if chosen is None else
                      AgentSpec(s, g, chosen.starts[s][1], chosen.starts[s][0], chosen.goals[g])
                      for s, g in placement.agents)
        candidate = Scenario("candidate", grid, specs, footprint, safety_distance, connectivity)
        if fleet is not None:
            candidate = _with_own_kinds(candidate, fleet, places)
            if candidate is None or candidate.problems():
                report.failures["a mixed fleet's own types do not fit where the largest was placed"] += 1
                continue
        specs = candidate.agents
        guides = guide_paths(candidate)
        if not all(g.found for g in guides):  # a start's heading or a place's pocket: no way out
            report.failures["a start that cannot reach its goal"] += 1
            continue
        if wanted is not None:
            conflicts = first_conflict(candidate, [g.path for g in guides]) is not None
            if wanted[conflicts] == 0:
                report.failures[("conflicting" if conflicts else "conflict-free") + " case not wanted"] += 1
                continue
            wanted[conflicts] -= 1
        with_headings = tuple(replace(a, heading=start_heading(a, g.path)) for a, g in zip(specs, guides))
        cases.append(Scenario(f"case-{len(cases):0{digits}d}", grid, with_headings, footprint, safety_distance,
                              connectivity, cell_m=cell_m))
        report.made = len(cases)
    return cases


def _with_own_kinds(scenario: Scenario, fleet, places) -> Scenario | None:
    """The agents of ``scenario`` (placed as the largest kind) each of its own kind of
    ``fleet``, standing where its own footprint stands at its places (None: one fits nowhere)."""
    agents = []
    for agent, (footprint, d) in zip(scenario.agents, fleet):
        default = (footprint, d) == fleet[0]  # the scenario's own footprint: not written per agent
        own = replace(agent, footprint=None if default else footprint, safety_distance=None if default else d)
        if agent.start_place or agent.goal_place:
            model = collision_model(scenario.map, footprint, d)
            start = standing_cell(model, places.resolve(agent.start_place)) if agent.start_place else agent.start
            goal = standing_cell(model, places.resolve(agent.goal_place)) if agent.goal_place else agent.goal
            if start is None or goal is None:
                return None
            own = replace(own, start=start, goal=goal)
        agents.append(own)
    return replace(scenario, agents=tuple(agents))


def _places_of(grid: GridMap):
    places = load_places(grid.path) if grid.path is not None else None
    if places is None:
        raise InputError.one(grid.path or grid.name, "map", f"departures and arrivals need the map's places: "
                             f"{places_path(grid.path or grid.name).name} beside it (see mappohr map import)")
    return places


def _advice(report: GenerationReport, wanted: dict | None) -> str:
    if report.best < report.agents:
        return (f"; this map holds no more than about {report.best} such agents "
                "(try fewer agents, a smaller safety distance or a shorter --min-length)")
    if wanted is not None:
        return (f"; still wanted: {wanted[True]} conflicting, {wanted[False]} conflict-free "
                "(try another rate, or --dense for many agents)")
    return ""


def conflict_rate(scenarios: Sequence[Scenario]) -> float:
    """The measured fraction of scenarios whose guide paths conflict."""
    if not scenarios:
        return math.nan
    return sum(first_conflict(s, [g.path for g in guide_paths(s)]) is not None for s in scenarios) / len(scenarios)


def write_cases(scenarios: Sequence[Scenario], folder: str | os.PathLike) -> list[Path]:
    """Write each scenario as ``<name>.toml`` in ``folder``, the suite as a whole: the generated
    cases (``case-*.toml``) the folder held before and the new set lacks are removed, and a
    crash leaves the old suite or the new one (other files in the folder are left alone)."""
    folder = Path(folder)
    texts = {f"{s.name}.toml": s.to_toml(folder / f"{s.name}.toml") for s in scenarios}
    return replace_together(folder, texts, remove=[p.name for p in folder.glob("case-*.toml")])
