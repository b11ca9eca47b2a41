"""Prioritized planning on its two low levels: space-time A* (the old one) against SIPP (the default).

    PYTHONPATH=src python benchmarks/bench_pp.py [--time-limit 30] [--sipp-time-limit 30] [--cases lax-8 lax-16]

Per case of each suite (built-in names or files, as ``mappohr.load_cases`` takes them): each
solver's status, seconds and cost (Added + Waiting plus the guide lengths, the solvers' own sum),
both run in this process one after the other with the same seed. Then per suite: cases solved,
the median seconds over all cases (a timeout counts its seconds) and over the cases both solved,
and the speed-up ratio of the medians (old / new). Both solvers plan each agent optimally around
the same kind of reservations, so their costs differ only where equally cheap paths of earlier
agents were picked differently.
"""

from __future__ import annotations

import argparse
import statistics

from bench_offline import problem_of

from mappohr import load_cases
from mappohr.planning.cbs import prioritized
from mappohr.planning.problem import Status


def run_suite(name: str, old_limit: float, new_limit: float) -> dict:
    print(f"\n{name}: spacetime time limit {old_limit:g} s, SIPP {new_limit:g} s per case")
    print(f"{'case':<10} {'agents':>6} | {'old':>8} {'s':>7} {'cost':>9} | {'sipp':>8} {'s':>7} {'cost':>9} | "
          f"{'speed-up':>8}")
    rows = []
    for scenario in load_cases(name):
        problem, _ = problem_of(scenario)
        old = prioritized(problem, old_limit, low_level="spacetime")
        new = prioritized(problem, new_limit)
        rows.append((old, new))
        cost = lambda s: f"{s.cost:9.2f}" if s.status == Status.SOLVED else f"{'-':>9}"  # noqa: E731
        print(f"{scenario.name:<10} {len(problem.starts):>6} | {old.status:>8} {old.seconds:>7.2f} {cost(old)} | "
              f"{new.status:>8} {new.seconds:>7.3f} {cost(new)} | {old.seconds / new.seconds:>7.1f}x")
    solved = [sum(s.status == Status.SOLVED for s in side) for side in zip(*rows)]
    medians = [statistics.median(s.seconds for s in side) for side in zip(*rows)]
    both = [(o, n) for o, n in rows if o.status == Status.SOLVED and n.status == Status.SOLVED]
    both_medians = [statistics.median(s.seconds for s in side) for side in zip(*both)] if both else [float("nan")] * 2
    print(f"solved: old {solved[0]}/{len(rows)}, sipp {solved[1]}/{len(rows)}; median s (all cases): "
          f"old {medians[0]:.2f}, sipp {medians[1]:.3f}, speed-up {medians[0] / medians[1]:.1f}x; "
          f"median s (both solved, {len(both)}): old {both_medians[0]:.2f}, sipp {both_medians[1]:.3f}, "
          f"speed-up {both_medians[0] / both_medians[1]:.1f}x")
    return {"suite": name, "solved": solved, "medians": medians, "cases": len(rows)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--time-limit", type=float, default=30.0, help="seconds per case, old solver (default 30)")
    parser.add_argument("--sipp-time-limit", type=float, default=30.0, help="seconds per case, SIPP (default 30)")
    parser.add_argument("--cases", nargs="+", default=["lax-8", "lax-16"], help="suites (default lax-8 lax-16)")
    args = parser.parse_args()
    warm, _ = problem_of(load_cases(args.cases[0])[0])  # load the compiled searches once, untimed
    prioritized(warm, 1.0, low_level="spacetime")
    prioritized(warm, 1.0)
    summary = [run_suite(name, args.time_limit, args.sipp_time_limit) for name in args.cases]
    print(f"\n{'suite':<10} {'cases':>5} {'old solved':>10} {'sipp solved':>11} {'old median s':>12} "
          f"{'sipp median s':>13} {'speed-up':>8}")
    for row in summary:
        print(f"{row['suite']:<10} {row['cases']:>5} {row['solved'][0]:>10} {row['solved'][1]:>11} "
              f"{row['medians'][0]:>12.2f} {row['medians'][1]:>13.3f} {row['medians'][0] / row['medians'][1]:>7.1f}x")


if __name__ == "__main__":
    main()
