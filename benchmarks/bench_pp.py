"""Prioritized planning in two settings, by default its two low levels: space-time A* (the old
one) against SIPP (the default).

    PYTHONPATH=src python benchmarks/bench_pp.py [--time-limit 30] [--new-time-limit 30] [--cases lax-8 lax-16]
    PYTHONPATH=src python benchmarks/bench_pp.py --old pibt-pp-exact --new pibt-pp --cases lax-32-train

Per case of each suite (built-in names or files, as ``mappohr.load_cases`` takes them): each
setting's status, seconds and cost (Added + Waiting plus the guide lengths, the solvers' own sum),
both run in this process one after the other with the same seed. Then per suite: cases solved,
the median seconds over all cases (a timeout counts its seconds) and over the cases both solved,
and the speed-up ratio of the medians (old / new). The settings (SETTINGS): ``spacetime`` and
``sipp`` plan each agent optimally around the same kind of reservations, so their costs differ
only where equally cheap paths of earlier agents were picked differently; ``pibt-pp`` is the
online controller's planning of everybody (parking at goals, shortest way first, the agent
that found no path first in the next order, SIPP keeping earliest arrivals only),
``pibt-pp-exact`` the same with exact SIPP.
"""

from __future__ import annotations

import argparse
import statistics

from bench_offline import problem_of

from mappohr import load_cases
from mappohr.control.pibt import PP_SETTINGS
from mappohr.planning.cbs import prioritized
from mappohr.planning.problem import Status


SETTINGS = {
    "spacetime": dict(low_level="spacetime"),
    "sipp": {},
    "pibt-pp": PP_SETTINGS,
    "pibt-pp-exact": {**PP_SETTINGS, "exact": True},
}


def run_suite(name: str, old: str, new: str, old_limit: float, new_limit: float) -> dict:
    print(f"\n{name}: old = {old}, time limit {old_limit:g} s; new = {new}, {new_limit:g} s per case")
    print(f"{'case':<10} {'agents':>6} | {'old':>8} {'s':>7} {'cost':>9} | {'new':>8} {'s':>7} {'cost':>9} | "
          f"{'speed-up':>8}")
    rows = []
    for scenario in load_cases(name):
        problem, _ = problem_of(scenario)
        before = prioritized(problem, old_limit, **SETTINGS[old])
        after = prioritized(problem, new_limit, **SETTINGS[new])
        rows.append((before, after))
        cost = lambda s: f"{s.cost:9.2f}" if s.status == Status.SOLVED else f"{'-':>9}"  # noqa: E731
        print(f"{scenario.name:<10} {len(problem.starts):>6} | {before.status:>8} {before.seconds:>7.2f} "
              f"{cost(before)} | {after.status:>8} {after.seconds:>7.3f} {cost(after)} | "
              f"{before.seconds / after.seconds:>7.1f}x")
    solved = [sum(s.status == Status.SOLVED for s in side) for side in zip(*rows)]
    medians = [statistics.median(s.seconds for s in side) for side in zip(*rows)]
    both = [(o, n) for o, n in rows if o.status == Status.SOLVED and n.status == Status.SOLVED]
    both_medians = [statistics.median(s.seconds for s in side) for side in zip(*both)] if both else [float("nan")] * 2
    both_costs = [sum(s.cost for s in side) for side in zip(*both)] if both else [float("nan")] * 2
    print(f"solved: old {solved[0]}/{len(rows)}, new {solved[1]}/{len(rows)}; median s (all cases): "
          f"old {medians[0]:.2f}, new {medians[1]:.3f}, speed-up {medians[0] / medians[1]:.1f}x; "
          f"both solved ({len(both)}): median s old {both_medians[0]:.2f}, new {both_medians[1]:.3f}, "
          f"speed-up {both_medians[0] / both_medians[1]:.1f}x, sum of costs new / old "
          f"{both_costs[1] / both_costs[0]:.3f}")
    return {"suite": name, "solved": solved, "medians": medians, "cases": len(rows)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", choices=SETTINGS, default="spacetime", help="the reference setting (default spacetime)")
    parser.add_argument("--new", choices=SETTINGS, default="sipp", help="the setting measured (default sipp)")
    parser.add_argument("--time-limit", type=float, default=30.0, help="seconds per case, old setting (default 30)")
    parser.add_argument("--new-time-limit", type=float, default=30.0, help="seconds per case, new setting (default 30)")
    parser.add_argument("--cases", nargs="+", default=["lax-8", "lax-16"], help="suites (default lax-8 lax-16)")
    args = parser.parse_args()
    warm, _ = problem_of(load_cases(args.cases[0])[0])  # load the compiled searches once, untimed
    prioritized(warm, 1.0, low_level="spacetime")
    prioritized(warm, 1.0)
    summary = [run_suite(name, args.old, args.new, args.time_limit, args.new_time_limit) for name in args.cases]
    print(f"\n{'suite':<10} {'cases':>5} {'old solved':>10} {'new solved':>10} {'old median s':>12} "
          f"{'new median s':>12} {'speed-up':>8}")
    for row in summary:
        print(f"{row['suite']:<10} {row['cases']:>5} {row['solved'][0]:>10} {row['solved'][1]:>10} "
              f"{row['medians'][0]:>12.2f} {row['medians'][1]:>12.3f} {row['medians'][0] / row['medians'][1]:>7.1f}x")


if __name__ == "__main__":
    main()
