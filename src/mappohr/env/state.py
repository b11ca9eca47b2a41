"""The world's arrays as named records, and the one structure the compiled code takes.

Each record is a ``NamedTuple`` of arrays (and a few numbers) over the agents, one per concept;
the world (:mod:`.world`) owns them, changes them in place tick by tick, and replaces a record
only when one of its arrays must grow. The compiled calls of a tick (:mod:`.tick`, :mod:`.risk`,
:mod:`.rules`, :mod:`.observation`) read the fields by name, so two arrays of the same type can
no longer be swapped by position.

They take the records together as one :class:`WorldArrays`, a numba structref: the records are
unboxed once, when it is built, and a call then costs one pointer. Passed as namedtuples, every
call would fingerprint and unbox each record afresh (about 1.4 us a record and 0.25 us an
array with numba 0.68), some 40 us on a tick of two aircraft that takes about 200.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
from numba.core import types
from numba.experimental import structref


class Rules(NamedTuple):
    """How the world plays, fixed for its life: the mode and its actions, the mask's domain
    rules, the look-ahead of the probes, the decision cap and the base rewards' terms."""

    guided: bool            # Move, Wait, Back, Replan on a guide path; else the grid moves and Wait
    n_actions: int
    wait: int               # the action a masked or unknown one becomes
    rule_mask: bool         # the paper's rules 2 to 6 on top of validity
    lookahead: int          # n: guide nodes (and cells up and down) probed ahead
    cap: int                # decisions an agent may take; -1: no cap
    paper_rewards: bool     # the paper's -1/L step term; else the metric preset's -(step length)
    collision_reward: float
    arrival_reward: float


class Tables(NamedTuple):
    """The case's look-up tables, never changed by a tick: the collision model, the moves of the
    map and each agent's static cost-to-go."""

    # A mixed fleet (docs/model.md#mixed-fleets): agent i's pose at heading h is kind8[i] + h,
    # the index of the three tables below; one kind: kind8 is all 0 and poses are headings.
    table: np.ndarray          # (8K, 8K, 2r+1, 2r+1) bool: poses a, b collide at offset (dx + r, dy + r)
    reach: int                 # r: no collision beyond this offset on either axis
    cspace: np.ndarray         # (8K, H, W) bool: the footprint at that pose at (x, y) meets the map
    static_edges: np.ndarray   # (H, W, 8K) bool: the move of that pose's heading out of (x, y) is valid
    kind8: np.ndarray          # (N,) 8 * each agent's kind
    grid_headings: np.ndarray  # grid mode: the heading of each move action
    costs: np.ndarray          # (N, H, W): each agent's static cost-to-go, inf where it cannot go home
    start_costs: np.ndarray    # (N,): the cost-to-go from each start
    guide_lengths: np.ndarray  # (N,): each global guide path's length
    width: int
    height: int


class Agents(NamedTuple):
    """Every agent's state: where it stands, how far along its guide path, what stopped it, what
    the rules remember of it."""

    cells: np.ndarray            # (N, 2) x, y
    headings: np.ndarray         # (N,)
    goals: np.ndarray            # (N, 2)
    k: np.ndarray                # (N,): its node on its guide path
    arrived: np.ndarray          # (N,) bool, as the next four
    collided: np.ndarray
    capped: np.ndarray           # out of decisions
    active: np.ndarray           # none of the three: it can still move
    replanned_alone: np.ndarray  # rule 2 made it replan (once)
    replan_failed: np.ndarray    # its last Replan found no path, and it has not moved since
    decisions: np.ndarray        # (N,): ticks whose mask left it two or more actions
    last_action: np.ndarray      # (N,): executed on the last tick; -1 before the first


class History(NamedTuple):
    """Every agent's history stack: the cells it moved out of, oldest first; Back pops the top."""

    cells: np.ndarray   # (N, T, 2), with room for one more push
    length: np.ndarray  # (N,)


class Guides(NamedTuple):
    """Every agent's guide path as a row padded to the longest (with room for the node a Back
    puts in front)."""

    cells: np.ndarray       # (N, L, 2)
    headings: np.ndarray    # (N, L): the heading of the step into each node, -1 at node 0
    cumulative: np.ndarray  # (N, L): the Euclidean length up to each node
    length: np.ndarray      # (N,): nodes in use


class Risks(NamedTuple):
    """The risk probes of the current state (docs/model.md#collision-risk), written by
    :func:`.risk.probe_world`, read by the rules, the observation and the controllers."""

    at_cell: np.ndarray     # (N, N) uint64: bit k-1, i's guide node k meets j at j's cell
    at_next: np.ndarray     # (N, N) uint64: ... at j's next guide node
    guide_risk: np.ndarray  # (N, n) bool: risk(i, k)
    updown: np.ndarray      # (N, 2n) bool: i's footprint k cells up, then down, meets the map or another
    back_risk: np.ndarray   # (N,) bool: i's Back target meets another
    pair_risk: np.ndarray   # (N, N) bool: i's next step meets j at j's cell or next node
    next_nodes: np.ndarray  # (N, 3): x, y, heading of i's next guide node ...
    has_next: np.ndarray    # (N,) bool: ... where it has one and can still move


class Trail(NamedTuple):
    """What the world records of the run: every agent's states and actions, and the counters
    the metrics read."""

    cells: np.ndarray         # (T + 1, N, 2): row t, the cells at state t
    headings: np.ndarray      # (T + 1, N)
    actions: np.ndarray       # (T + 1, N): row t, executed from state t to t + 1
    arrival_tick: np.ndarray  # (N,): -1 until it arrives
    travelled: np.ndarray     # (N,): Euclidean length moved
    waiting: np.ndarray       # (N,): ticks it stood still before it arrived


class TickBuffers(NamedTuple):
    """Scratch of one tick, filled by :func:`.tick.begin_tick` and :func:`.tick.finish_tick`,
    and the counts the world reads after it."""

    executed: np.ndarray        # (N,): the actions executed
    forbidden: np.ndarray       # (N,) bool: the action given was masked and became Wait
    left: np.ndarray            # (N,): L, the way to go when the tick began
    before: np.ndarray          # (N, 2): the cells when the tick began
    arrived_before: np.ndarray  # (N,) bool
    collided_now: np.ndarray    # (N,) bool: collided in this tick
    arrived_now: np.ndarray     # (N,) bool: arrived in this tick
    terms: np.ndarray           # (N,): the step term of the reward
    base: np.ndarray            # (N,): the base reward
    counts: np.ndarray          # (6,): see begin_tick and finish_tick
    summary: np.ndarray         # (3,): arrived and not collided, collided, active


def tick_buffers(count: int) -> TickBuffers:
    """Fresh scratch for ``count`` agents."""
    return TickBuffers(executed=np.zeros(count, np.int64), forbidden=np.zeros(count, bool), left=np.zeros(count),
                       before=np.zeros((count, 2), np.int64), arrived_before=np.zeros(count, bool),
                       collided_now=np.zeros(count, bool), arrived_now=np.zeros(count, bool), terms=np.zeros(count),
                       base=np.zeros(count), counts=np.zeros(6, np.int64), summary=np.zeros(3, np.int64))


def empty_risks(count: int, lookahead: int) -> Risks:
    """Probe results for ``count`` agents and a look-ahead of ``lookahead``, all clear."""
    return Risks(at_cell=np.zeros((count, count), np.uint64), at_next=np.zeros((count, count), np.uint64),
                 guide_risk=np.zeros((count, lookahead), bool), updown=np.zeros((count, 2 * lookahead), bool),
                 back_risk=np.zeros(count, bool), pair_risk=np.zeros((count, count), bool),
                 next_nodes=np.zeros((count, 3), np.int64), has_next=np.zeros(count, bool))


@structref.register
class WorldArraysType(types.StructRef):
    """The numba type of :class:`WorldArrays`."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class WorldArrays(structref.StructRefProxy):
    """Every record of one world (``rules``, ``tables``, ``agents``, ``history``, ``guides``,
    ``risks``, ``trail``, ``buffers``), the one argument the compiled calls share; made by
    :func:`world_arrays`. It holds the records' arrays themselves, not copies: a new one is
    needed only when a record is replaced."""


_FIELDS = ["rules", "tables", "agents", "history", "guides", "risks", "trail", "buffers"]
structref.define_proxy(WorldArrays, WorldArraysType, _FIELDS)


@numba.njit(cache=True)
def world_arrays(rules: Rules, tables: Tables, agents: Agents, history: History, guides: Guides, risks: Risks,
                 trail: Trail, buffers: TickBuffers) -> WorldArrays:
    """The records together, for the compiled calls."""
    return WorldArrays(rules, tables, agents, history, guides, risks, trail, buffers)
