"""Train MAPPOHR briefly, then evaluate the checkpoint against the D* Lite baseline.

A real training run, only a very short one: MAPPO with the paper's heuristics and rules
(``mappohr``, the ``fast`` preset) learns for ``--ticks`` environment ticks on the paper's
training suite ``airport-train`` (two aircraft per case), writes a checkpoint, and its greedy
policy then plays the first ``--eval-cases`` cases of the test suite ``airport-test`` beside
D* Lite and the policy shipped with the package (trained for 2,000,000 ticks)::

    python examples/train_and_evaluate.py                       # 20,000 ticks, about 15 s
    python examples/train_and_evaluate.py --ticks 300000 --eval-cases 10 --out runs/longer

A brief run does not make a good policy; it shows the steps. Into ``--out``: ``train/`` (the
run folder: ``log.csv``, ``tensorboard/``, ``checkpoint-<ticks>.pt``), ``training.png`` (the
training curves), and ``evaluate-brief/``, ``evaluate-shipped/``, ``evaluate-dstar/`` (each
``results.csv``, ``agents.csv``, ``trajectories.json``). The same ``--seed`` gives the same
run and the same evaluation, but for the measured seconds (Planning, and so Total).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import mappohr
from mappohr.evaluate import evaluate
from mappohr.learn import train_algo
from mappohr.plots import plot_training
from mappohr.validate import validate_file


def main(argv: list[str] | None = None) -> int:
    """Train, evaluate three controllers, print their tables; 1 if a claimed success is refuted."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=20_000, help="environment ticks to train for (default 20000)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the training and the evaluation (default 0)")
    parser.add_argument("--eval-cases", type=int, default=3, help="cases of airport-test to evaluate on (default 3)")
    parser.add_argument("--out", type=Path, default=Path("runs") / "train-and-evaluate",
                        help="output folder (default runs/train-and-evaluate)")
    args = parser.parse_args(argv)

    # 1. Train. The test suite is never trained on: we train on airport-train.
    training = mappohr.load_cases("airport-train")
    run = args.out / "train"
    print(f"training mappohr for {args.ticks} ticks on airport-train ({len(training)} cases)...", flush=True)
    started = time.perf_counter()
    # force=True: a run folder left by an earlier run of this script is started afresh
    # (mappohr refuses to mix two runs in one folder otherwise).
    checkpoint = train_algo("mappohr", training, run, seed=args.seed, steps=args.ticks, force=True,
                            progress_bar=sys.stderr.isatty())
    seconds = time.perf_counter() - started
    print(f"trained in {seconds:.1f} s: {checkpoint}")
    curves = plot_training([run], args.out / "training.png", labels=[f"mappohr, {args.ticks} ticks"])

    # 2. Evaluate the checkpoint greedily, beside the shipped policy and D* Lite, on the same
    #    cases with the same seeds (case i is played with seed + i).
    cases = mappohr.load_cases("airport-test")[:args.eval_cases]
    contenders = {"brief": ("mappohr", str(checkpoint)),  # our checkpoint
                  "shipped": ("mappohr", None),            # the package's policy
                  "dstar": ("dstar", None)}                # the paper's baseline
    summary = []
    refuted = 0
    for label, (controller, policy) in contenders.items():
        result = evaluate(controller, cases, seed=args.seed, checkpoint=policy)
        _, trajectories = result.write(args.out / f"evaluate-{label}")
        reports = validate_file(trajectories)  # re-check every success with exact geometry
        refuted += sum(r.refuted for r in reports)
        print(f"\n{label} ({controller}{', ' + policy if policy else ''}):")
        print(result.table())
        mean_total = sum(r.total for r in result.rows) / len(result.rows)
        summary.append((label, result.successes, mean_total, sum(not r.refuted for r in reports if r.claimed_success)))

    print(f"\n{'policy':<10} {'solved':>8} {'mean Total':>11} {'validated':>10}")
    for label, solved, mean_total, confirmed in summary:
        print(f"{label:<10} {f'{solved}/{len(cases)}':>8} {mean_total:>11.2f} {confirmed:>10}")
    print(f"\nA run of {args.ticks} ticks is far too short for a good policy (the shipped one trained for "
          "2,000,000); it shows the steps, not what MAPPOHR can do.")
    print(f"wrote {run}, {curves} and the evaluations in {args.out}")
    return 1 if refuted else 0


if __name__ == "__main__":
    sys.exit(main())
