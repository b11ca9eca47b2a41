"""Scenarios (one case: a map, a footprint, agents with start and goal) and suites of them.

The TOML format (docs/model.md#file-formats)::

    name = "apron-crossing"          # optional, default: the file's stem
    map = "airport"                  # a built-in map name, or a path relative to this file
    connectivity = 8                 # 4 or 8, default 8
    safety_distance = 1.0            # cells, default 1.0 (an aircraft type: its clearance)
    footprint = "aircraft"           # a preset name, an aircraft type ("A320"), or [x, y] vertices
    cell_m = 5.0                     # metres per cell, for an aircraft type (default: the places file's)
    [[agents]]
    start = [12, 20]                 # [x, y], or a place of the map ("gate:B22")
    goal = [150, 90]                 # or "runway:25R", "runway:25R@AA", "holding:...", "stand:..."
    heading = 0                      # optional start heading 0..7 (a place gives its own)
    footprint = "B77W"               # optional: this agent's own, as above (a mixed fleet)

A mixed fleet (docs/model.md#mixed-fleets): an agent's own footprint replaces the scenario's
for it, with its aircraft type's clearance as its safety distance (another footprint: the
scenario's ``safety_distance``); two agents keep the larger of their two apart.

MovingAI ``.scen`` files are read too (:func:`load_movingai_scen`), with the agent count,
footprint, safety distance and connectivity given by the caller; their map path is relative
to the ``.scen`` file. A suite is a folder of ``*.toml`` files taken in name order, or a
built-in suite name (:data:`BUILTIN_SUITES`).

Every problem in a file is reported, one line each, ``file: field: what is wrong``, in one
:class:`~mappohr.errors.InputError`.

An agent's start heading, when not given, is the direction of the first step of its guide
path, which is not known when a file is loaded. So the checks here are made at every
heading at which the footprint fits: two starts (or two goals) are rejected when they
collide at any pair of such headings.

A place (docs/model.md#places) is looked up in the map's places file (``NAME.places.json``
beside it, as ``mappohr map import`` writes it): its cell and heading. An aircraft at a gate or
stand stands where its footprint first fits going out from the place along its heading (a
gate's node lies on the terminal's edge, the aircraft in front of it); at other places, at
the place, or the first cell along its heading where it fits.
"""

from __future__ import annotations

import functools
import math
import os
import re
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Iterable

import numpy as np

from .errors import InputError, problem
from .files import atomic_write_text, finish_interrupted
from .fleet import TYPES, aircraft_type
from .geometry import DIRECTIONS, HEADING_NAMES, MAX_REACH, CollisionModel, Footprint, collision_model, pose_table
from .maps import BUILTIN_MAPS, GridMap, builtin_map_path, load_map
from .maps.places import Place, load_places, places_path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

TOP_KEYS = {"name", "map", "connectivity", "safety_distance", "footprint", "cell_m", "agents"}
#: How far out from a gate or stand (cells) an aircraft may stand before the place is refused.
MAX_STAND_STEPS = 40
AGENT_KEYS = {"start", "goal", "heading", "footprint"}


@dataclass(frozen=True)
class AgentSpec:
    """One agent's task: start and goal cells (x, y), an optional start heading, the places
    they were named by (``"gate:B22"``; None: given as cells), and in a mixed fleet the agent's
    own footprint and safety distance (None: the scenario's)."""

    start: tuple[int, int]
    goal: tuple[int, int]
    heading: int | None = None
    start_place: str | None = None
    goal_place: str | None = None
    footprint: Footprint | None = None
    safety_distance: float | None = None


@dataclass(frozen=True, eq=False)
class Scenario:
    """One case: the map, the footprint and safety distance (each agent's, unless it has its
    own: a mixed fleet), and the agents' tasks."""

    name: str
    map: GridMap
    agents: tuple[AgentSpec, ...]
    footprint: Footprint = field(default_factory=lambda: Footprint.preset("aircraft"))
    safety_distance: float = 1.0
    connectivity: int = 8
    source: Path | None = None
    cell_m: float | None = None  # metres per cell, where the footprint is an aircraft type

    @property
    def kinds(self) -> tuple[tuple[Footprint, float], ...]:
        """The agents' distinct (footprint, safety distance), in the order they first appear:
        one unless the fleet is mixed (kind k is the k-th)."""
        return tuple(dict.fromkeys(map(self.kind_spec, self.agents))) or ((self.footprint, self.safety_distance),)

    def kind_spec(self, agent: AgentSpec) -> tuple[Footprint, float]:
        """An agent's footprint and safety distance."""
        return (agent.footprint or self.footprint,
                self.safety_distance if agent.safety_distance is None else agent.safety_distance)

    @property
    def agent_kinds(self) -> tuple[int, ...]:
        """Each agent's kind, an index into :attr:`kinds`."""
        index = {kind: k for k, kind in enumerate(self.kinds)}
        return tuple(index[self.kind_spec(a)] for a in self.agents)

    @property
    def mixed(self) -> bool:
        """Whether the agents are of more than one kind."""
        return len(self.kinds) > 1

    @property
    def models(self) -> tuple[CollisionModel, ...]:
        """The collision model of each kind on this map (cached)."""
        return tuple(collision_model(self.map, footprint, d) for footprint, d in self.kinds)

    @property
    def collision(self) -> CollisionModel:
        """The collision model of the first kind: every agent's, unless the fleet is mixed (cached)."""
        return self.models[0]

    def pair_table(self) -> np.ndarray:
        """How the agents collide, by pose (8 * kind + heading; one kind: heading):
        :func:`~mappohr.geometry.pose_table`."""
        return self.collision.offset_table if not self.mixed else pose_table(self.kinds)

    def problems(self) -> list[str]:
        """What is wrong with the agents' placements (empty when the scenario is valid)."""
        return placement_problems(self)

    def describe(self) -> list[str]:
        """A few lines for people: map, footprint, where it fits, the agents."""
        model, grid = self.collision, self.map
        fits = ", ".join(f"{HEADING_NAMES[h]} {int((~model.cspace[h]).sum())}" for h in range(8))
        lines = [
            f"{self.name}: map {grid.name or grid.path} {grid.width} x {grid.height}, {grid.free_cells} free cells, "
            f"{self.connectivity}-connected",
            f"  footprint {self.footprint.describe()}: {len(self.footprint.occupied(0))} cells occupied at heading 0, "
            f"raster {len(self.footprint.cells(0, self.safety_distance))} cells at safety distance {self.safety_distance:g}",
            f"  the footprint fits at (cells per heading): {fits}",
        ]
        if self.mixed:
            for k, ((footprint, d), model) in enumerate(zip(self.kinds, self.models)):
                lines.append(f"  kind {k}: {footprint.describe()} at safety distance {d:g}, fits at "
                             f"{int((~model.cspace[0]).sum())} cells at heading E")
        kinds = self.agent_kinds
        for i, agent in enumerate(self.agents):
            heading = "" if agent.heading is None else f" heading {HEADING_NAMES[agent.heading]}"
            kind = f" (kind {kinds[i]})" if self.mixed else ""
            lines.append(f"  agent {i}{kind}: start {agent.start}{heading} -> goal {agent.goal}")
        return lines

    def to_toml(self, path: Path | None = None) -> str:
        """The scenario as TOML; the map as a built-in name or a path relative to ``path``'s folder."""
        lines = [f"name = {_toml_string(self.name)}", f"map = {_toml_string(self._map_reference(path))}",
                 f"connectivity = {self.connectivity}", f"safety_distance = {float(self.safety_distance)!r}"]
        lines.append(f"footprint = {_footprint_toml(self.footprint, self.cell_m)}")
        if any(fp.name in TYPES for fp, _ in self.kinds) and self.cell_m is not None:
            lines.append(f"cell_m = {float(self.cell_m)!r}")
        for agent in self.agents:
            lines += ["", "[[agents]]", f"start = {_cell_or_place(agent.start, agent.start_place)}",
                      f"goal = {_cell_or_place(agent.goal, agent.goal_place)}"]
            if agent.heading is not None:
                lines.append(f"heading = {agent.heading}")
            if agent.footprint is not None and agent.footprint != self.footprint:
                lines.append(f"footprint = {_footprint_toml(agent.footprint, self.cell_m)}")
        return "\n".join(lines) + "\n"

    def _map_reference(self, path: Path | None) -> str:
        if self.map.name in BUILTIN_MAPS and self.map.path == builtin_map_path(self.map.name).resolve():
            return self.map.name
        if self.map.path is None:
            raise ValueError(f"scenario {self.name!r}: its map has no file; save the map first")
        if path is None:
            return str(self.map.path)
        return os.path.relpath(self.map.path, Path(path).resolve().parent)


def _footprint_toml(footprint: Footprint, cell_m: float | None) -> str:
    """A footprint as the file names it: a preset's or an aircraft type's name, else its vertices."""
    if footprint.name in ("aircraft", "point") or footprint.name.startswith("square-") or \
            (footprint.name in TYPES and cell_m is not None):
        return _toml_string(footprint.name)
    return "[" + ", ".join(f"[{x!r}, {y!r}]" for x, y in footprint.vertices) + "]"


def _cell_or_place(cell: tuple[int, int], place: str | None) -> str:
    return _toml_string(place) if place else f"[{cell[0]}, {cell[1]}]"


def _toml_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def save_scenario(scenario: Scenario, path: str | os.PathLike) -> Path:
    """Write a scenario as TOML, atomically."""
    path = Path(path)
    atomic_write_text(path, scenario.to_toml(path))
    return path


def load_scenario(path: str | os.PathLike) -> Scenario:
    """Read and validate a TOML scenario; every problem is reported in one :class:`InputError`."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError.one(path, "", "no such file") from None
    except tomllib.TOMLDecodeError as err:
        raise InputError.one(path, "TOML syntax", str(err)) from None
    except (OSError, UnicodeDecodeError) as err:
        raise InputError.one(path, "", f"cannot read: {err}") from None
    return scenario_from_dict(data, path)


def scenario_from_dict(data: dict, path: Path) -> Scenario:
    """Build a scenario from parsed TOML (``path`` names the file in errors and anchors the map)."""
    problems: list[str] = []

    def bad(field_name: str, message: str) -> None:
        problems.append(problem(path, field_name, message))

    for key in sorted(set(data) - TOP_KEYS):
        bad(key, f"unknown key (expected one of {', '.join(sorted(TOP_KEYS))})")

    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name:
        bad("name", f"expected a non-empty string, got {name!r}")

    grid = None
    map_ref = data.get("map")
    if not isinstance(map_ref, str) or not map_ref:
        bad("map", "missing: expected a built-in map name (airport) or a path relative to this file"
            if map_ref is None else f"expected a string, got {map_ref!r}")
    elif map_ref not in BUILTIN_MAPS and not (path.parent / map_ref).is_file():
        bad("map", f"no map file {map_ref!r} (looked for {(path.parent / map_ref).resolve()}; "
            f"built-in maps: {', '.join(BUILTIN_MAPS)})")
    else:
        try:
            grid = _map_of(path, map_ref)
        except InputError as err:  # the map file's own problems, naming that file
            problems.extend(err.problems)

    connectivity = data.get("connectivity", 8)
    if connectivity not in (4, 8) or isinstance(connectivity, bool):
        bad("connectivity", f"expected 4 or 8, got {connectivity!r}")

    places = load_places(grid.path) if grid is not None and grid.path is not None else None
    cell_m = data.get("cell_m")
    if cell_m is not None and (not _is_number(cell_m) or not 0.1 <= cell_m <= 100):
        bad("cell_m", f"expected metres per cell from 0.1 to 100, got {cell_m!r}")
        cell_m = None
    footprint, clearance, cell_m = _footprint(data.get("footprint", "aircraft"), cell_m, places, bad)

    safety_distance = data.get("safety_distance", 1.0 if clearance is None else clearance)
    if not _is_number(safety_distance) or not math.isfinite(safety_distance) or not 0 <= safety_distance <= MAX_REACH:
        bad("safety_distance", f"expected a number from 0 to {MAX_REACH} (cells), got {safety_distance!r}")

    tasks = _agents(data.get("agents"), bad)
    for i, task in enumerate(tasks):  # a mixed fleet: the agents' own footprints
        if "footprint" in task:
            own, own_clearance, _ = _footprint(task["footprint"], cell_m, places,
                                               lambda _, message, i=i: bad(f"agents[{i}].footprint", message))
            task["footprint"], task["safety_distance"] = own, own_clearance
            if own is not None and footprint is not None and own.turns != footprint.turns:
                bad(f"agents[{i}].footprint", f"{own.describe()} {'turns' if own.turns else 'does not turn'} with "
                    f"its heading and the scenario's {footprint.describe()} {'does' if footprint.turns else 'does not'}: "
                    "a mixed fleet's footprints must all turn, or none")
    geometry_known = grid is not None and footprint is not None and not any(
        key in p for p in problems for key in (": safety_distance: ", ": agents: ", "].footprint: "))
    agents = []
    if geometry_known:  # placements can be checked even when another field is wrong
        before = len(problems)
        for i, task in enumerate(tasks):
            own_d = safety_distance if task.get("safety_distance") is None else task["safety_distance"]
            model = collision_model(grid, task.get("footprint") or footprint, float(own_d))
            agents.append(_placed(i, task, model, places, grid, bad))
        if len(problems) == before:  # every place found: where they are can be checked
            placed = Scenario(name, grid, tuple(agents), footprint, float(safety_distance), 8, path)
            problems += placed.problems()
    if problems:
        raise InputError(problems)
    return Scenario(name, grid, tuple(agents), footprint, float(safety_distance), connectivity, path, cell_m)


def _footprint(spec, cell_m, places, bad) -> tuple[Footprint | None, float | None, float | None]:
    """The footprint a scenario names, the clearance (cells) of an aircraft type, and the metres
    per cell that scaled it (None but for a type)."""
    if not isinstance(spec, str):
        try:
            return Footprint(spec, turns=True), None, cell_m
        except ValueError as err:
            bad("footprint", str(err))
            return None, None, cell_m
    try:
        return Footprint.preset(spec), None, cell_m
    except ValueError:
        pass
    try:
        aircraft_type(spec)
    except ValueError:
        bad("footprint", f"unknown footprint {spec!r}: expected a preset (aircraft, point, square-K with K odd), "
            f"an aircraft type ({', '.join(TYPES)}) or a list of [x, y] vertices")
        return None, None, cell_m
    try:
        return aircraft_footprint(spec, cell_m, places)
    except ValueError as err:
        bad("footprint", str(err))
        return None, None, None


def aircraft_footprint(name: str, cell_m: float | None, places) -> tuple[Footprint, float, float]:
    """An aircraft type's footprint and clearance (cells) at ``cell_m`` metres per cell, else at
    the places file's (``places``: :class:`~mappohr.maps.places.Places` or None), and those
    metres; ValueError naming what is missing."""
    kind = aircraft_type(name)
    cell_m = cell_m if cell_m is not None else places.cell_m if places is not None else None
    if cell_m is None:
        raise ValueError(f"{name} is an aircraft type: its size in cells needs the map's metres per cell: "
                         "give cell_m = M, or use a map with a places file beside it")
    try:
        return kind.footprint(cell_m), kind.safety_distance(cell_m), float(cell_m)
    except ValueError as err:  # too large for the cells: the footprint's own limit
        raise ValueError(f"{name} at {cell_m:g} m per cell: {err}") from None


def _placed(i: int, task: dict, model: CollisionModel, places, grid: GridMap, bad) -> AgentSpec:
    """One agent's task with its places resolved to cells (and the start's heading)."""
    cells, names, heading = {}, {}, task.get("heading")
    for key in ("start", "goal"):
        value = task[key]
        if not isinstance(value, str):
            cells[key] = value
            continue
        names[key] = value
        where = f"agents[{i}].{key}"
        if places is None:
            bad(where, f"{value!r} names a place, but the map has no places file ({places_path(grid.path or grid.name).name} "
                "beside it: see mappohr map import)")
            cells[key] = (0, 0)
            continue
        try:
            place = places.resolve(value)
        except ValueError as err:
            bad(where, str(err))
            cells[key] = (0, 0)
            continue
        found = standing_cell(model, place)
        if found is None:
            along = "" if place.heading is None else \
                f" or up to {MAX_STAND_STEPS} cells along its heading {HEADING_NAMES[place.heading]}"
            bad(where, f"the footprint fits nowhere at {value} ({list(place.cell)}){along}")
            found = place.cell
        cells[key] = found
        if key == "start" and heading is None and place.heading is not None:
            heading = place.heading
    return AgentSpec(cells["start"], cells["goal"], heading, names.get("start"), names.get("goal"),
                     task.get("footprint"), task.get("safety_distance"))


def standing_cell(model: CollisionModel, place: Place) -> tuple[int, int] | None:
    """Where the footprint of ``model`` stands at a place: at its cell (at its heading, or any
    heading), else the first cell out along its heading where it fits (None: nowhere within
    MAX_STAND_STEPS)."""
    if place.heading is None:
        return place.cell if any(model.admissible(*place.cell, h) for h in range(8)) else None
    dx, dy = DIRECTIONS[place.heading]
    for step in range(MAX_STAND_STEPS + 1):
        cell = (place.cell[0] + step * dx, place.cell[1] + step * dy)
        if model.admissible(*cell, place.heading):
            return cell
    return None


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _is_cell(value) -> bool:
    return isinstance(value, list) and len(value) == 2 and all(isinstance(v, int) and not isinstance(v, bool) for v in value)


def _map_of(path: Path, ref: str) -> GridMap:
    """The map a scenario file names: a built-in map, or a file relative to the scenario's."""
    return load_map(ref if ref in BUILTIN_MAPS else path.parent / ref)


def _agents(entries, bad) -> list[dict]:
    """Each agent's start and goal (a cell, or a place's name) and heading, as written."""
    if entries is None:
        bad("agents", "missing: expected at least one [[agents]] table")
        return []
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        bad("agents", "expected [[agents]] tables")
        return []
    if not entries:
        bad("agents", "expected at least one agent")
    agents = []
    for i, entry in enumerate(entries):
        where = f"agents[{i}]"
        for key in sorted(set(entry) - AGENT_KEYS):
            bad(f"{where}.{key}", f"unknown key (expected one of {', '.join(sorted(AGENT_KEYS))})")
        task = {}
        for key in ("start", "goal"):
            value = entry.get(key)
            if isinstance(value, str) and value:
                task[key] = value
            elif not _is_cell(value):
                bad(f"{where}.{key}", "missing: expected [x, y] or a place (\"gate:B22\")" if value is None
                    else f"expected [x, y] whole numbers or a place (\"gate:B22\"), got {value!r}")
            else:
                task[key] = (value[0], value[1])
        heading = entry.get("heading")
        if heading is not None and (not isinstance(heading, int) or isinstance(heading, bool) or not 0 <= heading <= 7):
            bad(f"{where}.heading", f"expected a whole number 0..7 (0 = east, 2 = north), got {heading!r}")
            heading = None
        if "footprint" in entry:
            task["footprint"] = entry["footprint"]  # resolved with the scenario's footprint and metres
        if "start" in task and "goal" in task:
            agents.append({**task, "heading": heading})
    return agents


def placement_problems(scenario: Scenario) -> list[str]:
    """Starts and goals on the map, where the footprint fits, and clear of each other."""
    source = scenario.source or scenario.name
    grid, models, kinds = scenario.map, scenario.models, scenario.agent_kinds
    table = scenario.pair_table()
    problems = []
    fitting: dict[tuple[int, str], list[int]] = {}
    for i, agent in enumerate(scenario.agents):
        model = models[kinds[i]]
        for key, cell in (("start", agent.start), ("goal", agent.goal)):
            where = f"agents[{i}].{key}"
            if not grid.in_bounds(*cell):
                problems.append(problem(source, where, f"{list(cell)} is off the map ({grid.width} x {grid.height})"))
                continue
            given = agent.heading if key == "start" else None
            headings = [h for h in (range(8) if given is None else [given]) if model.admissible(*cell, h)]
            if not headings:
                at = "at every heading" if given is None else f"at heading {given} ({HEADING_NAMES[given]})"
                problems.append(problem(source, where, f"the footprint collides with the map at {list(cell)} {at}"))
            fitting[i, key] = headings
    for key in ("start", "goal"):
        for i in range(len(scenario.agents)):
            for j in range(i + 1, len(scenario.agents)):
                if (i, key) in fitting and (j, key) in fitting:
                    clash = _clash(table, getattr(scenario.agents[i], key), 8 * kinds[i], fitting[i, key],
                                   getattr(scenario.agents[j], key), 8 * kinds[j], fitting[j, key])
                    if clash:
                        d = max(scenario.kinds[kinds[i]][1], scenario.kinds[kinds[j]][1])
                        problems.append(problem(source, f"agents[{i}].{key}, agents[{j}].{key}",
                                                f"the two {key}s collide (at headings {clash[0]} and {clash[1]}, "
                                                f"safety distance {d:g})"))
    if not scenario.agents:
        problems.append(problem(source, "agents", "expected at least one agent"))
    return problems


def _clash(table: np.ndarray, a, kind8_a: int, headings_a, b, kind8_b: int, headings_b) -> tuple[int, int] | None:
    """The first headings (in their order) at which agents at cells a and b, of kinds
    ``kind8 / 8``, collide by the pose ``table``, or None."""
    m, dx, dy = table.shape[-1] // 2, b[0] - a[0], b[1] - a[1]
    if max(abs(dx), abs(dy)) > m:  # apart at every heading: one test, not 64
        return None
    for ha in headings_a:
        for hb in headings_b:
            if table[kind8_a + ha, kind8_b + hb, dy + m, dx + m]:
                return ha, hb
    return None


def load_movingai_scen(path: str | os.PathLike, agents: int, footprint: Footprint | str = "point",
                       safety_distance: float = 0.0, connectivity: int = 8, name: str | None = None) -> Scenario:
    """The first ``agents`` tasks of a MovingAI ``.scen`` file as one scenario.

    The benchmark's own setting (point agents, no safety distance) is the default; the map
    path in the file is taken relative to the ``.scen`` file.
    """
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise InputError.one(path, "", "no such file") from None
    except UnicodeDecodeError:
        raise InputError.one(path, "", "not a MovingAI .scen file (not UTF-8 text)") from None
    rows = movingai_rows(path, lines)
    if agents < 1 or agents > len(rows):
        raise InputError.one(path, "agents", f"asked for {agents} agents; the file has {len(rows)} tasks")
    maps = {row["map"] for row in rows[:agents]}
    if len(maps) > 1:
        raise InputError.one(path, "map", f"the first {agents} tasks use several maps: {sorted(maps)}")
    grid = load_map(path.parent / maps.pop())
    if isinstance(footprint, str):
        footprint = Footprint.preset(footprint)
    specs = tuple(AgentSpec(row["start"], row["goal"]) for row in rows[:agents])
    scenario = Scenario(name or f"{path.stem}-{agents}", grid, specs, footprint, float(safety_distance), connectivity, path)
    problems = scenario.problems()
    if problems:
        raise InputError(problems)
    return scenario


def movingai_rows(path: Path, lines: list[str]) -> list[dict]:
    """The task rows of a ``.scen`` file: map, size, start, goal and optimal length."""
    if not lines or not lines[0].startswith("version"):
        raise InputError.one(path, "line 1", "expected 'version 1'")
    rows = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cols = line.split("\t")
        try:
            sx, sy, gx, gy = (int(c) for c in cols[4:8])
            rows.append({"bucket": int(cols[0]), "map": cols[1], "start": (sx, sy), "goal": (gx, gy),
                         "optimal": float(cols[8])})
        except (ValueError, IndexError):
            raise InputError.one(path, f"line {number}", "expected 9 tab-separated columns: "
                                 "bucket, map, width, height, start x, start y, goal x, goal y, optimal length") from None
    return rows


# --- Suites -------------------------------------------------------------------------------

def builtin_suites() -> dict[str, Path]:
    """Built-in suite names and their folders (package data)."""
    root = Path(str(resources.files("mappohr") / "data" / "suites"))
    return {p.name: p for p in sorted(root.iterdir()) if p.is_dir()} if root.is_dir() else {}


def test_suites() -> list[str]:
    """The built-in suites kept for testing, never for training or tuning: ``airport-test`` and
    every ``<map>-<N>`` (their ``-train`` twins are for training)."""
    return [name for name in builtin_suites() if name == "airport-test" or re.fullmatch(r".+-\d+", name)]


def test_suite_holding(scenario: Scenario) -> str | None:
    """The built-in test suite that holds a case with this map and these starts and goals (cells,
    or the places they name), or None: a copy of a test case is caught wherever it lies."""
    tasks = tuple((a.start_place or a.start, a.goal_place or a.goal) for a in scenario.agents)
    return _test_case_index().get((scenario.map.digest, tasks))


@functools.cache
def _test_case_index() -> dict:
    """(map digest, agents) -> the test suite of every built-in test case. They are package data,
    checked by the test suite: read here without checking their placements again (1.0 s
    instead of 3.3 s here, most of it the suites of 32 aircraft, in every process that trains)."""
    index = {}
    for name in test_suites():
        for path in suite_files(name):
            data = tomllib.loads(path.read_text(encoding="utf-8"))
            grid = _map_of(path, data["map"])
            tasks = tuple((t["start"], t["goal"]) for t in _agents(data["agents"], lambda *_: None))
            index[(grid.digest, tasks)] = name  # as written: cells, or the places they name
    return index


def describe_suites(names: Iterable[str]) -> str:
    """Suite names in short: ``lax-{4,8,16}[-train]`` stands for lax-4, lax-4-train and so on."""
    scale: dict[str, set[int]] = {}
    plain = []
    for name in names:
        found = re.fullmatch(r"(.+)-(\d+)(-train)?", name)
        if found:
            scale.setdefault(found[1], set()).add(int(found[2]))
        else:
            plain.append(name)
    grouped = [f"{m}-{{{','.join(map(str, sorted(ns)))}}}[-train]" for m, ns in scale.items()]
    return ", ".join(plain + grouped) or "none"


def suite_files(spec: str | os.PathLike) -> list[Path]:
    """The scenario files named by ``spec``: a built-in suite, a folder of ``*.toml``, or a file."""
    suites = builtin_suites()
    if str(spec) in suites:
        return sorted(suites[str(spec)].glob("*.toml"))
    path = Path(spec)
    if path.is_dir():
        finish_interrupted(path)  # a generated suite is replaced as a whole
        files = sorted(path.glob("*.toml"))
        if not files:
            raise InputError.one(path, "", "the folder holds no *.toml scenarios")
        return files
    if path.is_file():
        return [path]
    raise InputError.one(path, "", f"no such file, folder or built-in suite (built-in suites: {describe_suites(suites)})")


def load_cases(specs: str | os.PathLike | Iterable[str | os.PathLike], agents: int | None = None) -> list[Scenario]:
    """Load every scenario named by one spec or several; all problems are reported together.
    A MovingAI ``.scen`` file is one scenario of its first ``agents`` tasks (point agents, no
    safety distance: the benchmark's own setting)."""
    if isinstance(specs, (str, os.PathLike)):
        specs = [specs]
    scenarios, problems = [], []
    for spec in specs:
        try:
            if str(spec).endswith(".scen"):
                if agents is None:
                    raise InputError.one(spec, "agents", "a MovingAI .scen file needs a number of agents (--agents N)")
                scenarios.append(load_movingai_scen(spec, agents))
                continue
            files = suite_files(spec)
        except InputError as err:
            problems.extend(err.problems)
            continue
        for file in files:
            try:
                scenarios.append(load_scenario(file))
            except InputError as err:
                problems.extend(err.problems)
    if problems:
        raise InputError(problems)
    return scenarios
