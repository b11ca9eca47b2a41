"""The validator's pair check (a bounding-box pre-filter, then one vectorized shapely call)
against the plain loop over ticks and pairs, with shapely pair by pair, on good and on broken
trajectories: the same problems in the same order."""

import numpy as np
import pytest
import shapely
from hypothesis import given, settings, strategies as st

from mappohr.geometry import AIRCRAFT
from mappohr.validate import TOLERANCE, CaseReport, Geometry, _check_pairs, rotated

SQUARE = [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]


def placed(polygon, turns, cell, heading):
    """The polygon at ``cell`` and ``heading`` (the validator's rotation: the pair loop is under test)."""
    return shapely.Polygon(rotated(np.array(polygon, float), heading, turns) + (cell[0] + 0.5, cell[1] + 0.5))


def plain_pairs(polygons, turns, states, d):
    """Every tick, every pair i < j: closer than d (overlap at d = 0), then a swap. ``turns``
    and ``d``: one for all, or each agent's (a mixed fleet; a pair keeps the larger d)."""
    own = list(d) if isinstance(d, (list, tuple)) else [d] * len(states)
    turning = list(turns) if isinstance(turns, (list, tuple)) else [turns] * len(states)
    problems = []
    horizon = max(len(s) for s in states)
    for t in range(horizon):
        at = [s[min(t, len(s) - 1)] for s in states]
        for i in range(len(states)):
            for j in range(i + 1, len(states)):
                a = placed(polygons[i], turning[i], at[i][1:3], at[i][3])
                b = placed(polygons[j], turning[j], at[j][1:3], at[j][3])
                pair = max(own[i], own[j])
                close = shapely.distance(a, b) < pair - TOLERANCE if pair > 0 else \
                    shapely.area(shapely.intersection(a, b)) > TOLERANCE
                if close:
                    problems.append(f"tick {t}: agents {i} and {j} are closer than {pair:g}")
                if t > 0:
                    pa, pb = states[i][min(t - 1, len(states[i]) - 1)], states[j][min(t - 1, len(states[j]) - 1)]
                    if tuple(at[i][1:3]) == tuple(pb[1:3]) and tuple(at[j][1:3]) == tuple(pa[1:3]) and \
                            tuple(at[i][1:3]) != tuple(at[j][1:3]):
                        problems.append(f"tick {t - 1} -> {t}: agents {i} and {j} swap cells")
    return problems


def random_walks(rng, agents, ticks, size):
    """Random 8-connected walks (with waits) of uneven lengths, crowded enough to meet and swap."""
    out = []
    for _ in range(agents):
        cell = rng.integers(0, size, 2)
        heading = int(rng.integers(8))
        states = [[0, *cell.tolist(), heading]]
        for t in range(1, int(rng.integers(1, ticks + 1))):
            step = rng.integers(-1, 2, 2)
            cell = np.clip(cell + step, 0, size - 1)
            heading = int(rng.integers(8)) if step.any() else heading
            states.append([t, *cell.tolist(), heading])
        out.append(np.array(states, np.int64))
    return out


@settings(max_examples=40)
@given(seed=st.integers(0, 100_000), agents=st.integers(2, 7), ticks=st.integers(1, 30),
       shape=st.sampled_from([(SQUARE, False, 0.0), (SQUARE, False, 1.0), (AIRCRAFT, True, 1.0), (AIRCRAFT, True, 0.0),
                              (SQUARE, False, 0.5)]))
def test_pair_problems_are_those_of_the_plain_loop(seed, agents, ticks, shape):
    polygon, turns, d = shape
    rng = np.random.default_rng(seed)
    size = 6 if polygon is SQUARE else 25
    states = random_walks(rng, agents, ticks, size)
    geometries = [Geometry(np.zeros((size, size), bool), polygon, turns, d) for _ in range(agents)]
    report = CaseReport("random", True)
    _check_pairs(report, geometries, states)
    assert report.problems == plain_pairs([polygon] * agents, turns, states, d)


@settings(max_examples=25)
@given(seed=st.integers(0, 100_000), agents=st.integers(2, 6), ticks=st.integers(1, 20),
       distances=st.lists(st.sampled_from([0.0, 0.5, 1.0, 2.0]), min_size=6, max_size=6))
def test_a_mixed_fleet_keeps_each_pair_the_larger_of_its_two_distances(seed, agents, ticks, distances):
    rng = np.random.default_rng(seed)
    states = random_walks(rng, agents, ticks, 8)
    polygons = [SQUARE if k % 2 else AIRCRAFT for k in range(agents)]
    geometries = [Geometry(np.zeros((8, 8), bool), p, p is AIRCRAFT, x) for p, x in zip(polygons, distances)]
    report = CaseReport("mixed", True)
    _check_pairs(report, geometries, states)
    assert report.problems == plain_pairs(polygons, [p is AIRCRAFT for p in polygons], states, distances[:agents])


@pytest.mark.slow
def test_the_random_walks_meet_swap_and_touch():
    # The comparison above must see every kind of pair, or it proves little.
    seen = set()
    rng = np.random.default_rng(0)
    for _ in range(30):
        problems = plain_pairs([SQUARE] * 5, False, random_walks(rng, 5, 30, 6), 1.0)
        seen |= {"swap" if "swap" in p else "close" for p in problems}
    touching = [np.array([[0, 0, 0, 0]]), np.array([[0, 1, 0, 0]])]  # squares side by side, distance 0
    assert plain_pairs([SQUARE] * 2, False, touching, 0.0) == []
    report = CaseReport("touching", True)
    _check_pairs(report, [Geometry(np.zeros((3, 3), bool), SQUARE, False, 0.0)] * 2, touching)
    assert report.problems == [] and seen == {"swap", "close"}
