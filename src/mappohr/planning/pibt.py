"""PIBT for large agents: one tick of every agent at once, the configuration generator of LaCAM.

See docs/model.md#lacam-for-large-agents.

Priority Inheritance with Backtracking (Okumura et al. 2022) decides every agent's next
placement for one tick. Agents are taken in priority order; each tries its candidate
placements (stay, or one valid move; heading := the move's direction) from the nearest to its
goal, ties by a seeded draw. A candidate is refused when it collides with a placement already
decided for the next tick (the grid test through the offset table,
docs/model.md#collision-model) or swaps cells with a decided agent. An undecided agent whose
*current* placement the candidate collides with must make room: it inherits the priority and
chooses in turn (recursively). If one of those cannot move, the candidate fails.

What changes for footprints. A point agent pushes at most one other, so a failed push leaves
nothing behind; a large agent may push several, and a first push may succeed before a second
fails. Its decisions are then undone (an undo stack), so that a failure leaves the next
configuration as it was before the candidate was tried. That keeps the invariant the top
level needs: every decided placement is clear of every undecided agent's current placement,
so an agent reached at the top level can at least stay.

A placement is packed as ``node * 8 + heading`` with node ``y * width + x``; for footprints
that do not turn the heading is always 0 (they collide the same at every heading), as in
:mod:`.spacetime`. Compiled with numba: LaCAM calls it thousands of times per case.
"""

from __future__ import annotations

import numba
import numpy as np

from .graph import STEPS

UNDECIDED = -1


@numba.njit(cache=True)
def _collides_with(occupancy, placements, table, reach, width, height, i, x, y, h):
    """Whether agent i at (x, y, h) collides with an agent of ``occupancy`` (its reference cell
    -> agent) at that agent's placement in ``placements``."""
    for dy in range(-reach, reach + 1):
        oy = y + dy
        if oy < 0 or oy >= height:
            continue
        for dx in range(-reach, reach + 1):
            ox = x + dx
            if ox < 0 or ox >= width:
                continue
            o = occupancy[oy * width + ox]
            if o >= 0 and o != i and table[h, placements[o] & 7, dy + reach, dx + reach]:
                return True
    return False


@numba.njit(cache=True)
def _candidates(static, headings, turns, width, dist_i, ties_i, here):
    """An agent's candidate placements from ``here``: stay, or a valid move towards a cell from
    which its goal can still be reached; nearest to the goal first."""
    node = here >> 3
    out = np.empty(headings.shape[0] + 1, np.int64)
    keys = np.empty(headings.shape[0] + 1, np.float64)
    out[0], keys[0], count = here, dist_i[node] + 1e-6 * ties_i[0], 1
    for k in range(headings.shape[0]):
        d = headings[k]
        if static[node, d]:
            v = node + STEPS[d, 1] * width + STEPS[d, 0]
            if not np.isfinite(dist_i[v]):
                continue  # a cell from which the goal cannot be reached: never enter it
            out[count] = v * 8 + (d if turns else 0)
            keys[count] = dist_i[v] + 1e-6 * ties_i[k + 1]
            count += 1
    order = np.argsort(keys[:count], kind="mergesort")
    return out[:count][order]


@numba.njit(cache=True)
def _push(i, static, table, reach, width, height, headings, turns, dist, ties, here, there, occ_here,
          occ_there, undo, top):
    """Agent i chooses its next placement, making room as PIBT does. Returns the new top of the
    undo stack, or -1 when it cannot move anywhere (its decisions undone)."""
    for c in _candidates(static, headings, turns, width, dist[i], ties[i], here[i]):
        node = c >> 3
        x, y, h = node % width, node // width, c & 7
        if _collides_with(occ_there, there, table, reach, width, height, i, x, y, h):
            continue
        j = occ_here[node]  # a swap: j moves to my cell while I move to its cell
        if j >= 0 and j != i and there[j] != UNDECIDED and (there[j] >> 3) == (here[i] >> 3):
            continue
        mark = top
        there[i], occ_there[node], undo[top] = c, i, i
        top += 1
        ok = True
        for dy in range(-reach, reach + 1):
            if not ok:
                break
            oy = y + dy
            if oy < 0 or oy >= height:
                continue
            for dx in range(-reach, reach + 1):
                ox = x + dx
                if ox < 0 or ox >= width:
                    continue
                j = occ_here[oy * width + ox]
                if j < 0 or j == i or there[j] != UNDECIDED or not table[h, here[j] & 7, dy + reach, dx + reach]:
                    continue
                pushed = _push(j, static, table, reach, width, height, headings, turns, dist, ties, here, there,
                               occ_here, occ_there, undo, top)
                if pushed < 0:  # j undid its own decisions: the stack is back at ``top``
                    ok = False
                    break
                top = pushed
        if ok:
            return top
        top = _rollback(undo, mark, top, there, occ_there)
    return -1


@numba.njit(cache=True)
def _rollback(undo, mark, top, there, occ_there):
    """Undo every decision above ``mark``; returns ``mark``."""
    for k in range(top - 1, mark - 1, -1):
        a = undo[k]
        occ_there[there[a] >> 3] = -1
        there[a] = UNDECIDED
    return mark


@numba.njit(cache=True)
def next_configuration(static, table, reach, width, height, headings, turns, dist, ties, here, there, order,
                       occ_here, occ_there, undo):
    """Fill ``there`` (the next placement of every agent; entries already >= 0 are fixed:
    LaCAM's constraints, agents that may not move) by PIBT in ``order``. Returns whether a
    valid configuration was found: no two placements collide, no swaps, every agent stays or
    makes a valid move. ``occ_here``, ``occ_there`` (one entry per node) and ``undo`` (one per
    agent) are scratch arrays, all -1 on entry and on return."""
    count = here.shape[0]
    for i in range(count):
        occ_here[here[i] >> 3] = i
    top, ok = 0, True
    for i in range(count):  # the fixed placements first: they must not collide or swap
        c = there[i]
        if c == UNDECIDED:
            continue
        node = c >> 3
        if _collides_with(occ_there, there, table, reach, width, height, i, node % width, node // width, c & 7) \
                or occ_there[node] >= 0:
            ok = False
            break
        j = occ_here[node]
        if j >= 0 and j != i and there[j] != UNDECIDED and (there[j] >> 3) == (here[i] >> 3):
            ok = False
            break
        occ_there[node] = i
    if ok:  # whoever stands where a fixed placement goes must make room
        for i in range(count):
            c = there[i]
            if c == UNDECIDED or not ok:
                continue
            node = c >> 3
            x, y, h = node % width, node // width, c & 7
            for dy in range(-reach, reach + 1):
                oy = y + dy
                if not ok or oy < 0 or oy >= height:
                    continue
                for dx in range(-reach, reach + 1):
                    ox = x + dx
                    if ox < 0 or ox >= width:
                        continue
                    j = occ_here[oy * width + ox]
                    if j < 0 or j == i or there[j] != UNDECIDED or not table[h, here[j] & 7, dy + reach, dx + reach]:
                        continue
                    top = _push(j, static, table, reach, width, height, headings, turns, dist, ties, here, there,
                                occ_here, occ_there, undo, top)
                    if top < 0:
                        ok = False
                        break
    if ok:
        for i in order:
            if there[i] == UNDECIDED:
                top = _push(i, static, table, reach, width, height, headings, turns, dist, ties, here, there,
                            occ_here, occ_there, undo, top)
                if top < 0:
                    ok = False
                    break
    for i in range(count):
        occ_here[here[i] >> 3] = -1
        if there[i] != UNDECIDED:
            occ_there[there[i] >> 3] = -1
    undo[:] = -1
    return ok
