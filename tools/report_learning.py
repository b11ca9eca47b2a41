"""Train a learned planner on several seeds, measure it against the baselines, ship the median seed.

    python tools/report_learning.py --algo mappohr --seeds 0 1 2 --steps 2000000 --out runs/report \
        [--anneal] [--set KEY=VALUE ...] [--train-layouts SEED ...] [--with-shipped] [--ship]

1. Data, made once in ``OUT/data`` by seeded functions: training layouts (the airport made
   with other seeds, 40 generated cases each, used for training beside ``airport-train``),
   unseen layouts (three more seeds, 10 cases each) and validation layouts (six more, 20
   cases each); the last two are never trained on.
2. Training, two seeds at a time (one torch thread each), ``OUT/<algo>-<seed>``; a finished
   run is reused. Each run's wall time is recorded.
3. Evaluation (greedy) of every seed on the validation cases, ``airport-test`` and the unseen
   layouts, beside ``dstar`` (the paper's baseline), ``rules`` and ``random`` (floors), and
   with ``--with-shipped`` the policy the package ships now (the one ``--ship`` would replace).
4. The median seed, ranked by success and then Total on ``airport-train`` (never by the test
   suite or the unseen layouts), is the one shipped with ``--ship`` (as
   ``src/mappohr/data/policies/<algo>.pt``). Settings are chosen on the validation figures,
   never on the test suite.

Prints a table and writes ``OUT/report.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import fields
from pathlib import Path

from mappohr import load_cases, load_map, save_map
from mappohr.cases import generate_cases, write_cases
from mappohr.compare import BASELINES
from mappohr.control.registry import learned_controller
from mappohr.evaluate import evaluate
from mappohr.files import atomic_write_text
from mappohr.learn.checkpoint import export_policy
from mappohr.learn.config import TrainSettings
from mappohr.learn.mappo import train
from mappohr.learn.registry import LEARNERS
from mappohr.maps import make_airport

TRAIN_LAYOUTS = (11, 12)
UNSEEN_LAYOUTS = (21, 22, 23)
VALIDATION_LAYOUTS = (31, 32, 33, 34, 35, 36)
SUITES = ("validation", "airport-test", "unseen")


def make_data(folder: Path, train_layouts=TRAIN_LAYOUTS) -> dict[str, list[Path]]:
    """Generated suites on airports made with other seeds: ``train`` (40 cases per layout),
    ``unseen`` (10 per layout) and ``validation`` (20 per layout), each seeded."""
    plan = {"train": (train_layouts, 40, 1000), "unseen": (UNSEEN_LAYOUTS, 10, 1000),
            "validation": (VALIDATION_LAYOUTS, 20, 2000)}
    suites = {}
    for role, (layouts, count, case_seed) in plan.items():
        suites[role] = []
        for seed in layouts:
            suite = folder / f"airport-{seed}"
            if not suite.is_dir():
                map_path = save_map(make_airport(seed), folder / "maps" / f"airport-{seed}.map")
                write_cases(generate_cases(load_map(map_path), 2, count, 0.9, seed=case_seed + seed), suite)
            suites[role].append(suite)
    return suites


def train_seed(algo: str, seed: int, steps: int, cases: list[str], out: str, overrides: dict) -> dict:
    """One training run of the ``fast`` preset with ``overrides``, reused when it finished with
    the same settings (the run folder may have been moved since)."""
    run = Path(out)
    done = run / "done.json"
    settings = TrainSettings.preset_settings("fast", algo=algo, steps=steps, seed=seed, **overrides)
    if done.exists():
        record = json.loads(done.read_text())
        wanted, made = settings.to_dict(), record.get("settings", settings.to_dict())
        # A setting added since that run was made is missing from its record: it ran as the default.
        made = {**{f.name: f.default for f in fields(TrainSettings)}, **made}
        differing = [f"{k}: {made.get(k)!r} there, {v!r} asked" for k, v in wanted.items() if made.get(k) != v]
        if differing:
            raise SystemExit(f"{done}: that run was made with other settings ({'; '.join(differing)}); "
                             "choose another --out")
        return {**record, "checkpoint": str(run / Path(record["checkpoint"]).name)}
    began = time.perf_counter()
    checkpoint = train(settings, load_cases(cases), run, resume=True, progress_bar=False)
    record = {"seed": seed, "checkpoint": checkpoint.name, "seconds": time.perf_counter() - began,
              "settings": settings.to_dict()}
    atomic_write_text(done, json.dumps(record))
    return {**record, "checkpoint": str(checkpoint)}


def parse_setting(text: str, parser: argparse.ArgumentParser) -> tuple[str, object]:
    """``KEY=VALUE`` into a TrainSettings field and a value of that field's type."""
    key, _, value = text.partition("=")
    own_flags = ("algo", "preset", "seed", "steps")  # set by --algo, --seeds, --steps
    defaults = {f.name: f.default for f in fields(TrainSettings) if f.default is not None and f.name not in own_flags}
    if not value or key not in defaults:
        parser.error(f"--set {text}: expected KEY=VALUE with KEY one of {', '.join(sorted(defaults))}")
    kind = type(defaults[key])
    if kind is bool:
        if value.lower() not in ("true", "false", "1", "0"):
            parser.error(f"--set {text}: {value!r} is not true or false")
        return key, value.lower() in ("true", "1")
    try:
        return key, kind(value)
    except ValueError:
        parser.error(f"--set {text}: {value!r} is not a {kind.__name__}")


def summary(result) -> dict:
    """Success count and sums of a suite's evaluation."""
    rows = result.rows
    return {"success": sum(r.success for r in rows), "cases": len(rows),
            **{k: sum(getattr(r, k) for r in rows) for k in ("added", "planning", "waiting", "total")}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    # TrainSettings are MAPPO's: the tool trains MAPPO's variants.
    parser.add_argument("--algo", default="mappohr",
                        choices=[name for name, spec in LEARNERS.items() if spec.family == "mappo"])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=2_000_000)
    parser.add_argument("--out", default="runs/report")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--ship", action="store_true", help="export the median seed's policy into the package")
    parser.add_argument("--with-shipped", action="store_true",
                        help="also evaluate the policy the package ships now, on the same suites (row 'shipped')")
    parser.add_argument("--anneal", action="store_true", help="learning rate and entropy bonus fall linearly to 0")
    parser.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                        help="other TrainSettings of the fast preset, e.g. --set entropy=0 ticks_per_update=16384")
    parser.add_argument("--train-layouts", type=int, nargs="+", default=list(TRAIN_LAYOUTS),
                        help="seeds of the generated airport layouts trained on beside airport-train (default 11 12)")
    args = parser.parse_args()
    out = Path(args.out)
    if set(args.train_layouts) & set(UNSEEN_LAYOUTS + VALIDATION_LAYOUTS):
        parser.error(f"layouts {UNSEEN_LAYOUTS} are the unseen ones and {VALIDATION_LAYOUTS} the validation ones: "
                     "train on others")
    overrides = {"anneal": args.anneal, **dict(parse_setting(text, parser) for text in args.set)}
    data = make_data(out / "data", tuple(args.train_layouts))
    training_cases = ["airport-train"] + [str(p) for p in data["train"]]
    suites = {"airport-test": "airport-test",
              **{role: [c for suite in data[role] for c in load_cases(suite)] for role in ("unseen", "validation")}}

    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        runs = list(pool.map(train_seed, [args.algo] * len(args.seeds), args.seeds, [args.steps] * len(args.seeds),
                             [training_cases] * len(args.seeds), [str(out / f"{args.algo}-{s}") for s in args.seeds],
                             [overrides] * len(args.seeds)))

    report = {"algo": args.algo, "steps": args.steps, "settings": overrides,
              "training_cases": training_cases, "seeds": [], "baselines": {}}
    for name in BASELINES:
        report["baselines"][name] = {key: summary(evaluate(name, cases)) for key, cases in suites.items()}
    controller = learned_controller(args.algo).name
    for run in runs:
        report["seeds"].append({"seed": run["seed"], "checkpoint": run["checkpoint"], "train_seconds": run["seconds"],
                                **{key: summary(evaluate(controller, cases, checkpoint=run["checkpoint"]))
                                   for key, cases in {"airport-train": "airport-train", **suites}.items()}})
    if args.with_shipped:  # the policy a new run would replace, measured by the same code
        report["shipped"] = {key: summary(evaluate(controller, cases))
                             for key, cases in {"airport-train": "airport-train", **suites}.items()}
    # The median seed by the training cases (never by the test suite or the unseen layouts).
    ranked = sorted(report["seeds"], key=lambda r: (-r["airport-train"]["success"], r["airport-train"]["total"]))
    median = ranked[len(ranked) // 2]
    # One run stands for the learner: the median seed, on every suite (a median of each column
    # apart would mix seeds, and its figures would not add up).
    report["median_seed"] = median["seed"]

    print(f"{args.algo}, {args.steps} ticks per seed, {overrides}, trained on {', '.join(training_cases)}")
    print(f"{'':<24}" + "".join(f"{key:>24}" for key in SUITES) + f"{'train s':>9}")
    cell = lambda r: f"{r['success']:>6g}/{r['cases']:<4} Total {r['total']:>8.1f}"
    line = lambda name, r, s="": print(f"{name:<24}" + "".join(f"{cell(r[key]):>24}" for key in SUITES) + f"{s:>9}")
    for r in report["seeds"]:
        line(f"{args.algo} seed {r['seed']}" + (" (median)" if r is median else ""), r, f"{r['train_seconds']:.0f}")
    if "shipped" in report:
        line("shipped now", report["shipped"])
    for name, r in report["baselines"].items():
        line(name, r)
    atomic_write_text(out / "report.json", json.dumps(report, indent=1))
    if args.ship:
        target = Path(__file__).resolve().parents[1] / "src" / "mappohr" / "data" / "policies" / f"{args.algo}.pt"
        print(f"shipped seed {median['seed']}: {export_policy(median['checkpoint'], target)}")


if __name__ == "__main__":
    main()
