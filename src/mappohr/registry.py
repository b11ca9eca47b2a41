"""A registry: names to registrations of one kind (the controllers, the learners).

A name is registered once; looking up a name that is not there fails naming the ones that are,
so every command that takes a name answers a typo the same way.
"""

from __future__ import annotations

from typing import Callable, Generic, TypeVar

Spec = TypeVar("Spec")


class Registry(dict, Generic[Spec]):
    """``name -> registration``, in the order of registration."""

    def __init__(self, kind: str):
        super().__init__()
        self.kind = kind

    def register(self, spec: Spec) -> Spec:
        """Add ``spec`` under ``spec.name``; a name is registered once."""
        if spec.name in self:
            raise ValueError(f"{self.kind} {spec.name!r} is registered already")
        self[spec.name] = spec
        return spec

    def __missing__(self, name: str):
        raise ValueError(f"unknown {self.kind} {name!r}: expected one of {', '.join(self)}")

    def names(self, having: Callable[[Spec], object] = bool) -> list[str]:
        """The names whose registration has ``having`` true (all by default)."""
        return [name for name, spec in self.items() if having(spec)]
