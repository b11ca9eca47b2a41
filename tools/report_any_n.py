"""MAPPOHR for any number of aircraft (``mappohr-n``) on cases it never saw, by agent count.

    python tools/report_any_n.py --seeds 0 1 2 --steps 400000 --out runs/report-any-n \
        [--counts 2 4 8 16] [--cases 100] [--baselines dstar,rhcr,lacam] [--time-limit 5] [--workers 2]

1. Held-out cases, made once in ``OUT/data`` by seeded functions: for each agent count, half
   on generated airport layouts (``make_airport`` with seeds 41 to 45, never trained on) and
   half on DFW (a real airport never trained on), ``--cases`` in all.
2. Training, two seeds at a time, on the built-in ``-train`` suites of 2, 4 and 8 aircraft
   (the paper's airport, LAX and ATL; never a test suite): ``OUT/mappohr-n-<seed>``, reused
   when finished.
3. Evaluation of each seed, greedy and sampled (the median of three evaluation seeds), beside
   the baselines (``lacam`` within ``--time-limit`` seconds a case); every success is checked
   by the exact-geometry validator, and one it refutes counts as a failure. ``rhcr`` runs up
   to ``--rhcr-up-to`` aircraft (it takes minutes an episode beyond 16).

Prints a table by agent count (success rate, mean Total over all cases) and writes
``OUT/report.json``. Each evaluation's figures are kept in ``OUT/figures`` as soon as they are
known, so a long run can be read before it ends, and a rerun reuses them.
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
from mappohr.maps import make_airport
from mappohr.validate import validate_case

import report_learning  # noqa: E402  (tools/ is on the path when run as a script)

HELD_OUT_LAYOUTS = (41, 42, 43, 44, 45)
TRAINING = ("airport-train", "airport-4-train", "airport-8-train", "lax-4-train", "lax-8-train",
            "atl-4-train", "atl-8-train")
SAMPLING_SEEDS = (0, 1, 2)


def held_out(folder: Path, count: int, cases: int) -> Path:
    """``cases`` cases of ``count`` aircraft: half on the held-out generated layouts, half on DFW."""
    suite = folder / f"held-out-{count}"
    if not suite.is_dir():
        dense = None if count >= 8 else 0.9  # many aircraft nearly always conflict
        made = []
        per_layout = -(-(cases // 2) // len(HELD_OUT_LAYOUTS))
        for seed in HELD_OUT_LAYOUTS:
            grid = load_map(save_map(make_airport(seed), folder / "maps" / f"airport-{seed}.map"))
            made += generate_cases(grid, count, per_layout, dense, seed=5000 + seed)
        made = made[:cases // 2]
        made += generate_cases(load_map("dfw"), count, cases - len(made), dense, seed=6000 + count)
        write_cases([replace(case, name=f"case-{k:03d}") for k, case in enumerate(made)], suite)
    return suite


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=400_000)
    parser.add_argument("--counts", type=int, nargs="+", default=[2, 4, 8, 16])
    parser.add_argument("--cases", type=int, default=100, help="held-out cases per agent count")
    parser.add_argument("--baselines", default="dstar,rhcr,lacam")
    parser.add_argument("--time-limit", type=float, default=5.0, help="seconds a case for lacam")
    parser.add_argument("--sampling-seeds", type=int, nargs="+", default=list(SAMPLING_SEEDS))
    parser.add_argument("--rhcr-up-to", type=int, default=16, help="rhcr only up to this many aircraft (it is slow)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="runs/report-any-n")
    args = parser.parse_args()
    out = Path(args.out)
    suites = {n: str(held_out(out / "data", n, args.cases)) for n in args.counts}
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
                if name == "rhcr" and n > args.rhcr_up_to:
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
        figures = {key: job.result() for key, job in jobs.items()}

    def median(sampled: bool, n: int) -> dict:
        """The median over the training seeds (and the sampling seeds) of a figure."""
        keys = [k for k in figures if k[1] == n and k[0].startswith("seed ") and ("sampled" in k[0]) == sampled]
        return {m: statistics.median(figures[k][m] for k in keys) for m in ("success", "total")}

    report = {"steps": args.steps, "training": TRAINING, "runs": runs,
              "figures": {f"{name} @ {n}": value for (name, n), value in figures.items()}}
    print(f"mappohr-n, {args.steps} ticks per seed, seeds {args.seeds}, trained on {', '.join(TRAINING)}")
    print(f"{'':<28}" + "".join(f"{f'N = {n}':>20}" for n in args.counts))
    rows = [("mappohr-n greedy (median)", lambda n: median(False, n)),
            ("mappohr-n sampled (median)", lambda n: median(True, n))]
    rows += [(name, lambda n, name=name: figures.get((name, n))) for name in baselines]
    for label, get in rows:
        cells = [get(n) for n in args.counts]
        report.setdefault("table", {})[label] = cells
        print(f"{label:<28}" + "".join(f"{c['success']:>9.2f} {c['total']:>9.1f} " if c else f"{'not run':>20}"
                                       for c in cells))
    atomic_write_text(out / "report.json", json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
