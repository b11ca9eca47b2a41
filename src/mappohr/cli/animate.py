"""``mappohr animate``: animate one case of a trajectories file."""

from __future__ import annotations

from .command import MALFORMED, Command, bounded, output_file, trajectories_problem


def arguments(parser) -> None:
    """TRAJECTORIES, --case, --out, --fps."""
    parser.add_argument("trajectories", metavar="TRAJECTORIES")
    parser.add_argument("--case", required=True, metavar="N", help="a 0-based index or a case name")
    parser.add_argument("--out", required=True, metavar="FILE", help="a .gif (or .mp4) file")
    parser.add_argument("--fps", type=bounded(int, 1, 120), default=12, help="frames (ticks) per second, 1 to 120 (default 12)")


def run(args) -> int:
    """Animate; print the file."""
    from ..plots import animate_case, load_trajectories, pick_case

    out = output_file(args.out, (".gif", ".mp4"))
    try:
        cases, base = load_trajectories(args.trajectories)
        print(animate_case(pick_case(cases, args.case), base, out, fps=args.fps, progress=True))
    except MALFORMED as err:
        raise trajectories_problem(args.trajectories, err) from None
    return 0


COMMAND = Command(
    "animate", "animate one case of a trajectories file (GIF, or MP4 with ffmpeg)",
    "The agents' polygons and safety zones moving one frame per tick over the map, each agent's current guide path "
    "(redrawn after a Replan or a new plan), its trail and goal; the controller and case in the title, the tick and "
    "the agents by status under the map, a legend of each agent's last action or status beside it.", arguments, run)
