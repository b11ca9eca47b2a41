"""``mappohr map import``: an airport from an OpenStreetMap extract, as a map and its places."""

from __future__ import annotations

from .command import Command, bounded, output_folder


def import_arguments(parser) -> None:
    """FILE, --cell-m, --code, --name, --out."""
    parser.add_argument("file", metavar="FILE",
                        help="an OpenStreetMap extract of one airport: Overpass JSON or OSM XML, plain or .gz")
    parser.add_argument("--cell-m", type=bounded(float, 0.5, 100), default=5.0, metavar="M",
                        help="metres per cell, 0.5 to 100 (default 5)")
    parser.add_argument("--code", choices=("A", "B", "C", "D", "E", "F"), default="E",
                        help="the aerodrome's largest ICAO code letter: the Annex 14 width of a taxiway with no "
                             "width tag (default E, 23 m; F 25 m)")
    parser.add_argument("--name", metavar="NAME", help="the files' name (default: FILE's, up to its first dot)")
    parser.add_argument("--out", required=True, metavar="DIR", help="folder to write NAME.map, NAME.places.json "
                        "and NAME.report.json to")


def run_import(args) -> int:
    """Import, write, print what was made."""
    from ..maps.airports import import_airport

    out = output_folder(args.out)
    airport = import_airport(args.file, args.cell_m, args.code, args.name)
    files = airport.write(out)
    report, grid = airport.report, airport.map
    cells, dropped = report["cells"], report["dropped"]
    print(f"{grid.name}: {grid.width} x {grid.height} cells of {args.cell_m:g} m: {cells['pavement']:,} pavement, "
          f"{cells['grass']:,} grass, {cells['obstacle']:,} obstacle")
    print(f"largest pavement network: {report['largest_network']['share']:.1%} of the pavement; dropped "
          f"{dropped['disconnected_pavement']['cells']:,} cells in {dropped['disconnected_pavement']['pieces']} "
          f"disconnected pieces and {len(dropped['features'])} features (see the report)")
    print("places: " + ", ".join(f"{count} {kind}" for kind, count in report["places"].items()))
    for path in files:
        print(f"wrote {path}")
    print(report["attribution"])
    return 0


IMPORT = Command(
    "import", "an airport from an OpenStreetMap extract: a .map of pavement, grass and obstacles, and its places",
    "Rasterize the airport of FILE at M metres per cell: taxiways, runways, aprons and stand lead-ins are "
    "pavement, buildings and jet bridges obstacles, the rest grass (wings may pass over it, wheels may not). "
    "Write DIR/NAME.map, DIR/NAME.places.json (gates, parking positions, runways with their ends and taxiway "
    "junctions, holding positions, each by its OSM name, with its cell) and DIR/NAME.report.json (what was "
    "dropped, the largest pavement network). Derived maps are under the ODbL, as OpenStreetMap's data.",
    import_arguments, run_import)

COMMAND = Command("map", "import maps", subcommands=(IMPORT,))
