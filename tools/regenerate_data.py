"""Regenerate the package's built-in data from the seeded functions that made it.

    python tools/regenerate_data.py

Writes the airport map and the airport-train (20 cases, seed 1) and airport-test (10 cases,
seed 2) suites: two aircraft each, safety distance 1, conflict rate 0.9 as in the paper. The
tests check that the shipped files equal what these functions make, so run this after
changing one of them and commit the result.
"""

from mappohr.cases import conflict_rate, generate_cases, write_cases
from mappohr.maps import builtin_map_path, load_map, make_airport, save_map
from mappohr.scenario import builtin_suites

#: name -> (count, seed) of the built-in suites on the airport.
AIRPORT_SUITES = {"airport-train": (20, 1), "airport-test": (10, 2)}


def main() -> None:
    print(save_map(make_airport(), builtin_map_path("airport")))
    suites_folder = builtin_map_path("airport").parent.parent / "suites"
    for name, (count, seed) in AIRPORT_SUITES.items():
        cases = generate_cases(load_map("airport"), agents=2, count=count, conflict_rate=0.9, seed=seed)
        folder = suites_folder / name
        for old in folder.glob("*.toml"):
            old.unlink()
        write_cases(cases, folder)
        print(f"{folder}: {len(cases)} cases, conflict rate {conflict_rate(cases):.2f}")
    print("suites:", ", ".join(builtin_suites()))


if __name__ == "__main__":
    main()
