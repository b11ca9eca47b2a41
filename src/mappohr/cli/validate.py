"""``mappohr validate``: re-check trajectories with exact polygon geometry."""

from __future__ import annotations

from ..errors import InputError
from .command import Command


def arguments(parser) -> None:
    """TRAJECTORIES."""
    parser.add_argument("trajectories", metavar="TRAJECTORIES", help="a trajectories.json file")


def run(args) -> int:
    """Print the report; 1 when a claimed success is refuted."""
    from ..validate import report, validate_file

    try:
        return report(validate_file(args.trajectories))
    except FileNotFoundError:
        raise InputError.one(args.trajectories, "", "no such file") from None
    except IsADirectoryError:
        raise InputError.one(args.trajectories, "", "is a folder: give its trajectories.json") from None
    except (ValueError, KeyError, TypeError, OSError) as err:
        raise InputError.one(args.trajectories, "", f"not a trajectories file: {err}") from None


COMMAND = Command(
    "validate", "re-check trajectories with exact polygon geometry",
    "Re-check every tick of a trajectories.json with exact polygon distances (shapely), independently of the "
    "grid code: legal moves, corners and headings, starts and goals, bounds, distance to blocked cells and "
    "between agents, swaps. Exit 1 when a claimed success is refuted.", arguments, run)
