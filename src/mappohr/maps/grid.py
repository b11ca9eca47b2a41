"""Grid maps: the MovingAI ``.map`` format, its terrain, and the built-in maps.

A map is ``H`` rows by ``W`` columns of cells; cell ``(x, y)`` is column x, row y, origin
top-left, y down (docs/model.md#conventions). Each cell is one of three terrains
(docs/model.md#terrain):

- *pavement* (``.`` or ``G``): a footprint may stand anywhere on it;
- *grass* (``S``): a footprint's body (a wing) may pass over it, its reference point (the nose
  gear) may not: no placement has its reference cell on grass;
- *obstacle* (``@ O T W``): no part of a footprint comes within the safety distance of it.

``GridMap.blocked[y, x]`` is True for an obstacle, ``GridMap.grass[y, x]`` for grass. A map of
pavement and obstacles only (every MovingAI benchmark map, every map before grass existed)
means what it always meant: every free cell is pavement. MovingAI's own ``S`` (swamp) is
passable there; here it is grass, where only the body may be.

The format (MovingAI)::

    type octile
    height H
    width W
    map
    <H rows of W characters: . G pavement, S grass, @ O T W obstacle>

Writing uses ``.``, ``S`` and ``@`` only, so a round trip keeps the terrain, not the letters
(T for trees and so on): ``load_map(save_map(m, p)) == m``.

Built-in maps are named, not pathed: ``load_map("airport")`` reads the package's copy of
the paper's scene, made once by :func:`make_airport` (``tools/regenerate_data.py``);
``lax``, ``atl``, ``dfw`` (342 x 222) and ``atl-crop`` (171 x 111, central Atlanta) are real
airports rasterized from OpenStreetMap taxiways; ``lax-5m``, ``atl-5m`` and ``dfw-5m`` the same
airports at true scale, 5 m per cell, with pavement, grass and buildings and a places file
each (map data (c) OpenStreetMap contributors, ODbL 1.0: see ``data/maps/AIRPORTS.md`` in the
package).
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..files import atomic_write_text

PAVEMENT_CHARS = frozenset(".G")
GRASS_CHARS = frozenset("S")
BLOCKED_CHARS = frozenset("@OTW")
_PAVEMENT_CODES, _GRASS_CODES, _BLOCKED_CODES = (np.array(sorted(map(ord, chars)), dtype="<u4")
                                                 for chars in (PAVEMENT_CHARS, GRASS_CHARS, BLOCKED_CHARS))
#: The real airports: built-in name -> source file (``../shared/data/airports`` in the project).
AIRPORT_FILES = {"lax": "lax_342x222.map", "atl": "atl_342x222.map", "dfw": "dfw_342x222.map",
                 "atl-crop": "atl_crop_171x111.map"}
#: The real airports at true scale: built-in name -> OpenStreetMap extract
#: (``../shared/data/airports/osm``), imported at ``TRUE_SCALE_CELL_M`` metres per cell by
#: :func:`mappohr.maps.airports.import_airport`, each with its places file.
TRUE_SCALE_AIRPORTS = {"lax-5m": "lax.osm.json.gz", "atl-5m": "atl.osm.json.gz", "dfw-5m": "dfw.osm.json.gz"}
TRUE_SCALE_CELL_M = 5.0
BUILTIN_MAPS = ("airport", *AIRPORT_FILES, *TRUE_SCALE_AIRPORTS)
#: The most cells a map may have: the C-space (8 layers), the move graph and the cost-to-go
#: tables grow with it; 4096 x 4096 is four times the largest MovingAI benchmark map.
MAX_CELLS = 4096 * 4096


@dataclass(frozen=True, eq=False)
class GridMap:
    """A grid of pavement, grass and obstacle cells: ``blocked`` (obstacles) and ``grass`` have
    shape (height, width); every other cell is pavement. ``grass`` defaults to none."""

    blocked: np.ndarray
    name: str = ""
    path: Path | None = None
    grass: np.ndarray | None = None
    digest: str = field(init=False, repr=False)

    def __post_init__(self):
        blocked = np.array(self.blocked, dtype=bool)
        if blocked.ndim != 2 or blocked.size == 0:
            raise ValueError(f"a map needs a non-empty 2-D blocked mask, got shape {blocked.shape}")
        grass = np.zeros_like(blocked) if self.grass is None else np.array(self.grass, dtype=bool)
        if grass.shape != blocked.shape:
            raise ValueError(f"the grass mask has shape {grass.shape}, the map {blocked.shape}")
        grass &= ~blocked
        for mask in (blocked, grass):
            mask.setflags(write=False)  # shared by caches: nobody may change it in place
        object.__setattr__(self, "blocked", blocked)
        object.__setattr__(self, "grass", grass)
        key = hashlib.sha1(repr(blocked.shape).encode() + np.packbits(blocked).tobytes())
        if grass.any():  # a map without grass keeps the digest it had before grass existed
            key.update(b"grass" + np.packbits(grass).tobytes())
        object.__setattr__(self, "digest", key.hexdigest())

    @property
    def height(self) -> int:
        """Number of rows."""
        return self.blocked.shape[0]

    @property
    def width(self) -> int:
        """Number of columns."""
        return self.blocked.shape[1]

    @property
    def free_cells(self) -> int:
        """Number of cells that are not obstacles (pavement and grass)."""
        return int(self.blocked.size - self.blocked.sum())

    @property
    def pavement(self) -> np.ndarray:
        """(H, W) bool: the cells a footprint's reference point may stand on."""
        return ~self.blocked & ~self.grass

    def in_bounds(self, x: int, y: int) -> bool:
        """Whether (x, y) is a cell of the map."""
        return 0 <= x < self.width and 0 <= y < self.height

    # Equality and hashing by content, so caches keyed by a map (C-space) are shared by
    # every copy of the same grid.
    def __eq__(self, other: object) -> bool:
        return isinstance(other, GridMap) and self.digest == other.digest

    def __hash__(self) -> int:
        return hash(self.digest)

    def to_text(self) -> str:
        """The map in MovingAI ``.map`` format."""
        letters = np.where(self.blocked, "@", np.where(self.grass, "S", "."))
        rows = ["".join(row) for row in letters]
        header = f"type octile\nheight {self.height}\nwidth {self.width}\nmap\n"
        return header + "\n".join(rows) + "\n"


def parse_map(text: str, source: str = "<map>", name: str = "", path: Path | None = None) -> GridMap:
    """Parse MovingAI ``.map`` text; a malformed file raises :class:`InputError` naming the line."""
    lines = text.splitlines()
    header = {}
    for number, key in enumerate(("type", "height", "width"), start=1):
        words = lines[number - 1].split() if len(lines) >= number else []
        if len(words) != 2 or words[0] != key:
            raise InputError.one(source, f"line {number}", f"expected '{key} <value>', got {_show(lines, number)}")
        header[key] = words[1]
    for key in ("height", "width"):
        if not header[key].isdigit() or int(header[key]) < 1:
            raise InputError.one(source, key, f"expected a positive whole number, got {header[key]!r}")
    height, width = int(header["height"]), int(header["width"])
    if height * width > MAX_CELLS:
        raise InputError.one(source, "height/width", f"{width} x {height} is more than the {MAX_CELLS:,} cells allowed")
    if len(lines) < 4 or lines[3].strip() != "map":
        raise InputError.one(source, "line 4", f"expected 'map', got {_show(lines, 4)}")
    rows = [line.rstrip("\r\n") for line in lines[4:]]
    while rows and not rows[-1].strip():
        rows.pop()  # trailing blank lines are harmless
    if len(rows) != height:
        raise InputError.one(source, "map", f"height is {height} but {len(rows)} rows follow")
    for y, row in enumerate(rows):
        if len(row) != width:
            raise InputError.one(source, f"row {y} (line {y + 5})", f"width is {width} but the row has {len(row)} characters")
    # Every character at once, as its code point (a Python loop over 76,000 cells took 35 ms a map;
    # a suite of cases reads its map once a case).
    codes = np.frombuffer("".join(rows).encode("utf-32-le", "surrogatepass"), dtype="<u4").reshape(height, width)
    blocked, grass = np.isin(codes, _BLOCKED_CODES), np.isin(codes, _GRASS_CODES)
    unknown = ~blocked & ~grass & ~np.isin(codes, _PAVEMENT_CODES)
    if unknown.any():
        y, x = (int(v) for v in np.argwhere(unknown)[0])  # the first in reading order
        raise InputError.one(source, f"row {y} (line {y + 5}), column {x}",
                             f"unknown character {rows[y][x]!r} (pavement: . G; grass: S; obstacle: @ O T W)")
    return GridMap(blocked, name=name, path=path, grass=grass)


def _show(lines: list[str], number: int) -> str:
    return repr(lines[number - 1]) if len(lines) >= number else "end of file"


def builtin_map_path(name: str) -> Path:
    """The file of a built-in map (package data)."""
    return Path(str(resources.files("mappohr") / "data" / "maps" / f"{name}.map"))


def load_map(path_or_name: str | os.PathLike) -> GridMap:
    """Read a MovingAI ``.map`` file, or a built-in map by name (``"airport"``)."""
    if str(path_or_name) in BUILTIN_MAPS:
        name = str(path_or_name)
        path = builtin_map_path(name)
    else:
        path = Path(path_or_name)
        name = path.stem
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError.one(path, "map", "no such file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise InputError.one(path, "map", f"cannot read: {err}") from None
    return parse_map(text, source=str(path), name=name, path=path.resolve())


def save_map(grid: GridMap, path: str | os.PathLike) -> Path:
    """Write a map as MovingAI ``.map``, atomically (temporary file, then rename)."""
    path = Path(path)
    atomic_write_text(path, grid.to_text())
    return path


# --- The paper's scene --------------------------------------------------------------------

AIRPORT_SEED = 2023
TAXIWAY = 13  # cells across: one 7x7 aircraft with d = 1 needs 9, two abreast need 17


def make_airport(seed: int = AIRPORT_SEED) -> GridMap:
    """The paper's airport: 111 rows x 171 columns, obstacles around the border and in the middle.

    A ring of 13-cell taxiways (north, south, west, east) surrounds a central apron with a
    terminal building in its middle; connectors join ring and apron. Taxiways are one aircraft
    wide, so two aircraft meeting on one must give way: into a holding pocket (dead-end bays
    off the north and south taxiways, and gate bays cut into the terminal), or by taking the
    ring the other way. The seed places the pockets and gates; the layout is fixed.
    """
    rng = np.random.default_rng(seed)
    height, width = 111, 171
    blocked = np.ones((height, width), dtype=bool)

    def carve(x0: int, x1: int, y0: int, y1: int, free: bool = True) -> None:
        blocked[y0:y1, x0:x1] = not free

    t = TAXIWAY
    north, south = 3, height - 3 - t        # taxiway rows [3, 16) and [95, 108)
    west, east = 3, width - 3 - t           # columns [3, 16) and [155, 168)
    carve(west, east + t, north, north + t)
    carve(west, east + t, south, south + t)
    carve(west, west + t, north, south + t)
    carve(east, east + t, north, south + t)

    apron_x, apron_y = (34, 137), (32, 79)
    carve(*apron_x, *apron_y)
    terminal_x, terminal_y = (62, 109), (47, 64)
    carve(*terminal_x, *terminal_y, free=False)

    # Connectors, ring <-> apron: two from the north, one from the south, one each side.
    carve(40, 40 + t, north + t, apron_y[0])
    carve(118, 118 + t, north + t, apron_y[0])
    carve(79, 79 + t, apron_y[1], south)
    carve(west + t, apron_x[0], 49, 49 + t)
    carve(apron_x[1], east, 49, 49 + t)

    # Holding pockets (11 wide, 10 deep) between the ring and the apron, clear of connectors.
    pocket, depth = 11, 10
    ring_gap = range(west + t + 4, east - pocket - 4)
    north_slots = [x for x in ring_gap if _clear(x, pocket, [(40, 53), (118, 131)])]
    south_slots = [x for x in ring_gap if _clear(x, pocket, [(79, 92)])]
    for slots, y0 in ((north_slots, north + t), (south_slots, south - depth)):
        for x in _spread(rng, slots, count=2, gap=pocket + 6):
            carve(x, x + pocket, y0, y0 + depth)

    # Gate bays cut into the terminal from the apron, above and below.
    gate, gate_depth = 11, 7
    slots = list(range(terminal_x[0] + 2, terminal_x[1] - gate - 1))
    for x in _spread(rng, slots, count=2, gap=gate + 4):
        carve(x, x + gate, terminal_y[0], terminal_y[0] + gate_depth)
    for x in _spread(rng, slots, count=2, gap=gate + 4):
        carve(x, x + gate, terminal_y[1] - gate_depth, terminal_y[1])
    return GridMap(blocked, name="airport")


def _clear(x: int, size: int, taken: list[tuple[int, int]], margin: int = 4) -> bool:
    return all(x + size + margin <= a or x >= b + margin for a, b in taken)


def _spread(rng: np.random.Generator, slots: list[int], count: int, gap: int) -> list[int]:
    """``count`` positions drawn from ``slots``, at least ``gap`` apart."""
    chosen: list[int] = []
    for x in rng.permutation(slots):
        if all(abs(int(x) - c) >= gap for c in chosen):
            chosen.append(int(x))
        if len(chosen) == count:
            break
    return sorted(chosen)

