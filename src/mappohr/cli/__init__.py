"""The ``mappohr`` command line: argument parsing and printing only, one module per command.

Each module of this package defines one :class:`~.command.Command` as ``COMMAND`` (its name,
help line, description, arguments, and a ``run`` that calls one function of the library and
prints); adding a command is its module and its place in :data:`COMMANDS`. Bad input prints
one line per problem on stderr and exits 2, without a traceback.
"""

from __future__ import annotations

import argparse
import sys

from ..errors import InputError
from ..scenario import builtin_suites, describe_suites
from . import animate, benchmark, cases, check, clone, compare, demo, demonstrations, evaluate, export, plan, plot
from . import maps, plot_map, plot_training, train, validate, view
from .command import Command, Parser, quiet_broken_pipe

COMMANDS: tuple[Command, ...] = tuple(module.COMMAND for module in (
    check, plan, cases, maps, evaluate, benchmark, validate, demonstrations, clone, train, export, demo, compare, plot,
    animate, view, plot_map, plot_training))

DESCRIPTION = """\
Plan the paths of several large robots (aircraft, AGVs) that move at the same time.

Scenarios are TOML files (see the README), folders of them, or built-in suites:
  {suites}
"""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command."""
    from importlib.metadata import version

    parser = Parser(
        prog="mappohr", formatter_class=argparse.RawDescriptionHelpFormatter,
        description=DESCRIPTION.format(suites=describe_suites(builtin_suites())))
    parser.add_argument("--version", action="version", version=f"mappohr {version('mappohr')}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command in COMMANDS:
        command.add_to(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``mappohr`` console script."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as done:  # --help, --version, or a bad flag, its one line printed
        return int(done.code or 0)
    try:
        status = args.run(args)
        sys.stdout.flush()  # here, so that a closed pipe is caught below, not at exit
        return status
    except InputError as err:
        for line in err.problems:
            print(line, file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:
        print(f"interrupted{': ' + str(err) if str(err) else ''}", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader (``| head``) has gone: stop quietly
        quiet_broken_pipe()
        return 141
