"""``mappohr demo``: D* Lite against the shipped MAPPOHR on airport-test (:mod:`mappohr.demo`)."""

from __future__ import annotations

from .command import Command, bounded, output_folder


def arguments(parser) -> None:
    """--out, --workers."""
    parser.add_argument("--out", default="runs/demo", metavar="DIR", help="default runs/demo")
    parser.add_argument("--workers", type=bounded(int, 1, 2), metavar="W",
                        help="processes the two planners run in, side by side (default: 2 where there are two "
                             "cores; 1: one after the other, in this process, with progress bars)")


def run(args) -> int:
    """Run the demo, print its report."""
    from ..demo import run_demo

    print(run_demo(output_folder(args.out), progress=True, workers=args.workers).report())
    return 0


COMMAND = Command(
    "demo", "D* Lite against the shipped MAPPOHR on airport-test, like the paper's Tables 1 and 2",
    "Run the D* Lite baseline and the shipped MAPPOHR policy on airport-test; print both tables and a summary "
    "side by side; write results, trajectories, a picture per case and one animation to --out.", arguments, run)
