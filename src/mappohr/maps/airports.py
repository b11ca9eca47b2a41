"""An airport from an OpenStreetMap extract: its terrain at M metres per cell, its named places,
and a report of what the import kept and dropped.

See docs/model.md#airports-from-openstreetmap.

``import_airport(path, cell_m=5)`` reads the extract (:mod:`.osm`), projects it to metres about
the centre of its pavement, and rasterizes:

- *pavement*: taxiways and taxilanes (centrelines) at their ``width`` tag, else the ICAO
  Annex 14 width of the aerodrome's code letter (``code``); runways at their ``width`` (else
  45 m, Annex 14's width for code numbers 3 and 4); aprons as drawn; parking-position lead-in
  lines at the taxiway width. A cell is pavement when its centre lies on one.
- *obstacles*: terminals, hangars, control towers and every other building, and jet bridges
  (lines, ``JET_BRIDGE_WIDTH_M`` wide). A cell is an obstacle when one comes within half a cell of
  its centre, so that no wall, however thin, falls between cell centres. Obstacles win over
  pavement (a jet bridge drawn over an apron).
- *grass*: the rest, where a wing may pass but no wheel.

Only the largest 8-connected network of pavement is kept; smaller pieces (a helipad, an apron
no mapped taxiway reaches) become grass, and the report says how many cells that was.

The places (:attr:`Airport.places`): every gate and parking position (name, cell, the heading
towards its taxilane, which an aircraft leaves by), every runway (its name, both ends named by
their designators, and the *junctions* where a taxiway meets it: each an entry and an exit),
every holding position (name, cell, the runway it protects). Each has the name OSM gives it
(``ref``, else ``name``), else its element (``node/123``).
"""

from __future__ import annotations

import json
import math
import os
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely
import shapely.ops
from scipy import ndimage

from ..errors import InputError
from ..files import atomic_write_text
from .grid import MAX_CELLS, GridMap
from .osm import MAX_RADIUS_M, LocalProjection, OsmData, read_osm
from .places import nearest_heading

#: ICAO Annex 14 Vol. I (8th ed., 2018), 3.9.3: the width of a straight taxiway by the aerodrome
#: reference code letter (metres; code D and E as for an outer main gear wheel span of 9 m and more).
TAXIWAY_WIDTH_M = {"A": 7.5, "B": 10.5, "C": 15.0, "D": 18.0, "E": 23.0, "F": 25.0}
#: Annex 14, 3.1.10: runways of code number 3 and 4 (every jet airport) are 45 m wide (code letters D to F).
RUNWAY_WIDTH_M = 45.0
#: A jet bridge's tunnel, about 3 to 4 m wide (manufacturers' figures for passenger boarding bridges).
JET_BRIDGE_WIDTH_M = 4.0
#: A stand with a parking-position line within this distance has its lead-in; others get a
#: straight one to the nearest taxilane, if it is no longer than MAX_LEAD_IN_M.
LEAD_IN_SEARCH_M, MAX_LEAD_IN_M = 50.0, 300.0
#: Grass kept round the pavement's bounding box: room for wings over the edge.
MARGIN_M = 100.0
#: The largest code letter the eight US hubs' main taxiways serve without a wider tag (E: B777,
#: B747); an A380 route is code F: ``--code F``.
DEFAULT_CODE = "E"
ATTRIBUTION = ("Map data (c) OpenStreetMap contributors, available under the Open Database License (ODbL) 1.0: "
               "https://www.openstreetmap.org/copyright")

TAXI_KINDS = {"taxiway", "taxilane"}
AREA_PAVEMENT = {"apron"}
OBSTACLE_KINDS = {"terminal", "hangar", "control_tower", "jet_bridge"}
PLACE_KINDS = ("gates", "parking", "runways", "holding")


@dataclass
class Airport:
    """An imported airport: its map, its places (JSON-ready) and the import's report."""

    map: GridMap
    places: dict
    report: dict

    def write(self, folder: str | os.PathLike, name: str | None = None) -> list[Path]:
        """``NAME.map``, ``NAME.places.json`` and ``NAME.report.json`` in ``folder``, each atomically."""
        folder, name = Path(folder), name or self.map.name
        folder.mkdir(parents=True, exist_ok=True)
        places = {**self.places, "map": f"{name}.map"}
        written = [folder / f"{name}.map", folder / f"{name}.places.json", folder / f"{name}.report.json"]
        atomic_write_text(written[0], self.map.to_text())
        atomic_write_text(written[1], json.dumps(places, indent=1) + "\n")
        atomic_write_text(written[2], json.dumps(self.report, indent=1) + "\n")
        return written


@dataclass
class _Frame:
    """The raster's frame: cell (x, y) has its centre at east ``x0 + (x + 0.5) m``, north
    ``y0 - (y + 0.5) m`` (y down, as in every map)."""

    x0: float
    y0: float
    cell_m: float
    width: int
    height: int

    def cells(self, east, north) -> np.ndarray:
        """(..., 2) the cells (x, y) of points in metres, clipped to the map."""
        x = np.clip(np.floor((np.asarray(east) - self.x0) / self.cell_m), 0, self.width - 1)
        y = np.clip(np.floor((self.y0 - np.asarray(north)) / self.cell_m), 0, self.height - 1)
        return np.stack([x, y], axis=-1).astype(int)

    def cell(self, point: shapely.Point) -> list[int]:
        return self.cells(point.x, point.y).tolist()

    def raster(self, geometry, grow: float = 0.0) -> np.ndarray:
        """(H, W): the cells whose centre lies in ``geometry`` grown by ``grow`` metres."""
        if geometry is None or geometry.is_empty:
            return np.zeros((self.height, self.width), bool)
        if grow:
            geometry = geometry.buffer(grow)
        shapely.prepare(geometry)
        xs = self.x0 + (np.arange(self.width) + 0.5) * self.cell_m
        ys = self.y0 - (np.arange(self.height) + 0.5) * self.cell_m
        return shapely.contains_xy(geometry, xs[None, :], ys[:, None])


@dataclass
class _Features:
    """The extract's features in metres, by role, with what was dropped on the way."""

    taxiways: list[tuple[str, shapely.LineString]] = field(default_factory=list)  # (ref, centreline)
    lanes: list[shapely.LineString] = field(default_factory=list)  # the centrelines a stand's aircraft leaves by
    runways: dict[str, list[shapely.LineString]] = field(default_factory=dict)
    runway_widths: dict[str, float] = field(default_factory=dict)
    pavement: list = field(default_factory=list)
    obstacles: list = field(default_factory=list)
    parking_lines: list[tuple[str, str, shapely.LineString]] = field(default_factory=list)  # (name, element, line)
    # gates, parking positions and holding positions drawn as points: (name, element, point, tags)
    points: dict[str, list[tuple[str, str, shapely.Point, dict]]] = field(
        default_factory=lambda: {"gates": [], "parking": [], "holding": []})
    dropped: list[str] = field(default_factory=list)
    widths: Counter = field(default_factory=Counter)
    kinds: Counter = field(default_factory=Counter)


def import_airport(path: str | os.PathLike, cell_m: float = 5.0, code: str = DEFAULT_CODE,
                   name: str | None = None) -> Airport:
    """The airport of an OpenStreetMap extract at ``cell_m`` metres per cell; taxiways without
    a ``width`` tag are as wide as Annex 14 says for ``code`` (A to F)."""
    if code not in TAXIWAY_WIDTH_M:
        raise ValueError(f"the code letter must be one of {', '.join(TAXIWAY_WIDTH_M)}, got {code!r}")
    if not 0.5 <= cell_m <= 100:
        raise ValueError(f"the cell size must be from 0.5 to 100 metres, got {cell_m:g}")
    data = read_osm(path)
    source = data.source
    projection = _projection(data)
    features = _features(data, projection, TAXIWAY_WIDTH_M[code])
    pavement_shape = shapely.union_all(features.pavement)
    frame = _frame(source, pavement_shape, cell_m)
    obstacle = frame.raster(shapely.union_all(features.obstacles), grow=cell_m / 2)
    pavement = frame.raster(pavement_shape) & ~obstacle
    kept, pieces = _largest_network(pavement)
    grid = GridMap(obstacle, name=name or _stem(Path(path)), grass=~obstacle & ~kept)
    places = _places(features, frame, projection, grid)
    report = {
        "source": Path(source).name, "cell_m": cell_m, "code": code, "origin": [projection.lat0, projection.lon0],
        "size": [frame.width, frame.height],
        "cells": {"pavement": int(kept.sum()), "grass": int(grid.grass.sum()), "obstacle": int(obstacle.sum())},
        "largest_network": {"cells": int(kept.sum()), "share": round(float(kept.sum() / max(int(pavement.sum()), 1)), 4)},
        "dropped": {"disconnected_pavement": {"pieces": pieces - 1, "cells": int(pavement.sum() - kept.sum())},
                    "features": features.dropped},
        "taxiway_widths": dict(features.widths),
        "features": dict(sorted(features.kinds.items())),
        "places": {kind: len(places[kind]) for kind in PLACE_KINDS},
        "places_off_pavement": sum(1 for kind in ("gates", "parking", "holding") for p in places[kind]
                                   if not grid.pavement[p["cell"][1], p["cell"][0]]),
        "attribution": ATTRIBUTION,
    }
    return Airport(grid, places, report)


def _largest_network(pavement: np.ndarray) -> tuple[np.ndarray, int]:
    """The largest 8-connected piece of pavement, and how many pieces there were."""
    labels, pieces = ndimage.label(pavement, structure=np.ones((3, 3), bool))
    if pieces == 0:
        return pavement, 0
    return labels == int(np.argmax(np.bincount(labels.ravel())[1:])) + 1, int(pieces)


def _stem(path: Path) -> str:
    return path.name.split(".")[0] or "airport"


def _projection(data: OsmData) -> LocalProjection:
    """About the centre of the taxiways' and runways' nodes; every node a feature uses must lie
    within MAX_RADIUS_M of it."""
    taxi = [n for w, nodes in data.ways.items() if _kinds(data.way_tags[w]) & (TAXI_KINDS | {"runway"})
            for n in nodes if n in data.nodes]
    if not taxi:
        raise InputError.one(data.source, "aeroway", "no taxiway or runway in this extract: nothing to taxi on")
    lat, lon = np.array([data.nodes[n] for n in taxi]).T
    projection = LocalProjection(float((lat.min() + lat.max()) / 2), float((lon.min() + lon.max()) / 2))
    for w, nodes in data.ways.items():
        if not _kinds(data.way_tags[w]) and "building" not in data.way_tags[w]:
            continue
        points = np.array([data.nodes[n] for n in nodes if n in data.nodes]).reshape(-1, 2)
        east, north = projection(points[:, 0], points[:, 1])
        far = float(np.hypot(east, north).max(initial=0.0))
        if far > MAX_RADIUS_M:
            raise InputError.one(data.source, f"way/{w}", f"lies {far / 1000:.0f} km from the airport's centre "
                                 f"({projection.lat0:.4f}, {projection.lon0:.4f}); the local projection is accurate "
                                 f"to 0.1% only within {MAX_RADIUS_M / 1000:.0f} km: crop the extract to one airport")
    return projection


def _kinds(tags: dict) -> set[str]:
    """A feature's ``aeroway`` values (``taxiway;parking_position`` is both)."""
    return {k.strip() for k in tags.get("aeroway", "").split(";") if k.strip()}


def _name(tags: dict, element: str) -> str:
    return tags.get("ref") or tags.get("name") or element


def _metres(text: str | None) -> float | None:
    """A width tag in metres: ``46``, ``45.72 m``, ``150 ft``, ``150'``; None if unreadable."""
    match = re.fullmatch(r"\s*([0-9]+(?:\.[0-9]+)?)\s*(m|ft|'|feet)?\s*", text or "")
    if not match:
        return None
    value = float(match.group(1))
    return value * 0.3048 if match.group(2) in ("ft", "'", "feet") else value


def _features(data: OsmData, projection: LocalProjection, taxiway_width: float) -> _Features:
    found = _Features()

    def line_of(w: int) -> shapely.LineString | None:
        nodes = data.ways[w]
        missing = [n for n in nodes if n not in data.nodes]
        if missing or len(nodes) < 2:
            found.dropped.append(f"way/{w} ({data.way_tags[w].get('aeroway', 'building')}): "
                                 + (f"{len(missing)} of its {len(nodes)} nodes are not in the extract" if missing
                                    else "fewer than two nodes"))
            return None
        lat, lon = np.array([data.nodes[n] for n in nodes]).T
        return shapely.LineString(np.stack(projection(lat, lon), axis=1))

    def area_of(line: shapely.LineString, element: str, kind: str):
        if not line.is_closed or len(line.coords) < 4:
            found.dropped.append(f"{element} ({kind}): an area whose outline is not closed")
            return None
        return shapely.make_valid(shapely.Polygon(line.coords))

    for w, tags in data.way_tags.items():
        kinds, building = _kinds(tags), tags.get("building", "no") != "no"
        if not kinds and not building:
            continue
        element = f"way/{w}"
        found.kinds.update(kinds or {"building"})
        line = line_of(w)
        if line is None:
            continue
        if kinds & TAXI_KINDS:
            width = _metres(tags.get("width"))
            found.widths["tagged" if width else "code"] += 1
            width = width or taxiway_width
            found.taxiways.append((_name(tags, element), line))
            if "parking_position" not in kinds:  # a stand's own lead-in is not where it leads
                found.lanes.append(line)
            found.pavement.append(line.buffer(width / 2))
        if "runway" in kinds:
            name = _name(tags, element)
            found.runways.setdefault(name, []).append(line)
            width = _metres(tags.get("width")) or RUNWAY_WIDTH_M
            found.runway_widths[name] = max(width, found.runway_widths.get(name, 0.0))
            found.pavement.append(line.buffer(width / 2, cap_style="flat"))
        if "parking_position" in kinds:
            found.parking_lines.append((_name(tags, element), element, line))
            found.pavement.append(line.buffer(taxiway_width / 2))
        if kinds & AREA_PAVEMENT:
            area = area_of(line, element, "apron")
            if area is not None:
                found.pavement.append(area)
        if "jet_bridge" in kinds:
            found.obstacles.append(line.buffer(JET_BRIDGE_WIDTH_M / 2))
        elif building or kinds & OBSTACLE_KINDS:
            area = area_of(line, element, "building")
            if area is not None:
                found.obstacles.append(area)
        if "holding_position" in kinds:
            found.points["holding"].append((_name(tags, element), element, line.interpolate(0.5, normalized=True), tags))
    for r, members in data.relations.items():
        tags = data.relation_tags[r]
        kinds, building = _kinds(tags), tags.get("building", "no") != "no"
        if not (kinds & (AREA_PAVEMENT | OBSTACLE_KINDS) or building):
            continue
        found.kinds.update(kinds or {"building"})
        area = _multipolygon(data, r, members, line_of)
        if area is None:
            found.dropped.append(f"relation/{r} ({tags.get('aeroway', 'building')}): its rings do not close")
        elif kinds & AREA_PAVEMENT:
            found.pavement.append(area)
        else:
            found.obstacles.append(area)
    for n, tags in data.node_tags.items():
        kinds = _kinds(tags)
        role = "gates" if "gate" in kinds else "parking" if "parking_position" in kinds else \
            "holding" if "holding_position" in kinds else None
        if role:
            found.kinds.update(kinds)
            east, north = projection(*data.nodes[n])
            found.points[role].append((_name(tags, f"node/{n}"), f"node/{n}", shapely.Point(east, north), tags))
    _lead_ins(found, taxiway_width)
    return found


def _lead_ins(found: _Features, width: float) -> None:
    """A straight lead-in, at the taxiway width, to the nearest taxilane from every stand whose
    way there OSM does not draw: from a gate or parking position drawn as a point with no
    parking-position line near it, and from the taxilane end of a parking-position line that
    stops short of one. Without it an apron drawn short of its taxilanes (Atlanta's concourses:
    25 m of "grass" between apron and ramp) or a ring of stand lines (Las Vegas's D gates) is an
    island."""
    if not found.lanes:
        return
    lanes = shapely.STRtree(found.lanes)
    leads = shapely.STRtree([line for _, _, line in found.parking_lines]) if found.parking_lines else None
    starts = [(element, role, point) for role in ("gates", "parking") for _, element, point, _ in found.points[role]
              if leads is None or not leads.query(point, predicate="dwithin", distance=LEAD_IN_SEARCH_M).size]
    for _, element, line in found.parking_lines:
        ends = [shapely.Point(line.coords[0]), shapely.Point(line.coords[-1])]
        starts.append((element, "parking", min(ends, key=lambda p: found.lanes[int(lanes.nearest(p))].distance(p))))
    for element, role, point in starts:
        lane = found.lanes[int(lanes.nearest(point))]
        target = lane.interpolate(lane.project(point))
        if point.distance(target) <= width / 2:
            continue  # on the taxilane's pavement already
        if point.distance(target) > MAX_LEAD_IN_M:
            found.dropped.append(f"{element} ({role}): {point.distance(target):.0f} m from the nearest taxilane, "
                                 f"no lead-in drawn (at most {MAX_LEAD_IN_M:.0f} m)")
            continue
        found.pavement.append(shapely.LineString([point, target]).buffer(width / 2))
        found.kinds["lead-in (drawn by the import)"] += 1


def _multipolygon(data: OsmData, r: int, members, line_of):
    """A multipolygon relation's area: its outer rings less its inner ones (ways joined end to end)."""
    rings = {"outer": [], "inner": []}
    for kind, ref, role in members:
        if kind == "way" and ref in data.ways and role in rings:
            line = line_of(ref)
            if line is not None:
                rings[role].append(line)
    outer = shapely.union_all(list(shapely.polygonize(rings["outer"]).geoms)) if rings["outer"] else None
    if outer is None or outer.is_empty:
        return None
    inner = list(shapely.polygonize(rings["inner"]).geoms) if rings["inner"] else []
    return outer.difference(shapely.union_all(inner)) if inner else outer


def _frame(source: str, pavement, cell_m: float) -> _Frame:
    x0, y0, x1, y1 = pavement.bounds
    x0, y1 = x0 - MARGIN_M, y1 + MARGIN_M
    width, height = math.ceil((x1 + MARGIN_M - x0) / cell_m), math.ceil((y1 - (y0 - MARGIN_M)) / cell_m)
    if width * height > MAX_CELLS:
        raise InputError.one(source, "--cell-m", f"{width} x {height} cells at {cell_m:g} m is more than the "
                             f"{MAX_CELLS:,} a map may have: take larger cells")
    return _Frame(x0, y1, cell_m, width, height)


def _places(found: _Features, frame: _Frame, projection: LocalProjection, grid: GridMap) -> dict:
    tree = shapely.STRtree(found.lanes)

    def nearest_lane(point: shapely.Point) -> shapely.LineString:
        return found.lanes[int(tree.nearest(point))]

    def towards_taxiway(point: shapely.Point) -> int:
        lane = nearest_lane(point)
        target = lane.interpolate(lane.project(point))
        return nearest_heading(target.x - point.x, target.y - point.y)

    def place(name, element, point, **more) -> dict:
        lat, lon = _latlon(projection, point)
        return {"name": name, "osm": element, "lat": lat, "lon": lon, "cell": frame.cell(point), **more}

    gates = [place(n, e, p, heading=towards_taxiway(p)) for n, e, p, _ in found.points["gates"]]
    parking = [place(n, e, p, heading=towards_taxiway(p)) for n, e, p, _ in found.points["parking"]]
    for name, element, line in found.parking_lines:
        ends = [shapely.Point(line.coords[0]), shapely.Point(line.coords[-1])]
        stand, lead = sorted(ends, key=lambda p: -nearest_lane(p).distance(p))  # the stand: the end away from the lanes
        parking.append(place(name, element, stand, heading=nearest_heading(lead.x - stand.x, lead.y - stand.y)))
    runways = [_runway(name, lines, found, frame, projection) for name, lines in sorted(found.runways.items())]
    holding = []
    for name, element, point, tags in found.points["holding"]:
        near = min(runways, key=lambda r: r["_line"].distance(point)) if runways else None
        holding.append(place(name, element, point, runway=near["name"] if near else None,
                             type=tags.get("holding_position:type", "")))
    for runway in runways:
        del runway["_line"]
    return {"cell_m": frame.cell_m, "size": [frame.width, frame.height], "origin": [projection.lat0, projection.lon0],
            "headings": "0 east, 1 north-east, 2 north, ... 7 south-east (the map's y runs south)",
            "attribution": ATTRIBUTION, "gates": gates, "parking": parking, "runways": runways, "holding": holding}


def _latlon(projection: LocalProjection, point: shapely.Point) -> tuple[float, float]:
    """A place's latitude and longitude as the places file writes them (to 1 cm)."""
    lat, lon = projection.inverse(point.x, point.y)
    return round(lat, 7), round(lon, 7)


def _runway(name: str, lines: list, found: _Features, frame: _Frame, projection: LocalProjection) -> dict:
    """A runway's ends, named by their designators, and its junctions with the taxiways."""
    merged = shapely.line_merge(shapely.MultiLineString(lines))
    ends = [p for line in getattr(merged, "geoms", [merged]) for p in (line.coords[0], line.coords[-1])]
    a, b = max(((p, q) for p in ends for q in ends), key=lambda pq: math.dist(*pq))
    centreline = shapely.LineString([a, b])
    designators = [d.strip() for d in name.split("/")]
    bearing = math.degrees(math.atan2(b[0] - a[0], b[1] - a[1])) % 360  # true, clockwise from north, a to b
    if len(designators) == 2 and all(re.match(r"\d+", d) for d in designators):
        off = [abs((int(re.match(r"\d+", d).group()) * 10 - bearing + 180) % 360 - 180) for d in designators]
        names = designators if off[0] <= off[1] else designators[::-1]  # the end a runway's heading leaves from
    else:
        names = [f"{name} end 1", f"{name} end 2"]
    pavement = centreline.buffer(found.runway_widths[name] / 2, cap_style="flat")
    junctions, seen = [], set()
    for ref, line in found.taxiways:
        if not line.intersects(pavement):
            continue
        crossing = line.intersection(centreline)
        points = [g for g in getattr(crossing, "geoms", [crossing]) if isinstance(g, shapely.Point) and not g.is_empty]
        if not points:  # it stops at the runway's edge: where it would meet the centreline
            points = [centreline.interpolate(centreline.project(shapely.ops.nearest_points(line, centreline)[0]))]
        for point in points:
            key = (ref, *frame.cell(point))
            if key not in seen:
                seen.add(key)
                junctions.append({"taxiway": ref, "cell": frame.cell(point)})
    return {"name": name, "width_m": found.runway_widths[name], "length_m": round(centreline.length, 1),
            "ends": [{"name": n, "cell": frame.cell(point), **dict(zip(("lat", "lon"), _latlon(projection, point)))}
                     for n, point in zip(names, (shapely.Point(a), shapely.Point(b)))],
            "junctions": junctions, "_line": centreline}
