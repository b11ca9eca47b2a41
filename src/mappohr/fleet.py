"""Real aircraft types: footprints at true scale, ICAO code letters and clearances.

See docs/model.md#aircraft-types.

An :class:`AircraftType` holds what its manufacturer publishes (overall length and wingspan)
and what ICAO Annex 14 derives from them: the aerodrome reference code letter (by wingspan)
and the clearance that code keeps on an aircraft stand, from other aircraft and from buildings.
:meth:`AircraftType.footprint` draws its planform (fuselage, wings and tailplane) as the convex
polygon a footprint must be, in cells of a map of ``cell_m`` metres; :meth:`safety_distance`
is its clearance in the same cells. Two types keep the larger of their two clearances apart.

The planform's proportions, the same for every type (a swept-wing airliner): the nose gear,
the reference point by which an aircraft is placed and steered, ``NOSE_GEAR`` of the length
behind the nose; the wing tips from ``WING_TIP`` to ``WING_TIP + TIP_CHORD`` of the length behind
the nose; the tailplane's tips ``TAILPLANE`` of the wingspan apart, ``TAILPLANE_AT`` of the length
behind the nose. They place the hull's corners within a few metres of the drawings of the five
types below, less than a cell of 5 m; the length and span, which decide what passes where, are
the published ones.
"""

from __future__ import annotations

from dataclasses import dataclass

from .geometry import Footprint

NOSE_GEAR = 0.13
WING_TIP, TIP_CHORD = 0.58, 0.05
TAILPLANE, TAILPLANE_AT = 0.37, 0.95

#: ICAO Annex 14 Vol. I (8th ed., 2018), Table 1-1: the code letter by wingspan, each up to
#: (not including) the span given, in metres.
CODE_SPANS = (("A", 15.0), ("B", 24.0), ("C", 36.0), ("D", 52.0), ("E", 65.0), ("F", 80.0))
#: Annex 14, 3.13.6: the clearance between an aircraft on a stand and any adjacent aircraft,
#: building or other object, by code letter (metres).
CLEARANCE_M = {"A": 3.0, "B": 3.0, "C": 4.5, "D": 7.5, "E": 7.5, "F": 7.5}


def code_letter(wingspan_m: float) -> str:
    """The aerodrome reference code letter of a wingspan (Annex 14, Table 1-1)."""
    for letter, below in CODE_SPANS:
        if wingspan_m < below:
            return letter
    raise ValueError(f"a wingspan of {wingspan_m:g} m is beyond code F (under 80 m)")


@dataclass(frozen=True)
class AircraftType:
    """One type: its ICAO type designator, its name, and its published length and wingspan (m)."""

    designator: str
    name: str
    length_m: float
    wingspan_m: float
    source: str

    @property
    def code(self) -> str:
        """Its aerodrome reference code letter."""
        return code_letter(self.wingspan_m)

    @property
    def clearance_m(self) -> float:
        """The clearance its code keeps from other aircraft and objects (metres)."""
        return CLEARANCE_M[self.code]

    def footprint(self, cell_m: float) -> Footprint:
        """Its planform as a convex polygon in cells of ``cell_m`` metres, the nose gear at the
        origin, the nose along +x."""
        if not cell_m > 0:
            raise ValueError(f"metres per cell must be positive, got {cell_m:g}")
        length, half_span = self.length_m / cell_m, self.wingspan_m / cell_m / 2
        nose = NOSE_GEAR * length
        tip_front, tip_back = nose - WING_TIP * length, nose - (WING_TIP + TIP_CHORD) * length
        tail_x, tail_half = nose - TAILPLANE_AT * length, TAILPLANE * half_span
        outline = [(nose, 0.0), (tip_front, half_span), (tip_back, half_span), (tail_x, tail_half),
                   (nose - length, 0.0), (tail_x, -tail_half), (tip_back, -half_span), (tip_front, -half_span)]
        return Footprint(tuple(outline), turns=True, name=self.designator)

    def safety_distance(self, cell_m: float) -> float:
        """Its clearance in cells of ``cell_m`` metres."""
        return self.clearance_m / cell_m


def pair_clearance_m(a: AircraftType, b: AircraftType) -> float:
    """What two types keep apart: the larger of their clearances."""
    return max(a.clearance_m, b.clearance_m)


#: The types, by ICAO designator. Figures: the manufacturers' airport planning documents.
TYPES = {t.designator: t for t in (
    AircraftType("E190", "Embraer 190", 36.24, 28.72, "Embraer, E190 Airport Planning Manual, 2.1"),
    AircraftType("A320", "Airbus A320-200 (sharklets)", 37.57, 35.80,
                 "Airbus, A320 Aircraft Characteristics - Airport and Maintenance Planning, 2-1-1"),
    AircraftType("B738", "Boeing 737-800 (winglets)", 39.47, 35.79,
                 "Boeing, 737 Airplane Characteristics for Airport Planning (D6-58325-6), 2.1"),
    AircraftType("B77W", "Boeing 777-300ER", 73.86, 64.80,
                 "Boeing, 777 Airplane Characteristics for Airport Planning (D6-58329-2), 2.1"),
    AircraftType("A388", "Airbus A380-800", 72.72, 79.75,
                 "Airbus, A380 Aircraft Characteristics - Airport and Maintenance Planning, 2-1-1"),
)}
#: Names a user may also write.
ALIASES = {"A380": "A388", "B737-800": "B738", "B777-300ER": "B77W", "E190": "E190", "A320": "A320"}


def aircraft_type(name: str) -> AircraftType:
    """A type by ICAO designator (``A320``) or common name (``B777-300ER``), any case; an unknown
    name is a ValueError listing the known ones."""
    key = name.strip().upper()
    key = ALIASES.get(key, key)
    if key not in TYPES:
        raise ValueError(f"unknown aircraft type {name!r}: expected one of {', '.join(TYPES)} "
                         f"(or {', '.join(a for a in ALIASES if a not in TYPES)})")
    return TYPES[key]
