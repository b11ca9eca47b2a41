"""Footprints, their rasters, and the collision model as table look-ups (docs/model.md#collision-model).

A :class:`Footprint` is a convex polygon in the body frame: unit one cell, origin at the
centre of the agent's reference cell, x forward (the nose), y toward the right wing (down on
screen at heading 0). Headings ``h = 0..7`` are 45 degrees apart, 0 = east, counting
counter-clockwise as drawn (2 = north = -y). Turning footprints rotate with the heading;
quarter turns are exact (no floating-point sines).

Two rasters of a placed polygon ``A``, as integer ``(dx, dy)`` offsets from the reference cell:

- ``occupied(h)``: cells whose centre lies in the closed polygon (the paper's ``C^i_t``);
- ``cells(h, d)``: the collision raster ``R(A, d)``, cells whose unit square is closer than
  ``d`` to ``A`` (``d > 0``) or overlaps it with positive area (``d = 0``).

The grid test is conservative: agents A and B collide when ``R(A, d)`` meets ``R(B, 0)`` or
``R(B, d)`` meets ``R(A, 0)``; A collides with the map when ``R(A, d)`` meets a blocked cell
or leaves the map. :class:`CollisionModel` turns both into look-ups: a configuration-space
mask per heading and an offset mask per heading pair.

Exact ties: a distance within ``TOLERANCE`` of ``d`` counts as equal to ``d`` (no
collision), so that floating-point noise cannot flip an exact tie such as two point agents
two cells apart at ``d = 1``. This module uses nothing else of the package.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import shapely

TOLERANCE = 1e-9
#: Cells: the farthest a footprint's vertex, and the largest a safety distance, may reach.
#: Rasters, offset tables ((4 M + 1)^2 x 64 cells) and C-space dilations grow with the square of
#: the reach; beyond this they would exhaust memory before any map of interest needs them.
MAX_REACH = 64

#: Unit step of each heading, ``(round(cos 45h), -round(sin 45h))``.
DIRECTIONS: tuple[tuple[int, int], ...] = ((1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1))
HEADING_NAMES = ("E", "NE", "N", "NW", "W", "SW", "S", "SE")
#: The same as arrays, for compiled code: ``STEPS[h]`` the (dx, dy) of heading h, ``STEP_COST[h]``
#: its length, ``HEADING_OF_STEP[dx + 1, dy + 1]`` the heading of a unit step (-1 for no step).
#: The one table of directions: every module reads these (validate.py keeps its own, a witness).
STEPS = np.array(DIRECTIONS, dtype=np.int64)
STEP_COST = np.where(STEPS.all(axis=1), math.sqrt(2.0), 1.0)
HEADING_OF_STEP = np.full((3, 3), -1, dtype=np.int64)
HEADING_OF_STEP[STEPS[:, 0] + 1, STEPS[:, 1] + 1] = np.arange(8)
for _table in (STEPS, STEP_COST, HEADING_OF_STEP):
    _table.setflags(write=False)
_R = math.sqrt(0.5)
# (cos 45h, sin 45h), written out so that quarter turns are exact.
_COS_SIN = ((1.0, 0.0), (_R, _R), (0.0, 1.0), (-_R, _R), (-1.0, 0.0), (-_R, -_R), (0.0, -1.0), (_R, -_R))


def heading_of(dx: int, dy: int) -> int:
    """The heading of a unit step (dx, dy) in {-1, 0, 1}^2 other than (0, 0)."""
    return DIRECTIONS.index((int(np.sign(dx)), int(np.sign(dy))))


def rotate(vertices: np.ndarray, heading: int) -> np.ndarray:
    """Rotate body-frame vertices to ``heading`` (counter-clockwise as drawn, y down)."""
    c, s = _COS_SIN[heading % 8]
    x, y = vertices[:, 0], vertices[:, 1]
    return np.stack([x * c + y * s, -x * s + y * c], axis=1)


@dataclass(frozen=True)
class Footprint:
    """A convex polygon in the body frame; ``turns`` says whether it rotates with the heading.

    Build one from vertices, ``Footprint([(3, 0), (-1, 3.5), ...])``, or by name,
    ``Footprint.preset("aircraft")``. Invalid polygons raise ``ValueError`` saying why.
    """

    vertices: tuple[tuple[float, float], ...]
    turns: bool = True
    name: str = "polygon"

    def __post_init__(self):
        object.__setattr__(self, "vertices", _validated(self.vertices))

    @staticmethod
    def preset(name: str) -> "Footprint":
        """``aircraft`` (7x7 box, 23 cells at heading 0), ``point`` (its cell) or ``square-K`` (K odd)."""
        if name == "aircraft":
            return Footprint(AIRCRAFT, turns=True, name="aircraft")
        if name == "point":
            return Footprint(_square(1), turns=False, name="point")
        if name.startswith("square-"):
            size = name.removeprefix("square-")
            if size.isdigit() and int(size) % 2 == 1:
                return Footprint(_square(int(size)), turns=False, name=name)
        raise ValueError(f"unknown footprint {name!r}: expected one of {', '.join(PRESETS)} (K odd), or a list of [x, y] vertices")

    @property
    def polygon(self) -> np.ndarray:
        """The body-frame vertices, shape (n, 2)."""
        return np.array(self.vertices, dtype=float)

    def vertices_at(self, heading: int) -> np.ndarray:
        """The vertices rotated to ``heading`` (unchanged for shapes that do not turn)."""
        return rotate(self.polygon, heading) if self.turns else self.polygon

    def shape_at(self, x: float, y: float, heading: int) -> shapely.Polygon:
        """The polygon placed with its reference cell at (x, y), in world coordinates."""
        return shapely.Polygon(self.vertices_at(heading) + (x + 0.5, y + 0.5))

    def occupied(self, heading: int = 0) -> np.ndarray:
        """Cells whose centre lies in the polygon, as (dx, dy) offsets, shape (m, 2)."""
        return occupied_cells(self, heading % 8 if self.turns else 0)

    def cells(self, heading: int = 0, safety_distance: float = 0.0) -> np.ndarray:
        """The collision raster ``R(A, d)`` as (dx, dy) offsets, shape (m, 2)."""
        return collision_raster(self, heading % 8 if self.turns else 0, float(safety_distance))

    def describe(self) -> str:
        """A short name for tables: the preset name, or the vertex count."""
        return self.name if self.name != "polygon" else f"polygon of {len(self.vertices)} vertices"


# The paper's plane as a convex polygon: nose (3, 0), wing tips (-1, +-3.5), tail (-3, +-0.5).
AIRCRAFT = ((3.0, 0.0), (-1.0, 3.5), (-3.0, 0.5), (-3.0, -0.5), (-1.0, -3.5))
PRESETS = ("aircraft", "point", "square-K")


def _square(size: int) -> tuple[tuple[float, float], ...]:
    h = size / 2
    return ((-h, -h), (h, -h), (h, h), (-h, h))


def _validated(vertices: Sequence[Sequence[float]]) -> tuple[tuple[float, float], ...]:
    try:
        array = np.array(vertices, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("footprint vertices must be a list of [x, y] number pairs") from None
    if array.ndim != 2 or array.shape[1] != 2:
        raise ValueError("footprint vertices must be a list of [x, y] number pairs")
    if len(array) < 3:
        raise ValueError(f"a footprint needs at least 3 vertices, got {len(array)}")
    if not np.isfinite(array).all():
        bad = int(np.flatnonzero(~np.isfinite(array).all(axis=1))[0])
        raise ValueError(f"footprint vertex {bad} is not finite: {array[bad].tolist()}")
    if np.abs(array).max() > MAX_REACH:
        bad = int(np.flatnonzero(np.abs(array).max(axis=1) > MAX_REACH)[0])
        raise ValueError(f"footprint vertex {bad} lies {np.abs(array[bad]).max():g} cells from the centre; "
                         f"at most {MAX_REACH} are allowed")
    polygon, hull = shapely.Polygon(array), shapely.MultiPoint(array).convex_hull
    if hull.area <= TOLERANCE:
        raise ValueError("the footprint polygon has zero area")
    if not polygon.is_valid or hull.area - polygon.area > TOLERANCE * hull.area:
        raise ValueError("the footprint polygon is not convex (vertices must go around a convex outline in order)")
    return tuple((float(x), float(y)) for x, y in array)


def _candidate_cells(vertices: np.ndarray, reach: float) -> np.ndarray:
    """Every cell that could lie within ``reach`` of the polygon, row by row."""
    lo = np.floor(vertices.min(axis=0) - reach).astype(int) - 1
    hi = np.ceil(vertices.max(axis=0) + reach).astype(int) + 1
    ys, xs = np.mgrid[lo[1]:hi[1] + 1, lo[0]:hi[0] + 1]
    return np.stack([xs.ravel(), ys.ravel()], axis=1)


def _frozen(cells: np.ndarray) -> np.ndarray:
    cells = np.ascontiguousarray(cells, dtype=np.int64).reshape(-1, 2)
    cells.setflags(write=False)  # cached and shared
    return cells


@functools.lru_cache(maxsize=None)
def occupied_cells(footprint: Footprint, heading: int) -> np.ndarray:
    """Cells whose centre lies in the closed polygon at ``heading`` (tolerance 1e-9)."""
    vertices = footprint.vertices_at(heading)
    cells = _candidate_cells(vertices, 0.0)
    inside = shapely.distance(shapely.Polygon(vertices), shapely.points(cells)) <= TOLERANCE
    return _frozen(cells[inside])


@functools.lru_cache(maxsize=None)
def collision_raster(footprint: Footprint, heading: int, safety_distance: float) -> np.ndarray:
    """``R(A, d)``: cells closer than d to the polygon, or overlapping it with positive area."""
    if not (math.isfinite(safety_distance) and safety_distance >= 0):
        raise ValueError(f"safety distance must be finite and >= 0, got {safety_distance}")
    vertices = footprint.vertices_at(heading)
    polygon = shapely.Polygon(vertices)
    cells = _candidate_cells(vertices, safety_distance)
    squares = shapely.box(cells[:, 0] - 0.5, cells[:, 1] - 0.5, cells[:, 0] + 0.5, cells[:, 1] + 0.5)
    hit = shapely.area(shapely.intersection(polygon, squares)) > TOLERANCE
    if safety_distance > 0:
        hit |= shapely.distance(polygon, squares) < safety_distance - TOLERANCE
    return _frozen(cells[hit])


def dilate(blocked: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """``out[y, x]`` = whether any ``(x + dx, y + dy)`` is blocked or off the map.

    That is the blocked mask dilated by the reflected offsets, with the outside blocked: the
    C-space of a shape whose raster is ``offsets``.
    """
    height, width = blocked.shape
    if len(offsets) == 0:
        return np.zeros_like(blocked, dtype=bool)
    m = int(np.abs(offsets).max())
    padded = np.pad(np.asarray(blocked, dtype=bool), m, constant_values=True)
    out = np.zeros((height, width), dtype=bool)
    for dx, dy in offsets:
        out |= padded[m + dy:m + dy + height, m + dx:m + dx + width]
    return out


@dataclass(frozen=True, eq=False)
class CollisionModel:
    """The grid collision test of one footprint and safety distance on one map, as look-ups.

    - ``cspace[h, y, x]``: True where the footprint at heading h collides with the map;
      ``admissible(x, y, h)`` is its negation, False off the map.
    - ``offsets(ha, hb)``: the offsets ``p_b - p_a`` at which two agents at headings ha, hb
      collide (both directions of the grid test); ``agents_collide`` looks one up.

    Build it with :func:`collision_model`, which caches one per (map, footprint, d).
    """

    footprint: Footprint
    safety_distance: float
    cspace: np.ndarray  # (8, H, W) bool
    offset_table: np.ndarray  # (8, 8, 2M+1, 2M+1) bool, centred at (M, M)

    @property
    def reach(self) -> int:
        """M: no two agents farther apart than M cells on either axis can collide."""
        return self.offset_table.shape[-1] // 2

    def admissible(self, x: int, y: int, heading: int) -> bool:
        """Whether the footprint fits at (x, y) at ``heading``."""
        _, height, width = self.cspace.shape
        return 0 <= x < width and 0 <= y < height and not self.cspace[heading, y, x]

    def within_reach(self, a: tuple[int, int], b: tuple[int, int]) -> bool:
        """Whether agents at cells a and b may collide at some headings: no farther apart than
        :attr:`reach` on either axis."""
        return max(abs(b[0] - a[0]), abs(b[1] - a[1])) <= self.reach

    def agents_collide(self, a: tuple[int, int], ha: int, b: tuple[int, int], hb: int) -> bool:
        """Whether agents at cell a (heading ha) and cell b (heading hb) collide (grid test)."""
        m = self.reach
        return self.within_reach(a, b) and bool(self.offset_table[ha, hb, b[1] - a[1] + m, b[0] - a[0] + m])

    def collisions(self, cells: np.ndarray, headings: np.ndarray) -> np.ndarray:
        """(N, N) bool: agents i and j (at ``cells[i]``, ``headings[i]``) collide by the grid
        test; the diagonal is False. One vectorized look-up for every pair."""
        return pair_collisions(self.offset_table, cells, headings)

    def offsets(self, ha: int, hb: int) -> np.ndarray:
        """The (dx, dy) offsets ``p_b - p_a`` at which the agents collide, shape (k, 2)."""
        ys, xs = np.nonzero(self.offset_table[ha, hb])
        return np.stack([xs, ys], axis=1) - self.reach


def pair_collisions(table: np.ndarray, cells: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """(N, N) bool: agents i and j (at ``cells[i]``, pose ``poses[i]``: a heading, or a
    :func:`pose_table` pose) collide by ``table``; the diagonal is False. One vectorized
    look-up for every pair within reach."""
    cells, poses = np.asarray(cells, np.int64).reshape(-1, 2), np.asarray(poses, np.int64)
    m = table.shape[-1] // 2
    dx = cells[None, :, 0] - cells[:, None, 0]
    dy = cells[None, :, 1] - cells[:, None, 1]
    near = (np.abs(dx) <= m) & (np.abs(dy) <= m)
    np.fill_diagonal(near, False)
    i, j = np.nonzero(near)
    out = np.zeros(near.shape, bool)
    out[i, j] = table[poses[i], poses[j], dy[i, j] + m, dx[i, j] + m]
    return out


def offset_table(footprint_a: Footprint, footprint_b: Footprint, safety_distance: float) -> np.ndarray:
    """For every heading pair, the offsets ``p_b - p_a`` at which the grid test finds a collision."""
    rasters = [[(fp.cells(h, safety_distance), fp.cells(h, 0.0)) for h in range(8)] for fp in (footprint_a, footprint_b)]
    reach = max(int(np.abs(r).max()) for side in rasters for pair in side for r in pair)
    size = 4 * reach + 1
    table = np.zeros((8, 8, size, size), dtype=bool)
    centre = 2 * reach
    for ha, (grown_a, body_a) in enumerate(rasters[0]):
        for hb, (grown_b, body_b) in enumerate(rasters[1]):
            # R(A, d) + p_a meets R(B, 0) + p_b  <=>  p_b - p_a = a - b for some a, b; and the other way.
            for first, second in ((grown_a, body_b), (body_a, grown_b)):
                delta = (first[:, None, :] - second[None, :, :]).reshape(-1, 2) + centre
                table[ha, hb, delta[:, 1], delta[:, 0]] = True
    table.setflags(write=False)
    return table


@functools.lru_cache(maxsize=32)
def collision_model(grid, footprint: Footprint, safety_distance: float) -> CollisionModel:
    """The (cached) collision model of ``footprint`` with ``safety_distance`` on ``grid``.

    ``grid`` is any hashable object with a ``blocked`` (H, W) bool array, such as a GridMap,
    and optionally a ``grass`` one: the body keeps the safety distance from every blocked cell,
    and the reference cell (the nose gear) is never on grass (docs/model.md#terrain).
    """
    safety_distance = float(safety_distance)
    if not 0.0 <= safety_distance <= MAX_REACH:
        raise ValueError(f"the safety distance must be from 0 to {MAX_REACH} cells, got {safety_distance:g}")
    headings = range(8) if footprint.turns else [0]
    grass = getattr(grid, "grass", None)
    layers = {h: dilate(grid.blocked, footprint.cells(h, safety_distance)) for h in headings}
    if grass is not None:
        layers = {h: layer | grass for h, layer in layers.items()}
    cspace = np.stack([layers[h if footprint.turns else 0] for h in range(8)])
    cspace.setflags(write=False)
    return CollisionModel(footprint, safety_distance, cspace, offset_table(footprint, footprint, safety_distance))


@functools.lru_cache(maxsize=32)
def pose_table(kinds: tuple[tuple[Footprint, float], ...]) -> np.ndarray:
    """How agents of several kinds (footprint, safety distance) collide, as one offset table over
    *poses*, ``p = 8 * kind + heading`` (docs/model.md#mixed-fleets): ``table[pa, pb]`` holds the
    offsets ``p_b - p_a`` at which the grid test finds a collision, at the pair's safety
    distance, the larger of the two. Every pair's table is centred in the largest one's reach.
    With one kind, poses are headings and this is that kind's :func:`offset_table`."""
    if not kinds:
        raise ValueError("a fleet needs at least one kind of agent")
    parts = {(a, b): offset_table(kinds[a][0], kinds[b][0], max(kinds[a][1], kinds[b][1]))
             for a in range(len(kinds)) for b in range(len(kinds))}
    if len(kinds) == 1:
        return parts[0, 0]
    reach = max(part.shape[-1] // 2 for part in parts.values())
    table = np.zeros((8 * len(kinds), 8 * len(kinds), 2 * reach + 1, 2 * reach + 1), dtype=bool)
    for (a, b), part in parts.items():
        lo, hi = reach - part.shape[-1] // 2, reach + part.shape[-1] // 2 + 1
        table[8 * a:8 * a + 8, 8 * b:8 * b + 8, lo:hi, lo:hi] = part
    table.setflags(write=False)
    return table
