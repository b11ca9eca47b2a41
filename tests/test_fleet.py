"""Aircraft types: code letters from Annex 14's table, planforms at their published size, and
on a real gate area an A320 goes where an A380 cannot."""

import numpy as np
import pytest
import shapely

from mappohr.fleet import TYPES, aircraft_type, code_letter, pair_clearance_m

from conftest import shared_data


@pytest.mark.parametrize("designator, code", [("E190", "C"), ("A320", "C"), ("B738", "C"), ("B77W", "E"), ("A388", "F")])
def test_each_type_has_its_code_letter_and_its_clearance(designator, code):
    kind = aircraft_type(designator)
    assert kind.code == code
    assert kind.clearance_m == {"C": 4.5, "E": 7.5, "F": 7.5}[code]
    assert kind.safety_distance(5.0) == pytest.approx(kind.clearance_m / 5)


@pytest.mark.parametrize("span, letter", [(14.99, "A"), (15.0, "B"), (23.9, "B"), (24.0, "C"), (35.99, "C"),
                                          (36.0, "D"), (52.0, "E"), (64.99, "E"), (65.0, "F"), (79.9, "F")])
def test_code_letters_follow_annex_14s_spans(span, letter):
    assert code_letter(span) == letter


@pytest.mark.parametrize("designator", sorted(TYPES))
@pytest.mark.parametrize("cell_m", [2.0, 5.0])
def test_the_planform_spans_the_published_length_and_wingspan_with_the_nose_gear_inside(designator, cell_m):
    kind = aircraft_type(designator)
    footprint = kind.footprint(cell_m)
    x0, y0, x1, y1 = shapely.Polygon(footprint.vertices).bounds
    assert x1 - x0 == pytest.approx(kind.length_m / cell_m) and y1 - y0 == pytest.approx(kind.wingspan_m / cell_m)
    assert shapely.Polygon(footprint.vertices).contains(shapely.Point(0, 0))
    assert x1 > 0 > x0 and x1 < -x0  # the nose gear is forward of the middle
    # a planform, not a box: its area is well under length x span
    assert shapely.Polygon(footprint.vertices).area < 0.6 * (x1 - x0) * (y1 - y0)


def test_names_any_case_and_aliases_and_an_unknown_type_lists_the_known():
    assert aircraft_type("a380") is aircraft_type("A388") and aircraft_type("B777-300ER").designator == "B77W"
    with pytest.raises(ValueError, match="unknown aircraft type 'B747'.*A320"):
        aircraft_type("B747")
    assert pair_clearance_m(aircraft_type("A320"), aircraft_type("A388")) == 7.5


def test_on_lax_an_a320_reaches_stands_that_an_a380_cannot():
    """Both taxi from a runway junction; every cell the A380 reaches, the A320 reaches too, and
    at LAX's gates some stands only the A320 reaches (its span and clearance fit, the A380's not)."""
    from mappohr.geometry import collision_model
    from mappohr.maps.airports import import_airport
    from mappohr.planning.graph import cost_to_go, move_graph

    airport = import_airport(shared_data("airports", "osm", "lax.osm.json.gz"), 5.0)
    runway = next(r for r in airport.places["runways"] if r["name"] == "06L/24R")
    start = tuple(next(j["cell"] for j in runway["junctions"] if j["taxiway"] == "AA"))
    reach = {}
    for designator in ("A320", "A388"):
        kind = aircraft_type(designator)
        model = collision_model(airport.map, kind.footprint(5.0), kind.safety_distance(5.0))
        reach[designator] = np.isfinite(cost_to_go(move_graph(model, 8), start))
    assert not (reach["A388"] & ~reach["A320"]).any()
    stands = [tuple(p["cell"]) for p in airport.places["parking"]]
    only_a320 = [s for s in stands if reach["A320"][s[1], s[0]] and not reach["A388"][s[1], s[0]]]
    both = [s for s in stands if reach["A388"][s[1], s[0]]]
    assert len(only_a320) >= 5 and len(both) >= 50
