"""Make a small benchmark in MovingAI's formats: a 32 x 32 map and a scenario file of tasks.

This is how ``blocks-32-32.map`` and ``blocks-32-32-random-1.scen`` beside this script were
made, once, with the default seed; run it again to see that it writes the same two files::

    python examples/movingai/make_benchmark.py --out /tmp/bench

MovingAI's grid benchmark (https://movingai.com/benchmarks) stores a map as text, one
character per cell, and a scenario (``.scen``) as one task per line: a start, a goal and the
length of the shortest path between them for a point agent on the 8-connected grid, where a
straight step costs 1, a diagonal one sqrt(2) and no diagonal step cuts the corner of a
blocked cell. Multi-agent solvers take the first N tasks of a file as N agents. The optimal
lengths here are computed with mappohr's own A* under exactly those rules.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

import mappohr
from mappohr.planning import astar, move_graph

SIZE = 32
TASKS = 32


def make_map(rng: np.random.Generator) -> mappohr.GridMap:
    """A 32 x 32 map: a few rectangular blocks (buildings) and scattered single obstacles."""
    blocked = np.zeros((SIZE, SIZE), dtype=bool)
    for _ in range(7):  # buildings of 2 to 5 cells a side
        w, h = rng.integers(2, 6, size=2)
        x, y = rng.integers(0, SIZE - w), rng.integers(0, SIZE - h)
        blocked[y:y + h, x:x + w] = True
    blocked |= rng.random((SIZE, SIZE)) < 0.08  # and 8 % of the cells at random
    return mappohr.GridMap(blocked, name="blocks-32-32")


def make_tasks(grid: mappohr.GridMap, rng: np.random.Generator, count: int) -> list[tuple]:
    """``count`` tasks ((start, goal, optimal length)) for point agents: every start different
    from the others, every goal too, each goal reachable from its start and not its start."""
    model = mappohr.collision_model(grid, mappohr.Footprint.preset("point"), 0.0)
    graph = move_graph(model, connectivity=8)
    free = [(int(x), int(y)) for y, x in zip(*np.nonzero(~grid.blocked))]
    tasks, starts, goals = [], set(), set()
    while len(tasks) < count:
        start, goal = (free[i] for i in rng.choice(len(free), size=2, replace=False))
        if start in starts or goal in goals:
            continue
        path = astar(graph, start, goal)
        if not math.isfinite(path.length):  # the goal lies in another part of the map
            continue
        starts.add(start)
        goals.add(goal)
        tasks.append((start, goal, path.length))
    return tasks


def scen_text(map_file: str, grid: mappohr.GridMap, tasks: list[tuple]) -> str:
    """The tasks in MovingAI's ``.scen`` format (version 1): tab-separated bucket, map file,
    map width and height, start x and y, goal x and y, optimal length. The bucket groups tasks
    by length, four cells a bucket, as in MovingAI's files."""
    lines = ["version 1"]
    for (sx, sy), (gx, gy), length in tasks:
        lines.append("\t".join(map(str, (int(length // 4), map_file, grid.width, grid.height, sx, sy, gx, gy,
                                         f"{length:.8f}"))))
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    """Write the map and the scenario file into ``--out``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).parent, help="folder (default: beside this script)")
    parser.add_argument("--seed", type=int, default=1, help="random seed of the map and the tasks (default 1)")
    args = parser.parse_args(argv)

    rng = np.random.default_rng(args.seed)
    grid = make_map(rng)
    tasks = make_tasks(grid, rng, TASKS)
    args.out.mkdir(parents=True, exist_ok=True)
    map_path = mappohr.save_map(grid, args.out / "blocks-32-32.map")
    scen_path = args.out / "blocks-32-32-random-1.scen"
    scen_path.write_text(scen_text(map_path.name, grid, tasks), encoding="utf-8")
    print(f"wrote {map_path} ({grid.free_cells} free cells) and {scen_path} ({len(tasks)} tasks)")


if __name__ == "__main__":
    main()
