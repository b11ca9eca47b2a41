"""The observation (docs/model.md#observation) and the critic input (docs/model.md#learning).

Layout of one agent's vector (float32, every feature bounded; ``A`` actions, ``K`` neighbours,
``n`` look-ahead):

==========  ======  =========================================================================
block       size    features (bounds)
==========  ======  =========================================================================
``o_g``     3       goal dx / W, goal dy / H (-1..1); guide length left over the initial one,
                    clipped to 0..2 (grid mode: cost-to-go over the initial cost-to-go)
``o_r``     2       ``features="scale"`` only: ticks since the agent last came closer to its
                    goal, over 32, clipped to 1; its rank by distance left among the agents
                    still moving, over N - 1 (0: the farthest; ties by index, so no two agents
                    share a rank)
``o_c``     A - 1   ``features="scale"`` in grid mode only: per grid move, how much it
                    brings the agent closer to its goal, the change of the static cost-to-go
                    over the move's length (-1..1: -1 straight down the cost-to-go); 1 where
                    the move is off the pavement or leads nowhere
``o_d``     K(4+A)  per nearest other agent: dx / W, dy / H (-1..1), distance / diagonal
                    (0..1), collision possible next tick (0/1), its last action one-hot (0/1);
                    zeros where fewer agents exist; ``features="scale"`` in guided mode adds
                    one more, whether its next n guide nodes and mine cross (a pair of them
                    collides), K(5+A)
``o_p``     n       risk at guide node k = 1..n (grid mode: the k-th cell ahead along the
                    heading, the map included); 0 past the goal
``o_n``     2n      my footprint at my heading k cells up (-y), then k cells down (+y),
                    collides with the map or another agent's current raster (0/1)
==========  ======  =========================================================================

Two aircraft, K = 1, n = 20, guided (A = 4): 3 + 8 + 20 + 40 = 71 features, the paper's
input; grid mode (A = 9): 76. ``features="scale"``, K = 4: guided, 3 + 2 + 36 + 60 = 101; grid
(the shield's policy, which chooses among the moves, so it is told what each is worth),
3 + 2 + 8 + 52 + 60 = 125; whatever the number of agents.

The critic input of agent i: its observation, the others' in agent order, a one-hot of i,
and its distances to the others over the map diagonal (145 for two aircraft, guided); or,
pooled, its observation and the mean and maximum of the others' (3D, for any number of agents).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from ..geometry import STEP_COST, STEPS
from .risk import hit
from .world import World

PROGRESS_CLIP = 2.0  # what is left can exceed the start's after replans, backs or detours
STALL_TICKS = 32     # ticks without coming closer at which the o_r stall feature saturates


class Blocks(NamedTuple):
    """The offsets of :class:`ObservationLayout` that the compiled pass writes at."""

    path: int            # o_p's start
    updown: int          # o_n's start
    neighbours: int      # o_d's start
    neighbour_size: int  # features per neighbour
    crossing: bool       # the last feature of a neighbour: whether our guides cross
    moves: int           # o_c's start, or -1: none


@dataclass(frozen=True)
class ObservationLayout:
    """Where each block of an agent's vector lies, and its bounds: the one definition used by
    :func:`observe`, the observation space, the critic input and the checkpoints."""

    mode: str          # "guided" or "grid": o_p holds risks (0/1) or cost-to-go ratios (0..2)
    n_actions: int     # A: the last-action one-hot of a neighbour
    k_nearest: int     # K neighbours
    lookahead: int     # n
    features: str = "paper"  # "scale": the priority block o_r and the guides-cross feature

    @functools.cached_property
    def crossing(self) -> bool:
        """Whether a neighbour's block ends with whether our guides cross (at scale, guided)."""
        return self.features == "scale" and self.mode == "guided"

    @functools.cached_property
    def neighbour_size(self) -> int:
        """Features per neighbour: dx, dy, distance, collision possible, last action (and
        :attr:`crossing`)."""
        return 4 + self.n_actions + self.crossing

    @functools.cached_property
    def goal(self) -> slice:
        """``o_g``."""
        return slice(0, 3)

    @functools.cached_property
    def priority(self) -> slice:
        """``o_r``: stall and rank (empty with the paper's features)."""
        return slice(3, 5 if self.features == "scale" else 3)

    @functools.cached_property
    def moves(self) -> slice:
        """``o_c``: what each grid move is worth (empty but at scale in grid mode)."""
        size = self.n_actions - 1 if self.features == "scale" and self.mode == "grid" else 0
        return slice(self.priority.stop, self.priority.stop + size)

    @functools.cached_property
    def neighbours(self) -> slice:
        """``o_d``: K blocks of :attr:`neighbour_size`."""
        return slice(self.moves.stop, self.moves.stop + self.k_nearest * self.neighbour_size)

    @functools.cached_property
    def path(self) -> slice:
        """``o_p``."""
        return slice(self.neighbours.stop, self.neighbours.stop + self.lookahead)

    @functools.cached_property
    def updown(self) -> slice:
        """``o_n``: n up, then n down."""
        return slice(self.path.stop, self.path.stop + 2 * self.lookahead)

    @functools.cached_property
    def size(self) -> int:
        """Length of one agent's vector."""
        return self.updown.stop

    @functools.cached_property
    def blocks(self) -> Blocks:
        """Where the compiled pass writes: the starts of ``o_p``, ``o_n`` and ``o_d``, and the
        neighbour block."""
        return Blocks(self.path.start, self.updown.start, self.neighbours.start, self.neighbour_size, self.crossing,
                      self.moves.start if self.moves.stop > self.moves.start else -1)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) of the observation Box."""
        low, high = np.zeros(self.size, np.float32), np.ones(self.size, np.float32)
        low[:2] = -1.0
        high[2] = PROGRESS_CLIP
        low[self.moves] = -1.0
        for slot in range(self.k_nearest):
            base = self.neighbours.start + slot * self.neighbour_size
            low[base:base + 2] = -1.0
        if self.mode == "grid":
            high[self.path] = PROGRESS_CLIP
        return low, high

    def critic_size(self, agents: int) -> int:
        """Length of the critic input: every agent's vector, an index one-hot, the distances."""
        return agents * self.size + agents + agents - 1

    def to_dict(self) -> dict:
        """Plain data, for checkpoints."""
        # The paper's features are named by their absence: older checkpoints hold no such key.
        return {"mode": self.mode, "actions": self.n_actions, "k_nearest": self.k_nearest,
                "lookahead": self.lookahead, "observation": self.size,
                **({"features": self.features} if self.features != "paper" else {})}


@functools.lru_cache(maxsize=None)
def observation_layout(mode: str, n_actions: int, k_nearest: int, lookahead: int,
                       features: str = "paper") -> ObservationLayout:
    """The layout of one setting: one shared object, so that its slices are computed once."""
    return ObservationLayout(mode, n_actions, k_nearest, lookahead, features)


def layout_of(world: World) -> ObservationLayout:
    """The layout of the observations of ``world``."""
    settings = world.settings
    return observation_layout(settings.mode, world.n_actions, settings.k_nearest, settings.lookahead,
                              settings.features)


def observe(world: World) -> np.ndarray:
    """(N, D) float32: every agent's observation of the current state, in one compiled pass."""
    layout = layout_of(world)
    count = len(world.agents)
    out = np.zeros((count, layout.size), dtype=np.float32)
    _observe(world.arrays, layout.blocks, min(layout.k_nearest, count - 1), out)
    if layout.features == "scale":
        out[:, layout.priority] = priority_features(world)
    return out


def priority_features(world: World) -> np.ndarray:
    """(N, 2) ``o_r`` (PIBT's kind of priority): ticks since each agent last came closer to its
    goal, over :data:`STALL_TICKS`, clipped to 1; its rank by distance left among the agents
    still moving, over N - 1 (0: the farthest; a tie goes to the lower index first). An agent
    that no longer moves has 0 and 1."""
    count = len(world.agents)
    rank = np.where(world.active, world.progress_rank() / max(count - 1, 1), 1.0)
    stall = np.where(world.active, np.minimum(world.stalled / STALL_TICKS, 1.0), 0.0)
    return np.column_stack([stall, rank]).astype(np.float32)


@numba.njit(cache=True)
def _observe(world, blocks, slots, out):
    """Every block of every agent's vector (see the table above) but ``o_r``, into ``out`` (zeros
    on entry), ``slots`` neighbours each."""
    agents, guides, tables, risks = world.agents, world.guides, world.tables, world.risks
    guided, cells, headings, goals, k = world.rules.guided, agents.cells, agents.headings, agents.goals, agents.k
    path_len, path_cumulative = guides.length, guides.cumulative
    width, height = tables.width, tables.height
    guide_lengths, fields, initial = tables.guide_lengths, tables.costs, tables.start_costs
    guide_risk, updown = risks.guide_risk, risks.updown
    path_start, updown_start, clip = blocks.path, blocks.updown, PROGRESS_CLIP
    count, lookahead = cells.shape[0], updown.shape[1] // 2
    for i in range(count):
        x, y = cells[i, 0], cells[i, 1]
        out[i, 0] = (goals[i, 0] - x) / width
        out[i, 1] = (goals[i, 1] - y) / height
        if guided:
            remaining = path_cumulative[i, path_len[i] - 1] - path_cumulative[i, k[i]]
            out[i, 2] = min(clip, remaining / guide_lengths[i] if guide_lengths[i] > 0 else 0.0)
            for m in range(lookahead):
                out[i, path_start + m] = guide_risk[i, m]
        else:
            out[i, 2] = _cost_ratio_at(fields, initial, i, x, y, clip)
            h = headings[i]
            for m in range(lookahead):
                out[i, path_start + m] = _cost_ratio_at(fields, initial, i, x + (m + 1) * STEPS[h, 0],
                                                        y + (m + 1) * STEPS[h, 1], clip)
            if blocks.moves >= 0:
                _move_worth(fields[i], tables.static_edges, tables.grid_headings, tables.kind8[i], x, y,
                            out[i, blocks.moves:])
        for m in range(2 * lookahead):
            out[i, updown_start + m] = updown[i, m]
    if slots > 0:
        _neighbour_features(world, blocks, slots, lookahead, out)


@numba.njit(cache=True)
def _neighbour_features(world, blocks, slots, lookahead, out):
    """For every agent i, its ``slots`` nearest others j (by distance, ties: lower index), in
    ``out[i, start + s * size:]``: dx / W, dy / H, distance / diagonal, collision possible, j's
    last action one-hot (and, ``crossing``, whether the next ``lookahead`` guide nodes cross).
    Collision possible, guided: i at its next guide node (or its cell) against j the same way;
    grid (i able to move): i at its cell or after any of its valid moves against j at its cell."""
    agents, tables, guided = world.agents, world.tables, world.rules.guided
    cells, last_action = agents.cells, agents.last_action
    width, height = tables.width, tables.height
    diagonal = np.hypot(width, height)
    start, size, crossing = blocks.neighbours, blocks.neighbour_size, blocks.crossing
    count = cells.shape[0]
    best, best_squared = np.empty(slots, np.int64), np.empty(slots, np.int64)
    for i in range(count):
        found = 0
        for j in range(count):
            if j == i:
                continue
            dx, dy = cells[j, 0] - cells[i, 0], cells[j, 1] - cells[i, 1]
            squared = dx * dx + dy * dy  # exact on integer cells
            if found < slots:
                slot = found
                found += 1
            elif squared < best_squared[slots - 1]:  # a tie keeps the lower index already in
                slot = slots - 1
            else:
                continue
            while slot > 0 and best_squared[slot - 1] > squared:
                best[slot], best_squared[slot] = best[slot - 1], best_squared[slot - 1]
                slot -= 1
            best[slot], best_squared[slot] = j, squared
        for s in range(found):
            j, base = best[s], start + s * size
            out[i, base] = (cells[j, 0] - cells[i, 0]) / width
            out[i, base + 1] = (cells[j, 1] - cells[i, 1]) / height
            out[i, base + 2] = np.sqrt(best_squared[s]) / diagonal
            out[i, base + 3] = _collision_possible(i, j, guided, agents, world.risks, tables)
            if last_action[j] >= 0:
                out[i, base + 4 + last_action[j]] = 1.0
            if crossing:
                out[i, base + size - 1] = _guides_cross(i, j, agents.k, world.guides, lookahead, tables)


@numba.njit(cache=True, inline="always")
def _guides_cross(i, j, k, guides, lookahead, tables):
    """Whether one of i's next ``lookahead`` guide nodes collides with one of j's."""
    path_len, path_cells, path_headings = guides.length, guides.cells, guides.headings
    table, reach, mine, theirs = tables.table, tables.reach, tables.kind8[i], tables.kind8[j]
    # The boxes of the two stretches first: apart by more than the reach, no pair can collide
    # (most pairs: the pairwise test below is lookahead^2 lookups).
    if _apart(_box(path_cells[i], k[i] + 1, min(k[i] + lookahead + 1, path_len[i])),
              _box(path_cells[j], k[j] + 1, min(k[j] + lookahead + 1, path_len[j])), reach):
        return False
    for a in range(k[i] + 1, min(k[i] + lookahead + 1, path_len[i])):
        ax, ay, ah = path_cells[i, a, 0], path_cells[i, a, 1], path_headings[i, a]
        for b in range(k[j] + 1, min(k[j] + lookahead + 1, path_len[j])):
            if hit(table, reach, mine + ah, theirs + path_headings[j, b], path_cells[j, b, 0] - ax,
                   path_cells[j, b, 1] - ay):
                return True
    return False


@numba.njit(cache=True, inline="always")
def _box(cells, begin, end):
    """(x min, y min, x max, y max) of ``cells[begin:end]`` (empty: min above max)."""
    x0, y0, x1, y1 = 1 << 30, 1 << 30, -(1 << 30), -(1 << 30)
    for a in range(begin, end):
        x0, y0 = min(x0, cells[a, 0]), min(y0, cells[a, 1])
        x1, y1 = max(x1, cells[a, 0]), max(y1, cells[a, 1])
    return x0, y0, x1, y1


@numba.njit(cache=True, inline="always")
def _apart(a, b, reach):
    """Whether two boxes are more than ``reach`` apart along x or y (or one is empty)."""
    return a[0] > a[2] or b[0] > b[2] or b[0] - a[2] > reach or a[0] - b[2] > reach or \
        b[1] - a[3] > reach or a[1] - b[3] > reach


@numba.njit(cache=True, inline="always")
def _collision_possible(i, j, guided, agents, risks, tables):
    """Guided: my next guide node against its next (or its cell). Grid: any of my moves against its cell."""
    cells, headings, active, nxt, has_next = agents.cells, agents.headings, agents.active, risks.next_nodes, \
        risks.has_next
    static_edges, grid_headings, table, reach = tables.static_edges, tables.grid_headings, tables.table, tables.reach
    mine, theirs = tables.kind8[i], tables.kind8[j]
    if guided:
        ax, ay, ah = (nxt[i, 0], nxt[i, 1], nxt[i, 2]) if has_next[i] else (cells[i, 0], cells[i, 1], headings[i])
        bx, by, bh = (nxt[j, 0], nxt[j, 1], nxt[j, 2]) if has_next[j] else (cells[j, 0], cells[j, 1], headings[j])
        return hit(table, reach, mine + ah, theirs + bh, bx - ax, by - ay)
    if not active[i]:
        return False
    x, y = cells[i, 0], cells[i, 1]
    dx, dy = cells[j, 0] - x, cells[j, 1] - y
    if hit(table, reach, mine + headings[i], theirs + headings[j], dx, dy):
        return True
    for m in range(grid_headings.shape[0]):
        h = grid_headings[m]
        if static_edges[y, x, mine + h] and hit(table, reach, mine + h, theirs + headings[j], dx - STEPS[h, 0],
                                                dy - STEPS[h, 1]):
            return True
    return False


@numba.njit(cache=True, inline="always")
def _move_worth(field, static_edges, grid_headings, kind8, x, y, out):
    """``o_c`` of one agent at (x, y), into ``out[:len(grid_headings)]``: each move's change of
    the cost-to-go ``field`` over its length (-1 straight down it), 1 where the move is not on
    the pavement or either end has no way to the goal."""
    here = field[y, x]
    for m in range(grid_headings.shape[0]):
        h = grid_headings[m]
        out[m] = 1.0
        if static_edges[y, x, kind8 + h] and np.isfinite(here):
            there = field[y + STEPS[h, 1], x + STEPS[h, 0]]
            if np.isfinite(there):
                out[m] = min(1.0, max(-1.0, (there - here) / STEP_COST[h]))


@numba.njit(cache=True, inline="always")
def _cost_ratio_at(fields, initial, i, x, y, clip):
    """Agent i's static cost-to-go at (x, y) over its initial one, clipped to ``clip``; a cell
    off the map, blocked or with no way to the goal counts as ``clip``, as far as the feature
    goes; an agent that started on its goal has 0 left (where the goal can be reached)."""
    height, width = fields.shape[1], fields.shape[2]
    left = fields[i, y, x] if 0 <= x < width and 0 <= y < height else np.inf
    if not np.isfinite(left):
        return clip
    if initial[i] <= 0:
        return 0.0
    return min(left / initial[i], clip)


def _distances(cells) -> np.ndarray:
    """(N, N) Euclidean distances between cells."""
    offsets = np.asarray(cells, np.float64).reshape(-1, 1, 2) - np.asarray(cells, np.float64).reshape(1, -1, 2)
    return np.sqrt((offsets ** 2).sum(axis=2))


def critic_observation(observations: np.ndarray, world: World, i: int) -> np.ndarray:
    """The critic input for agent i, from every agent's observation."""
    count = len(world.agents)
    order = [i] + [j for j in range(count) if j != i]
    one_hot = np.zeros(count, dtype=np.float32)
    one_hot[i] = 1.0
    diagonal = math.hypot(world.scenario.map.width, world.scenario.map.height)
    distances = _distances([a.cell for a in world.agents])[i, order[1:]] / diagonal
    return np.concatenate([observations[order].ravel(), one_hot, distances.astype(np.float32)])


def pooled_critic_inputs(observations: np.ndarray) -> np.ndarray:
    """(N, 3D) float32: each agent's critic input whatever N, its own observation, then the
    mean and the maximum, feature by feature, of the others' (zeros when it is alone): the same
    for any order of the others (docs/model.md#learning)."""
    count, size = observations.shape
    if count == 1:
        return np.concatenate([observations, np.zeros((1, 2 * size), np.float32)], axis=1)
    mean = (observations.sum(axis=0, keepdims=True) - observations) / (count - 1)
    # The largest of the others: the column's maximum, or for the agent holding it the second largest.
    order = np.argsort(observations, axis=0)
    top, second = observations[order[-1], np.arange(size)], observations[order[-2], np.arange(size)]
    holds = np.arange(count)[:, None] == order[-1][None, :]
    largest = np.where(holds, second[None, :], top[None, :])
    return np.concatenate([observations, mean, largest], axis=1).astype(np.float32)
