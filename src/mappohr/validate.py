"""An independent re-check of ``trajectories.json`` with exact polygon geometry (shapely).

It shares only the file formats with the rest of mappohr (it imports nothing of the package):
the map is read from its ``.map`` file, the polygons are rotated here, and every tick is checked
against the exact semantics (docs/model.md#collision-model), not the grid code:

- states: one per tick from t = 0, inside the map, the first at the start; one action per tick;
- moves: at most one cell in x and y per tick; a forward move (Move or a direction) sets the
  heading to its direction; Back reverses exactly against the heading and keeps it; Wait and
  Replan stay and keep the heading;
- the map: at every state, and for a move at both ends and (diagonal) both corner cells at
  the move's heading, the polygon is no closer than d to an obstacle cell or the outside, and
  at every state its reference cell (the nose gear) is not grass (docs/model.md#terrain);
- agents: at the end of every tick every two polygons are no closer than d (no overlap at
  d = 0), and no two agents swap cells; in a mixed fleet each agent has its own polygon and d
  (``agents[i].polygon``, ``agents[i].safety_distance``), and a pair keeps the larger d;
- goals: an agent said to have reached its goal ends there; a claimed success needs all of
  that, for every agent, with no collision;
- the file itself: at least one agent, d >= 0, whole-number states, no more ticks than the
  tick limit, a guide path that is a valid path from start to goal; the metrics re-derived
  from the states (Waiting exactly, Added exactly for an agent that arrived and as a lower
  bound otherwise, Total as their sum) must equal the recorded ones;
- the scenario: where the record names its scenario file, the map, safety distance,
  connectivity, footprint, starts and goals are read from it (TOML, read here) and must be
  the record's, so that a file whose goals or map were rewritten is caught (starts and goals
  named by a place, and the footprint and default safety distance of an aircraft type, are
  left to the grid code: resolving them needs its C-space).

Distances within 1e-9 of d count as equal to d (no collision), as in docs/model.md#collision-model.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

TOLERANCE = 1e-9
BOX_SLACK = 1e-6  # the pre-filter keeps pairs whose boxes are this much beyond d: it can only keep too many
PAIR_CHUNK = 256  # ticks per vectorized pass over the pairs (bounds the memory)
STEPS = {(1, 0): 0, (1, -1): 1, (0, -1): 2, (-1, -1): 3, (-1, 0): 4, (-1, 1): 5, (0, 1): 6, (1, 1): 7}
DIRECTION = {h: step for step, h in STEPS.items()}
NAMES = ("E", "NE", "N", "NW", "W", "SW", "S", "SE")
PACKAGE_DATA = Path(__file__).resolve().parent / "data"  # built-in maps and suites, found without importing
AIRCRAFT = ((3.0, 0.0), (-1.0, 3.5), (-3.0, 0.5), (-3.0, -0.5), (-1.0, -3.5))  # the preset, written down again
METRIC_TOLERANCE = 1e-4


@dataclass
class CaseReport:
    """What the re-check found in one case."""

    name: str
    claimed_success: bool
    problems: list[str] = field(default_factory=list)
    faulty: bool = False  # the record itself is wrong (malformed, or its figures or scenario disagree)

    @property
    def refuted(self) -> bool:
        """A success was claimed and something contradicts it."""
        return self.claimed_success and bool(self.problems)

    def fault(self, problem: str) -> None:
        """A problem of the file, not of the run it describes: the file is not to be trusted."""
        self.problems.append(problem)
        self.faulty = True


PAVEMENT, GRASS, OBSTACLE = 0, 1, 2


def read_terrain(path: Path) -> np.ndarray:
    """The terrain of a MovingAI .map file (read here, independently): (H, W) of PAVEMENT
    (``.`` ``G``), GRASS (``S``) and OBSTACLE (``@ O T W``)."""
    lines = path.read_text(encoding="utf-8").splitlines()
    height, width = int(lines[1].split()[1]), int(lines[2].split()[1])
    rows = lines[4:4 + height]
    kind = {**dict.fromkeys("@OTW", OBSTACLE), "S": GRASS}
    return np.array([[kind.get(c, PAVEMENT) for c in row[:width]] for row in rows], dtype=np.int8)


def rotated(polygon: np.ndarray, heading: int, turns: bool) -> np.ndarray:
    """Vertices at ``heading``: counter-clockwise as drawn (y down), quarter turns exact."""
    if not turns or heading % 8 == 0:
        return polygon.copy()
    x, y = polygon[:, 0], polygon[:, 1]
    if heading % 2 == 0:
        for _ in range(heading // 2):
            x, y = y, -x  # a quarter turn counter-clockwise on screen
        return np.stack([x, y], axis=1)
    angle = math.radians(45 * heading)
    c, s = math.cos(angle), math.sin(angle)
    return np.stack([x * c + y * s, -x * s + y * c], axis=1)


class Geometry:
    """Exact placements and distances on one map, cached per (cell, heading)."""

    def __init__(self, blocked: np.ndarray, polygon, turns: bool, d: float):
        self.blocked, self.d = blocked, d
        self.polygon, self.turns = np.array(polygon, dtype=float), turns
        height, width = blocked.shape
        self.inside = shapely.box(0, 0, width, height)
        self.outside = shapely.box(-1e4, -1e4, width + 1e4, height + 1e4).difference(self.inside)
        self._clear: dict = {}
        self._shapes: dict = {}
        self._extent: dict = {}  # heading -> the rotated polygon's (x0, y0, x1, y1) about the reference cell's centre

    def shape(self, cell, heading) -> shapely.Polygon:
        """The polygon with its reference cell at ``cell``, in world coordinates."""
        return shapely.Polygon(rotated(self.polygon, heading, self.turns) + (cell[0] + 0.5, cell[1] + 0.5))

    def placed(self, cell, heading) -> shapely.Polygon:
        """:meth:`shape`, cached per (cell, heading): stopped agents stand for many ticks."""
        key = (int(cell[0]), int(cell[1]), int(heading))
        shape = self._shapes.get(key)
        if shape is None:
            shape = self._shapes[key] = self.shape(key[:2], key[2])
        return shape

    def boxes(self, cells: np.ndarray, headings: np.ndarray) -> np.ndarray:
        """(M, 4) the bounding boxes (x0, y0, x1, y1) of the polygon at ``cells`` (M, 2) and ``headings``."""
        out = np.empty((len(cells), 4))
        for heading in np.unique(headings).tolist():
            if heading not in self._extent:
                vertices = rotated(self.polygon, heading, self.turns)
                self._extent[heading] = np.concatenate([vertices.min(axis=0), vertices.max(axis=0)])
            rows = headings == heading
            out[rows] = self._extent[heading] + np.tile(cells[rows] + 0.5, 2)
        return out

    def too_close(self, a: shapely.Geometry, b: shapely.Geometry) -> bool:
        """Closer than d (overlapping with positive area at d = 0)."""
        if self.d > 0:
            return shapely.distance(a, b) < self.d - TOLERANCE
        return shapely.area(shapely.intersection(a, b)) > TOLERANCE

    def clear_of_map(self, cell, heading) -> bool:
        """The placed polygon keeps d from every blocked cell and from the outside."""
        key = (tuple(cell), heading)
        if key not in self._clear:
            shape = self.shape(cell, heading)
            x0, y0, x1, y1 = shape.bounds
            reach = self.d + 1
            height, width = self.blocked.shape
            ys, xs = np.nonzero(self.blocked[max(0, int(y0 - reach)):min(height, int(y1 + reach) + 1),
                                             max(0, int(x0 - reach)):min(width, int(x1 + reach) + 1)])
            xs, ys = xs + max(0, int(x0 - reach)), ys + max(0, int(y0 - reach))
            near = shapely.union_all(shapely.box(xs, ys, xs + 1, ys + 1)) if len(xs) else None
            self._clear[key] = not self.too_close(shape, self.outside) and (near is None or not self.too_close(shape, near))
        return self._clear[key]


def validate_case(case: dict, base: Path) -> CaseReport:
    """Re-check one case of a trajectories file (``base``: the file's folder, for relative
    references). A record that cannot be read as one is a problem, not a crash."""
    report = CaseReport(str(case.get("name", "?")) if isinstance(case, dict) else "?",
                        bool(case.get("success")) if isinstance(case, dict) else False)
    try:
        _check_case(case, base, report)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError, OSError, tomllib.TOMLDecodeError) as err:
        report.fault(f"the record is malformed: {type(err).__name__}: {err}")
    return report


def resolve(reference: str, base: Path, is_map: bool = False) -> Path:
    """A map or scenario reference of a record: a built-in map name, ``package:<path>`` in the
    package's data folder, or a path (relative ones to ``base``)."""
    if reference.startswith("package:"):
        return PACKAGE_DATA / reference[len("package:"):]
    if is_map and "/" not in reference and not reference.endswith(".map"):
        return PACKAGE_DATA / "maps" / f"{reference}.map"
    path = Path(reference)
    return path if path.is_absolute() else base / path


def _check_case(case: dict, base: Path, report: CaseReport) -> None:
    bad = report.problems.append
    terrain = read_terrain(resolve(case["map"], base, is_map=True))
    blocked, grass = terrain == OBSTACLE, terrain == GRASS
    height, width = blocked.shape
    d = float(case["safety_distance"])
    agents = case["agents"]
    if not math.isfinite(d) or d < 0:
        return report.fault(f"safety distance {d:g}: expected a finite number >= 0")
    if not agents:
        return report.fault("the case has no agents")
    tick_limit = case.get("tick_limit")
    raw = [np.array(a["states"], dtype=float).reshape(-1, 4) for a in agents]
    if any((r != np.round(r)).any() for r in raw):
        return report.fault("states must be whole numbers [t, x, y, heading]")
    own = [float(a.get("safety_distance", d)) for a in agents]  # a mixed fleet: each agent's own d
    if not all(math.isfinite(x) and x >= 0 for x in own):
        return report.fault("an agent's safety distance is not a finite number >= 0")
    geometries = [Geometry(blocked, a["polygon"], bool(a["turns"]), x) for a, x in zip(agents, own)]
    states = [r.astype(np.int64) for r in raw]
    for a, g, s in zip(agents, geometries, states):
        who = f"agent {a['id']}"
        if len(s) == 0 or list(s[:, 0]) != list(range(len(s))):
            bad(f"{who}: states are not one per tick from t = 0")
            continue
        if tick_limit is not None and len(s) - 1 > tick_limit:
            report.fault(f"{who}: {len(s) - 1} ticks, past the tick limit {tick_limit}")
        if len(a["actions"]) != len(s) - 1:
            bad(f"{who}: {len(a['actions'])} actions for {len(s)} states (expected one fewer)")
        if tuple(s[0, 1:3]) != tuple(a["start"]):
            bad(f"{who}: starts at {s[0, 1:3].tolist()}, not at its start {a['start']}")
        for t, (_, x, y, h) in enumerate(s):
            if not (0 <= x < width and 0 <= y < height and 0 <= h < 8):
                bad(f"{who}: tick {t}: ({x}, {y}) heading {h} is off the map or not a heading")
                break
            if not g.clear_of_map((x, y), h):
                bad(f"{who}: tick {t}: at ({x}, {y}) heading {NAMES[h]} it is closer than {g.d:g} to a blocked cell or the edge")
            if grass[y, x]:
                bad(f"{who}: tick {t}: its reference point (the nose gear) stands on grass at ({x}, {y})")
        for t in range(1, len(s)):
            action = a["actions"][t - 1] if t - 1 < len(a["actions"]) else None
            problem = _move_problem(g, s[t - 1], s[t], action)
            if action == "arrived" and tuple(s[t - 1, 1:3]) != tuple(a["goal"]):
                problem = f"recorded as arrived at {s[t - 1, 1:3].tolist()}, not at its goal {a['goal']}"
            if problem:
                bad(f"{who}: tick {t - 1} -> {t}: {problem}")
        if a.get("reached_goal") and tuple(s[-1, 1:3]) != tuple(a["goal"]):
            bad(f"{who}: said to have reached its goal {a['goal']} but ends at {s[-1, 1:3].tolist()}")
        if report.claimed_success and not a.get("reached_goal"):
            bad(f"{who}: the case claims success but the agent did not reach its goal")
        guide = _guide_problem(g, a)
        if guide:
            report.fault(f"{who}: guide path: {guide}")
    _check_pairs(report, geometries, states)
    found = _metric_problems(case, agents, states) if all(len(s) for s in states) else []
    if case.get("scenario"):
        found += _scenario_problems(case, resolve(case["scenario"], base), terrain)
    for problem in found:
        report.fault(problem)


def _guide_problem(g: "Geometry", agent: dict) -> str | None:
    """Whether the record's guide path goes from the start to the goal by valid moves."""
    path = np.array(agent["guide_path"], dtype=np.int64).reshape(-1, 2)
    if len(path) == 0 or tuple(path[0]) != tuple(agent["start"]) or tuple(path[-1]) != tuple(agent["goal"]):
        return f"does not run from the start {agent['start']} to the goal {agent['goal']}"
    for (x0, y0), (x1, y1) in zip(path[:-1], path[1:]):
        step = (int(x1 - x0), int(y1 - y0))
        if step not in STEPS:
            return f"jumps from ({x0}, {y0}) to ({x1}, {y1})"
        h = STEPS[step]
        problem = _move_problem(g, (0, x0, y0, h), (1, x1, y1, h), "Move")
        if problem:
            return f"({x0}, {y0}) -> ({x1}, {y1}): {problem}"
    return None


def _length(cells: np.ndarray) -> float:
    steps = np.abs(np.diff(cells, axis=0))
    return float(np.sqrt((steps ** 2).sum(axis=1)).sum())


def _metric_problems(case: dict, agents: list[dict], states: list[np.ndarray]) -> list[str]:
    """The recorded Added, Waiting and Total against those re-derived from the states."""
    metrics, limit = case["metrics"], case.get("tick_limit")
    added = waiting = 0.0
    exact = True  # Added is exact when every agent arrived; otherwise a lower bound
    for a, s in zip(agents, states):
        cells = s[:, 1:3]
        moved = (np.diff(cells, axis=0) != 0).any(axis=1)
        travelled, guide = _length(cells), _length(np.array(a["guide_path"], dtype=float))
        # Waiting stops at an arrival (even one hit afterwards); a failure also waits out the limit.
        reached = bool(a.get("reached_goal"))
        waiting += int((~moved[:int(a["arrival_tick"])] if reached else ~moved).sum())
        if reached and not a.get("collided"):
            added += travelled - guide
        else:
            exact = False
            waiting += max(0, (limit if limit is not None else len(s) - 1) - (len(s) - 1))
            dx, dy = np.abs(cells[-1] - np.array(a["goal"]))
            octile = math.sqrt(2) * min(dx, dy) + abs(dx - dy)  # no path to the goal is shorter
            added += max(0.0, travelled + octile - guide)
    problems = []
    if abs(metrics["waiting"] - waiting) > METRIC_TOLERANCE:
        problems.append(f"metrics: Waiting is {metrics['waiting']:g}, the states give {waiting:g}")
    if exact and abs(metrics["added"] - added) > METRIC_TOLERANCE:
        problems.append(f"metrics: Added is {metrics['added']:g}, the states give {added:g}")
    if not exact and metrics["added"] < added - METRIC_TOLERANCE:
        problems.append(f"metrics: Added is {metrics['added']:g}, less than the states allow ({added:g})")
    total = metrics["added"] + metrics["waiting"] + (0.0 if "solver" in case else metrics["planning"])
    if abs(metrics["total"] - total) > METRIC_TOLERANCE:
        problems.append(f"metrics: Total is {metrics['total']:g}, not the sum of its parts ({total:g})")
    succeeded = all(a.get("reached_goal") and not a.get("collided") for a in agents)
    if bool(case.get("success")) != succeeded or bool(metrics.get("success", succeeded)) != succeeded:
        problems.append(f"success is {case.get('success')}, but the agents say {succeeded}")
    return problems


def _scenario_problems(case: dict, path: Path, terrain: np.ndarray) -> list[str]:
    """The record against the scenario file it names (read here): map, d, connectivity, footprint, tasks."""
    if path.suffix != ".toml":
        return []  # a MovingAI .scen: its tasks are the file's first lines, checked by their starts
    scenario = tomllib.loads(path.read_text(encoding="utf-8"))
    problems = []
    own_map = read_terrain(resolve(scenario["map"], path.parent, is_map=True))
    if own_map.shape != terrain.shape or (own_map != terrain).any():
        problems.append(f"scenario {path.name}: its map is not the record's map")
    # An aircraft type's default is its clearance, which this witness does not derive: then only
    # a distance the scenario writes down is compared.
    typed = _footprint(scenario.get("footprint", "aircraft")) is None and "safety_distance" not in scenario
    if not typed and float(scenario.get("safety_distance", 1.0)) != float(case["safety_distance"]):
        problems.append(f"scenario {path.name}: safety distance {scenario.get('safety_distance', 1.0)}, "
                        f"the record says {case['safety_distance']}")
    if int(scenario.get("connectivity", 8)) != int(case["connectivity"]):
        problems.append(f"scenario {path.name}: connectivity {scenario.get('connectivity', 8)}, "
                        f"the record says {case['connectivity']}")
    # A start or goal the scenario names by a place ("gate:B22") is resolved by the places file
    # and the footprint's C-space, which this witness does not rebuild: those are not compared.
    def same(written, recorded) -> bool:
        return isinstance(written, str) or list(written) == list(recorded)
    if len(scenario["agents"]) != len(case["agents"]) or not all(
            same(t["start"], a["start"]) and same(t["goal"], a["goal"]) for t, a in zip(scenario["agents"], case["agents"])):
        problems.append(f"scenario {path.name}: its starts and goals are not the record's")
    default = scenario.get("footprint", "aircraft")
    written = [_footprint(t.get("footprint", default)) for t in scenario["agents"]]  # a mixed fleet: each its own
    if any(p is not None and (p.shape != np.shape(a["polygon"]) or not np.allclose(p, np.array(a["polygon"], dtype=float)))
           for p, a in zip(written, case["agents"])):
        problems.append(f"scenario {path.name}: its footprint is not the record's polygon")
    return problems


def _footprint(spec) -> np.ndarray | None:
    """A scenario's footprint as vertices (None for a name this validator does not know)."""
    if isinstance(spec, list):
        return np.array(spec, dtype=float)
    if spec == "aircraft":
        return np.array(AIRCRAFT)
    size = 1 if spec == "point" else int(spec.removeprefix("square-")) if spec.startswith("square-") else None
    if size is None:
        return None
    h = size / 2
    return np.array([(-h, -h), (h, -h), (h, h), (-h, h)])


def _move_problem(g: Geometry, before, after, action) -> str | None:
    (_, x0, y0, h0), (_, x1, y1, h1) = before, after
    dx, dy = int(x1 - x0), int(y1 - y0)
    if (dx, dy) == (0, 0):
        if h1 != h0:
            return f"it turned from {NAMES[h0]} to {NAMES[h1]} without moving"
        if action not in (None, "Wait", "Replan", "arrived"):
            return f"action {action} but it did not move"
        return None
    if (dx, dy) not in STEPS:
        return f"jumped by ({dx}, {dy})"
    direction = STEPS[dx, dy]
    backing = action == "Back"
    if backing:
        if h1 != h0 or direction != (h0 + 4) % 8:
            return f"Back must reverse against heading {NAMES[h0]} and keep it; it went {NAMES[direction]} facing {NAMES[h1]}"
        heading = h0
    else:
        if h1 != direction:
            return f"moved {NAMES[direction]} but faces {NAMES[h1]}"
        if action not in (None, "Move", NAMES[direction]):
            return f"action {action} does not match a move {NAMES[direction]}"
        heading = direction
    cells = [(x0, y0), (x1, y1)] + ([(x0 + dx, y0), (x0, y0 + dy)] if dx and dy else [])
    for cell in cells:
        if not g.clear_of_map(cell, heading):
            return f"the move {NAMES[direction]} needs ({cell[0]}, {cell[1]}) at heading {NAMES[heading]}, which is too close to the map"
    return None


def _check_pairs(report: CaseReport, geometries, states) -> None:
    """Every two agents at the end of every tick: closer than d (the larger of their two), or
    swapped cells.

    A coarse pre-filter first: the distance between two placed polygons is at least that of
    their bounding boxes, so the exact (shapely) test runs only for the pairs whose boxes are
    closer than d (touching, at d = 0), all of them in one vectorized call. The problems come
    out in the order of a plain loop over ticks, then pairs, then the two tests."""
    count = len(states)
    horizon = max((len(s) for s in states), default=0)
    if count < 2 or horizon == 0:
        return
    first, second = np.triu_indices(count, 1)  # every pair i < j, i first
    own = np.array([g.d for g in geometries])
    pair_d = np.maximum(own[first], own[second])
    events = []  # (tick, pair, kind): kind 0 too close at the end of tick, 1 swap into tick
    for start in range(0, horizon, PAIR_CHUNK):
        ticks = np.arange(start, min(horizon, start + PAIR_CHUNK))
        at = np.stack([s[np.minimum(ticks, len(s) - 1)] for s in states], axis=1)  # (T, N, 4)
        boxes = np.stack([g.boxes(at[:, i, 1:3], at[:, i, 3]) for i, g in enumerate(geometries)], axis=1)
        a, b = boxes[:, first], boxes[:, second]  # (T, P, 4): x0, y0, x1, y1
        gap_x = np.maximum(0.0, np.maximum(a[..., 0] - b[..., 2], b[..., 0] - a[..., 2]))
        gap_y = np.maximum(0.0, np.maximum(a[..., 1] - b[..., 3], b[..., 1] - a[..., 3]))
        t, pair = np.nonzero(np.hypot(gap_x, gap_y) < pair_d + BOX_SLACK)
        if len(t):
            i, j = first[pair], second[pair]
            shapes_a = [geometries[m].placed(at[k, m, 1:3], at[k, m, 3]) for k, m in zip(t.tolist(), i.tolist())]
            shapes_b = [geometries[m].placed(at[k, m, 1:3], at[k, m, 3]) for k, m in zip(t.tolist(), j.tolist())]
            close = too_close_many(np.array(shapes_a, dtype=object), np.array(shapes_b, dtype=object), pair_d[pair])
            events += [(ticks[k], p, 0) for k, p in zip(t[close].tolist(), pair[close].tolist())]
        previous = np.stack([s[np.minimum(np.maximum(ticks - 1, 0), len(s) - 1)] for s in states], axis=1)
        cells, before = at[..., 1:3], previous[..., 1:3]
        swap = (cells[:, first] == before[:, second]).all(axis=2) & (cells[:, second] == before[:, first]).all(axis=2) & \
            (cells[:, first] != cells[:, second]).any(axis=2) & (ticks > 0)[:, None]
        events += [(ticks[k], p, 1) for k, p in zip(*np.nonzero(swap))]
    for tick, pair, kind in sorted(events):
        i, j = int(first[pair]), int(second[pair])
        if kind == 0:
            report.problems.append(f"tick {tick}: agents {i} and {j} are closer than {pair_d[pair]:g}")
        else:
            report.problems.append(f"tick {tick - 1} -> {tick}: agents {i} and {j} swap cells")


def too_close_many(a: np.ndarray, b: np.ndarray, d) -> np.ndarray:
    """:meth:`Geometry.too_close` of arrays of geometries and their distances d (one, or one
    per pair), elementwise, in vectorized shapely calls."""
    d = np.broadcast_to(np.asarray(d, dtype=float), a.shape)
    out = np.zeros(a.shape, bool)
    apart = d > 0
    out[apart] = shapely.distance(a[apart], b[apart]) < d[apart] - TOLERANCE
    out[~apart] = shapely.area(shapely.intersection(a[~apart], b[~apart])) > TOLERANCE
    return out


def validate_file(path: str | Path) -> list[CaseReport]:
    """Re-check every case of a trajectories file."""
    path = Path(path)
    data = json.loads(path.read_text(encoding="utf-8"))
    if not isinstance(data, dict) or not isinstance(data.get("cases"), list):
        raise ValueError('expected a JSON object {"controller": ..., "cases": [...]}')
    return [validate_case(case, path.parent) for case in data["cases"]]


def main(argv: list[str] | None = None) -> int:
    """``python -m mappohr.validate TRAJECTORIES``; ``mappohr validate`` calls the same."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: mappohr validate TRAJECTORIES", file=sys.stderr)
        return 2
    return report(validate_file(args[0]))


def report(cases: list[CaseReport]) -> int:
    """Print the findings; exit status 1 when a claimed success is refuted or a record is faulty."""
    for case in cases:
        for problem in case.problems:
            print(f"{case.name}: {problem}")
    claimed = sum(c.claimed_success for c in cases)
    refuted = sum(c.refuted for c in cases)
    faulty = sum(c.faulty for c in cases)
    print(f"{len(cases)} cases, {claimed} claimed successes, {claimed - refuted} confirmed, {refuted} refuted"
          + (f"; {faulty} faulty records (the file is not to be trusted)" if faulty else ""))
    return 1 if refuted or faulty else 0


if __name__ == "__main__":
    sys.exit(main())
