"""``mappohr check``: validate scenarios and describe them."""

from __future__ import annotations

from ..errors import InputError
from ..scenario import load_cases
from .command import Command, bounded


def arguments(parser) -> None:
    """SCENARIO..."""
    parser.add_argument("scenarios", nargs="+", metavar="SCENARIO",
                        help="a .toml file, a folder, a suite name, or a MovingAI .scen file (with --agents)")
    parser.add_argument("--agents", type=bounded(int, 1, 100_000), metavar="N",
                        help="a .scen file's first N tasks, as point agents with no safety distance")


def run(args) -> int:
    """Describe the valid scenarios, report every problem of the others (unreachable goals too)."""
    from ..planning.guides import unreachable_goals

    problems: list[str] = []
    count = 0
    for spec in args.scenarios:
        try:
            scenarios = load_cases(spec, args.agents)
        except InputError as err:
            problems.extend(err.problems)
            continue
        for scenario in scenarios:
            unreachable = unreachable_goals(scenario)
            if unreachable:
                problems.extend(unreachable)
                continue
            print("\n".join(scenario.describe()))
            count += 1
    if problems:
        raise InputError(problems)
    print(f"{count} scenario{'s' if count != 1 else ''} valid")
    return 0


COMMAND = Command(
    "check", "validate scenarios and describe them",
    "Validate each scenario (file, folder of *.toml, or built-in suite) and describe it: map size, free cells, "
    "footprint, where it fits, the agents; a goal the footprint cannot reach from its start is a problem. Exit 0 when all are valid; otherwise one line per problem on stderr "
    "and exit 2.", arguments, run)
