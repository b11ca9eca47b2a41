"""Footprints and the grid collision test, against shapely's exact geometry and brute force."""

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings, strategies as st

from mappohr import Footprint, GridMap, collision_model
from mappohr.geometry import DIRECTIONS, TOLERANCE, dilate, heading_of


def as_set(cells):
    return {tuple(map(int, c)) for c in cells}


# --- Footprints ---------------------------------------------------------------------------

def test_aircraft_is_the_papers_plane():
    plane = Footprint.preset("aircraft")
    assert len(plane.occupied(0)) == 23
    assert len(plane.cells(0, 0.0)) == 33
    xs, ys = plane.polygon[:, 0], plane.polygon[:, 1]
    assert xs.max() - xs.min() <= 7 and ys.max() - ys.min() <= 7, "inside a 7x7 box"
    assert as_set(plane.occupied(0)) <= {(x, y) for x in range(-3, 4) for y in range(-3, 4)}


def test_point_with_no_safety_distance_covers_exactly_its_cell():
    point = Footprint.preset("point")
    assert as_set(point.cells(0, 0.0)) == {(0, 0)} == as_set(point.occupied(5))
    assert as_set(point.cells(3, 1.0)) == {(x, y) for x in (-1, 0, 1) for y in (-1, 0, 1)}, \
        "two cells away at d = 1 is an exact tie: no collision"


def test_squares_keep_their_orientation():
    square = Footprint.preset("square-5")
    assert not square.turns
    assert all(as_set(square.cells(h, 1.5)) == as_set(square.cells(0, 1.5)) for h in range(8))
    assert len(square.occupied(0)) == 25


@pytest.mark.parametrize("heading", range(8))
def test_turning_is_a_rotation_and_quarter_turns_are_exact(heading):
    plane = Footprint.preset("aircraft")
    nose = plane.vertices_at(heading)[0]
    dx, dy = DIRECTIONS[heading]
    assert np.allclose(nose / np.linalg.norm(nose), np.array([dx, dy]) / math.hypot(dx, dy))
    if heading % 2 == 0:
        # (x, y) -> (y, -x) per quarter turn, exactly: the rasters rotate as integer sets.
        turned = as_set(plane.occupied(0))
        for _ in range(heading // 2):
            turned = {(y, -x) for x, y in turned}
        assert turned == as_set(plane.occupied(heading))
        assert set(map(tuple, plane.vertices_at(heading).tolist())) <= {(float(a), float(b)) for a in np.arange(-4, 4.5, 0.5) for b in np.arange(-4, 4.5, 0.5)}


def test_heading_of_inverts_directions():
    assert [heading_of(dx, dy) for dx, dy in DIRECTIONS] == list(range(8))


@pytest.mark.parametrize("vertices, message", [
    ([(0, 0), (1, 0)], "at least 3 vertices"),
    ([(0, 0), (1, 0), (float("nan"), 1)], "vertex 2 is not finite"),
    ([(0, 0), (1, 0), (2, 0)], "zero area"),
    ([(0, 0), (2, 0), (0.5, 0.5), (0, 2)], "not convex"),
    ([(0, 0), (2, 2), (2, 0), (0, 2)], "not convex"),
    ("abc", "pairs"),
])
def test_invalid_polygons_say_why(vertices, message):
    with pytest.raises(ValueError, match=message):
        Footprint(vertices)


@pytest.mark.parametrize("name", ["square-4", "square-", "plane", "square-x"])
def test_unknown_presets_are_rejected(name):
    with pytest.raises(ValueError, match="unknown footprint"):
        Footprint.preset(name)


# --- Strategies ---------------------------------------------------------------------------

coordinate = st.floats(-4, 4, allow_nan=False).map(lambda v: round(v * 8) / 8)


@st.composite
def footprints(draw):
    """Presets, and random convex polygons (asymmetric almost surely) that may turn."""
    if draw(st.integers(0, 4)) == 0:
        return Footprint.preset(draw(st.sampled_from(["aircraft", "point", "square-3"])))
    points = draw(st.lists(st.tuples(coordinate, coordinate), min_size=3, max_size=8))
    hull = shapely.MultiPoint(points).convex_hull
    if not isinstance(hull, shapely.Polygon) or hull.area < 0.25:
        return Footprint.preset("aircraft")
    return Footprint(list(hull.exterior.coords)[:-1], turns=draw(st.booleans()))


distances = st.one_of(st.just(0.0), st.just(1.0), st.floats(0.05, 2.5).map(lambda v: round(v, 3)))
headings = st.integers(0, 7)


def exact_collision(a: shapely.Polygon, b: shapely.Geometry, d: float) -> bool:
    """The exact semantics: closer than d (ties within TOLERANCE are not), or overlap at d = 0."""
    if d > 0:
        return shapely.distance(a, b) < d - TOLERANCE
    return shapely.area(shapely.intersection(a, b)) > TOLERANCE


# --- The grid test never misses an exact collision -----------------------------------------

def grid_test(fa, ha, fb, hb, d, dx, dy) -> bool:
    """The grid test written as sets: R(A, d) meets R(B, 0), or R(B, d) meets R(A, 0)."""
    b_body, b_grown = as_set(fb.cells(hb, 0.0) + (dx, dy)), as_set(fb.cells(hb, d) + (dx, dy))
    return bool(as_set(fa.cells(ha, d)) & b_body) or bool(as_set(fa.cells(ha, 0.0)) & b_grown)


@pytest.mark.slow
@settings(max_examples=500)
@given(footprints(), footprints(), headings, headings, distances, st.integers(-9, 9), st.integers(-9, 9))
def test_grid_test_never_misses_an_agent_collision(fa, fb, ha, hb, d, dx, dy):
    if exact_collision(fa.shape_at(0, 0, ha), fb.shape_at(dx, dy, hb), d):
        assert grid_test(fa, ha, fb, hb, d, dx, dy)


@st.composite
def sparse_maps(draw, max_size=12):
    height, width = draw(st.integers(3, max_size)), draw(st.integers(3, max_size))
    density = draw(st.sampled_from([0.0, 0.05, 0.15, 0.3]))
    seed = draw(st.integers(0, 2**31))
    return np.random.default_rng(seed).random((height, width)) < density


@pytest.mark.slow
@settings(max_examples=250)
@given(footprints(), headings, distances, sparse_maps(), st.integers(0, 11), st.integers(0, 11))
def test_cspace_never_misses_a_map_collision(footprint, heading, d, blocked, x, y):
    height, width = blocked.shape
    x, y = x % width, y % height
    model = collision_model(GridMap(blocked), footprint, d)
    shape = footprint.shape_at(x, y, heading)
    cy, cx = np.nonzero(blocked)
    obstacles = list(shapely.box(cx, cy, cx + 1, cy + 1))
    obstacles.append(shapely.box(-50, -50, width + 50, height + 50).difference(shapely.box(0, 0, width, height)))
    if any(exact_collision(shape, o, d) for o in obstacles):
        assert not model.admissible(x, y, heading)


@settings(max_examples=150)
@given(footprints(), headings, distances, sparse_maps())
def test_cspace_equals_a_brute_force_check(footprint, heading, d, blocked):
    model = collision_model(GridMap(blocked), footprint, d)
    height, width = blocked.shape
    raster = footprint.cells(heading, d)
    for y in range(height):
        for x in range(width):
            hits = any(not (0 <= x + cx < width and 0 <= y + cy < height) or blocked[y + cy, x + cx]
                       for cx, cy in raster)
            assert model.cspace[heading, y, x] == hits


@pytest.mark.slow
@settings(max_examples=250)
@given(footprints(), headings, headings, distances, st.integers(-12, 12), st.integers(-12, 12))
def test_offset_mask_equals_two_placed_footprints(footprint, ha, hb, d, dx, dy):
    model = collision_model(GridMap(np.zeros((3, 3), bool)), footprint, d)
    assert model.agents_collide((0, 0), ha, (dx, dy), hb) == grid_test(footprint, ha, footprint, hb, d, dx, dy)
    # Every offset at once: B placed at p_b collides with A at the origin iff p_b is in the mask.
    grown_a, body_a = as_set(footprint.cells(ha, d)), as_set(footprint.cells(ha, 0.0))
    grown_b, body_b = as_set(footprint.cells(hb, d)), as_set(footprint.cells(hb, 0.0))
    expected = {(ax - bx, ay - by) for ax, ay in grown_a for bx, by in body_b}
    expected |= {(ax - bx, ay - by) for ax, ay in body_a for bx, by in grown_b}
    assert as_set(model.offsets(ha, hb)) == expected


def test_grid_test_is_not_trivially_conservative():
    """Agents well apart do not collide; touching ones do."""
    model = collision_model(GridMap(np.zeros((40, 40), bool)), Footprint.preset("aircraft"), 1.0)
    assert model.agents_collide((10, 10), 0, (16, 10), 4)   # nose to nose, touching
    assert not model.agents_collide((10, 10), 0, (18, 10), 4)  # nose to nose, 2 cells apart
    assert not model.agents_collide((10, 10), 0, (10, 20), 0)  # side by side, 10 rows apart
    assert not model.agents_collide((10, 10), 0, (19, 10), 0)  # 9 apart: nose to tail 3 cells
    point = collision_model(GridMap(np.zeros((5, 5), bool)), Footprint.preset("point"), 0.0)
    assert point.agents_collide((1, 1), 0, (1, 1), 3) and not point.agents_collide((1, 1), 0, (2, 2), 0)


def test_dilate_marks_the_outside_as_blocked():
    blocked = np.zeros((4, 5), bool)
    out = dilate(blocked, np.array([[1, 0]]))
    assert out[:, -1].all() and not out[:, :-1].any()


@pytest.mark.parametrize("footprint,d", [("aircraft", 1.0), ("square-3", 0.5), ("point", 0.0)])
def test_pairwise_collisions_equal_the_single_test(footprint, d):
    from mappohr import collision_model, load_map

    model = collision_model(load_map("airport"), Footprint.preset(footprint), d)
    rng = np.random.default_rng(7)
    for _ in range(20):
        count = int(rng.integers(1, 12))
        cells = rng.integers(0, 25, size=(count, 2))
        headings = rng.integers(0, 8, size=count)
        expected = [[i != j and model.agents_collide(tuple(cells[i]), headings[i], tuple(cells[j]), headings[j])
                     for j in range(count)] for i in range(count)]
        assert model.collisions(cells, headings).tolist() == expected


def test_on_grass_the_body_may_pass_but_not_the_reference_point():
    """A one-cell pavement strip in a field of grass: the aircraft stands with its nose gear on
    the strip and its wings over the grass; on grass, or with obstacles for grass, it cannot."""
    grass = np.ones((15, 21), bool)
    grass[7, :] = False  # the strip, row 7
    aircraft = Footprint.preset("aircraft")
    model = collision_model(GridMap(np.zeros_like(grass), grass=grass), aircraft, 1.0)
    assert model.admissible(10, 7, 0) and model.admissible(10, 7, 4)
    assert not model.admissible(10, 6, 0) and not model.admissible(10, 8, 0)
    free = ~model.cspace[0]
    assert not (free & grass).any()  # no placement anywhere has its reference on grass
    walled = collision_model(GridMap(grass), aircraft, 1.0)  # the grass made obstacles
    assert not (~walled.cspace).any()
