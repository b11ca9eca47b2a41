"""Offline solvers: time per case of CBS and prioritized planning, and how it grows with agents.

    python benchmarks/bench_offline.py [--time-limit 60] [--cases 5] [--seed 40]

Part 1, on ``airport-test``: per case, CBS's status, seconds, CBS nodes, low-level expansions
and its optimum (Added + Waiting); PP's seconds and cost, and PP's gap to the optimum.
Part 2, on the airport with 2, 3 and 4 aircraft (d = 1, every case with conflicting guide
paths, generated with ``--seed``): how many of ``--cases`` CBS and PP solve within the limit,
and their median seconds over the solved ones. The reference run in the same process is the
static guide paths (one A* per agent), to read the seconds against.
"""

from __future__ import annotations

import argparse
import statistics
import time

from mappohr import load_cases, load_map
from mappohr.cases import generate_cases
from mappohr.env.world import case_data
from mappohr.planning import guide_paths, scenario_graph
from mappohr.planning.cbs import cbs, prioritized
from mappohr.planning.problem import Problem, Status


def problem_of(scenario) -> tuple[Problem, float]:
    """The solver's input and the sum of the guide lengths (to turn costs into Added + Waiting)."""
    data = case_data(scenario)
    problem = Problem(scenario_graph(scenario), tuple(a.start for a in scenario.agents), data.headings,
                      tuple(a.goal for a in scenario.agents), data.tick_limit)
    return problem, sum(data.guide_lengths)


def guide_seconds(scenario) -> float:
    began = time.perf_counter()
    guide_paths(scenario)
    return time.perf_counter() - began


def airport_test(limit: float) -> None:
    print(f"airport-test, time limit {limit:.0f} s per case")
    print(f"{'case':<9} {'cbs':>8} {'s':>7} {'nodes':>6} {'expansions':>11} {'optimum':>8} | "
          f"{'pp s':>6} {'pp':>7} {'gap':>6}")
    for scenario in load_cases("airport-test"):
        problem, guides = problem_of(scenario)
        best, fast = cbs(problem, limit), prioritized(problem, limit)
        optimum = best.cost - guides if best.status == Status.SOLVED else float("nan")
        pp = fast.cost - guides if fast.status == Status.SOLVED else float("nan")
        print(f"{scenario.name:<9} {best.status:>8} {best.seconds:>7.2f} {best.nodes:>6} {best.expansions:>11} "
              f"{optimum:>8.2f} | {fast.seconds:>6.2f} {pp:>7.2f} {pp - optimum:>6.2f}")


def scaling(limit: float, count: int, seed: int) -> None:
    grid = load_map("airport")
    print(f"\nagents on the airport: {count} conflicting cases each (seed {seed}), time limit {limit:.0f} s")
    print(f"{'agents':>6} {'guides ms':>10} {'cbs solved':>11} {'cbs median s':>13} {'pp solved':>10} "
          f"{'pp median s':>12}")
    for agents in (2, 3, 4):
        cases = generate_cases(grid, agents, count, 1.0, seed=seed + agents)
        reference = statistics.median(guide_seconds(c) for c in cases) * 1000
        rows = {"cbs": [], "pp": []}
        for scenario in cases:
            problem, _ = problem_of(scenario)
            for name, solve in (("cbs", cbs), ("pp", prioritized)):
                solution = solve(problem, limit)
                if solution.status == Status.SOLVED:
                    rows[name].append(solution.seconds)
        cells = [f"{len(rows[n])}/{count}" for n in ("cbs", "pp")]
        medians = [f"{statistics.median(rows[n]):.2f}" if rows[n] else "-" for n in ("cbs", "pp")]
        print(f"{agents:>6} {reference:>10.1f} {cells[0]:>11} {medians[0]:>13} {cells[1]:>10} {medians[1]:>12}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--time-limit", type=float, default=60.0, help="seconds per case and solver (default 60)")
    parser.add_argument("--cases", type=int, default=5, help="cases per agent count (default 5)")
    parser.add_argument("--seed", type=int, default=40, help="seed of the generated cases (default 40)")
    args = parser.parse_args()
    # Load the compiled searches once, untimed.
    problem_of(load_cases("airport-test")[0])
    cbs(problem_of(load_cases("airport-test")[0])[0], args.time_limit)
    airport_test(args.time_limit)
    scaling(args.time_limit, args.cases, args.seed)


if __name__ == "__main__":
    main()
