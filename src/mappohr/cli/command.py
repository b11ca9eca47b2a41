"""What a command of the ``mappohr`` line is, and the parsing helpers several commands share."""

from __future__ import annotations

import argparse
import shutil
import textwrap
from dataclasses import dataclass
from typing import Callable

from ..errors import InputError
from ..geometry import Footprint


@dataclass(frozen=True)
class Command:
    """One sub-command: ``mappohr NAME ...``; either it runs, or it holds sub-commands of its own."""

    name: str
    help: str                                                 # its line in ``mappohr --help``
    description: str = ""                                     # the head of ``mappohr NAME --help``
    arguments: Callable[[argparse.ArgumentParser], None] = lambda parser: None
    run: Callable[[argparse.Namespace], int] | None = None    # parsed arguments -> exit status
    epilog: Callable[[], str] | None = None                   # the tail of its --help, made when parsing
    subcommands: tuple["Command", ...] = ()

    def add_to(self, commands) -> argparse.ArgumentParser:
        """Its parser, added to an ``add_subparsers()`` group."""
        if self.epilog:  # a list in the epilog keeps its lines: wrap the description by hand instead
            width = max(shutil.get_terminal_size().columns - 2, 40)
            parser = commands.add_parser(self.name, help=self.help, epilog=self.epilog(),
                                         description=textwrap.fill(self.description, width) or None,
                                         formatter_class=argparse.RawDescriptionHelpFormatter)
        else:
            parser = commands.add_parser(self.name, help=self.help, description=self.description or None)
        self.arguments(parser)
        if self.subcommands:
            group = parser.add_subparsers(dest=f"{self.name}_command", metavar="COMMAND", required=True)
            for command in self.subcommands:
                command.add_to(group)
        else:
            parser.set_defaults(run=self.run)
        return parser


def footprint(name: str | None, flag: str = "--footprint") -> Footprint | None:
    """A footprint preset named on the command line (None stays None)."""
    try:
        return None if name is None else Footprint.preset(name)
    except ValueError as err:
        raise InputError.one(flag, "", str(err)) from None


def refuse_test_suite(cases: list[str]) -> None:
    """Learners never train on a test case (the comparison would be worthless): a case of a
    built-in test suite is refused by its content, wherever it lies and whatever its name."""
    from ..scenario import load_cases, suite_files, test_suite_holding

    for spec in cases:
        for file in suite_files(spec):
            suite = test_suite_holding(load_cases(file)[0])
            if suite:
                raise InputError.one("--cases", str(file), f"this is a case of the test suite {suite}: "
                                     "train on a -train suite or generated cases")


def trajectories_problem(path: str, err: Exception) -> InputError:
    """A trajectories file that cannot be read, in one line."""
    if isinstance(err, FileNotFoundError):
        return InputError.one(path, "", "no such file")
    return InputError.one(path, "", str(err) if isinstance(err, ValueError) else f"not a trajectories file: {err}")
