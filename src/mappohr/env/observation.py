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

import numpy as np

from ..geometry import DIRECTIONS
from .world import RAYS, World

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
    """(N, D) float32: every agent's observation of the current state."""
    layout = layout_of(world)
    count = len(world.agents)
    width, height = world.scenario.map.width, world.scenario.map.height
    diagonal = math.hypot(width, height)
    out = np.zeros((count, layout.size), dtype=np.float32)
    out[:, layout.path] = world.guide_risk if world.settings.mode == "guided" else _cost_ahead(world)
    out[:, layout.updown] = world.updown
    cells = [a.cell for a in world.agents]
    distances = _distances(cells)
    np.fill_diagonal(distances, np.inf)
    nearest = np.argsort(distances, axis=1, kind="stable")[:, :min(layout.k_nearest, count - 1)]  # ties: lower index
    for i, agent in enumerate(world.agents):
        row = out[i]
        x, y = agent.cell
        row[0] = (agent.goal[0] - x) / width
        row[1] = (agent.goal[1] - y) / height
        row[2] = min(PROGRESS_CLIP, _progress_left(world, i))
        for slot, j in enumerate(nearest[i].tolist()):
            distance = distances[i, j]
            base = layout.neighbours.start + slot * layout.neighbour_size
            row[base] = (cells[j][0] - x) / width
            row[base + 1] = (cells[j][1] - y) / height
            row[base + 2] = distance / diagonal
            row[base + 3] = _collision_possible(world, i, j)
            if world.agents[j].last_action >= 0:
                row[base + 4 + world.agents[j].last_action] = 1.0
    return out


def _distances(cells) -> np.ndarray:
    """(N, N) Euclidean distances between cells."""
    offsets = np.asarray(cells, np.float64).reshape(-1, 1, 2) - np.asarray(cells, np.float64).reshape(1, -1, 2)
    return np.sqrt((offsets ** 2).sum(axis=2))


def _progress_left(world: World, i: int) -> float:
    """Guided: the guide length left over the initial one; grid: the same of the cost-to-go."""
    agent = world.agents[i]
    if world.settings.mode == "guided":
        initial = world.data.guide_lengths[i]
        return agent.remaining_length() / initial if initial > 0 else 0.0
    return float(_cost_ratio(world, i, np.array([agent.cell]))[0])


def _cost_ratio(world: World, i: int, cells: np.ndarray) -> np.ndarray:
    """Agent i's static cost-to-go at ``cells`` (M, 2) over its initial one, in 0..2; a cell off
    the map, blocked or with no way to the goal counts as 2, as far as the feature goes."""
    field = world.data.cost_to_go[i]
    start = world.scenario.agents[i].start
    initial = field[start[1], start[0]]
    height, width = field.shape
    inside = (cells[:, 0] >= 0) & (cells[:, 0] < width) & (cells[:, 1] >= 0) & (cells[:, 1] < height)
    left = np.full(len(cells), np.inf)
    left[inside] = field[cells[inside, 1], cells[inside, 0]]
    if initial <= 0:  # started on the goal: nothing left, except from where it is unreachable
        return np.where(np.isfinite(left), 0.0, PROGRESS_CLIP)
    return np.minimum(np.where(np.isfinite(left), left / initial, PROGRESS_CLIP), PROGRESS_CLIP)


def _cost_ahead(world: World) -> np.ndarray:
    """(N, n): grid mode's ``o_p``, the cost-to-go ratio of the n cells ahead along the heading."""
    n = world.settings.lookahead
    return np.stack([_cost_ratio(world, i, np.asarray(a.cell) + RAYS[a.heading, :n])
                     for i, a in enumerate(world.agents)])


def _collision_possible(world: World, i: int, j: int) -> bool:
    """Guided: my next guide node against its next (or its cell). Grid: any of my moves against its cell."""
    me, other = world.agents[i], world.agents[j]
    model = world.model
    if world.settings.mode == "guided":
        mine = _next_placement(me)
        theirs = _next_placement(other)
        return model.agents_collide(mine[0], mine[1], theirs[0], theirs[1])
    if not me.active:
        return False
    x, y = me.cell
    if model.agents_collide(me.cell, me.heading, other.cell, other.heading):
        return True
    for move, h in enumerate(world.grid_moves):
        if world.grid_move_valid(i, move):
            dx, dy = DIRECTIONS[h]
            if model.agents_collide((x + dx, y + dy), h, other.cell, other.heading):
                return True
    return False


def _next_placement(agent) -> tuple[tuple[int, int], int]:
    node = agent.next_node if agent.active else None
    if node is None:
        return agent.cell, agent.heading
    return node, int(agent.path.headings[agent.k + 1])


def critic_observation(observations: np.ndarray, world: World, i: int) -> np.ndarray:
    """The critic input for agent i, from every agent's observation."""
    count = len(world.agents)
    order = [i] + [j for j in range(count) if j != i]
    one_hot = np.zeros(count, dtype=np.float32)
    one_hot[i] = 1.0
    diagonal = math.hypot(world.scenario.map.width, world.scenario.map.height)
    distances = _distances([a.cell for a in world.agents])[i, order[1:]] / diagonal
    return np.concatenate([observations[order].ravel(), one_hot, distances.astype(np.float32)])
