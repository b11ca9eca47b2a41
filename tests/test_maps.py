"""Maps: the MovingAI format, its errors, and the built-in airport."""

from collections import deque

import numpy as np
import pytest
from hypothesis import given, strategies as st
from hypothesis.extra.numpy import arrays

from mappohr import Footprint, GridMap, InputError, collision_model, load_map, save_map
from mappohr.geometry import DIRECTIONS
from mappohr.maps import builtin_map_path, make_airport, parse_map

from conftest import shared_data

GOOD = "type octile\nheight 2\nwidth 3\nmap\n.@G\nSTW\n"


def test_parse_reads_free_and_blocked_letters():
    grid = parse_map(GOOD)
    assert (grid.width, grid.height) == (3, 2)
    assert grid.blocked.tolist() == [[False, True, False], [False, True, True]]
    assert grid.free_cells == 3


@given(arrays(bool, st.tuples(st.integers(1, 12), st.integers(1, 12))))
def test_round_trip_keeps_the_blocked_mask(tmp_path_factory, blocked):
    path = tmp_path_factory.mktemp("maps") / "m.map"
    save_map(GridMap(blocked), path)
    again = load_map(path)
    assert np.array_equal(again.blocked, blocked)
    assert again == GridMap(blocked)


@pytest.mark.parametrize("text, field", [
    ("height 2\nwidth 3\nmap\n...\n...\n", "line 1"),
    ("type octile\nwidth 3\nheight 2\nmap\n...\n...\n", "line 2"),
    ("type octile\nheight two\nwidth 3\nmap\n...\n...\n", "height"),
    ("type octile\nheight 2\nwidth 3\n...\n...\n", "line 4"),
    ("type octile\nheight 3\nwidth 3\nmap\n...\n...\n", "map"),
    ("type octile\nheight 2\nwidth 3\nmap\n...\n....\n", "row 1 (line 6)"),
    ("type octile\nheight 2\nwidth 3\nmap\n...\n.x.\n", "row 1 (line 6), column 1"),
])
def test_malformed_files_name_the_field(text, field):
    with pytest.raises(InputError) as err:
        parse_map(text, source="bad.map")
    assert len(err.value.problems) == 1
    assert err.value.problems[0].startswith(f"bad.map: {field}: ")


def test_missing_map_file_is_a_clear_error(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        load_map(tmp_path / "nope.map")


@pytest.mark.parametrize("name, size", [("empty-32-32.map", (32, 32)), ("den312d.map", (65, 81))])
def test_reads_movingai_benchmark_maps(name, size):
    grid = load_map(shared_data("movingai", name))
    assert (grid.width, grid.height) == size
    assert 0 < grid.free_cells <= grid.width * grid.height


def test_airport_is_the_papers_size_with_a_blocked_border():
    grid = load_map("airport")
    assert (grid.height, grid.width) == (111, 171)
    assert grid.blocked[0].all() and grid.blocked[-1].all() and grid.blocked[:, 0].all() and grid.blocked[:, -1].all()
    assert grid.blocked[54:57, 62:109].all(), "the terminal building stands in the middle"
    assert grid.path == builtin_map_path("airport").resolve()


def test_shipped_airport_is_what_the_seeded_function_makes():
    assert load_map("airport") == make_airport()
    assert make_airport(seed=1) != make_airport(), "the seed places pockets and gates"


def reachable(model, start, blocked_extra=None):
    """Cells reachable from start by the model's moves (8-connected), forward and backward."""
    admissible = ~model.cspace
    if blocked_extra is not None:
        admissible = admissible & ~blocked_extra
    _, height, width = admissible.shape

    def valid(u, h):
        (x, y), (dx, dy) = u, DIRECTIONS[h]
        cells = [(x, y), (x + dx, y + dy)] + ([(x + dx, y), (x, y + dy)] if dx and dy else [])
        return all(0 <= cx < width and 0 <= cy < height and admissible[h, cy, cx] for cx, cy in cells)

    result = []
    for sign in (1, -1):  # forward moves, then moves into the cell (the reversed graph)
        seen, queue = {start}, deque([start])
        while queue:
            u = queue.popleft()
            for h, (dx, dy) in enumerate(DIRECTIONS):
                v = (u[0] + sign * dx, u[1] + sign * dy)
                if v not in seen and valid(u if sign == 1 else v, h):
                    seen.add(v)
                    queue.append(v)
        result.append(seen)
    return result


def test_two_aircraft_can_reach_every_area_of_the_airport():
    grid = load_map("airport")
    model = collision_model(grid, Footprint.preset("aircraft"), 1.0)
    forward, backward = reachable(model, (20, 9))
    areas = {"north taxiway": (150, 9), "south taxiway": (85, 101), "west": (9, 60), "east": (161, 60),
             "apron above the terminal": (85, 39), "apron below the terminal": (85, 71)}
    for area, cell in areas.items():
        assert cell in forward and cell in backward, area
    # Nearly every cell where the aircraft fits heading along a taxiway (E, N, W, S) is in
    # one strongly connected region; the rest are inner corners of the ring.
    fits = {(int(x), int(y)) for y, x in zip(*np.nonzero((~model.cspace[[0, 2, 4, 6]]).any(axis=0)))}
    assert len(fits & forward & backward) >= 0.97 * len(fits)


def test_the_ring_gives_a_second_way_round():
    grid = load_map("airport")
    model = collision_model(grid, Footprint.preset("aircraft"), 1.0)
    cut = np.zeros(model.cspace.shape, dtype=bool)
    cut[:, 3:16, 84:87] = True   # close the north taxiway in the middle
    cut[:, 16:80, 30:140] = True  # and the apron with its connectors
    forward, backward = reachable(model, (20, 9), cut)
    assert (150, 9) in forward and (150, 9) in backward, "west to east round by the south taxiway"


def test_pockets_let_one_aircraft_stand_clear_of_the_taxiway():
    """Somewhere off the north taxiway an aircraft fits clear of another one passing on it."""
    grid = load_map("airport")
    model = collision_model(grid, Footprint.preset("aircraft"), 1.0)
    pocket_cells = [(x, y) for y in range(17, 31) for x in range(20, 150)
                    if any(model.admissible(x, y, h) for h in (2, 6))]
    passing = [(x, 9) for x in range(20, 150)]
    clear = [p for p in pocket_cells
             if all(not model.agents_collide(p, h, q, hq) for q in passing for hq in (0, 4) for h in (2, 6)
                    if abs(q[0] - p[0]) <= model.reach)]
    pocket_columns = {x // 20 for x, _ in clear}
    assert len(pocket_columns) >= 2, "at least two pockets off the north taxiway"


@pytest.mark.parametrize("name, source", [("lax", "lax_342x222.map"), ("atl", "atl_342x222.map"),
                                          ("dfw", "dfw_342x222.map"), ("atl-crop", "atl_crop_171x111.map")])
def test_builtin_airports_are_the_openstreetmap_maps(name, source):
    grid = load_map(name)
    assert grid == load_map(shared_data("airports", source))
    assert grid.name == name and grid.path == builtin_map_path(name).resolve()


def test_builtin_airports_carry_their_attribution():
    notice = (builtin_map_path("lax").parent / "AIRPORTS.md").read_text(encoding="utf-8")
    assert "© OpenStreetMap contributors" in notice and "ODbL" in notice
    for name in ("lax", "atl", "dfw", "atl-crop"):
        assert f"| {name} |" in notice


def test_a_map_too_large_is_refused_before_reading_it(tmp_path):
    (tmp_path / "huge.map").write_text("type octile\nheight 100000\nwidth 100000\nmap\n")
    with pytest.raises(InputError, match="more than the 16,777,216 cells allowed"):
        load_map(tmp_path / "huge.map")


# --- Terrain: pavement, grass, obstacles ---------------------------------------------------

TERRAIN = "type octile\nheight 2\nwidth 4\nmap\n.GS@\nSSTW\n"


def test_grass_is_read_apart_from_pavement_and_obstacles():
    grid = parse_map(TERRAIN)
    assert grid.blocked.tolist() == [[False, False, False, True], [False, False, True, True]]
    assert grid.grass.tolist() == [[False, False, True, False], [True, True, False, False]]
    assert grid.pavement.tolist() == [[True, True, False, False], [False, False, False, False]]
    assert grid.free_cells == 5  # pavement and grass: not obstacles


@given(arrays(np.int8, st.tuples(st.integers(1, 12), st.integers(1, 12)), elements=st.integers(0, 2)))
def test_round_trip_keeps_the_terrain(tmp_path_factory, terrain):
    path = tmp_path_factory.mktemp("maps") / "m.map"
    grid = GridMap(terrain == 2, grass=terrain == 1)
    save_map(grid, path)
    again = load_map(path)
    assert np.array_equal(again.blocked, terrain == 2) and np.array_equal(again.grass, terrain == 1)
    assert again == grid


def test_a_map_without_grass_keeps_its_digest_and_grass_changes_it():
    blocked = np.eye(4, dtype=bool)
    plain = GridMap(blocked)
    assert plain == GridMap(blocked, grass=np.zeros((4, 4), bool))
    assert plain != GridMap(blocked, grass=np.fliplr(np.eye(4, dtype=bool)))
    # the digest of the era before grass, written down: built-in suites and records name maps by it
    import hashlib
    assert plain.digest == hashlib.sha1(repr((4, 4)).encode() + np.packbits(blocked).tobytes()).hexdigest()
