"""Regenerate the package's built-in data from the seeded functions that made it.

    python tools/regenerate_data.py

The tests check that the shipped files equal what these functions make, so run this after
changing one of them and commit the result.
"""

from mappohr.maps import builtin_map_path, make_airport, save_map

if __name__ == "__main__":
    print(save_map(make_airport(), builtin_map_path("airport")))
