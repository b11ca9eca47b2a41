"""``mappohr plot-training``: draw return, success rate and Total curves from training runs."""

from __future__ import annotations

from ..errors import InputError
from .command import Command, output_file


def arguments(parser) -> None:
    """RUN_DIR..., --out."""
    parser.add_argument("runs", nargs="+", metavar="RUN_DIR")
    parser.add_argument("--out", default="training.png", metavar="FILE", help="default: training.png")


def run(args) -> int:
    """Draw; print the file."""
    from ..plots import plot_training

    out = output_file(args.out, (".png", ".pdf", ".svg"))
    try:
        print(plot_training(args.runs, out))
    except (OSError, ValueError, KeyError) as err:
        raise InputError.one(args.runs[0], "log.csv", f"cannot read the training log: {err}") from None
    return 0


COMMAND = Command(
    "plot-training", "draw return, success rate and Total curves from training runs",
    "One figure with three panels against environment ticks: mean episode return, success rate and Total, one "
    "line per run folder (its log.csv).", arguments, run)
