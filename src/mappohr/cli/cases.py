"""``mappohr cases generate``: write random well-formed cases, with a chosen rate of conflicting guide paths."""

from __future__ import annotations

import argparse

from ..errors import InputError
from .command import SAFETY_DISTANCE, SEED, Command, bounded, footprint, output_folder


def generate_arguments(parser) -> None:
    """The map, the counts, the rate or dense mode, the seed and the agents' shape."""
    parser.add_argument("--map", required=True, metavar="MAP", help="a built-in map name or a .map file")
    parser.add_argument("--agents", type=bounded(int, 1, 1000), default=2, metavar="N",
                        help="agents per case, 1 to 1000 (default 2)")
    parser.add_argument("--count", type=bounded(int, 1, 10_000), required=True, metavar="C",
                        help="number of cases, 1 to 10,000")
    parser.add_argument("--conflict-rate", type=bounded(float, 0, 1), default=None, metavar="R",
                        help="fraction of cases whose guide paths conflict (default 0.9, the paper's)")
    parser.add_argument("--dense", action="store_true",
                        help="keep every case, whatever its guides do: for many agents, where almost every case "
                             "conflicts and a rate is not meaningful")
    parser.add_argument("--well-formed", action=argparse.BooleanOptionalAction, default=True,
                        help="every agent keeps a path around the others' goals (default: yes)")
    parser.add_argument("--seed", type=SEED, default=0, metavar="S", help="random seed (default 0)")
    parser.add_argument("--out", required=True, metavar="DIR", help="folder to write case-NN.toml files to")
    parser.add_argument("--footprint", default="aircraft", metavar="NAME", help="default: aircraft")
    parser.add_argument("--safety-distance", type=SAFETY_DISTANCE, default=None, metavar="D",
                        help="cells, 0 to 64 (default 1.0, or the --fleet type's clearance)")
    parser.add_argument("--connectivity", type=int, choices=(4, 8), default=8, help="default: 8")
    parser.add_argument("--min-length", type=bounded(int, 1, 100_000), default=30, metavar="L",
                        help="shortest guide path, cells (default 30)")
    movements = parser.add_mutually_exclusive_group()
    movements.add_argument("--departures", action="store_const", const="departures", dest="movements",
                           help="each agent from a gate or stand to a runway entry (runway:END@TAXIWAY), "
                                "named by their places (a map with a places file: see mappohr map import)")
    movements.add_argument("--arrivals", action="store_const", const="arrivals", dest="movements",
                           help="each agent from a runway exit to a gate or stand")
    parser.add_argument("--fleet", metavar="TYPE[:N],...", help="the agents' aircraft types (A320, B738, B77W, A388, "
                        "E190), as large as the map's metres per cell make them, each one's clearance its safety "
                        "distance unless --safety-distance is given: one type (A320), or a mix whose counts add "
                        "up to the agents (A320:6,B77W:2: the first 6 agents of every case A320s, the next 2 "
                        "B777-300ERs)")


def generate(args) -> int:
    """Write the cases and report what was made."""
    from ..cases import GenerationReport, conflict_rate, generate_cases, write_cases
    from ..maps import load_map

    if args.dense and args.conflict_rate is not None:
        raise InputError.one("--dense", "", "dense mode keeps every case: it takes no --conflict-rate")
    out = output_folder(args.out)
    rate = None if args.dense else (0.9 if args.conflict_rate is None else args.conflict_rate)
    report = GenerationReport(args.count, args.agents)
    grid = load_map(args.map)
    shape, distance, cell_m, fleet = footprint(args.footprint), args.safety_distance, None, None
    if args.fleet:
        fleet, cell_m = fleet_kinds(args.fleet, grid, args.agents)
        if distance is not None:
            fleet = [(shape, distance) for shape, _ in fleet]
        (shape, distance), fleet = fleet[0], fleet if len(set(fleet)) > 1 else None  # one type: not a mixed fleet
    scenarios = generate_cases(grid, args.agents, args.count, rate, args.seed, shape,
                               1.0 if distance is None else distance, args.connectivity, args.min_length,
                               well_formed=args.well_formed, report=report, movements=args.movements, cell_m=cell_m,
                               fleet=fleet)
    files = write_cases(scenarios, out)
    asked = "dense mode" if rate is None else f"asked {rate:.2f}"
    print(f"wrote {len(files)} cases to {out}: {report.describe()}; "
          f"measured conflict rate {conflict_rate(scenarios):.2f} ({asked})")
    return 0


def fleet_kinds(spec: str, grid, agents: int):
    """``--fleet TYPE[:N],...``: each agent's footprint and clearance (cells) at the map's metres
    per cell (its places file's), in the order written, and those metres."""
    from ..fleet import aircraft_type
    from ..maps.places import load_places, places_path
    from ..scenario import aircraft_footprint

    parts = [part.partition(":") for part in spec.split(",")]
    if len(parts) == 1 and not parts[0][2]:
        parts = [(parts[0][0], ":", str(agents))]  # one type: every agent
    for name, _, count in parts:
        if not count.isdigit() or int(count) < 1:
            raise InputError.one("--fleet", spec, f"expected TYPE:N with N a whole number of agents, got {name}:{count}")
        try:
            aircraft_type(name)
        except ValueError as err:
            raise InputError.one("--fleet", spec, str(err)) from None
    if sum(int(count) for _, _, count in parts) != agents:
        raise InputError.one("--fleet", spec, f"the counts add up to {sum(int(c) for _, _, c in parts)}, "
                             f"not to the agents ({agents})")
    places = load_places(grid.path) if grid.path is not None else None
    if places is None:
        raise InputError.one("--fleet", spec, f"an aircraft type is sized by the map's metres per cell: "
                             f"{places_path(grid.path or grid.name).name} beside the map gives them (see mappohr map import)")
    try:
        sized = {name: aircraft_footprint(name, None, places) for name, _, _ in parts}
    except ValueError as err:
        raise InputError.one("--fleet", spec, str(err)) from None
    fleet = [sized[name][:2] for name, _, count in parts for _ in range(int(count))]
    return fleet, sized[parts[0][0]][2]


GENERATE = Command(
    "generate", "write random well-formed cases, with a chosen rate of conflicting guide paths",
    "Write COUNT scenario files to DIR. Agents are placed one at a time, each start and goal clear of every "
    "earlier one; by default every agent keeps a path around the others' goals (well-formed, as on airports). "
    "A fraction RATE of the cases (as near as the count allows) has guide paths that conflict when every agent "
    "follows its own one cell per tick; --dense keeps every case instead. When the map holds no more agents "
    "the command says so. The same seed gives the same files.", generate_arguments, generate)

COMMAND = Command("cases", "make scenario suites", subcommands=(GENERATE,))
