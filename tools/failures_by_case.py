"""Which cases the trained policies fail, greedily: one line per run, then a tally per case.

    python tools/failures_by_case.py runs/*/mappohr-* --cases runs/report3/data/airport-21 \
        runs/report3/data/airport-22 runs/report3/data/airport-23

Every run folder's last checkpoint is evaluated on the cases (folders of case files, in the
order given); runs whose last checkpoint is short of the run's ticks (not finished), cannot
be read or does not fit the environment are skipped with a line saying so. A case that most
policies fail points at an encounter the policy class cannot answer; failures spread thinly
over many cases point at noise between seeds. Labels are ``<folder>/<case>``.
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

from mappohr import load_cases
from mappohr.control.registry import learned_controller
from mappohr.evaluate import evaluate
from mappohr.learn.checkpoint import latest_checkpoint, read


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run folders of report_learning or mappohr train")
    parser.add_argument("--cases", nargs="+", type=Path, required=True, help="folders of case files")
    args = parser.parse_args()
    cases, labels = [], []
    for folder in args.cases:
        for scenario in load_cases(folder):
            cases.append(scenario)
            labels.append(f"{folder.name}/{scenario.name}")
    tally, evaluated = Counter(), 0
    for run in args.runs:
        checkpoint = latest_checkpoint(run)
        try:
            data = read(checkpoint) if checkpoint else None
            if data is None or data["progress"]["ticks"] < data["settings"]["steps"]:
                print(f"{run}: skipped, not finished")
                continue
            controller = learned_controller(data["settings"]["algo"]).name
            result = evaluate(controller, cases, checkpoint=str(checkpoint))
        except ValueError as error:  # an unreadable checkpoint, one that does not fit, or of no known learner
            print(f"{run}: skipped, {error}")
            continue
        failed = [label for label, row in zip(labels, result.rows) if not row.success]
        tally.update(failed)
        evaluated += 1
        print(f"{run}: {result.successes}/{len(cases)}, failed {' '.join(failed) or 'none'}")
    print(f"policies evaluated: {evaluated}; failures per case: "
          + (", ".join(f"{label} {count}" for label, count in tally.most_common()) or "none"))


if __name__ == "__main__":
    main()
