"""Train a learned planner on several seeds, measure it against the baselines, ship the median seed.

    python tools/report_learning.py --algo mappohr --seeds 0 1 2 --steps 2000000 --out runs/report [--ship]

1. Data, made once in ``OUT/data`` by seeded functions: training layouts (the airport made
   with other seeds, 40 generated cases each, used for training beside ``airport-train``) and
   unseen layouts (three more seeds, 10 cases each, never trained on).
2. Training, two seeds at a time (one torch thread each), ``OUT/<algo>-<seed>``; a finished
   run is reused. Each run's wall time is recorded.
3. Evaluation (greedy) of every seed on ``airport-test`` and on the unseen layouts, beside
   ``dstar`` (the paper's baseline), ``rules`` and ``random`` (floors).
4. The median seed, ranked by Total on the training cases (never by the test suite), is the
   one shipped with ``--ship`` (as ``src/mappohr/data/policies/<algo>.pt``).

Prints a table and writes ``OUT/report.json``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from mappohr import load_cases, load_map, save_map
from mappohr.cases import generate_cases, write_cases
from mappohr.evaluate import evaluate
from mappohr.learn.checkpoint import export_policy
from mappohr.learn.config import TrainSettings
from mappohr.learn.mappo import train
from mappohr.maps import make_airport

TRAIN_LAYOUTS = (11, 12)
UNSEEN_LAYOUTS = (21, 22, 23)


def make_data(folder: Path, train_layouts=TRAIN_LAYOUTS) -> tuple[list[Path], list[Path]]:
    """Generated training and unseen suites on airports made with other seeds."""
    suites = {}
    for seed, count in [(s, 40) for s in train_layouts] + [(s, 10) for s in UNSEEN_LAYOUTS]:
        suite = folder / f"airport-{seed}"
        if not suite.is_dir():
            map_path = save_map(make_airport(seed), folder / "maps" / f"airport-{seed}.map")
            write_cases(generate_cases(load_map(map_path), 2, count, 0.9, seed=1000 + seed), suite)
        suites[seed] = suite
    return [suites[s] for s in train_layouts], [suites[s] for s in UNSEEN_LAYOUTS]


def train_seed(algo: str, seed: int, steps: int, cases: list[str], out: str, overrides: dict) -> dict:
    """One training run of the ``fast`` preset with ``overrides`` (reused when it finished)."""
    run = Path(out)
    done = run / "done.json"
    if done.exists():
        return json.loads(done.read_text())
    settings = TrainSettings.preset_settings("fast", algo=algo, steps=steps, seed=seed, **overrides)
    began = time.perf_counter()
    checkpoint = train(settings, load_cases(cases), run, resume=True, progress_bar=False)
    record = {"seed": seed, "checkpoint": str(checkpoint), "seconds": time.perf_counter() - began}
    done.write_text(json.dumps(record))
    return record


def summary(result) -> dict:
    """Success count and sums of a suite's evaluation."""
    rows = result.rows
    return {"success": sum(r.success for r in rows), "cases": len(rows),
            **{k: sum(getattr(r, k) for r in rows) for k in ("added", "planning", "waiting", "total")}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", default="mappohr")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=2_000_000)
    parser.add_argument("--out", default="runs/report")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--ship", action="store_true", help="export the median seed's policy into the package")
    parser.add_argument("--anneal", action="store_true", help="learning rate and entropy bonus fall linearly to 0")
    parser.add_argument("--temperature", type=float, default=1.0,
                        help="rollout temperature reached at half the run (TrainSettings.temperature)")
    parser.add_argument("--train-layouts", type=int, nargs="+", default=list(TRAIN_LAYOUTS),
                        help="seeds of the generated airport layouts trained on beside airport-train (default 11 12)")
    args = parser.parse_args()
    out = Path(args.out)
    if set(args.train_layouts) & set(UNSEEN_LAYOUTS):
        parser.error(f"layouts {UNSEEN_LAYOUTS} are the unseen ones: train on others")
    train_suites, unseen_suites = make_data(out / "data", tuple(args.train_layouts))
    training_cases = ["airport-train"] + [str(p) for p in train_suites]
    unseen = [c for suite in unseen_suites for c in load_cases(suite)]

    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        runs = list(pool.map(train_seed, [args.algo] * len(args.seeds), args.seeds, [args.steps] * len(args.seeds),
                             [training_cases] * len(args.seeds), [str(out / f"{args.algo}-{s}") for s in args.seeds],
                             [{"anneal": args.anneal, "temperature": args.temperature}] * len(args.seeds)))

    report = {"algo": args.algo, "steps": args.steps, "anneal": args.anneal, "temperature": args.temperature,
              "training_cases": training_cases, "seeds": [], "baselines": {}}
    for name in ("dstar", "rules", "random"):
        report["baselines"][name] = {"airport-test": summary(evaluate(name, "airport-test")),
                                     "unseen": summary(evaluate(name, unseen))}
    for run in runs:
        checkpoint = run["checkpoint"]
        report["seeds"].append({
            "seed": run["seed"], "checkpoint": checkpoint, "train_seconds": run["seconds"],
            "airport-train": summary(evaluate(args.algo, "airport-train", checkpoint=checkpoint)),
            "airport-test": summary(evaluate(args.algo, "airport-test", checkpoint=checkpoint)),
            "unseen": summary(evaluate(args.algo, unseen, checkpoint=checkpoint)),
        })
    ranked = sorted(report["seeds"], key=lambda r: (-r["airport-train"]["success"], r["airport-train"]["total"]))
    median = ranked[len(ranked) // 2]
    report["median_seed"] = median["seed"]

    print(f"{args.algo}, {args.steps} ticks per seed, trained on {', '.join(training_cases)}")
    print(f"{'':<22} {'airport-test':>22} {'unseen layouts':>22} {'train s':>8}")
    line = lambda name, r, s="": print(f"{name:<22} {r['airport-test']['success']:>4}/{r['airport-test']['cases']:<3} "
                                       f"Total {r['airport-test']['total']:>8.1f} {r['unseen']['success']:>4}/"
                                       f"{r['unseen']['cases']:<3} Total {r['unseen']['total']:>8.1f} {s:>8}")
    for r in report["seeds"]:
        line(f"{args.algo} seed {r['seed']}" + (" (median)" if r is median else ""), r, f"{r['train_seconds']:.0f}")
    for key in ("airport-test", "unseen"):
        report[f"median_{key}"] = {k: statistics.median(r[key][k] for r in report["seeds"]) for k in ("success", "total")}
    print(f"{'median over seeds':<22} {report['median_airport-test']['success']:>4}    Total "
          f"{report['median_airport-test']['total']:>8.1f} {report['median_unseen']['success']:>4}    Total "
          f"{report['median_unseen']['total']:>8.1f}")
    for name, r in report["baselines"].items():
        line(name, r)
    (out / "report.json").write_text(json.dumps(report, indent=1))
    if args.ship:
        target = Path(__file__).resolve().parents[1] / "src" / "mappohr" / "data" / "policies" / f"{args.algo}.pt"
        print(f"shipped seed {median['seed']}: {export_policy(median['checkpoint'], target)}")


if __name__ == "__main__":
    main()
