"""Regenerate the package's built-in data from the seeded functions and sources that made it.

    python tools/regenerate_data.py [--frozen] [--only SUITE ...]

Writes:
- the paper's airport map (:func:`mappohr.maps.make_airport`);
- the real airports ``lax``, ``atl``, ``dfw``, ``atl-crop``, copied from
  ``../shared/data/airports`` (OpenStreetMap, ODbL; skipped with a message where it is absent);
- the suites at scale, ``<map>-<N>`` (test) and ``<map>-<N>-train``, 10 cases each, for the
  maps and agent counts of :data:`SCALE_SUITES`, with the seeds of :func:`scale_seed`:
  aircraft, d = 1, well-formed, every case with conflicting guide paths (rate 1.0).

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
from mappohr.maps import AIRPORT_FILES, builtin_map_path, load_map, make_airport, save_map
from mappohr.scenario import builtin_suites

SHARED_AIRPORTS = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "airports"

#: map -> the agent counts of its suites: every N of 4, 8, 16, 24, 32, 48, 64 that the map
#: holds (the paper's airport holds about 24 well-formed aircraft at most, and 10 cases of 24
#: are rare draws there; atl holds about 55; atl-crop is kept to 32).
SCALE_SUITES = {"airport": (4, 8, 16), "atl-crop": (4, 8, 16, 24, 32), "lax": (4, 8, 16, 24, 32, 48, 64),
                "dfw": (4, 8, 16, 24, 32, 48, 64), "atl": (4, 8, 16, 24, 32, 48)}
SCALE_CASES = 10
FROZEN_SUITES = {"airport-train": (20, 1), "airport-test": (10, 2)}


def scale_seed(map_name: str, agents: int, train: bool) -> int:
    """The seed of one suite at scale: distinct for every map, agent count and split."""
    return 10_000 + 1_000 * list(SCALE_SUITES).index(map_name) + 10 * agents + int(train)


def scale_suite(map_name: str, agents: int, train: bool) -> list:
    """The cases of suite ``<map>-<N>`` (or ``-train``), as the package ships them."""
    return generate_cases(load_map(map_name), agents, SCALE_CASES, 1.0, seed=scale_seed(map_name, agents, train))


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
    parser.add_argument("--only", nargs="+", metavar="SUITE", help="write these suites at scale only, nothing else")
    args = parser.parse_args()
    if args.frozen:
        print("frozen:", ", ".join(f"{name} ({count} cases, seed {seed})" for name, (count, seed) in FROZEN_SUITES.items()))
        return
    scale = {suite_name(m, n, t): (m, n, t)
             for m, counts in SCALE_SUITES.items() for n in counts for t in (False, True)}
    wanted = args.only or list(scale)
    unknown = set(wanted) - set(scale)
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
    suites_folder = builtin_map_path("airport").parent.parent / "suites"
    for name in wanted:
        write_suite(suites_folder / name, scale_suite(*scale[name]))
    print("suites:", ", ".join(builtin_suites()))

if __name__ == "__main__":
    main()
