"""Airports from OpenStreetMap: reading, the projection against pyproj's geodesics, the terrain,
the places against the extracts' own coordinates and tags, and bad input."""

import gzip
import json
import math
import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest

from mappohr import InputError, load_map
from mappohr.cli import main
from mappohr.maps.airports import import_airport
from mappohr.maps.osm import LocalProjection, read_osm

from conftest import shared_data

AIRPORTS = ("atl", "clt", "den", "dfw", "iah", "las", "lax", "mia")
CELL_M = 5.0


def extract(name):
    return shared_data("airports", "osm", f"{name}.osm.json.gz")


@pytest.fixture(scope="module")
def imported():
    """Every airport imported once at 5 m per cell (each in well under a second)."""
    return {name: import_airport(extract(name), CELL_M) for name in AIRPORTS}


def geodesic(lat1, lon1, lat2, lon2):
    import pyproj
    return pyproj.Geod(ellps="WGS84").inv(lon1, lat1, lon2, lat2)[2]


@pytest.mark.parametrize("name", AIRPORTS)
def test_the_projection_keeps_distances_within_a_thousandth(name):
    data = read_osm(extract(name))
    rng = np.random.default_rng(0)
    ids = rng.choice(sorted(data.nodes), 400)
    lat, lon = np.array([data.nodes[i] for i in ids]).T
    projection = LocalProjection(float(lat.mean()), float(lon.mean()))
    east, north = projection(lat, lon)
    a, b = np.arange(0, 400, 2), np.arange(1, 400, 2)
    planar = np.hypot(east[a] - east[b], north[a] - north[b])
    import pyproj
    exact = pyproj.Geod(ellps="WGS84").inv(lon[a], lat[a], lon[b], lat[b])[2]
    far = exact > 200
    assert far.sum() > 150
    assert np.abs(planar[far] / exact[far] - 1).max() < 1e-3


@pytest.mark.parametrize("name", AIRPORTS)
def test_every_named_gate_and_runway_is_a_place_and_the_network_holds_the_pavement(imported, name):
    airport, data = imported[name], read_osm(extract(name))
    named_gates = {t.get("ref") or t.get("name") for t in data.node_tags.values()
                   if t.get("aeroway") == "gate" and (t.get("ref") or t.get("name"))}
    runways = {t["ref"] for t in data.way_tags.values() if t.get("aeroway") == "runway" and "ref" in t}
    assert named_gates and named_gates <= {p["name"] for p in airport.places["gates"]}
    assert runways == {r["name"] for r in airport.places["runways"]}
    report = airport.report
    assert report["largest_network"]["share"] >= 0.95
    grid = airport.map
    assert report["cells"]["pavement"] == int(grid.pavement.sum()) > 50_000  # true scale: many cells
    assert grid.grass.any() and grid.blocked.any()


@pytest.mark.parametrize("name, runway, length_m", [("lax", "06L/24R", 2720), ("atl", "9R/27L", 9000 * 0.3048)])
def test_runways_have_their_published_length_and_ends_named_by_their_headings(imported, name, runway, length_m):
    places = imported[name].places
    found = next(r for r in places["runways"] if r["name"] == runway)
    assert found["length_m"] == pytest.approx(length_m, rel=0.01)
    (low, a), (high, b) = sorted((int(e["name"][:2].rstrip("LRC")), e["cell"]) for e in found["ends"])
    # runway 06 (or 09) is flown eastwards: its end is the western one
    assert a[0] < b[0]
    cells = math.dist(a, b) * CELL_M
    assert cells == pytest.approx(geodesic(*[v for e in found["ends"] for v in (e["lat"], e["lon"])]), abs=2 * CELL_M)
    assert found["junctions"] and all(j["taxiway"] for j in found["junctions"])


@pytest.mark.parametrize("name, gate, lat, lon", [
    ("lax", "21", 33.9459, -118.4037153),   # the extract's node 3268466272
    ("atl", "E15", 33.6405127, -84.4241395),  # node 2687660286
])
def test_a_gate_is_where_the_extract_puts_it(imported, name, gate, lat, lon):
    """Its cell, measured from a runway end of known coordinates, at the geodesic distance."""
    places = imported[name].places
    found = next(p for p in places["gates"] if p["name"] == gate)
    assert (found["lat"], found["lon"]) == pytest.approx((lat, lon), abs=1e-6)
    end = places["runways"][0]["ends"][0]
    distance = math.dist(found["cell"], end["cell"]) * CELL_M
    assert distance == pytest.approx(geodesic(lat, lon, end["lat"], end["lon"]), abs=1.5 * CELL_M)
    assert 0 <= found["heading"] < 8


def test_holding_positions_name_the_runway_they_protect(imported):
    holding = imported["lax"].places["holding"]
    runways = {r["name"] for r in imported["lax"].places["runways"]}
    assert len(holding) == 180 and {h["runway"] for h in holding} <= runways


def to_xml(data: dict) -> bytes:
    """An Overpass JSON answer written as OSM XML."""
    root = ElementTree.Element("osm", version="0.6")
    for e in data["elements"]:
        element = ElementTree.SubElement(root, e["type"], id=str(e["id"]))
        if e["type"] == "node":
            element.set("lat", repr(e["lat"]))
            element.set("lon", repr(e["lon"]))
        for n in e.get("nodes", []):
            ElementTree.SubElement(element, "nd", ref=str(n))
        for m in e.get("members", []):
            ElementTree.SubElement(element, "member", type=m["type"], ref=str(m["ref"]), role=m.get("role", ""))
        for k, v in e.get("tags", {}).items():
            ElementTree.SubElement(element, "tag", k=k, v=v)
    return ElementTree.tostring(root)


def test_osm_xml_plain_or_gzip_gives_the_same_airport_as_overpass_json(imported, tmp_path):
    raw = json.loads(gzip.decompress(extract("clt").read_bytes()))
    (tmp_path / "clt.osm").write_bytes(to_xml(raw))
    (tmp_path / "clt.osm.gz").write_bytes(gzip.compress(to_xml(raw)))
    (tmp_path / "clt.json").write_text(json.dumps(raw))
    for path in ("clt.osm", "clt.osm.gz", "clt.json"):
        again = import_airport(tmp_path / path, CELL_M)
        assert again.map == imported["clt"].map
        assert again.places == imported["clt"].places


def test_map_import_writes_a_loadable_map_and_its_places(tmp_path, capsys):
    assert main(["map", "import", str(extract("mia")), "--out", str(tmp_path), "--cell-m", "10"]) == 0
    out = capsys.readouterr().out
    assert "OpenStreetMap contributors" in out and "largest pavement network" in out
    grid = load_map(tmp_path / "mia.map")
    places = json.loads((tmp_path / "mia.places.json").read_text())
    report = json.loads((tmp_path / "mia.report.json").read_text())
    assert places["map"] == "mia.map" and places["cell_m"] == 10
    assert int(grid.pavement.sum()) == report["cells"]["pavement"] and grid.grass.sum() == report["cells"]["grass"]
    # at twice the cell, a quarter of the cells (give or take the edges)
    assert report["cells"]["pavement"] == pytest.approx(142_319 / 4, rel=0.05)


def synthetic(elements) -> dict:
    return {"version": 0.6, "elements": elements}


TAXIWAY = [{"type": "node", "id": 1, "lat": 33.94, "lon": -118.40}, {"type": "node", "id": 2, "lat": 33.94, "lon": -118.39},
           {"type": "way", "id": 10, "nodes": [1, 2], "tags": {"aeroway": "taxiway", "ref": "A"}}]


@pytest.mark.parametrize("content, expected", [
    (b"hello, world\n", "not an OpenStreetMap file"),
    (b"<html><body>no</body></html>", "the root element is <html>"),
    (b'{"elements": 3}', "not an Overpass answer"),
    (json.dumps(synthetic(TAXIWAY[:2] + [{"type": "way", "id": 5, "nodes": [1, 2], "tags": {"building": "yes"}}])).encode(),
     "no taxiway or runway"),
    (json.dumps(synthetic(TAXIWAY + [{"type": "node", "id": 3, "lat": 34.9, "lon": -118.4},
                                     {"type": "way", "id": 11, "nodes": [1, 3], "tags": {"aeroway": "taxiway"}}])).encode(),
     "crop the extract to one airport"),
])
def test_bad_extracts_get_one_line_and_exit_2(tmp_path, capsys, content, expected):
    path = tmp_path / "bad.json"
    path.write_bytes(content)
    assert main(["map", "import", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(str(path)) and expected in err[0], err


def test_a_small_synthetic_airport_is_paved_where_its_taxiway_runs(tmp_path):
    path = tmp_path / "one.json"
    path.write_text(json.dumps(synthetic(TAXIWAY)))
    airport = import_airport(path, CELL_M)
    grid = airport.map
    # 0.01 degrees of longitude at 33.94 N: 924 m of taxiway, 23 m wide (code E): 5 cells across
    rows = np.nonzero(grid.pavement.any(axis=1))[0]
    assert len(rows) in (4, 5)
    assert grid.pavement.sum(axis=1).max() == pytest.approx(924 / CELL_M, abs=6)
    with pytest.raises(InputError):
        import_airport(tmp_path / "none.json")


@pytest.mark.parametrize("name", ["lax", "atl", "dfw"])
def test_the_built_in_true_scale_airports_are_what_the_import_makes(imported, name):
    from mappohr.maps.places import load_places

    shipped = load_map(f"{name}-5m")
    assert shipped == imported[name].map
    places = load_places(shipped.path)
    assert places.cell_m == CELL_M and places.data["runways"] == imported[name].places["runways"]
