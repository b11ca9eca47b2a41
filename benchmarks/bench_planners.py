"""Guide-path A*, D* Lite's first plan and its repair, beside libtcod's C A*, on the airport.

    pip install tcod   # benchmark-only dependency
    python benchmarks/bench_planners.py [--pairs 30] [--seed 0]

Aircraft, safety distance 1, 8-connected, on the built-in airport map. For random start/goal
pairs (guide paths of at least 60 cells), in the same run:

- our A* over the footprint-aware directed move graph (search time only);
- libtcod's A* (``tcod.path.AStar``, C) on the heading-0 admissibility grid: the reference;
- D* Lite's first plan with another aircraft parked across the middle of the path, and its
  repair after that aircraft moves one cell and the agent one step (edges changed, printed).

Compiled code is warmed up first; figures are medians over the pairs.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from mappohr import Footprint, collision_model, load_map
from mappohr.geometry import DIRECTIONS
from mappohr.planning import DStarLite, astar, move_graph


def random_pairs(graph, rng, count, min_length=60):
    height, width = graph.shape
    cells = [(x, y) for y in range(height) for x in range(width) if graph.static_edges[y, x].any()]
    pairs = []
    while len(pairs) < count:
        a, b = (cells[i] for i in rng.choice(len(cells), 2, replace=False))
        result = astar(graph, a, b)
        if result.found and len(result.path) >= min_length:
            pairs.append((a, b, result.path))
    return pairs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pairs", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    import tcod  # imported here: a benchmark-only dependency

    grid = load_map("airport")
    model = collision_model(grid, Footprint.preset("aircraft"), 1.0)
    graph = move_graph(model, 8)
    pairs = random_pairs(graph, np.random.default_rng(args.seed), args.pairs)
    reference = tcod.path.AStar((~model.cspace[0]).astype(np.int8).T, diagonal=2 ** 0.5)

    warm = DStarLite(graph, pairs[0][0], pairs[0][1])  # compile (or load) the kernels first
    warm.plan()
    warm.replan(pairs[0][2][1], [(*pairs[0][2][5], 0)])
    ours, theirs, first, repair, changed, expansions = [], [], [], [], [], []
    for start, goal, path in pairs:
        result = astar(graph, start, goal)
        ours.append(result.time_s)
        expansions.append(result.expansions)
        began = time.perf_counter()
        reference.get_path(*start, *goal)
        theirs.append(time.perf_counter() - began)

        # Another aircraft parked across the middle of the path, heading along it.
        mid = len(path) // 2
        step = (path[mid + 1][0] - path[mid][0], path[mid + 1][1] - path[mid][1])
        heading = DIRECTIONS.index(step)
        other = (*path[mid], heading)
        planner = DStarLite(graph, start, goal, [other])
        first.append(planner.plan().time_s)
        moved = (other[0] + step[0], other[1] + step[1], heading)
        if not model.admissible(moved[0], moved[1], heading):
            moved = other[:2] + ((heading + 1) % 8,)
        fixed = planner.replan(path[1], [moved])
        repair.append(fixed.time_s)
        changed.append(planner.changed_edges)

    ms = lambda xs: 1e3 * statistics.median(xs)
    print(f"airport {grid.width}x{grid.height}, aircraft, d = 1, 8-connected, {len(pairs)} pairs "
          f"(median guide path {statistics.median(len(p) for *_, p in pairs)} cells, "
          f"{statistics.median(expansions):.0f} expansions)")
    print(f"A* (ours, numba)         {ms(ours):7.3f} ms median")
    print(f"A* (libtcod, C)          {ms(theirs):7.3f} ms median   ours / tcod = {ms(ours) / ms(theirs):.2f}  (target <= 2)")
    print(f"D* Lite first plan       {ms(first):7.3f} ms median   (target <= 10)")
    print(f"D* Lite repair           {ms(repair):7.3f} ms median   (target <= 1; "
          f"{statistics.median(changed):.0f} edges changed, median)")


if __name__ == "__main__":
    main()
