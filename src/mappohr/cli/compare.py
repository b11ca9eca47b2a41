"""``mappohr compare``: the learning comparison (:mod:`mappohr.compare`)."""

from __future__ import annotations

from ..errors import InputError
from ..learn.registry import LEARNERS
from ..scenario import load_cases
from .command import Command, bounded, output_folder, refuse_test_suite


def arguments(parser) -> None:
    """The learners, the training cases and budget, the seeds, the output, the test cases, the workers."""
    parser.add_argument("--algos", default=",".join(LEARNERS), metavar="A,B,...",
                        help=f"comma-separated (default all {len(LEARNERS)}: {', '.join(LEARNERS)})")
    parser.add_argument("--cases", nargs="+", default=["airport-train"], metavar="CASES", help="training cases")
    parser.add_argument("--steps", type=bounded(int, 1, 10**10), required=True, metavar="N", help="environment ticks per run")
    parser.add_argument("--seeds", type=bounded(int, 1, 100), default=3, metavar="K", help="seeds 0..K-1 (default 3)")
    parser.add_argument("--out", required=True, metavar="DIR")
    parser.add_argument("--test-cases", default="airport-test", metavar="CASES", help="default airport-test")
    parser.add_argument("--workers", type=bounded(int, 1, 256), default=2, metavar="W", help="parallel trainings (default 2)")
    parser.add_argument("--cluster", metavar="ADDRESS",
                        help="train on the Dask scheduler at ADDRESS (tcp://HOST:8786) instead, as mappohr benchmark "
                             "does; OUT must be on a file system every worker sees at the same path")


def run(args) -> int:
    """Train, evaluate, draw; print the table."""
    from ..compare import compare, markdown

    refuse_test_suite(load_cases(args.cases))  # the trainings load them again, in their workers
    out = output_folder(args.out)
    try:
        table = compare(args.algos.split(","), args.cases, args.steps, args.seeds, out, args.test_cases,
                        args.workers, args.cluster, progress=True)
    except InputError:
        raise
    except ValueError as err:
        raise InputError.one("mappohr compare", "", str(err)) from None
    print(markdown(table))
    print(f"wrote {out}/comparison.png, comparison.md, comparison.json")
    return 0


COMMAND = Command(
    "compare", "the paper's learning comparison: train every variant and seed, one figure, one table",
    "Train every algorithm for every seed in parallel worker processes or on a Dask cluster (--cluster; one "
    "torch thread each), then draw "
    "training return, success rate and Total against ticks (mean over seeds and spread) in OUT/comparison.png, "
    "and tabulate each one's final greedy metrics on the test suite beside dstar, rules and random in "
    "OUT/comparison.md: a row is one run, for a learner its seed of median Total, named in the seed column. "
    "Finished runs are reused.", arguments, run)
