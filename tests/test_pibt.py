"""PIBT's push chain: a crowd in a one-cell corridor, each agent wanting the next one's cell,
is decided in one call without recursion and moves up as a whole."""

import numpy as np

from mappohr import Footprint, GridMap
from mappohr.geometry import collision_model
from mappohr.planning.graph import move_graph
from mappohr.planning.pibt import UNDECIDED, Grid, next_configuration

CHAIN = 1000  # agents in the chain, each one frame of the push stack


def corridor_chain(count: int, free_ahead: int):
    """``count`` point agents at x = 0 .. count - 1 of a corridor one cell high, with
    ``free_ahead`` free cells before the east wall, every goal at its east end; PIBT's arrays
    for them, the agent at the back first."""
    width = count + free_ahead
    graph = move_graph(collision_model(GridMap(np.zeros((1, width), bool)), Footprint.preset("point"), 0.0), 4)
    static, table, reach, headings = graph.compiled
    x = np.arange(width)
    dist = np.tile((width - 1 - x).astype(np.float64), (count, 1))
    ties = np.zeros((count, len(headings) + 1))
    here = np.arange(count, dtype=np.int64) * 8  # node x at heading 0
    scratch = (np.full(width, -1, np.int64), np.full(width, -1, np.int64), np.full(count, -1, np.int64))
    return (Grid(static, table, reach, width, 1, headings, False, np.zeros(count, np.int64)), dist, ties, here,
            np.full(count, UNDECIDED, np.int64), np.arange(count, dtype=np.int64), *scratch)


def test_a_push_chain_of_hundreds_of_agents_moves_the_whole_chain():
    arrays = corridor_chain(CHAIN, free_ahead=5)
    here, there, occ_here, occ_there, undo = arrays[3], arrays[4], *arrays[6:]
    assert next_configuration(*arrays)
    before, after = here >> 3, there >> 3
    assert len(set(after.tolist())) == CHAIN, "no two agents on one cell"
    assert (np.abs(after - before) <= 1).all(), "each moved to a neighbour or stayed"
    assert (after == before + 1).all(), "the back agent pushed the whole chain one cell east"
    assert (occ_here == -1).all() and (occ_there == -1).all() and (undo == -1).all(), "scratch left as found"


def test_a_chain_against_the_wall_stays_where_it_is():
    arrays = corridor_chain(CHAIN, free_ahead=0)
    here, there = arrays[3], arrays[4]
    assert next_configuration(*arrays), "everyone can at least stay"
    assert (there == here).all()
