"""The observation (docs/model.md#observation) and the critic input (docs/model.md#learning).

Layout of one agent's vector (float32, every feature bounded; ``A`` actions, ``K`` neighbours,
``n`` look-ahead):

==========  ======  =========================================================================
block       size    features (bounds)
==========  ======  =========================================================================
``o_g``     3       goal dx / W, goal dy / H (-1..1); guide length left over the initial one,
                    clipped to 0..2 (grid mode: cost-to-go over the initial cost-to-go)
``o_d``     K(4+A)  per nearest other agent: dx / W, dy / H (-1..1), distance / diagonal
                    (0..1), collision possible next tick (0/1), its last action one-hot (0/1);
                    zeros where fewer agents exist
``o_p``     n       risk at guide node k = 1..n (grid mode: the k-th cell ahead along the
                    heading, the map included); 0 past the goal
``o_n``     2n      my footprint at my heading k cells up (-y), then k cells down (+y),
                    collides with the map or another agent's current raster (0/1)
==========  ======  =========================================================================

Two aircraft, K = 1, n = 20, guided (A = 4): 3 + 8 + 20 + 40 = 71 features, the paper's
input; grid mode (A = 9): 76.

The critic input of agent i: its observation, the others' in agent order, a one-hot of i,
and its distances to the others over the map diagonal (145 for two aircraft, guided).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np

from .risk import _hit
from .world import RAYS, STEP_OF, World

PROGRESS_CLIP = 2.0  # what is left can exceed the start's after replans, backs or detours


@dataclass(frozen=True)
class ObservationLayout:
    """Where each block of an agent's vector lies, and its bounds: the one definition used by
    :func:`observe`, the observation space, the critic input and the checkpoints."""

    mode: str          # "guided" or "grid": o_p holds risks (0/1) or cost-to-go ratios (0..2)
    n_actions: int     # A: the last-action one-hot of a neighbour
    k_nearest: int     # K neighbours
    lookahead: int     # n

    @functools.cached_property
    def neighbour_size(self) -> int:
        """Features per neighbour: dx, dy, distance, collision possible, last action."""
        return 4 + self.n_actions

    @functools.cached_property
    def goal(self) -> slice:
        """``o_g``."""
        return slice(0, 3)

    @functools.cached_property
    def neighbours(self) -> slice:
        """``o_d``: K blocks of :attr:`neighbour_size`."""
        return slice(3, 3 + self.k_nearest * self.neighbour_size)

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

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) of the observation Box."""
        low, high = np.zeros(self.size, np.float32), np.ones(self.size, np.float32)
        low[:2] = -1.0
        high[2] = PROGRESS_CLIP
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
        return {"mode": self.mode, "actions": self.n_actions, "k_nearest": self.k_nearest,
                "lookahead": self.lookahead, "observation": self.size}


@functools.lru_cache(maxsize=None)
def observation_layout(mode: str, n_actions: int, k_nearest: int, lookahead: int) -> ObservationLayout:
    """The layout of one setting: one shared object, so that its slices are computed once."""
    return ObservationLayout(mode, n_actions, k_nearest, lookahead)


def layout_of(world: World) -> ObservationLayout:
    """The layout of the observations of ``world``."""
    settings = world.settings
    return observation_layout(settings.mode, world.n_actions, settings.k_nearest, settings.lookahead)


def observe(world: World) -> np.ndarray:
    """(N, D) float32: every agent's observation of the current state, array by array."""
    layout = layout_of(world)
    count = len(world.agents)
    width, height = world.scenario.map.width, world.scenario.map.height
    out = np.zeros((count, layout.size), dtype=np.float32)
    out[:, layout.path] = world.guide_risk if world.settings.mode == "guided" else _cost_ahead(world)
    out[:, layout.updown] = world.updown
    cells = world.cells
    out[:, 0] = (world.goals[:, 0] - cells[:, 0]) / width
    out[:, 1] = (world.goals[:, 1] - cells[:, 1]) / height
    out[:, 2] = np.minimum(PROGRESS_CLIP, _progress_left(world))
    slots = min(layout.k_nearest, count - 1)
    if slots > 0:
        _neighbours(world, layout, out, slots)
    return out


def _neighbours(world: World, layout: ObservationLayout, out: np.ndarray, slots: int) -> None:
    """Fill ``o_d``: the ``slots`` nearest other agents of every agent (ties: lower index)."""
    width, height = world.scenario.map.width, world.scenario.map.height
    model, guided = world.model, world.settings.mode == "guided"
    places, place_headings = world.next_placements() if guided else (world.cells, world.headings)
    moves = world.grid_moves_valid() if not guided else np.zeros((len(world.agents), 0), bool)
    move_headings = np.asarray(world.grid_moves, np.int64)
    _neighbour_features(world.cells, world.headings, places, place_headings, world.active, world.last_action,
                        moves, move_headings, STEP_OF, guided, model.offset_table, model.reach, slots, width, height,
                        math.hypot(width, height), out, layout.neighbours.start, layout.neighbour_size)


@numba.njit(cache=True)
def _neighbour_features(cells, headings, places, place_headings, active, last_action, moves, move_headings, steps,
                        guided, table, reach, slots, width, height, diagonal, out, start, size):
    """For every agent i, its ``slots`` nearest others j (by distance, ties: lower index), in
    ``out[i, start + s * size:]``: dx / W, dy / H, distance / diagonal, collision possible, j's
    last action one-hot. Collision possible, guided: i's next placement against j's; grid (i
    able to move): i at its cell or after any of its valid moves against j at its cell."""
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
            if guided:
                possible = _hit(table, reach, place_headings[i], place_headings[j],
                                places[j, 0] - places[i, 0], places[j, 1] - places[i, 1])
            else:
                possible = active[i] and _hit(table, reach, headings[i], headings[j],
                                              cells[j, 0] - cells[i, 0], cells[j, 1] - cells[i, 1])
                for m in range(moves.shape[1]):
                    if possible or not active[i]:
                        break
                    h = move_headings[m]
                    possible = moves[i, m] and _hit(table, reach, h, headings[j], cells[j, 0] - cells[i, 0] - steps[h, 0],
                                                    cells[j, 1] - cells[i, 1] - steps[h, 1])
            out[i, base + 3] = possible
            if last_action[j] >= 0:
                out[i, base + 4 + last_action[j]] = 1.0


def _distances(cells) -> np.ndarray:
    """(N, N) Euclidean distances between cells."""
    offsets = np.asarray(cells, np.float64).reshape(-1, 1, 2) - np.asarray(cells, np.float64).reshape(1, -1, 2)
    return np.sqrt((offsets ** 2).sum(axis=2))


def _progress_left(world: World) -> np.ndarray:
    """(N,) guided: the guide length left over the initial one; grid: the same of the cost-to-go."""
    if world.settings.mode == "guided":
        initial = np.array(world.data.guide_lengths)
        return np.where(initial > 0, world.distances_left() / np.where(initial > 0, initial, 1.0), 0.0)
    return _cost_ratio(world, world.cells[:, None, :])[:, 0]


def _cost_ratio(world: World, cells: np.ndarray) -> np.ndarray:
    """(N, M): agent i's static cost-to-go at ``cells[i]`` (N, M, 2) over its initial one, in
    0..2; a cell off the map, blocked or with no way to the goal counts as 2, as far as the
    feature goes."""
    out = np.empty(cells.shape[:2])
    _cost_ratios(world.data.cost_stack, world.data.start_costs, np.ascontiguousarray(cells), PROGRESS_CLIP, out)
    return out


@numba.njit(cache=True)
def _cost_ratios(fields, initial, cells, clip, out):
    """``out[i, m]``: field i at ``cells[i, m]`` over ``initial[i]``, clipped to ``clip``; off
    the map or unreachable counts as ``clip``; an agent that started on its goal has 0 left."""
    height, width = fields.shape[1], fields.shape[2]
    for i in range(cells.shape[0]):
        for m in range(cells.shape[1]):
            x, y = cells[i, m, 0], cells[i, m, 1]
            left = fields[i, y, x] if 0 <= x < width and 0 <= y < height else np.inf
            if not np.isfinite(left):
                out[i, m] = clip
            elif initial[i] <= 0:
                out[i, m] = 0.0
            else:
                out[i, m] = min(left / initial[i], clip)


def _cost_ahead(world: World) -> np.ndarray:
    """(N, n): grid mode's ``o_p``, the cost-to-go ratio of the n cells ahead along the heading."""
    n = world.settings.lookahead
    return _cost_ratio(world, world.cells[:, None, :] + RAYS[world.headings, :n])


def critic_observation(observations: np.ndarray, world: World, i: int) -> np.ndarray:
    """The critic input for agent i, from every agent's observation."""
    count = len(world.agents)
    order = [i] + [j for j in range(count) if j != i]
    one_hot = np.zeros(count, dtype=np.float32)
    one_hot[i] = 1.0
    diagonal = math.hypot(world.scenario.map.width, world.scenario.map.height)
    distances = _distances([a.cell for a in world.agents])[i, order[1:]] / diagonal
    return np.concatenate([observations[order].ravel(), one_hot, distances.astype(np.float32)])
