"""The ``mappohr`` command line: argument parsing and printing only.

Every sub-command calls one function of the library. Bad input prints one line per
problem on stderr and exits 2, without a traceback.
"""

from __future__ import annotations

import argparse
import sys

from .errors import InputError
from .scenario import builtin_suites, load_cases

DESCRIPTION = """\
Plan the paths of several large robots (aircraft, AGVs) that move at the same time.

Scenarios are TOML files (see the README), folders of them, or built-in suites:
  {suites}
"""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command."""
    parser = argparse.ArgumentParser(
        prog="mappohr", formatter_class=argparse.RawDescriptionHelpFormatter,
        description=DESCRIPTION.format(suites=", ".join(builtin_suites()) or "(none)"))
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    check = commands.add_parser(
        "check", help="validate scenarios and describe them",
        description="Validate each scenario (file, folder of *.toml, or built-in suite) and describe it: "
                    "map size, free cells, footprint, where it fits, the agents. Exit 0 when all are "
                    "valid; otherwise one line per problem on stderr and exit 2.")
    check.add_argument("scenarios", nargs="+", metavar="SCENARIO", help="a .toml file, a folder, or a suite name")
    check.set_defaults(run=run_check)
    return parser


def run_check(args: argparse.Namespace) -> int:
    """``mappohr check``: describe the valid scenarios, report every problem of the others."""
    problems: list[str] = []
    count = 0
    for spec in args.scenarios:
        try:
            scenarios = load_cases(spec)
        except InputError as err:
            problems.extend(err.problems)
            continue
        for scenario in scenarios:
            print("\n".join(scenario.describe()))
            count += 1
    if problems:
        raise InputError(problems)
    print(f"{count} scenario{'s' if count != 1 else ''} valid")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``mappohr`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except InputError as err:
        for line in err.problems:
            print(line, file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
