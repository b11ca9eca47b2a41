"""PIBT for large agents: one tick of every agent at once, the configuration generator of LaCAM.

See docs/model.md#lacam-for-large-agents.

Priority Inheritance with Backtracking (Okumura et al. 2022) decides every agent's next
placement for one tick. Agents are taken in priority order; each tries its candidate
placements (stay, or one valid move; heading := the move's direction) from the nearest to its
goal, ties by a seeded draw (``bias``: what each agent adds to each candidate's distance, a
draw of size ``TIE_BREAK`` for PIBT's own order, or a policy's preferences, which PIBT then
makes collision-free). A candidate is refused when it collides with a placement already
decided for the next tick (the grid test through the offset table,
docs/model.md#collision-model) or swaps cells with a decided agent. An undecided agent whose
*current* placement the candidate collides with must make room: it inherits the priority and
chooses in turn. If one of those cannot move, the candidate fails. The chain of agents making
room runs on an explicit stack (:class:`_Pushes`, one frame per agent), not by recursion: a
chain as long as the crowd must not overflow the C stack.

What changes for footprints. A point agent pushes at most one other, so a failed push leaves
nothing behind; a large agent may push several, and a first push may succeed before a second
fails. Its decisions are then undone (an undo stack), so that a failure leaves the next
configuration as it was before the candidate was tried. That keeps the invariant the top
level needs: every decided placement is clear of every undecided agent's current placement,
so an agent reached at the top level can at least stay.

Cautious PIBT (``Grid.cautious``) also refuses a candidate that meets another agent's
placement *now*, so that an agent that does not move as told is run into by nobody; then
nobody is pushed, since no decided placement meets an undecided agent's placement now.

A placement is packed as ``node * 8 + heading`` with node ``y * width + x``; for footprints
that do not turn the heading is always 0 (they collide the same at every heading), as in
:mod:`.spacetime`. Compiled with numba: LaCAM calls it thousands of times per case.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from ..geometry import STEP_COST, STEPS
from .problem import COST_TOLERANCE

UNDECIDED = -1
#: The scale of the seeded draw that breaks ties between equally near candidates (``bias``):
#: far below any difference of distance.
TIE_BREAK = 1e-6
_TRYING, _MAKING_ROOM = 0, 1  # a frame chooses its agent's next candidate / pushes who is in its way


class Grid(NamedTuple):
    """The moves and the collision model PIBT plays on (node = y * width + x)."""

    static: np.ndarray    # (V, 8K) bool: the move of heading d out of the node is valid for kind k at 8k + d
    table: np.ndarray     # (8K, 8K, 2r+1, 2r+1) bool: poses a, b collide at offset (dx + r, dy + r)
    reach: int            # r
    width: int
    height: int
    headings: np.ndarray  # the headings of the moves
    turns: bool           # the footprint turns with its heading (else every placement has heading 0)
    kind8: np.ndarray     # (N,) 8 * each agent's kind (mixed fleets, docs/model.md#mixed-fleets): its pose
    #                       at heading h is kind8 + h; one kind: all 0, poses are headings
    # Cautious: no agent may move into space that another occupies now, so that whoever does not
    # move as told (held, delayed) is run into by nobody. Nobody is then pushed: room is made
    # only by agents moving of their own accord, and taken a tick after it is made.
    cautious: bool = False


class Placements(NamedTuple):
    """Where the agents are and where they go: what one call of PIBT reads and fills."""

    dist: np.ndarray       # (N, V): each agent's distance to its goal
    bias: np.ndarray       # (N, A + 1): added to each candidate's distance (stay, then each move)
    here: np.ndarray       # (N,) packed placements now
    there: np.ndarray      # (N,) packed next placements, UNDECIDED until decided
    occ_here: np.ndarray   # (V,) node -> the agent whose placement now is at that node, or -1
    occ_there: np.ndarray  # (V,) node -> the agent decided to go there, or -1
    undo: np.ndarray       # (N,) the agents in the order they were decided, for a rollback


class _Pushes(NamedTuple):
    """The push chain, one frame per agent being decided (at most one frame per agent)."""

    agent: np.ndarray       # (N,) the frame's agent
    candidates: np.ndarray  # (N, A + 1) its candidate placements, best first ...
    count: np.ndarray       # (N,) ... how many ...
    tried: np.ndarray       # (N,) ... and how many it has tried
    mark: np.ndarray        # (N,) the undo stack's top before its current candidate
    scan: np.ndarray        # (N,) the next offset its make-room scan looks at


@numba.njit(cache=True)
def _collides_with(occupancy, placements, table, kind8, reach, width, height, i, x, y, h):
    """Whether agent i at (x, y, h) collides with an agent of ``occupancy`` (its reference cell
    -> agent) at that agent's placement in ``placements`` (poses: ``kind8`` + heading)."""
    h += kind8[i]
    for dy in range(-reach, reach + 1):
        oy = y + dy
        if oy < 0 or oy >= height:
            continue
        for dx in range(-reach, reach + 1):
            ox = x + dx
            if ox < 0 or ox >= width:
                continue
            o = occupancy[oy * width + ox]
            if o >= 0 and o != i and table[h, kind8[o] + (placements[o] & 7), dy + reach, dx + reach]:
                return True
    return False


@numba.njit(cache=True)
def _candidates(static, headings, turns, width, dist_i, bias_i, here, kind8):
    """An agent's candidate placements from ``here``: stay, or a valid move (of its kind's,
    ``static``'s columns from ``kind8``) towards a cell from which its goal can still be
    reached; the least distance to the goal plus bias first."""
    node = here >> 3
    out = np.empty(headings.shape[0] + 1, np.int64)
    keys = np.empty(headings.shape[0] + 1, np.float64)
    out[0], keys[0], count = here, dist_i[node] + bias_i[0], 1
    for k in range(headings.shape[0]):
        d = headings[k]
        if static[node, kind8 + d]:
            v = node + STEPS[d, 1] * width + STEPS[d, 0]
            if not np.isfinite(dist_i[v]):
                continue  # a cell from which the goal cannot be reached: never enter it
            out[count] = v * 8 + (d if turns else 0)
            keys[count] = dist_i[v] + bias_i[k + 1]
            count += 1
    order = np.argsort(keys[:count], kind="mergesort")
    return out[:count][order]


@numba.njit(cache=True)
def _settle(roots, choose, grid, p, pushes, top):
    """Each agent of ``roots`` still to settle (``choose``: undecided, it chooses its next
    placement; else decided already) has whoever stands in the way of its placement make room,
    in turn, as PIBT does. Returns the new top of the undo stack, or -1 at the first failure:
    a root that cannot move anywhere (its decisions undone), or one in a decided root's way
    that cannot."""
    width, height, reach, table = grid.width, grid.height, grid.reach, grid.table
    here, there, occ_here, occ_there, undo = p.here, p.there, p.occ_here, p.occ_there, p.undo
    agent, candidates, count, tried, mark, scan = pushes.agent, pushes.candidates, pushes.count, pushes.tried, \
        pushes.mark, pushes.scan
    side = 2 * reach + 1
    for root in roots:
        if (there[root] == UNDECIDED) != choose:
            continue
        depth, state = 0, _MAKING_ROOM
        agent[0], scan[0] = root, 0
        if choose:
            state = _enter(np.int64(0), root, grid, p, pushes)  # not a literal 0: _enter would compile twice
        while True:
            a = agent[depth]
            if state == _TRYING:  # its next candidate clear of every decision, or the frame fails
                while state == _TRYING and tried[depth] < count[depth]:
                    c = candidates[depth, tried[depth]]
                    tried[depth] += 1
                    node = c >> 3
                    if not _collides_with(occ_there, there, table, grid.kind8, reach, width, height, a, node % width,
                                          node // width, c & 7) and not _swaps(a, node, here, there, occ_here) \
                            and not _enters_occupied(grid, a, c, here, occ_here):
                        mark[depth], scan[depth] = top, 0
                        there[a], occ_there[node], undo[top] = c, a, a
                        top += 1
                        state = _MAKING_ROOM
                if state == _MAKING_ROOM:
                    continue
                if depth == 0 or (depth == 1 and not choose):
                    return -1  # the root cannot move, or a decided root has no other candidate
                depth -= 1  # the candidate that pushed it fails with it
                top = _rollback(undo, mark[depth], top, there, occ_there)
                continue
            # Making room: the next agent, not decided yet, whose placement now meets a's next one.
            c = there[a]
            node = c >> 3
            x, y, h = node % width, node // width, c & 7
            blocker = -1
            while blocker < 0 and scan[depth] < side * side:
                offset = scan[depth]
                scan[depth] += 1
                dy, dx = offset // side - reach, offset % side - reach
                oy, ox = y + dy, x + dx
                if oy < 0 or oy >= height or ox < 0 or ox >= width:
                    continue
                j = occ_here[oy * width + ox]
                if j >= 0 and j != a and there[j] == UNDECIDED and \
                        table[grid.kind8[a] + h, grid.kind8[j] + (here[j] & 7), dy + reach, dx + reach]:
                    blocker = j
            if blocker >= 0:  # it chooses in turn, one frame up
                depth += 1
                agent[depth] = blocker
                state = _enter(depth, blocker, grid, p, pushes)
            elif depth == 0:
                break  # the root's placement stands, room made
            else:  # a's placement stands, room made: back to the one that pushed it
                depth -= 1
    return top


@numba.njit(cache=True)
def _enter(depth, a, grid, p, pushes):
    """Frame ``depth`` starts agent a's choice: its candidates, none tried yet. Returns ``_TRYING``."""
    options = _candidates(grid.static, grid.headings, grid.turns, grid.width, p.dist[a], p.bias[a], p.here[a],
                          grid.kind8[a])
    for k in range(options.shape[0]):  # not a slice assignment, which compiles numba's shape-error formatting
        pushes.candidates[depth, k] = options[k]
    pushes.count[depth], pushes.tried[depth] = options.shape[0], 0
    return _TRYING


@numba.njit(cache=True)
def _enters_occupied(grid, a, c, here, occ_here):
    """Cautious PIBT: whether agent a at placement c (not its own now) meets another agent's
    placement now."""
    if not grid.cautious or c == here[a]:
        return False
    node = c >> 3
    return _collides_with(occ_here, here, grid.table, grid.kind8, grid.reach, grid.width, grid.height, a, node % grid.width,
                          node // grid.width, c & 7)


@numba.njit(cache=True, inline="always")
def _swaps(a, node, here, there, occ_here):
    """Whether a moving to ``node`` swaps with a decided agent: j moves to a's cell while a moves to j's."""
    j = occ_here[node]
    return j >= 0 and j != a and there[j] != UNDECIDED and (there[j] >> 3) == (here[a] >> 3)


@numba.njit(cache=True)
def _rollback(undo, mark, top, there, occ_there):
    """Undo every decision above ``mark``; returns ``mark``."""
    for k in range(top - 1, mark - 1, -1):
        a = undo[k]
        occ_there[there[a] >> 3] = -1
        there[a] = UNDECIDED
    return mark


@numba.njit(cache=True)
def next_configuration(grid, dist, bias, here, there, order, occ_here, occ_there, undo):
    """Fill ``there`` (the next placement of every agent; entries already >= 0 are fixed:
    LaCAM's constraints, agents that may not move) by PIBT in ``order`` on ``grid`` (a
    :class:`Grid`). Returns whether a valid configuration was found: no two placements collide,
    no swaps, every agent stays or makes a valid move. ``occ_here``, ``occ_there`` (one entry
    per node) and ``undo`` (one per agent) are scratch arrays, all -1 on entry and on return."""
    p = Placements(dist, bias, here, there, occ_here, occ_there, undo)
    width = grid.width
    count = here.shape[0]
    for i in range(count):
        occ_here[here[i] >> 3] = i
    ok, fixed = True, False
    for i in range(count):  # the fixed placements first: they must not collide or swap
        c = there[i]
        if c == UNDECIDED:
            continue
        fixed, node = True, c >> 3
        if _collides_with(occ_there, there, grid.table, grid.kind8, grid.reach, width, grid.height, i, node % width,
                          node // width, c & 7) or occ_there[node] >= 0 or _swaps(i, node, here, there, occ_here) \
                or _enters_occupied(grid, i, c, here, occ_here):
            ok = False
            break
        occ_there[node] = i
    options = grid.headings.shape[0] + 1
    pushes = _Pushes(np.empty(count, np.int64), np.empty((count, options), np.int64), np.empty(count, np.int64),
                     np.empty(count, np.int64), np.empty(count, np.int64), np.empty(count, np.int64))
    top = 0 if ok else -1
    # First whoever stands where a fixed placement goes makes room, then the others choose, in
    # order. (A loop, so that ``choose`` is a bool to numba: _settle compiles once, not per literal.)
    for choose in (False, True):
        if top >= 0 and (choose or fixed):
            top = _settle(order if choose else np.arange(count), choose, grid, p, pushes, top)
    ok = top >= 0
    for i in range(count):
        occ_here[here[i] >> 3] = -1
        if there[i] != UNDECIDED:
            occ_there[there[i] >> 3] = -1
    undo[:] = -1
    return ok


@numba.njit(cache=True)
def _downhill(dist, static, headings, width, node, kind8):
    """The first move out of ``node``, in heading order, along a shortest way down ``dist`` (one
    agent's cost-to-go, node-major; its moves ``static``'s columns from ``kind8``, as in
    :class:`Grid`); -1 at the goal, where there is no way, or where ``dist`` is not a distance
    field of these moves."""
    if not np.isfinite(dist[node]) or dist[node] <= 0.0:
        return -1
    for k in range(headings.shape[0]):
        d = headings[k]
        if static[node, kind8 + d] and abs(dist[node] - STEP_COST[d] - dist[node + STEPS[d, 1] * width + STEPS[d, 0]]) \
                < COST_TOLERANCE:
            return d
    return -1


@numba.njit(cache=True)
def route_meets(dist, static, headings, width, node, blocked, kind8):
    """Whether the way straight down ``dist`` (:func:`_downhill` at every step) from ``node`` to
    its goal passes a placement that ``blocked`` (8, V: my footprint at that heading and node
    meets an obstacle) marks: the test of whether an aircraft parked somewhere lies on
    another's way (``kind8``: the agent's kind, as in :class:`Grid`). False where there is no
    way at all."""
    for _ in range(dist.shape[0]):
        step = _downhill(dist, static, headings, width, node, kind8)
        if step < 0:
            return False
        node += STEPS[step, 1] * width + STEPS[step, 0]
        if blocked[step, node]:
            return True
    return False


@numba.njit(cache=True)
def ways_ahead(dist, static, headings, width, nodes, moving_headings, moving, steps, kind8):
    """(N, steps + 1) nodes and headings: each moving agent's way straight down its cost-to-go
    (``dist``, one row per agent; ``kind8`` each one's kind, as in :class:`Grid`) for ``steps``
    ticks, as :func:`route_meets` walks it; an agent that is not moving, or has arrived, rests
    where it is (heading -1 while it rests)."""
    count = nodes.shape[0]
    way = np.empty((count, steps + 1), np.int64)
    heading = np.full((count, steps + 1), -1, np.int64)
    for i in range(count):
        node = nodes[i]
        way[i, 0], heading[i, 0] = node, moving_headings[i] if moving[i] else -1
        for t in range(1, steps + 1):
            step = _downhill(dist[i], static, headings, width, node, kind8[i]) if moving[i] else -1
            if step >= 0:
                node += STEPS[step, 1] * width + STEPS[step, 0]
            way[i, t], heading[i, t] = node, step
    return way, heading


@numba.njit(cache=True)
def head_on(way, heading, table, reach, width, height, turns, occupancy, kind8):
    """(k, 2) pairs i < j whose ways ahead (:func:`ways_ahead`) collide at some tick while both
    move and head apart by 135 degrees or more: two aircraft about to meet nose to nose, which
    in a one-lane taxiway neither can get out of (``table`` by pose, ``kind8`` each agent's kind,
    as in :class:`Grid`). ``occupancy`` (one entry per node) is scratch, all -1 on entry and on
    return."""
    count, ticks = way.shape
    found = np.zeros((count, count), np.bool_)
    for t in range(ticks):
        for i in range(count):
            occupancy[way[i, t]] = i
        for i in range(count):
            hi = heading[i, t]
            if hi < 0:
                continue
            x, y = way[i, t] % width, way[i, t] // width
            for dy in range(-reach, reach + 1):
                oy = y + dy
                if oy < 0 or oy >= height:
                    continue
                for dx in range(-reach, reach + 1):
                    ox = x + dx
                    if ox < 0 or ox >= width:
                        continue
                    j = occupancy[oy * width + ox]
                    if j < 0 or j == i or heading[j, t] < 0:
                        continue
                    apart = (hi - heading[j, t]) % 8
                    if 3 <= apart <= 5 and table[kind8[i] + (hi if turns else 0),
                                                 kind8[j] + (heading[j, t] if turns else 0), dy + reach, dx + reach]:
                        found[min(i, j), max(i, j)] = True
        for i in range(count):
            occupancy[way[i, t]] = -1
    return np.argwhere(found)
