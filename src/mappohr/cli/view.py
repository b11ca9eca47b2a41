"""``mappohr view``: an interactive HTML viewer of a trajectories file."""

from __future__ import annotations

from .command import MALFORMED, Command, output_file, trajectories_problem


def arguments(parser) -> None:
    """TRAJECTORIES, --case, --out."""
    parser.add_argument("trajectories", metavar="TRAJECTORIES", help="a trajectories.json written by mappohr evaluate")
    parser.add_argument("--case", metavar="N", help="only this case: a 0-based index or a case name "
                        "(default: every case, with a case selector on the page)")
    parser.add_argument("--out", metavar="FILE.html", help="the page to write (default: view.html beside TRAJECTORIES)")


def run(args) -> int:
    """Write the page; print its path."""
    from ..viewer import write_viewer

    out = output_file(args.out, (".html", ".htm")) if args.out is not None else None
    try:
        print(write_viewer(args.trajectories, out, case=args.case))
    except MALFORMED as err:
        raise trajectories_problem(args.trajectories, err) from None
    return 0


COMMAND = Command(
    "view", "write an interactive HTML viewer of a trajectories file (one self-contained page)",
    "One HTML file that needs no network: the map with every agent's polygon, safety zone, goal, guide path in "
    "force and flown trail at the current tick; play/pause, a timeline slider, a speed control and a case "
    "selector; click an agent for its action, Added so far and Waiting so far (defined in the page's help). "
    "Open it from disk in a browser. The address can name what to show: view.html#case=0&tick=120 opens paused at "
    "that case and tick; scale=4 fixes the pixels per cell, agent=ID selects an agent, play=1&speed=20 plays.",
    arguments, run)
