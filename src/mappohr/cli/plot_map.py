"""``mappohr plot-map``: draw a map and where a footprint fits at each heading."""

from __future__ import annotations

from .command import SAFETY_DISTANCE, Command, footprint, output_file


def arguments(parser) -> None:
    """MAP, --footprint, --safety-distance, --out."""
    parser.add_argument("map", metavar="MAP", help="a built-in map name or a .map file")
    parser.add_argument("--footprint", default="aircraft", metavar="NAME", help="default: aircraft")
    parser.add_argument("--safety-distance", type=SAFETY_DISTANCE, default=1.0, metavar="D",
                        help="cells, 0 to 64 (default 1.0)")
    parser.add_argument("--out", metavar="FILE", help="default: MAP-NAME-FOOTPRINT.png")


def run(args) -> int:
    """Draw; print the file."""
    from ..maps import load_map
    from ..plots import plot_map

    grid = load_map(args.map)
    shape = footprint(args.footprint)
    out = output_file(args.out or f"{grid.name}-{shape.name}.png", (".png", ".pdf", ".svg"))
    print(plot_map(grid, shape, args.safety_distance, out))
    return 0


COMMAND = Command(
    "plot-map", "draw a map and where a footprint fits at each heading",
    "Eight panels, one per heading: the map with the cells where the footprint fits, for checking a new map.",
    arguments, run)
