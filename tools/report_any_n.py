"""MAPPOHR for any number of aircraft (``mappohr-n``) on cases it never saw, by agent count.

    python tools/report_any_n.py --seeds 0 1 2 --steps 250000 --out runs/report-any-n \
        [--counts 2 4 8 16] [--cases 100] [--baselines dstar,rhcr,lacam] [--time-limit 5] [--workers 2] [--ship]

1. Held-out cases, made once in ``OUT/data`` by seeded functions: for each agent count, half
   on generated airport layouts (``make_airport`` with seeds 41 to 45, never trained on) and
   half on DFW (a real airport never trained on), ``--cases`` in all.
2. Training, two seeds at a time, on the built-in ``-train`` suites of 2, 4 and 8 aircraft
   (the paper's airport, LAX and ATL; never a test suite): ``OUT/mappohr-n-<seed>``, reused
   when finished.
3. Evaluation of each seed, greedy and sampled (the median of three evaluation seeds), beside
   the baselines (``lacam`` within ``--time-limit`` seconds a case); every success is checked
   by the exact-geometry validator, and one it refutes counts as a failure. ``rhcr`` runs up
   to ``--rhcr-up-to`` aircraft (at 16 it takes 30 s a case on average, minutes on some).
4. The seed shipped with ``--ship`` (as ``src/mappohr/data/policies/mappohr-n.pt``) is the best,
   greedy, on validation cases of 4 and 8 aircraft (20 each, on five more generated layouts):
   success first, then Total; never chosen by the held-out cases.

The same evaluations run on ``airport-test`` (the paper's 2-aircraft test suite, never trained
on). Prints a table by agent count and for ``airport-test`` (success rate, mean Total over all
cases), then each of the learner issue's goals, met or not, and writes ``OUT/report.json``.
Each evaluation's figures are kept in ``OUT/figures`` as soon as they are known, so a long run
can be read before it ends, and a rerun reuses them.
"""

from __future__ import annotations

import argparse
import json
import statistics
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

from mappohr import load_map, save_map
from mappohr.cases import generate_cases, write_cases
from mappohr.evaluate import evaluate
from mappohr.files import atomic_write_text
from mappohr.learn.checkpoint import export_policy
from mappohr.maps import make_airport
from mappohr.validate import validate_case

import report_learning  # noqa: E402  (tools/ is on the path when run as a script)

HELD_OUT_LAYOUTS = (41, 42, 43, 44, 45)
TRAINING = ("airport-train", "airport-4-train", "airport-8-train", "lax-4-train", "lax-8-train",
            "atl-4-train", "atl-8-train")
SAMPLING_SEEDS = (0, 1, 2)
TEST = "airport-test"
# The shipped seed is the best, greedy, on these (success, then Total): the layouts
# report_learning validates on, which nothing here trains or reports on.
VALIDATION_LAYOUTS = report_learning.VALIDATION_LAYOUTS[:5]
VALIDATION_COUNTS = (4, 8)
VALIDATION_CASES = 20


def density(count: int) -> float | None:
    """The share of cases whose guides must conflict: none asked for from 8 aircraft on, where
    nearly every case conflicts anyway."""
    return None if count >= 8 else 0.9


def layout_cases(folder: Path, layouts, count: int, cases: int, seed: int) -> list:
    """``cases`` seeded cases of ``count`` aircraft, spread over airports generated with ``layouts``."""
    per_layout = -(-cases // len(layouts))
    made = []
    for layout in layouts:
        grid = load_map(save_map(make_airport(layout), folder / "maps" / f"airport-{layout}.map"))
        made += generate_cases(grid, count, per_layout, density(count), seed=seed + layout)
    return made[:cases]


def suite_of(folder: Path, made: list) -> str:
    """The cases written as a suite folder (once; a rerun reads it again)."""
    write_cases([replace(case, name=f"case-{k:03d}") for k, case in enumerate(made)], folder)
    return str(folder)


def held_out(folder: Path, count: int, cases: int) -> str:
    """``cases`` cases of ``count`` aircraft: half on the held-out generated layouts, half on DFW."""
    suite = folder / f"held-out-{count}"
    if suite.is_dir():
        return str(suite)
    made = layout_cases(folder, HELD_OUT_LAYOUTS, count, cases // 2, 5000)
    made += generate_cases(load_map("dfw"), count, cases - len(made), density(count), seed=6000 + count)
    return suite_of(suite, made)


def validation(folder: Path, count: int) -> str:
    """The cases the shipped seed is chosen on: generated layouts neither trained on nor held out."""
    suite = folder / f"validation-{count}"
    if suite.is_dir():
        return str(suite)
    return suite_of(suite, layout_cases(folder, VALIDATION_LAYOUTS, count, VALIDATION_CASES, 7000))


def measured(controller: str, suite: str, checkpoint: str | None = None, seed: int = 0, sample: bool = False,
             time_limit: float | None = None, keep: str | None = None) -> dict:
    """Success rate (successes the validator confirms) and mean Total of one evaluation; kept
    in the file ``keep`` as soon as it is known, and read from there when a rerun finds it."""
    if keep and Path(keep).exists():
        return json.loads(Path(keep).read_text())
    result = evaluate(controller, suite, seed=seed, checkpoint=checkpoint, sample=sample, time_limit=time_limit)
    confirmed = [row.success and not validate_case(record, Path(suite)).refuted
                 for row, record in zip(result.rows, result.cases)]
    figure = {"success": sum(confirmed) / len(result.rows), "cases": len(result.rows),
              "total": sum(row.total for row in result.rows) / len(result.rows)}
    if keep:
        atomic_write_text(Path(keep), json.dumps(figure))
    return figure


def goals(table: dict, columns: list) -> list[tuple[str, bool]]:
    """The learner issue's goals, each with whether the medians meet it: success at least D* Lite's
    and Total at most D* Lite's at every count, success 0.9 at 8, and on the test suite every
    case solved at most 0.8 x D* Lite's Total."""
    checks = []
    dstar = dict(zip(columns, table.get("dstar", [None] * len(columns))))
    for mode in ("greedy", "sampled"):
        learner = dict(zip(columns, table[f"mappohr-n {mode} (median)"]))
        for n in columns:
            if n == TEST or not dstar[n]:
                continue
            mine, theirs = learner[n], dstar[n]
            checks.append((f"{mode}, N = {n}: success {mine['success']:.2f} >= D* Lite's {theirs['success']:.2f}",
                           mine["success"] >= theirs["success"]))
            checks.append((f"{mode}, N = {n}: Total {mine['total']:.1f} <= D* Lite's {theirs['total']:.1f}",
                           mine["total"] <= theirs["total"]))
        if 8 in learner:
            checks.append((f"{mode}, N = 8: success {learner[8]['success']:.2f} >= 0.9", learner[8]["success"] >= 0.9))
        if TEST in learner and dstar.get(TEST):
            mine, theirs = learner[TEST], dstar[TEST]
            checks.append((f"{mode}, {TEST}: success {mine['success']:.2f} = 1 and Total {mine['total']:.1f} <= "
                           f"0.8 x D* Lite's {theirs['total']:.1f}",
                           mine["success"] == 1 and mine["total"] <= 0.8 * theirs["total"]))
    return checks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=250_000)
    parser.add_argument("--counts", type=int, nargs="+", default=[2, 4, 8, 16])
    parser.add_argument("--cases", type=int, default=100, help="held-out cases per agent count")
    parser.add_argument("--baselines", default="dstar,rhcr,lacam")
    parser.add_argument("--time-limit", type=float, default=5.0, help="seconds a case for lacam")
    parser.add_argument("--sampling-seeds", type=int, nargs="+", default=list(SAMPLING_SEEDS))
    parser.add_argument("--rhcr-up-to", type=int, default=16, help="rhcr only up to this many aircraft (it is slow)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="runs/report-any-n")
    parser.add_argument("--ship", action="store_true",
                        help="copy the seed best on the validation cases to src/mappohr/data/policies/mappohr-n.pt")
    args = parser.parse_args()
    out = Path(args.out)
    # The held-out cases by agent count, then the paper's test suite (2 aircraft), whose goal
    # is its own: every case, at most 0.8 x D* Lite's Total.
    suites = {**{n: held_out(out / "data", n, args.cases) for n in args.counts}, TEST: TEST}
    baselines = [b for b in args.baselines.split(",") if b]

    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        runs = list(pool.map(report_learning.train_seed, ["mappohr-n"] * len(args.seeds), args.seeds,
                             [args.steps] * len(args.seeds), [list(TRAINING)] * len(args.seeds),
                             [str(out / f"mappohr-n-{s}") for s in args.seeds], [{}] * len(args.seeds)))
        jobs = {}
        kept = out / "figures"
        kept.mkdir(parents=True, exist_ok=True)
        keep = lambda label, n: str(kept / f"{label.replace(' ', '-')}-at-{n}.json")  # noqa: E731
        for n, suite in suites.items():
            for name in baselines:
                if name == "rhcr" and n != TEST and n > args.rhcr_up_to:
                    continue
                jobs[(name, n)] = pool.submit(measured, name, suite,
                                              time_limit=args.time_limit if name == "lacam" else None,
                                              keep=keep(f"{name}-{args.time_limit:g}s" if name == "lacam" else name, n))
            for run in runs:
                label = f"seed {run['seed']}"
                jobs[(label, n)] = pool.submit(measured, "mappohr-n", suite, run["checkpoint"],
                                               keep=keep(f"{label}-{args.steps}", n))
                for s in args.sampling_seeds:
                    jobs[(f"{label} sampled {s}", n)] = pool.submit(
                        measured, "mappohr-n", suite, run["checkpoint"], s, True,
                        keep=keep(f"{label}-{args.steps}-sampled-{s}", n))
        checks = {(run["seed"], n): pool.submit(measured, "mappohr-n", validation(out / "data", n), run["checkpoint"],
                                                keep=keep(f"validation-seed-{run['seed']}-{args.steps}", n))
                  for run in runs for n in VALIDATION_COUNTS}
        figures = {key: job.result() for key, job in jobs.items()}
        checked = {key: job.result() for key, job in checks.items()}
    score = lambda run: (-sum(checked[run["seed"], n]["success"] for n in VALIDATION_COUNTS),  # noqa: E731
                         sum(checked[run["seed"], n]["total"] for n in VALIDATION_COUNTS))
    best = min(runs, key=score)

    def median(sampled: bool, n: int, prefix: str = "seed ") -> dict:
        """The median over the training seeds (or those of ``prefix``) and the sampling seeds of a figure."""
        keys = [k for k in figures if k[1] == n and k[0].startswith(prefix) and ("sampled" in k[0]) == sampled]
        return {m: statistics.median(figures[k][m] for k in keys) for m in ("success", "total")}

    report = {"steps": args.steps, "training": TRAINING, "runs": runs,
              "figures": {f"{name} @ {n}": value for (name, n), value in figures.items()},
              "validation": {f"seed {seed} @ {n}": value for (seed, n), value in checked.items()},
              "best_seed": best["seed"]}
    print(f"mappohr-n, {args.steps} ticks per seed, seeds {args.seeds}, trained on {', '.join(TRAINING)}")
    columns = list(suites)
    print(f"{'':<28}" + "".join(f"{n if n == TEST else f'N = {n}':>20}" for n in columns))
    rows = [("mappohr-n greedy (median)", lambda n: median(False, n)),
            ("mappohr-n sampled (median)", lambda n: median(True, n)),
            (f"seed {best['seed']} (best) greedy", lambda n: median(False, n, f"seed {best['seed']}")),
            (f"seed {best['seed']} (best) sampled", lambda n: median(True, n, f"seed {best['seed']}"))]
    rows += [(name, lambda n, name=name: figures.get((name, n))) for name in baselines]
    for label, get in rows:
        cells = [get(n) for n in columns]
        report.setdefault("table", {})[label] = cells
        print(f"{label:<28}" + "".join(f"{c['success']:>9.2f} {c['total']:>9.1f} " if c else f"{'not run':>20}"
                                       for c in cells))
    report["goals"] = goals(report["table"], columns)
    for goal, met in report["goals"]:
        print(f"{'met' if met else 'NOT met':>8}: {goal}")
    atomic_write_text(out / "report.json", json.dumps(report, indent=1))
    if args.ship:
        target = Path(__file__).resolve().parents[1] / "src" / "mappohr" / "data" / "policies" / "mappohr-n.pt"
        print(f"shipped seed {best['seed']}: {export_policy(best['checkpoint'], target)}")


if __name__ == "__main__":
    main()
