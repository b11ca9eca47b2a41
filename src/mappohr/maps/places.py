"""Named places of a map: gates, stands, runways and holding points, as ``mappohr map import``
writes them beside the map (``NAME.places.json``).

See docs/model.md#places.

A scenario names a place as ``KIND:NAME``:

- ``gate:B22``, ``stand:12A``: a gate or parking position, facing its taxilane;
- ``runway:25R``: the end of a runway named by its designator, facing along the runway (the
  way a take-off from it, or a landing on it, runs);
- ``runway:25R@AA``: where taxiway ``AA`` meets that runway (the meeting nearest the end
  ``25R``), facing the same way: an entry for a departure, an exit for an arrival;
- ``holding:NAME``: a holding position, at any heading.

Where OSM gives several places one name, ``KIND:node/123`` (or ``way/123``) names one of them.
:meth:`Places.resolve` gives a :class:`Place` (a cell and a heading); where on the map a given
footprint then stands is the scenario's business (a gate's node lies on the terminal's edge:
an aircraft stands along its heading from it).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError

KINDS = {"gate": "gates", "stand": "parking", "runway": "runways", "holding": "holding"}


@dataclass(frozen=True)
class Place:
    """A resolved place: its written name, cell, heading (None: any) and whether an aircraft
    stands out along its heading from it (a gate or stand)."""

    name: str
    cell: tuple[int, int]
    heading: int | None
    stand: bool = False


@dataclass(frozen=True)
class Places:
    """The places of one map, as read from its places file."""

    path: Path
    data: dict

    @property
    def cell_m(self) -> float:
        """The map's metres per cell."""
        return float(self.data["cell_m"])

    def resolve(self, text: str) -> Place:
        """The place ``KIND:NAME``; a name that is not in the file raises ValueError saying what is."""
        kind, _, name = text.partition(":")
        if kind not in KINDS or not name:
            raise ValueError(f"{text!r} is not a place: expected KIND:NAME with KIND one of {', '.join(KINDS)}")
        if kind == "runway":
            return self._runway(text, name)
        entries = self.data.get(KINDS[kind], [])
        found = [e for e in entries if e["name"] == name or e["osm"] == name]
        if len(found) > 1:
            raise ValueError(f"{len(found)} places are named {text!r}: name one by its element, "
                             + " or ".join(f"{kind}:{e['osm']}" for e in found))
        if not found:
            raise ValueError(f"no {kind} {name!r} in {self.path.name}" + _some(kind, [e["name"] for e in entries]))
        entry = found[0]
        return Place(text, tuple(entry["cell"]), entry.get("heading"), stand=kind in ("gate", "stand"))

    def _runway(self, text: str, name: str) -> Place:
        end_name, _, taxiway = name.partition("@")
        for runway in self.data.get("runways", []):
            ends = {e["name"]: e for e in runway["ends"]}
            if end_name not in ends:
                continue
            end = ends[end_name]
            other = next(e for e in runway["ends"] if e is not end)
            (ax, ay), (bx, by) = end["cell"], other["cell"]
            heading = nearest_heading(bx - ax, ay - by)  # the map's y runs south
            if not taxiway:
                return Place(text, tuple(end["cell"]), heading)
            meetings = [j for j in runway["junctions"] if j["taxiway"] == taxiway]
            if not meetings:
                raise ValueError(f"taxiway {taxiway!r} does not meet runway {runway['name']} in {self.path.name}"
                                 + _some("taxiway", sorted({j["taxiway"] for j in runway["junctions"]})))
            nearest = min(meetings, key=lambda j: math.dist(j["cell"], end["cell"]))
            return Place(text, tuple(nearest["cell"]), heading)
        ends = [e["name"] for r in self.data.get("runways", []) for e in r["ends"]]
        raise ValueError(f"no runway end {end_name!r} in {self.path.name}" + _some("runway", ends))

    def names(self, kind: str) -> list[str]:
        """Every place of a kind as a scenario writes it (runways: each end and each junction)."""
        if kind == "runway":
            return [f"runway:{e['name']}" + (f"@{j['taxiway']}" if j else "")
                    for r in self.data.get("runways", []) for e in r["ends"]
                    for j in [None, *_distinct(r["junctions"])]]
        return [f"{kind}:{e['name']}" for e in self.data.get(KINDS[kind], [])]


def _distinct(junctions: list[dict]) -> list[dict]:
    """One junction per taxiway (the name ``runway:END@TAXIWAY`` picks the one nearest the end)."""
    seen, out = set(), []
    for j in junctions:
        if j["taxiway"] not in seen:
            seen.add(j["taxiway"])
            out.append(j)
    return out


def nearest_heading(east: float, north: float) -> int:
    """The nearest of the eight headings (0 east, 2 north, counter-clockwise as drawn) of a
    direction ``east``, ``north`` (any unit)."""
    return int(round(math.atan2(north, east) / (math.pi / 4))) % 8


def _some(kind: str, names: list[str]) -> str:
    shown = ", ".join(names[:8]) + (", ..." if len(names) > 8 else "")
    return f" (its {kind} names: {shown})" if names else f" (it has no {kind})"


def places_path(map_path: str | os.PathLike) -> Path:
    """Where a map's places file lies: beside it, ``NAME.places.json``."""
    path = Path(map_path)
    return path.with_name(path.name.split(".")[0] + ".places.json")


def load_places(map_path: str | os.PathLike) -> Places | None:
    """The places beside a map file, or None when it has none."""
    path = places_path(map_path)
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        float(data["cell_m"])
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise InputError.one(path, "", f"not a places file: {err}") from None
    return Places(path, data)
