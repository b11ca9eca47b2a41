"""What a command of the ``mappohr`` line is, and the parsing helpers several commands share."""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from ..errors import InputError
from ..geometry import Footprint


class Parser(argparse.ArgumentParser):
    """argparse with its errors in one line (``mappohr plan: argument --budget: ...``), exit status 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: {message}\n")


def bounded(kind: type, low: float, high: float, open_below: bool = False) -> Callable[[str], float]:
    """An argparse type: a finite ``kind`` (int or float) in [low, high], or (low, high] with
    ``open_below``; anything else is refused naming the range (argparse adds the flag)."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            value = None
        too_low = value is not None and (value <= low if open_below else value < low)
        if value is None or not math.isfinite(value) or too_low or value > high:
            what, show = ("a whole number", "{:,}".format) if kind is int else ("a number", "{:,g}".format)
            span = (f"greater than {show(low)} and at most {show(high)}" if open_below
                    else f"from {show(low)} to {show(high)}")
            raise argparse.ArgumentTypeError(f"expected {what} {span}, got {text!r}")
        return value
    parse.__name__ = "whole number" if kind is int else "number"  # what argparse names in its messages
    parse.bounds = (kind, low, high, open_below)  # for the tests' probes of every bounded flag
    return parse


#: The bounds of the flags several commands share.
SEED = bounded(int, 0, 2**32 - 1)
SAFETY_DISTANCE = bounded(float, 0, 64)  # cells; geometry.MAX_REACH bounds footprints the same way
TIME_LIMIT = bounded(float, 0, 7 * 86400, open_below=True)  # seconds


def output_folder(path: str | os.PathLike, flag: str = "--out") -> Path:
    """A folder to write into, made now (before any work), or a one-line error."""
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise InputError.one(flag, str(folder), "is a file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError.one(flag, str(folder), f"cannot make this folder: {err.strerror or err}") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError.one(flag, str(folder), "this folder is not writable")
    return folder


def output_file(path: str | os.PathLike, suffixes: tuple[str, ...], flag: str = "--out") -> Path:
    """A file to write, its folder made now, or a one-line error (a folder is refused: the
    user names the file, so that the path printed is the path written)."""
    file = Path(path)
    if file.is_dir():
        raise InputError.one(flag, str(file), f"is a folder: name a file ({', '.join(suffixes)})")
    if file.suffix.lower() not in suffixes:
        raise InputError.one(flag, str(file), f"expected a file name ending in {' or '.join(suffixes)}")
    output_folder(file.parent if str(file.parent) else ".", flag)
    return file


def quiet_broken_pipe() -> None:
    """After ``mappohr ... | head`` closed the pipe: no traceback at exit."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())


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


def refuse_test_suite(scenarios) -> None:
    """Learners never train on a test case (the comparison would be worthless): a case of a
    built-in test suite is refused by its content, wherever it lies and whatever its name."""
    from ..scenario import test_suite_holding

    for scenario in scenarios:
        suite = test_suite_holding(scenario)
        if suite:
            raise InputError.one("--cases", str(scenario.source), f"this is a case of the test suite {suite}: "
                                 "train on a -train suite or generated cases")


#: What reading a malformed trajectories file can raise: each becomes :func:`trajectories_problem`'s line.
MALFORMED = (OSError, ValueError, KeyError, TypeError, IndexError, AttributeError)


def trajectories_problem(path: str, err: Exception) -> InputError:
    """A trajectories file that cannot be read, in one line."""
    if isinstance(err, FileNotFoundError):
        return InputError.one(path, "", "no such file")
    return InputError.one(path, "", str(err) if isinstance(err, ValueError) else f"not a trajectories file: {err}")
