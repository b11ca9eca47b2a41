"""``mappohr plot-map``: draw a map and where a footprint fits at each heading."""

from __future__ import annotations

from .command import Command, footprint


def arguments(parser) -> None:
    """MAP, --footprint, --safety-distance, --out."""
    parser.add_argument("map", metavar="MAP", help="a built-in map name or a .map file")
    parser.add_argument("--footprint", default="aircraft", metavar="NAME", help="default: aircraft")
    parser.add_argument("--safety-distance", type=float, default=1.0, metavar="D", help="default: 1.0")
    parser.add_argument("--out", metavar="FILE", help="default: MAP-NAME-FOOTPRINT.png")


def run(args) -> int:
    """Draw; print the file."""
    from ..maps import load_map
    from ..plots import plot_map

    grid = load_map(args.map)
    shape = footprint(args.footprint)
    print(plot_map(grid, shape, args.safety_distance, args.out or f"{grid.name}-{shape.name}.png"))
    return 0


COMMAND = Command(
    "plot-map", "draw a map and where a footprint fits at each heading",
    "Eight panels, one per heading: the map with the cells where the footprint fits, for checking a new map.",
    arguments, run)
