"""The one error type for bad user input.

Every problem is one line that names the file, the field and what is wrong, so the CLI can
print them as they are (no traceback) and a library user can read ``err.problems``.
"""

from __future__ import annotations

from os import PathLike


class InputError(ValueError):
    """Bad input from a file or argument: one line per problem, ``source: field: message``."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))

    @classmethod
    def one(cls, source: str | PathLike, field: str, message: str) -> "InputError":
        """A single problem, formatted ``source: field: message``."""
        return cls([problem(source, field, message)])


def problem(source: str | PathLike, field: str, message: str) -> str:
    """Format one problem line; an empty field is left out."""
    return f"{source}: {field}: {message}" if field else f"{source}: {message}"
