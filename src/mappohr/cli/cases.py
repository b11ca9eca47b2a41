"""``mappohr cases generate``: write random cases with a chosen rate of conflicting guide paths."""

from __future__ import annotations

from .command import Command, footprint


def generate_arguments(parser) -> None:
    """The map, the counts, the rate, the seed and the agents' shape."""
    parser.add_argument("--map", required=True, metavar="MAP", help="a built-in map name or a .map file")
    parser.add_argument("--agents", type=int, default=2, metavar="N", help="agents per case (default 2)")
    parser.add_argument("--count", type=int, required=True, metavar="C", help="number of cases")
    parser.add_argument("--conflict-rate", type=float, default=0.9, metavar="R", help="default 0.9, the paper's")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    parser.add_argument("--out", required=True, metavar="DIR", help="folder to write case-NN.toml files to")
    parser.add_argument("--footprint", default="aircraft", metavar="NAME", help="default: aircraft")
    parser.add_argument("--safety-distance", type=float, default=1.0, metavar="D", help="default: 1.0")
    parser.add_argument("--connectivity", type=int, choices=(4, 8), default=8, help="default: 8")
    parser.add_argument("--min-length", type=int, default=30, metavar="L", help="shortest guide path, cells (default 30)")


def generate(args) -> int:
    """Write the cases and report the measured conflict rate."""
    from ..cases import conflict_rate, generate_cases, write_cases
    from ..maps import load_map

    scenarios = generate_cases(load_map(args.map), args.agents, args.count, args.conflict_rate, args.seed,
                               footprint(args.footprint), args.safety_distance, args.connectivity, args.min_length)
    files = write_cases(scenarios, args.out)
    print(f"wrote {len(files)} cases to {args.out}; measured conflict rate {conflict_rate(scenarios):.2f} "
          f"(asked {args.conflict_rate:.2f})")
    return 0


GENERATE = Command(
    "generate", "write random cases with a chosen rate of conflicting guide paths",
    "Write COUNT scenario files to DIR in which a fraction RATE (as near as the count allows) has guide paths "
    "that conflict when every agent follows its own one cell per tick; starts and goals are clear of each "
    "other. The same seed gives the same files.", generate_arguments, generate)

COMMAND = Command("cases", "make scenario suites", subcommands=(GENERATE,))
