"""The environment's per-tick quantities written out agent by agent and pair by pair, with plain
loops and the collision model's own pair test, from docs/model.md; the vectorized and compiled
code of the environment is compared against these (tests/test_speed.py)."""

from __future__ import annotations

import math

import numpy as np

from mappohr.env import BACK, MOVE, REPLAN, WAIT
from mappohr.geometry import DIRECTIONS

CLIP = 2.0


def guide_nodes(agent, count):
    """Guide nodes k = 1..count ahead as ((x, y), heading)."""
    last = min(len(agent.path) - 1, agent.k + count)
    path = agent.path
    return [(path.cell(k), int(path.headings[k])) for k in range(agent.k + 1, last + 1)]


def next_place(agent):
    """At the next guide node if it can move there, else where it stands."""
    node = agent.next_node if agent.active else None
    return (agent.cell, agent.heading) if node is None else (node, int(agent.path.headings[agent.k + 1]))


def probes(world):
    """(at_cell, at_next, guide_risk, updown, back_risk) from the definitions."""
    agents, model, n = world.agents, world.model, world.settings.lookahead
    count = len(agents)
    at_cell, at_next = np.zeros((count, count), np.uint64), np.zeros((count, count), np.uint64)
    guide_risk, updown, back_risk = np.zeros((count, n), bool), np.zeros((count, 2 * n), bool), np.zeros(count, bool)
    guided = world.settings.mode == "guided"
    for i, a in enumerate(agents):
        nodes = guide_nodes(a, n) if guided else []
        for j, b in enumerate(agents):
            if j == i:
                continue
            b_next = guided and b.active and b.next_node is not None
            for k, (node, h) in enumerate(nodes):
                if model.agents_collide(node, h, b.cell, b.heading):
                    at_cell[i, j] |= np.uint64(1 << k)
                    guide_risk[i, k] = True
                if b_next and model.agents_collide(node, h, *next_place(b)):
                    at_next[i, j] |= np.uint64(1 << k)
                    guide_risk[i, k] = True
        x, y = a.cell
        for k in range(n):
            for side, cy in enumerate((y - k - 1, y + k + 1)):
                updown[i, side * n + k] = not model.admissible(x, cy, a.heading) or any(
                    model.agents_collide((x, cy), a.heading, b.cell, b.heading) for j, b in enumerate(agents) if j != i)
        if a.history:
            target = a.history[-1]
            back_risk[i] = any(model.agents_collide(target, a.heading, b.cell, b.heading) or (
                guided and b.active and b.next_node is not None and model.agents_collide(target, a.heading, *next_place(b)))
                for j, b in enumerate(agents) if j != i)
    return at_cell, at_next, guide_risk, updown, back_risk


def end_of_tick_collisions(world, before):
    """(N,) bool: the grid test at the end of the tick, or a swap of cells, pair by pair."""
    agents = world.agents
    hit = np.zeros(len(agents), bool)
    for i, a in enumerate(agents):
        for j, b in enumerate(agents):
            if i < j:
                swap = a.cell == before[j] and b.cell == before[i] and a.cell != b.cell
                if swap or world.model.agents_collide(a.cell, a.heading, b.cell, b.heading):
                    hit[i] = hit[j] = True
    return hit


def masks(world, back_risk):
    """(N, A) int8: validity, then rule steps 2 to 6, agent by agent (docs/model.md#rules-and-the-action-mask);
    ``back_risk`` from :func:`probes`."""
    agents, guided = world.agents, world.settings.mode == "guided"
    count = len(agents)
    arrived = sum(a.arrived for a in agents)
    movers = [a for a in agents if a.active]
    out = np.zeros((count, world.n_actions), np.int8)
    for i, a in enumerate(agents):
        mask = out[i]
        if not guided:
            mask[-1] = 1
            if a.active:
                for move, h in enumerate(world.grid_moves):
                    mask[move] = bool(world.graph.static_edges[a.cell[1], a.cell[0], h])
            continue
        mask[WAIT] = 1
        if not a.active:
            continue
        mask[MOVE] = a.next_node is not None
        mask[BACK] = back_possible(world, a) and not back_risk[i]
        mask[REPLAN] = 1
        if not world.settings.rule_mask:
            continue
        shortest = world.data.cost_to_go[i][a.cell[1], a.cell[0]]
        if not a.replanned_alone and arrived - a.arrived == count - 1 and a.remaining_length() > shortest + 1e-9:
            mask[:] = 0
            mask[REPLAN] = 1
            continue
        risks = world.guide_risk[i]
        if not risks.any():
            mask[WAIT] = mask[BACK] = mask[REPLAN] = 0
        if risks[0]:
            mask[MOVE] = 0
        if a.last_action == BACK:
            mask[BACK] = 0
        others = [b for b in movers if b is not a]
        if others and all(b.last_action == WAIT for b in others):
            mask[WAIT] = mask[BACK] = 0
        if not mask.any():
            mask[WAIT] = 1
    return out


def back_possible(world, agent):
    """History, the exact reverse of the heading, and the forward move into the cell valid."""
    if not agent.history:
        return False
    target = agent.history[-1]
    dx, dy = DIRECTIONS[agent.heading]
    return (target[0] - agent.cell[0], target[1] - agent.cell[1]) == (-dx, -dy) and \
        bool(world.graph.static_edges[target[1], target[0], agent.heading])


def cost_ratio(world, i, cell):
    """Agent i's cost-to-go at ``cell`` over its initial one, in 0..2 (2: off the map or no way)."""
    field = world.data.cost_to_go[i]
    start = world.scenario.agents[i].start
    initial = field[start[1], start[0]]
    x, y = cell
    left = field[y, x] if 0 <= x < field.shape[1] and 0 <= y < field.shape[0] else math.inf
    if initial <= 0:
        return 0.0 if math.isfinite(left) else CLIP
    return min(left / initial, CLIP) if math.isfinite(left) else CLIP


def observations(world, guide_risk, updown):
    """(N, D) float32: every agent's observation, agent by agent and neighbour by neighbour;
    ``guide_risk`` and ``updown`` from :func:`probes`."""
    from mappohr.env.observation import layout_of

    layout, agents, model = layout_of(world), world.agents, world.model
    guided = world.settings.mode == "guided"
    width, height = world.scenario.map.width, world.scenario.map.height
    out = np.zeros((len(agents), layout.size), np.float32)
    n = world.settings.lookahead
    for i, a in enumerate(agents):
        row = out[i]
        x, y = a.cell
        row[0], row[1] = (a.goal[0] - x) / width, (a.goal[1] - y) / height
        if guided:
            initial = world.data.guide_lengths[i]
            row[2] = min(CLIP, a.remaining_length() / initial if initial > 0 else 0.0)
            row[layout.path] = guide_risk[i]
        else:
            row[2] = cost_ratio(world, i, a.cell)
            dx, dy = DIRECTIONS[a.heading]
            row[layout.path] = [cost_ratio(world, i, (x + k * dx, y + k * dy)) for k in range(1, n + 1)]
        row[layout.updown] = updown[i]
        others = sorted((math.dist(a.cell, b.cell), j) for j, b in enumerate(agents) if j != i)
        for slot, (distance, j) in enumerate(others[:layout.k_nearest]):
            b = agents[j]
            base = layout.neighbours.start + slot * layout.neighbour_size
            row[base] = (b.cell[0] - x) / width
            row[base + 1] = (b.cell[1] - y) / height
            row[base + 2] = distance / math.hypot(width, height)
            if guided:
                row[base + 3] = model.agents_collide(*next_place(a), *next_place(b))
            elif a.active:
                moves = [((x + DIRECTIONS[h][0], y + DIRECTIONS[h][1]), h) for h in world.grid_moves
                         if world.graph.static_edges[y, x, h]]
                row[base + 3] = any(model.agents_collide(c, h, b.cell, b.heading) for c, h in [(a.cell, a.heading)] + moves)
            if b.last_action >= 0:
                row[base + 4 + b.last_action] = 1.0
    return out


def distance_left(world, i):
    """The reward's L: guided, the guide path ahead; grid, the static cost-to-go (1 with no way home)."""
    agent = world.agents[i]
    if world.settings.mode == "guided":
        return agent.remaining_length()
    left = float(world.data.cost_to_go[i][agent.cell[1], agent.cell[0]])
    return left if math.isfinite(left) else 1.0


def before_tick(world):
    """What the rewards of the coming tick depend on: each agent's cell, arrived, L and
    activity, and the pairs at risk of each other."""
    agents = world.agents
    return {"cells": [a.cell for a in agents], "arrived": [a.arrived for a in agents],
            "collided": [a.collided for a in agents], "active": [a.active for a in agents],
            "left": [distance_left(world, i) for i in range(len(agents))],
            "risk": [[world.at_risk_of_each_other(i, j) for j in range(len(agents))] for i in range(len(agents))]}


def team_reward(world, before, executed):
    """The tick's team reward from the definitions (docs/model.md#rewards), agent by agent."""
    reward, agents = world.settings.reward, world.agents
    count = len(agents)
    base = []
    for i, a in enumerate(agents):
        term = 0.0
        if not before["arrived"][i]:
            if reward.preset == "paper":
                term = -1.0 / max(before["left"][i], 1.0)
            else:
                moved = math.dist(before["cells"][i], a.cell)
                term = -moved if moved else -1.0
        term += reward.collision if a.collided and not before["collided"][i] else 0.0
        term += reward.arrival if a.arrived and not before["arrived"][i] else 0.0
        base.append(term)
    team = sum(base) / count
    if reward.rule_rewards and world.settings.mode == "guided":
        unfinished = [i for i in range(count) if before["active"][i]]
        if unfinished and all(executed[i] == WAIT for i in unfinished):
            team += reward.all_wait
        if unfinished and all(executed[i] == REPLAN for i in unfinished):
            team += reward.all_replan
        team += reward.replan_against_move * sum(
            1 for i in unfinished for j in unfinished
            if executed[i] in (MOVE, BACK) and executed[j] == REPLAN and before["risk"][i][j])
    return team
