"""``mappohr plot``: draw each case of a trajectories file as a PNG."""

from __future__ import annotations

from .command import MALFORMED, Command, output_folder, trajectories_problem


def arguments(parser) -> None:
    """TRAJECTORIES, --out, --case."""
    parser.add_argument("trajectories", metavar="TRAJECTORIES")
    parser.add_argument("--out", required=True, metavar="DIR", help="folder for the PNG files")
    parser.add_argument("--case", metavar="N", help="only this case: a 0-based index or a case name")


def run(args) -> int:
    """Draw; print the files."""
    from ..plots import plot_trajectories

    try:
        files = plot_trajectories(args.trajectories, output_folder(args.out), args.case)
    except MALFORMED as err:
        raise trajectories_problem(args.trajectories, err) from None
    print("\n".join(str(f) for f in files))
    return 0


COMMAND = Command(
    "plot", "draw each case of a trajectories file as a PNG",
    "A PNG per case: the map, guide paths dashed, actual paths solid, footprints at the start, the goal, at "
    "intervals and where an agent waited, backed off or replanned (marked), the safety zone at the closest "
    "approach; the case's metrics in the title.", arguments, run)
