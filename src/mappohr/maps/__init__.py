"""Maps: grid maps in the MovingAI format with their terrain (:mod:`.grid`), the built-in
maps, and the import of an airport from OpenStreetMap (:mod:`.osm`) with its named places
(:mod:`.places`). Nothing here uses the rest of mappohr."""

from .grid import (AIRPORT_FILES, BUILTIN_MAPS, MAX_CELLS, TRUE_SCALE_AIRPORTS, TRUE_SCALE_CELL_M, GridMap,
                   builtin_map_path, load_map, make_airport, parse_map, save_map)

__all__ = ["AIRPORT_FILES", "BUILTIN_MAPS", "MAX_CELLS", "TRUE_SCALE_AIRPORTS", "TRUE_SCALE_CELL_M", "GridMap",
           "builtin_map_path", "load_map", "make_airport", "parse_map", "save_map"]
