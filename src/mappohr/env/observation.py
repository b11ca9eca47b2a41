"""The observation of SPEC 5 and the critic input of SPEC 8.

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

import math

import numpy as np

from ..geometry import DIRECTIONS
from .world import World


def observation_size(n_actions: int, k_nearest: int, lookahead: int) -> int:
    """Length of one agent's observation vector."""
    return 3 + k_nearest * (4 + n_actions) + 3 * lookahead


def observation_bounds(n_actions: int, k_nearest: int, lookahead: int) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the observation Box, in the layout above."""
    neighbour_low = [-1.0, -1.0, 0.0, 0.0] + [0.0] * n_actions
    low = [-1.0, -1.0, 0.0] + neighbour_low * k_nearest + [0.0] * (3 * lookahead)
    high = [1.0, 1.0, 2.0] + [1.0] * (k_nearest * (4 + n_actions) + 3 * lookahead)
    return np.array(low, dtype=np.float32), np.array(high, dtype=np.float32)


def critic_size(observation: int, agents: int) -> int:
    """Length of the critic input: all observations, an index one-hot, the distances."""
    return agents * observation + agents + agents - 1


def observe(world: World) -> np.ndarray:
    """(N, D) float32: every agent's observation of the current state."""
    settings = world.settings
    n, k_nearest, actions = settings.lookahead, settings.k_nearest, world.n_actions
    count = len(world.agents)
    width, height = world.scenario.map.width, world.scenario.map.height
    diagonal = math.hypot(width, height)
    out = np.zeros((count, observation_size(actions, k_nearest, n)), dtype=np.float32)
    start = 3 + k_nearest * (4 + actions)
    out[:, start:start + n] = world.guide_risk
    out[:, start + n:start + 3 * n] = world.updown
    cells = [a.cell for a in world.agents]
    for i, agent in enumerate(world.agents):
        row = out[i]
        x, y = agent.cell
        row[0] = (agent.goal[0] - x) / width
        row[1] = (agent.goal[1] - y) / height
        row[2] = min(2.0, _progress_left(world, i))
        nearest = sorted((math.dist(cells[i], cells[j]), j) for j in range(count) if j != i)[:k_nearest]
        for slot, (distance, j) in enumerate(nearest):
            base = 3 + slot * (4 + actions)
            row[base] = (cells[j][0] - x) / width
            row[base + 1] = (cells[j][1] - y) / height
            row[base + 2] = distance / diagonal
            row[base + 3] = _collision_possible(world, i, j)
            if world.agents[j].last_action >= 0:
                row[base + 4 + world.agents[j].last_action] = 1.0
    return out


def _progress_left(world: World, i: int) -> float:
    agent = world.agents[i]
    if world.settings.mode == "guided":
        initial = world.data.guide_lengths[i]
        return agent.remaining_length() / initial if initial > 0 else 0.0
    field = world.data.cost_to_go[i]
    initial = field[world.scenario.agents[i].start[1], world.scenario.agents[i].start[0]]
    left = field[agent.cell[1], agent.cell[0]]
    return float(left / initial) if initial > 0 and math.isfinite(left) else (0.0 if initial == 0 else 2.0)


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
    """SPEC 8's critic input for agent i, from every agent's observation."""
    count = len(world.agents)
    order = [i] + [j for j in range(count) if j != i]
    one_hot = np.zeros(count, dtype=np.float32)
    one_hot[i] = 1.0
    diagonal = math.hypot(world.scenario.map.width, world.scenario.map.height)
    me = world.agents[i].cell
    distances = [math.dist(me, world.agents[j].cell) / diagonal for j in range(count) if j != i]
    return np.concatenate([observations[order].ravel(), one_hot, np.array(distances, dtype=np.float32)])
