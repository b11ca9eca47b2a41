"""OpenStreetMap extracts: read one (Overpass JSON or OSM XML, plain or gzip) and project it
to metres about the airport.

See docs/model.md#airports-from-openstreetmap.

:func:`read_osm` gives the file's nodes, ways and relations as they are (ids, tags, node
coordinates); :class:`LocalProjection` maps latitude and longitude to metres east and north of
an origin. The projection is the plane tangent to the WGS84 ellipsoid at the origin, scaled by
the ellipsoid's two radii of curvature there (meridian and prime vertical): within
``MAX_RADIUS_M`` of the origin its distances are within 0.1% of the geodesic ones (a test
checks them against pyproj's geodesics over every airport), which is all an airport needs, so
the package does not depend on a projection library.
"""

from __future__ import annotations

import gzip
import json
import math
import os
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError

#: WGS84: the semi-major axis (m) and the first eccentricity squared.
WGS84_A, WGS84_E2 = 6378137.0, 6.69437999014e-3
#: How far from the origin a feature may lie: beyond, the tangent plane's error grows past 0.1%
#: (it grows with the distance), and an extract that wide holds more than one airport.
MAX_RADIUS_M = 20_000.0


@dataclass
class OsmData:
    """An extract as read: nodes (id -> (lat, lon)), their tags, ways (id -> node ids), their
    tags, relations (id -> members as (type, ref, role)), their tags."""

    source: str
    nodes: dict[int, tuple[float, float]] = field(default_factory=dict)
    node_tags: dict[int, dict[str, str]] = field(default_factory=dict)
    ways: dict[int, list[int]] = field(default_factory=dict)
    way_tags: dict[int, dict[str, str]] = field(default_factory=dict)
    relations: dict[int, list[tuple[str, int, str]]] = field(default_factory=dict)
    relation_tags: dict[int, dict[str, str]] = field(default_factory=dict)


def read_osm(path: str | os.PathLike) -> OsmData:
    """An extract from ``path``: Overpass JSON or OSM XML, gzip-compressed or not (told by the
    content, not the name). Anything else is an :class:`InputError` naming the file."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise InputError.one(path, "", "no such file") from None
    except OSError as err:
        raise InputError.one(path, "", f"cannot read: {err.strerror or err}") from None
    if raw[:2] == b"\x1f\x8b":
        try:
            raw = gzip.decompress(raw)
        except (OSError, EOFError) as err:
            raise InputError.one(path, "", f"a broken gzip file: {err}") from None
    text = raw.lstrip()
    if text.startswith(b"{"):
        return _from_json(path, text)
    if text.startswith(b"<"):
        return _from_xml(path, text)
    raise InputError.one(path, "", "not an OpenStreetMap file: expected Overpass JSON or OSM XML (plain or gzip)")


def _from_json(path: Path, text: bytes) -> OsmData:
    try:
        elements = json.loads(text)["elements"]
        data = OsmData(str(path))
        for e in elements:
            kind, number, tags = e["type"], int(e["id"]), dict(e.get("tags", {}))
            # An element may come twice (Overpass repeats the nodes of a way, without their tags):
            # the tags of every copy are kept.
            if kind == "node":
                data.nodes[number] = float(e["lat"]), float(e["lon"])
                data.node_tags[number] = {**data.node_tags.get(number, {}), **tags}
            elif kind == "way":
                data.ways[number] = [int(n) for n in e.get("nodes", [])] or data.ways.get(number, [])
                data.way_tags[number] = {**data.way_tags.get(number, {}), **tags}
                for n, point in zip(e.get("nodes", []), e.get("geometry", [])):  # ``out geom``
                    data.nodes.setdefault(int(n), (float(point["lat"]), float(point["lon"])))
            elif kind == "relation":
                data.relations[number] = [(m["type"], int(m["ref"]), m.get("role", "")) for m in e.get("members", [])]
                data.relation_tags[number] = tags
    except (ValueError, KeyError, TypeError) as err:
        raise InputError.one(path, "elements", f"not an Overpass answer: {type(err).__name__}: {err}") from None
    return data


def _from_xml(path: Path, text: bytes) -> OsmData:
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as err:
        raise InputError.one(path, "", f"not well-formed XML: {err}") from None
    if root.tag != "osm":
        raise InputError.one(path, "", f"not an OpenStreetMap file: the root element is <{root.tag}>, not <osm>")
    data = OsmData(str(path))
    try:
        for e in root:
            tags = {t.get("k"): t.get("v") for t in e.iter("tag")}
            if e.tag == "node":
                number = int(e.get("id"))
                data.nodes[number] = float(e.get("lat")), float(e.get("lon"))
                data.node_tags[number] = {**data.node_tags.get(number, {}), **tags}
            elif e.tag == "way":
                number = int(e.get("id"))
                data.ways[number] = [int(n.get("ref")) for n in e.iter("nd")] or data.ways.get(number, [])
                data.way_tags[number] = {**data.way_tags.get(number, {}), **tags}
            elif e.tag == "relation":
                number = int(e.get("id"))
                data.relations[number] = [(m.get("type"), int(m.get("ref")), m.get("role", "")) for m in e.iter("member")]
                data.relation_tags[number] = tags
    except (TypeError, ValueError) as err:
        raise InputError.one(path, "", f"a malformed OSM element: {err}") from None
    return data


@dataclass(frozen=True)
class LocalProjection:
    """Latitude and longitude (degrees) to metres east and north of ``(lat0, lon0)``."""

    lat0: float
    lon0: float

    @property
    def radii(self) -> tuple[float, float]:
        """The meridian and prime-vertical radii of curvature (m) at the origin."""
        s2 = math.sin(math.radians(self.lat0)) ** 2
        meridian = WGS84_A * (1 - WGS84_E2) / (1 - WGS84_E2 * s2) ** 1.5
        return meridian, WGS84_A / math.sqrt(1 - WGS84_E2 * s2)

    def __call__(self, lat, lon) -> tuple[np.ndarray, np.ndarray]:
        """(east, north) in metres, for arrays or numbers."""
        meridian, vertical = self.radii
        north = np.radians(np.asarray(lat, float) - self.lat0) * meridian
        east = np.radians(np.asarray(lon, float) - self.lon0) * vertical * math.cos(math.radians(self.lat0))
        return east, north

    def inverse(self, east: float, north: float) -> tuple[float, float]:
        """(lat, lon) in degrees of a point ``east``, ``north`` metres from the origin."""
        meridian, vertical = self.radii
        return (self.lat0 + math.degrees(north / meridian),
                self.lon0 + math.degrees(east / (vertical * math.cos(math.radians(self.lat0)))))
