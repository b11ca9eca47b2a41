"""An interactive HTML viewer of a trajectories file: one self-contained page, no network.

:func:`write_viewer` writes the page: the map, every agent's polygon and safety zone at the
current tick, its goal, its guide path in force and the trail it has flown, with play/pause,
a timeline slider, a speed control, a case selector (every case of the file, or only the one
asked for) and, for the agent clicked, its id, action, tick, Added so far and Waiting so far.
Everything the page draws is computed here and embedded as JSON (``<script id="data">``):
the page only looks numbers up, so what it shows is what this module computed.

The metrics "so far" (docs/model.md, "Metrics"), at state ``t`` of an agent:

- **Waiting so far**: the ticks ``s`` in ``1..t`` on which the agent did not change cell
  (state ``s`` in the cell of state ``s - 1``) and had not arrived before (``s <=
  arrival_tick``), exactly the ticks the Waiting metric counts. A failed agent's Waiting
  also counts every tick from the end of the episode to the tick limit; those ticks are not
  in the file, so they are added to the *final* Waiting only (shown beside it).
- **Added so far**: the Added the metric would give if the episode ended at ``t``: the
  length travelled up to ``t`` plus the static shortest distance from the cell at ``t`` to
  the goal, minus the global guide path's length, never below 0 (the octile distance where
  no way leads back, as the metric does). It never decreases (a step cannot shorten the way
  left by more than its own length), it is 0 while the agent keeps to a shortest way, and at
  the last state it is the agent's final Added.

The page's address may name what to show: ``view.html#case=0&tick=120`` opens paused at that
case and tick; ``scale=4`` fixes the pixels per cell; ``guides=0``, ``trails=0``,
``zones=0``, ``goals=0`` hide those layers; ``agent=ID`` selects an agent; ``speed=20``
(ticks per second) and ``play=1`` play; ``bench=1`` draws every tick of the case once,
forwards then backwards, and records the mean time per frame in the page (``data-frame-ms``,
``data-back-ms``). The page writes the map-to-pixel transform into ``data-left``,
``data-top`` and ``data-scale`` of its ``<body>`` (pixel = left + scale * x), so that a
picture of it can be read back (see :func:`dump_dom`).

:func:`screenshot` photographs the page at a tick with a headless Chromium, :func:`dump_dom`
reads the page as the browser left it.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import tempfile
from importlib import resources
from pathlib import Path

import numpy as np

from .files import atomic_write_text
from .geometry import Footprint, collision_model
from .maps.places import load_places
from .plots import (MAP_COLOURS, agent_colours, drawable, footprint_shapes, load_trajectories, own_distance, pick_case,
                    record_map, terrain)

#: The browsers :func:`screenshot` looks for on PATH, in this order.
BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
ZONE_SEGMENTS = 8  # segments per quarter circle of a safety zone's rounded corners: smooth at any zoom


def write_viewer(trajectories: str | os.PathLike, out: str | os.PathLike | None = None,
                 case: str | int | None = None) -> Path:
    """Write the viewer of a trajectories file (every case, or only ``case``: an index or a
    name) to ``out`` (default: ``view.html`` beside the file), atomically; return its path.
    A malformed file raises ValueError (or OSError) saying what is wrong."""
    trajectories = Path(trajectories)
    cases, base = load_trajectories(trajectories)
    chosen = [pick_case(cases, case)] if case is not None else cases
    out = Path(out) if out is not None else trajectories.parent / "view.html"
    title = f"{trajectories.parent.name}/{trajectories.name}" if trajectories.parent.name else trajectories.name
    return atomic_write_text(out, page(page_data(chosen, base, title=title)))


def page_data(cases: list[dict], base: Path, title: str = "") -> dict:
    """What the page shows, as plain JSON-able data: the maps (each once) and the cases."""
    maps: dict[str, int] = {}
    grids = []
    shown = []
    for case in cases:
        grid = record_map(case, base)
        key = str(grid.path or grid.name)
        if key not in maps:
            maps[key] = len(grids)
            grids.append({**_map_data(terrain(grid)), "places": _place_names(grid)})
        shown.append(_case_data(case, grid, maps[key]))
    colours = [_hex(c) for c in MAP_COLOURS]
    return {"title": title, "colours": colours, "maps": grids, "cases": shown}


def page(data: dict) -> str:
    """The HTML page with ``data`` embedded (every ``<`` as ``\\u003c``, so that no string
    can end the script or start a comment in it)."""
    template = resources.files("mappohr").joinpath("data/viewer.html").read_text(encoding="utf-8")
    fill = {"DATA": json.dumps(data, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c"),
            "TITLE": _escape(data.get("title", ""))}
    # One pass, so that a case named "{{TITLE}}" stays as it is.
    return re.sub(r"\{\{(DATA|TITLE)\}\}", lambda m: fill[m.group(1)], template)


def embedded_data(html: str) -> dict:
    """The data embedded in a page written by :func:`page` (for tests and tools)."""
    start = html.index('<script type="application/json" id="data">') + len('<script type="application/json" id="data">')
    return json.loads(html[start:html.index("</script>", start)])


# --- What the page needs of a case -----------------------------------------------------------

def _case_data(case: dict, grid, map_index: int) -> dict:
    """One case as the page shows it (its map by index into the page's maps)."""
    _viewable(case, grid.blocked.shape)
    agents = case["agents"]
    horizon = max(len(a["states"]) for a in agents)  # an agent whose states end stays where it was
    d = float(case["safety_distance"])
    graphs = {}  # one move graph per footprint and distance (one per kind of a mixed fleet), for the distances left
    shown = []
    for agent, colour in zip(agents, agent_colours(len(agents))):
        kind = (Footprint([tuple(v) for v in agent["polygon"]], turns=agent["turns"]), own_distance(case, agent))
        if kind not in graphs:
            graphs[kind] = _move_graph(grid, *kind, int(case.get("connectivity", 8)))
        shown.append(_agent_data(agent, colour, horizon, kind[1], graphs[kind], case.get("tick_limit")))
    return {"name": case.get("name", "?"), "controller": case.get("controller"), "map": map_index,
            "safety_distance": d, "ticks": horizon, "success": case.get("success"),
            "metrics": case.get("metrics", {}), "agents": shown}


def _agent_data(agent: dict, colour: str, horizon: int, d: float, graph, tick_limit) -> dict:
    """One agent over ``horizon`` ticks: states, actions, the metrics so far (see the module
    docstring), its polygon and zone per heading, its guide paths."""
    states = np.asarray(agent["states"], dtype=np.int64)
    pad = horizon - len(states)
    states = np.concatenate([states, np.repeat(states[-1:], pad, axis=0)])
    cells = states[:, 1:3]
    moved = np.concatenate([[False], (np.diff(cells, axis=0) != 0).any(axis=1)])
    steps = np.concatenate([[0.0], np.hypot(*np.diff(cells, axis=0).T)])
    arrival = agent.get("arrival_tick")
    ticks = np.arange(horizon)
    # Waiting counts tick s (from state s - 1 to s) when the cell stayed and the agent had not arrived before s.
    counted = ~moved & (ticks >= 1) & (ticks <= (arrival if arrival is not None else horizon))
    waiting = np.cumsum(counted)
    guide = np.asarray(agent["guide_path"], dtype=float)
    guide_length = float(np.hypot(*np.diff(guide, axis=0).T).sum()) if len(guide) > 1 else 0.0
    left = _distance_left(graph, tuple(agent["goal"]), cells)
    added = np.maximum(0.0, np.cumsum(steps) + left - guide_length)
    succeeded = bool(agent.get("reached_goal")) and not agent.get("collided")
    penalty = 0 if succeeded else max(0, int(tick_limit if tick_limit is not None else horizon - 1) - (horizon - 1))
    actions = list(agent["actions"]) + ["-"] * (pad + 1)  # the action from each state; none from the last
    guides = agent.get("guides") or [{"tick": 0, "path": agent["guide_path"]}]
    return {
        "id": agent.get("id"), "colour": colour, "goal": [int(v) for v in agent["goal"]],
        "x": cells[:, 0].tolist(), "y": cells[:, 1].tolist(), "h": states[:, 3].tolist(),
        "actions": actions, "added": np.round(added, 3).tolist(), "waiting": waiting.tolist(),
        "final": {"added": round(float(added[-1]), 3), "waiting": int(waiting[-1]) + penalty,
                  "limit_ticks": penalty},
        **_per_heading(agent, d),
        "guides": [{"tick": int(g["tick"]), "path": [[int(x), int(y)] for x, y in g["path"]]} for g in guides],
        "arrival_tick": arrival, "reached_goal": bool(agent.get("reached_goal")),
        "collided": bool(agent.get("collided")),
    }


def _per_heading(agent: dict, d: float) -> dict:
    """``body`` and ``zone`` (the body buffered by ``d``; None when d = 0) at each heading,
    relative to the centre of the agent's cell: the page adds (x + 0.5, y + 0.5), as
    plots._placed does. The zone's ring is sent without its closing vertex."""
    bodies, zones = footprint_shapes(agent["polygon"], agent["turns"], d, ZONE_SEGMENTS)
    return {"body": [np.round(b, 4).tolist() for b in bodies],
            "zone": [np.round(z[:-1], 4).tolist() for z in zones] if d > 0 else None}


def _move_graph(grid, footprint: Footprint, d: float, connectivity: int):
    from .planning.graph import move_graph

    return move_graph(collision_model(grid, footprint, d), connectivity)


def _distance_left(graph, goal: tuple[int, int], cells: np.ndarray) -> np.ndarray:
    """The static shortest distance from each cell to the goal, the octile distance where the
    directed graph has no way (as metrics._distance_left)."""
    from .planning.graph import cost_to_go

    dist = cost_to_go(graph, (int(goal[0]), int(goal[1])))[cells[:, 1], cells[:, 0]]
    dx, dy = np.abs(cells[:, 0] - goal[0]), np.abs(cells[:, 1] - goal[1])
    octile = math.sqrt(2) * np.minimum(dx, dy) + np.abs(dx - dy)
    return np.where(np.isfinite(dist), dist, octile)


def _viewable(case: dict, shape: tuple[int, int]) -> None:
    """What the page needs beyond what plots.drawable checks, on a map of ``shape`` (height,
    width): ValueError naming the first thing wrong."""
    drawable(case)
    name = case.get("name", "?")
    height, width = shape
    for agent in case["agents"]:
        who = f"case {name}: agent {agent.get('id')}"
        cells = np.asarray(agent["states"], dtype=float)[:, 1:3]
        if not ((cells >= 0) & (cells < (width, height))).all():
            raise ValueError(f"{who}: states leave the {width} x {height} map")
        arrival = agent.get("arrival_tick")
        if arrival is not None and not (isinstance(arrival, int) and 0 <= arrival < len(agent["states"])):
            raise ValueError(f"{who}: arrival_tick must be null or the tick of a state, got {arrival!r:.40}")
        if not isinstance(agent.get("turns"), bool):
            raise ValueError(f"{who}: turns must be true or false, got {agent.get('turns')!r:.40}")
        if not _cell(agent.get("goal")) or not (0 <= agent["goal"][0] < width and 0 <= agent["goal"][1] < height):
            raise ValueError(f"{who}: goal must be [x, y] on the map, got {agent.get('goal')!r:.40}")
        if not _cells(agent.get("guide_path")):
            raise ValueError(f"{who}: guide_path must be a list of [x, y] cells, got {agent.get('guide_path')!r:.40}")
        guides = agent.get("guides")
        if guides is not None and not (isinstance(guides, list) and guides and all(
                isinstance(g, dict) and isinstance(g.get("tick"), int) and _cells(g.get("path")) for g in guides)):
            raise ValueError(f"{who}: guides must be a list of {{\"tick\": t, \"path\": [[x, y], ...]}}")


def _cell(value) -> bool:
    """An [x, y] of whole numbers."""
    return isinstance(value, list) and len(value) == 2 and all(isinstance(v, int) and not isinstance(v, bool)
                                                               for v in value)


def _cells(value) -> bool:
    """A non-empty list of [x, y] cells."""
    return isinstance(value, list) and len(value) >= 1 and all(_cell(v) for v in value)


def _map_data(cells: np.ndarray) -> dict:
    """The map's terrain (plots.terrain) as runs over its cells row by row: each run's length
    and terrain (an index into the page's colours). Small, and drawn without any image decoding."""
    flat = cells.ravel()
    starts = np.concatenate([[0], np.flatnonzero(np.diff(flat)) + 1])
    runs = np.diff(np.concatenate([starts, [len(flat)]]))
    return {"width": int(cells.shape[1]), "height": int(cells.shape[0]), "runs": runs.tolist(),
            "kinds": flat[starts].tolist()}


def _place_names(grid) -> list:
    """[name, x, y] of the map's gates and runway ends (none without a places file)."""
    places = load_places(grid.path) if grid.path is not None else None
    if places is None:
        return []
    gates = [[p["name"], *p["cell"]] for p in places.data.get("gates", [])]
    ends = [[e["name"], *e["cell"]] for r in places.data.get("runways", []) for e in r["ends"]]
    return gates + ends


def _hex(rgb) -> str:
    """#rrggbb of an (r, g, b) in [0, 1]."""
    return "#" + "".join(f"{round(float(c) * 255):02x}" for c in rgb)


def _escape(text: str) -> str:
    """Text for HTML, in an element or a quoted attribute."""
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")


# --- A headless browser ----------------------------------------------------------------------

def find_chromium() -> str:
    """The path of a Chromium or Chrome on PATH, or RuntimeError saying how to install one."""
    for name in BROWSERS:
        found = shutil.which(name)
        if found:
            return found
    raise RuntimeError(f"no headless browser found (looked for {', '.join(BROWSERS)} on PATH): "
                       "install one, e.g. apt-get install chromium")


def page_url(html: str | os.PathLike, tick: int, case: int = 0, **options) -> str:
    """The file URL of the page, paused at ``tick`` of ``case``; ``options`` add to the hash
    (``scale=4``, ``guides=0``, ...)."""
    hash_ = "&".join(f"{k}={v}" for k, v in {"case": case, "tick": tick, **options}.items())
    return f"{Path(html).resolve().as_uri()}#{hash_}"


def screenshot(html: str | os.PathLike, png: str | os.PathLike, tick: int, case: int = 0,
               size: tuple[int, int] = (1280, 800), wait_ms: int = 0, **options) -> Path:
    """A PNG of the page at ``tick`` of ``case`` in a ``size`` (width, height) window, by a
    headless Chromium, ``wait_ms`` of the page's (virtual) time after it loaded; ``options``
    as in :func:`page_url`. RuntimeError when no browser is found or it fails."""
    png = Path(png).resolve()
    png.parent.mkdir(parents=True, exist_ok=True)
    png.unlink(missing_ok=True)  # so that a browser that writes nothing cannot pass for one that did
    _chromium(page_url(html, tick, case, **options), size, wait_ms, f"--screenshot={png}")
    if not png.is_file():
        raise RuntimeError(f"the browser wrote no screenshot {png}")
    return png


def dump_dom(html: str | os.PathLike, tick: int, case: int = 0, size: tuple[int, int] = (1280, 800),
             wait_ms: int = 0, **options) -> str:
    """The page's DOM after its script ran (and ``wait_ms`` of its virtual time more), as a
    headless Chromium in a ``size`` window sees it; its ``<body>`` carries the map-to-pixel
    transform."""
    return _chromium(page_url(html, tick, case, **options), size, wait_ms, "--dump-dom")


def _chromium(url: str, size: tuple[int, int], wait_ms: int, *flags: str) -> str:
    browser = find_chromium()
    with tempfile.TemporaryDirectory(prefix="mappohr-chromium-") as profile:
        # --no-sandbox: Chromium's sandbox refuses to run as root (containers, CI); the page
        # is our own file. The networking flags keep it from calling home on a closed network.
        command = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                   "--disable-background-networking", "--disable-component-update", "--disable-sync",
                   "--hide-scrollbars", "--force-device-scale-factor=1", f"--user-data-dir={profile}",
                   f"--window-size={size[0]},{size[1]}", *flags, url]
        if wait_ms:  # virtual time: the page's clock runs that far, however slow the machine
            command.insert(-1, f"--virtual-time-budget={int(wait_ms)}")
        try:
            done = subprocess.run(command, capture_output=True, text=True, timeout=120)
        except subprocess.TimeoutExpired:
            raise RuntimeError(f"{browser} did not finish within 120 s") from None
    if done.returncode != 0:
        raise RuntimeError(f"{browser} failed ({done.returncode}): {done.stderr.strip()[-500:]}")
    return done.stdout
