"""Regenerate the package's built-in data from the seeded functions and sources that made it.

    python tools/regenerate_data.py [--frozen] [--maps] [--only SUITE ...]

Writes:
- the paper's airport map (:func:`mappohr.maps.make_airport`);
- the real airports ``lax``, ``atl``, ``dfw``, ``atl-crop``, copied from
  ``../shared/data/airports`` (OpenStreetMap, ODbL; skipped with a message where it is absent);
- the real airports at true scale ``lax-5m``, ``atl-5m``, ``dfw-5m`` and their places files,
  imported from the OpenStreetMap extracts of ``../shared/data/airports/osm`` at 5 m per cell;
- the suites at scale, ``<map>-<N>`` (test) and ``<map>-<N>-train``, 10 cases each, for the
  maps and agent counts of :data:`SCALE_SUITES`, with the seeds of :func:`scale_seed`:
  aircraft, d = 1, well-formed, every case with conflicting guide paths (rate 1.0);
- the movement suites of the true-scale airports, ``<map>-dep-<N>`` and ``<map>-arr-<N>`` (and
  ``-train``), 10 cases each of N departures (gate or stand to a runway entry) or arrivals
  (runway exit to a gate or stand) of :data:`MOVEMENT_FLEET`, at its clearance, well-formed,
  every case kept (dense), with the seeds of :func:`movement_seed`; and the mixed-fleet
  departure suites ``<map>-mix-<N>`` (and ``-train``) of :data:`MIXED_SUITES`, the fleet of
  :data:`MIXED_FLEET`.

``airport-train`` (20 cases, seed 1) and ``airport-test`` (10 cases, seed 2), two aircraft
each, conflict rate 0.9 as in the paper, were drawn by version 0.1's generator, which drew all
endpoints at once; the published two-aircraft figures and the shipped policy were measured on
them, so they are frozen (``--frozen`` lists them). The tests check that the shipped files
equal what these functions make, so run this after changing one of them and commit the result.
"""

import argparse
import shutil
import sys
from pathlib import Path

from mappohr.cases import conflict_rate, generate_cases, write_cases
from mappohr.maps import (AIRPORT_FILES, TRUE_SCALE_AIRPORTS, TRUE_SCALE_CELL_M, builtin_map_path, load_map,
                          make_airport, save_map)
from mappohr.maps.airports import import_airport
from mappohr.scenario import aircraft_footprint, builtin_suites

SHARED_AIRPORTS = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "airports"

#: map -> the agent counts of its suites: every N of 4, 8, 16, 24, 32, 48, 64 that the map
#: holds (the paper's airport holds about 24 well-formed aircraft at most, and 10 cases of 24
#: are rare draws there; atl holds about 55; atl-crop is kept to 32).
SCALE_SUITES = {"airport": (4, 8, 16), "atl-crop": (4, 8, 16, 24, 32), "lax": (4, 8, 16, 24, 32, 48, 64),
                "dfw": (4, 8, 16, 24, 32, 48, 64), "atl": (4, 8, 16, 24, 32, 48)}
SCALE_CASES = 10
FROZEN_SUITES = {"airport-train": (20, 1), "airport-test": (10, 2)}
#: The true-scale airports' movement suites: map -> agent counts, for departures and arrivals.
MOVEMENT_SUITES = {name: (8, 16, 32) for name in TRUE_SCALE_AIRPORTS}
MOVEMENT_KINDS = {"dep": "departures", "arr": "arrivals"}
MOVEMENT_FLEET = "A320"
#: The mixed-fleet departure suites: map -> agent counts, and the mix of each count, the type
#: and how many (narrow bodies most, as at LAX: 3 in 4 A320s, the rest wide bodies).
MIXED_SUITES = {"lax-5m": (32,)}
MIXED_FLEET = {32: (("A320", 24), ("B77W", 6), ("A388", 2))}


def scale_seed(map_name: str, agents: int, train: bool) -> int:
    """The seed of one suite at scale: distinct for every map, agent count and split."""
    return 10_000 + 1_000 * list(SCALE_SUITES).index(map_name) + 10 * agents + int(train)


def scale_suite(map_name: str, agents: int, train: bool) -> list:
    """The cases of suite ``<map>-<N>`` (or ``-train``), as the package ships them."""
    return generate_cases(load_map(map_name), agents, SCALE_CASES, 1.0, seed=scale_seed(map_name, agents, train))


def movement_seed(map_name: str, kind: str, agents: int, train: bool) -> int:
    """The seed of one movement suite: distinct for every map, kind, agent count and split."""
    if kind == "mix":
        return 30_000 + 1_000 * list(MOVEMENT_SUITES).index(map_name) + 10 * agents + int(train)
    return 20_000 + 1_000 * list(MOVEMENT_SUITES).index(map_name) + 500 * list(MOVEMENT_KINDS).index(kind) \
        + 10 * agents + int(train)


def movement_suite(map_name: str, kind: str, agents: int, train: bool) -> list:
    """The cases of suite ``<map>-<kind>-<N>`` (or ``-train``), as the package ships them:
    ``kind`` "dep", "arr", or "mix" (departures of :data:`MIXED_FLEET`)."""
    mix = MIXED_FLEET[agents] if kind == "mix" else ((MOVEMENT_FLEET, agents),)
    sized = {name: aircraft_footprint(name, TRUE_SCALE_CELL_M, None)[:2] for name, _ in mix}  # each type once
    fleet = [sized[name] for name, count in mix for _ in range(count)]
    return generate_cases(load_map(map_name), agents, SCALE_CASES, None, movement_seed(map_name, kind, agents, train),
                          *fleet[0], movements=MOVEMENT_KINDS.get(kind, "departures"), cell_m=TRUE_SCALE_CELL_M,
                          fleet=fleet if len(mix) > 1 else None)


def movement_suites() -> dict[str, tuple]:
    """Every movement suite's name -> its (map, kind, agents, train)."""
    single = {f"{m}-{k}-{n}" + ("-train" if t else ""): (m, k, n, t)
              for m, counts in MOVEMENT_SUITES.items() for k in MOVEMENT_KINDS for n in counts for t in (False, True)}
    mixed = {f"{m}-mix-{n}" + ("-train" if t else ""): (m, "mix", n, t)
             for m, counts in MIXED_SUITES.items() for n in counts for t in (False, True)}
    return {**single, **mixed}


def suite_name(map_name: str, agents: int, train: bool) -> str:
    """``<map>-<N>`` or ``<map>-<N>-train``."""
    return f"{map_name}-{agents}" + ("-train" if train else "")


def write_suite(folder: Path, cases: list) -> None:
    """Replace the suite's files by ``cases``."""
    write_cases(cases, folder)
    print(f"{folder.name}: {len(cases)} cases, conflict rate {conflict_rate(cases):.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frozen", action="store_true", help="list the frozen suites and exit")
    parser.add_argument("--only", nargs="+", metavar="SUITE", help="write these suites only, nothing else")
    parser.add_argument("--maps", action="store_true", help="write the built-in maps only, no suite")
    args = parser.parse_args()
    if args.frozen:
        print("frozen:", ", ".join(f"{name} ({count} cases, seed {seed})" for name, (count, seed) in FROZEN_SUITES.items()))
        return
    scale = {suite_name(m, n, t): (m, n, t)
             for m, counts in SCALE_SUITES.items() for n in counts for t in (False, True)}
    movements = movement_suites()
    wanted = args.only or [*scale, *movements]
    unknown = set(wanted) - set(scale) - set(movements)
    if unknown:
        parser.error(f"not a suite at scale: {', '.join(sorted(unknown))}")
    if not args.only:
        print(save_map(make_airport(), builtin_map_path("airport")))
        for name, source in AIRPORT_FILES.items():
            if (SHARED_AIRPORTS / source).is_file():
                shutil.copyfile(SHARED_AIRPORTS / source, builtin_map_path(name))
                print(builtin_map_path(name))
            else:
                print(f"{SHARED_AIRPORTS / source} is absent: {name} left as it is", file=sys.stderr)
        for name, source in TRUE_SCALE_AIRPORTS.items():
            if (SHARED_AIRPORTS / "osm" / source).is_file():
                written = import_airport(SHARED_AIRPORTS / "osm" / source, TRUE_SCALE_CELL_M, name=name).write(
                    builtin_map_path(name).parent)
                print(*written, sep="\n")
            else:
                print(f"{SHARED_AIRPORTS / 'osm' / source} is absent: {name} left as it is", file=sys.stderr)
    if args.maps:
        return
    suites_folder = builtin_map_path("airport").parent.parent / "suites"
    for name in wanted:
        write_suite(suites_folder / name, scale_suite(*scale[name]) if name in scale else movement_suite(*movements[name]))
    print("suites:", ", ".join(builtin_suites()))

if __name__ == "__main__":
    main()
