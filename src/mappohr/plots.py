"""Pictures from trajectories, maps and training logs (matplotlib, headless).

- :func:`plot_case`: one case in the spirit of the paper's path figures: the map, each agent's
  global guide path dashed and its actual path solid in its colour, its footprint at the start,
  the goal, at intervals and where it waited, backed off or replanned (marked), the safety zone
  where two agents came closest; the case's metrics in the title.
- :func:`animate_case`: one frame per tick (GIF by Pillow, MP4 where ffmpeg exists), drawn by a
  :class:`Stage`: the polygons and their safety zones, each agent's current guide path (redrawn
  after a Replan), its trail and goal, a caption under the map and a legend of each agent's last
  action or status. ``env.render()`` draws its frames with the same :class:`Stage`.
- :func:`plot_map`: where a footprint fits at each heading, for checking a new map.
- :func:`plot_training`: return, success rate and Total against ticks, from training logs.
"""

from __future__ import annotations

import csv
import functools
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import matplotlib

matplotlib.use("Agg")  # files only: works without a display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import shapely  # noqa: E402
from tqdm import tqdm  # noqa: E402
from matplotlib import animation  # noqa: E402
from matplotlib.patches import Polygon as PolygonPatch  # noqa: E402
from PIL import Image  # noqa: E402  (matplotlib's own dependency)

from .files import atomic_write, finish_interrupted  # noqa: E402
from .geometry import HEADING_NAMES, rotate  # noqa: E402
from .maps import BUILTIN_MAPS, load_map  # noqa: E402

COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf")
MARKS = {"Wait": ("o", "waited"), "Back": ("v", "backed off"), "Replan": ("*", "replanned")}
LEGEND_AGENTS = 16  # agents named one by one in a picture's legend
#: Pavement, obstacle and grass: the rows :func:`terrain` indexes (docs/model.md#terrain).
MAP_COLOURS = np.array([[1.0, 1.0, 1.0], [0.35, 0.35, 0.38], [0.80, 0.90, 0.74]])
FITS_COLOUR = (0.55, 0.70, 0.95)  # plot_map: where the footprint fits


def save_figure(fig, out: str | os.PathLike) -> Path:
    """Lay out, write (creating the folder) and close a figure."""
    fig.tight_layout()
    # Laid out once: with the layout engine tight_layout leaves behind, savefig would draw the
    # whole figure twice (a third of a case picture's time), for the same pixels.
    fig.set_layout_engine(None)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def load_trajectories(path: str | os.PathLike) -> tuple[list[dict], Path]:
    """The cases of a trajectories file and its folder (for relative map paths)."""
    path = Path(path)
    finish_interrupted(path.parent)  # an evaluation's files are replaced together
    data = json.loads(path.read_text(encoding="utf-8"))
    if not isinstance(data, dict) or not isinstance(data.get("cases"), list):
        raise ValueError('expected a JSON object {"controller": ..., "cases": [...]}')
    for case in data["cases"]:
        drawable(case)
        case.setdefault("controller", data.get("controller"))  # for the pictures' titles
    return data["cases"], path.parent


def drawable(case: dict) -> None:
    """What drawing a case needs of it (ValueError naming the first thing missing or wrong)."""
    if not isinstance(case, dict):
        raise ValueError(f"a case must be an object, got {case!r:.40}")
    name = case.get("name", "?")
    d = case.get("safety_distance")
    if not isinstance(d, (int, float)) or not math.isfinite(d) or d < 0:
        raise ValueError(f"case {name}: safety_distance must be a number >= 0, got {d!r}")
    agents = case.get("agents")
    if not isinstance(agents, list) or not agents:
        raise ValueError(f"case {name}: agents must be a non-empty list")
    for agent in agents:
        states = np.asarray(agent["states"], dtype=float)
        if states.ndim != 2 or states.shape[1] != 4 or len(states) == 0:
            raise ValueError(f"case {name}: agent {agent.get('id')}: states must be [t, x, y, heading] rows")
        if (states != np.round(states)).any() or not ((states[:, 3] >= 0) & (states[:, 3] < 8)).all():
            raise ValueError(f"case {name}: agent {agent.get('id')}: states must be whole numbers, headings 0 to 7")
        actions = agent.get("actions")
        if not isinstance(actions, list) or len(actions) != len(states) - 1:
            raise ValueError(f"case {name}: agent {agent.get('id')}: actions must be a list, one fewer than the states")
        polygon = np.asarray(agent["polygon"], dtype=float)
        if polygon.ndim != 2 or polygon.shape[1] != 2 or len(polygon) < 3:
            raise ValueError(f"case {name}: agent {agent.get('id')}: polygon must be three or more [x, y] vertices")
        for guide in [{"tick": 0, "path": agent["guide_path"]}, *(agent.get("guides") or [])]:
            guide = guide if isinstance(guide, dict) else {}
            path = np.asarray(guide.get("path", []), dtype=float)
            if path.ndim != 2 or path.shape[1] != 2 or not isinstance(guide.get("tick"), int):
                raise ValueError(f"case {name}: agent {agent.get('id')}: guide_path and guides must be "
                                 "[x, y] cells (guides: from a tick on, {\"tick\", \"path\"})")


def pick_case(cases: list[dict], which: str | int) -> dict:
    """A case by 0-based index or by name."""
    if isinstance(which, int) or str(which).isdigit():
        index = int(which)
        if not 0 <= index < len(cases):
            raise ValueError(f"case {index} is out of range: the file has {len(cases)} cases")
        return cases[index]
    for case in cases:
        if case["name"] == which:
            return case
    raise ValueError(f"no case named {which!r}: the file has {', '.join(c['name'] for c in cases)}")


def terrain(grid) -> np.ndarray:
    """(H, W) int8 of a map: 0 pavement, 1 obstacle, 2 grass (the rows of MAP_COLOURS)."""
    return grid.blocked.astype(np.int8) + 2 * grid.grass.astype(np.int8)


def record_map(case: dict, base: Path):
    """The map a record names: a built-in name, or a path (relative ones to the trajectories
    file's folder ``base``)."""
    where = case.get("map")
    if not isinstance(where, str):
        raise ValueError(f"case {case.get('name', '?')}: map must be a built-in name or a path, got {where!r:.40}")
    if where in BUILTIN_MAPS:
        return load_map(where)
    path = Path(where)
    return load_map(path if path.is_absolute() else base / path)


def _terrain(case: dict, base: Path) -> np.ndarray:
    """The record's map as :func:`terrain`."""
    return terrain(record_map(case, base))


def _placed(agent: dict, x: int, y: int, heading: int) -> np.ndarray:
    vertices = np.array(agent["polygon"], dtype=float)
    if agent["turns"]:
        vertices = rotate(vertices, heading)
    return vertices + (x + 0.5, y + 0.5)


def agent_colours(count: int) -> list:
    """``count`` distinct colours: the eight of :data:`COLOURS`, then matplotlib's tab20, tab20b
    and tab20c (60 in all), then evenly spaced hues: nobody shares a colour, nobody is left out."""
    if count <= len(COLOURS):
        return list(COLOURS[:count])
    import matplotlib.colors as mcolors

    table = [mcolors.to_hex(c) for name in ("tab20", "tab20b", "tab20c") for c in matplotlib.colormaps[name].colors]
    if count <= len(table):
        return table[:count]
    return [mcolors.to_hex(matplotlib.colormaps["hsv"](k / count)) for k in range(count)]


def _cell_ticks(ax, width: int, height: int) -> None:
    """Axis ticks at cell centres, labelled with the cells' x and y as scenarios give them."""
    for size, place in ((width, ax.set_xticks), (height, ax.set_yticks)):
        step = next(s for s in (1, 2, 5, 10, 20, 25, 50, 100, 200, 500, 1000, 10**9) if size / s <= 12)
        cells = np.arange(0, size, step)
        place(cells + 0.5, [str(c) for c in cells], fontsize=7)


def _draw_map(ax, cells: np.ndarray) -> None:
    """A map's :func:`terrain` (or a blocked mask), one square per cell."""
    height, width = cells.shape
    ax.imshow(MAP_COLOURS[np.asarray(cells, np.intp)], extent=(0, width, height, 0), interpolation="nearest")
    ax.set_xlim(0, width)
    ax.set_ylim(height, 0)
    ax.set_aspect("equal")
    _cell_ticks(ax, width, height)


def _closest(case: dict) -> tuple[int, int, int, float] | None:
    """(tick, i, j, distance) of the closest approach of two agents."""
    agents = case["agents"]
    best = None
    horizon = max(len(a["states"]) for a in agents)
    for t in range(horizon):
        shapes = []
        for a in agents:
            _, x, y, h = a["states"][min(t, len(a["states"]) - 1)]
            shapes.append(shapely.Polygon(_placed(a, x, y, h)))
        for i in range(len(agents)):
            for j in range(i + 1, len(agents)):
                d = shapely.distance(shapes[i], shapes[j])
                if best is None or d < best[3]:
                    best = (t, i, j, d)
    return best


def _title(case: dict) -> str:
    m = case.get("metrics", {})
    outcome = "success" if case.get("success") else "failed"
    who = f"{case['controller']} on " if case.get("controller") else ""
    return (f"{who}{case['name']}: {outcome}\nAdded {m.get('added', 0):.1f}, Planning {m.get('planning', 0):.2f}, "
            f"Waiting {m.get('waiting', 0):.0f}, Total {m.get('total', 0):.1f}, {m.get('ticks', 0)} ticks")


def plot_case(case: dict, base: Path, out: str | os.PathLike, every: int = 15, dpi: int = 100) -> Path:
    """One case as a PNG (see the module docstring)."""
    cells = _terrain(case, base)
    height, width = cells.shape
    fig, ax = plt.subplots(figsize=(max(6.0, width / 14), max(4.0, height / 14)), dpi=dpi)
    _draw_map(ax, cells)
    named = len(case["agents"]) <= LEGEND_AGENTS  # beyond that the colours speak for themselves
    for agent, colour in zip(case["agents"], agent_colours(len(case["agents"]))):
        guide = np.array(agent["guide_path"], dtype=float) + 0.5
        states = np.array(agent["states"], dtype=float)
        ax.plot(guide[:, 0], guide[:, 1], "--", color=colour, lw=1.2, alpha=0.7)
        ax.plot(states[:, 1] + 0.5, states[:, 2] + 0.5, "-", color=colour, lw=2.0,
                label=f"agent {agent['id']}" if named else None)
        marked = set()
        for t, (_, x, y, h) in enumerate(agent["states"]):
            action = agent["actions"][t - 1] if t > 0 else None
            show = t == 0 or t == len(agent["states"]) - 1 or t % every == 0 or action in MARKS
            if show and (x, y, h) not in marked:
                marked.add((x, y, h))
                alpha = 0.35 if t in (0, len(agent["states"]) - 1) else 0.12
                ax.add_patch(PolygonPatch(_placed(agent, x, y, h), closed=True, fc=colour, ec=colour, alpha=alpha, lw=0.8))
            if action in MARKS:
                ax.plot(x + 0.5, y + 0.5, MARKS[action][0], color="black", ms=5, mfc=colour)
        gx, gy = agent["goal"]
        ax.plot(gx + 0.5, gy + 0.5, "X", color=colour, ms=9, mec="black")
    closest = _closest(case)
    if closest is not None and max(own_distance(case, a) for a in case["agents"]) > 0:
        t, i, j, distance = closest
        for k in (i, j):
            a = case["agents"][k]
            _, x, y, h = a["states"][min(t, len(a["states"]) - 1)]
            zone = shapely.Polygon(_placed(a, x, y, h)).buffer(own_distance(case, a))
            ax.add_patch(PolygonPatch(np.array(zone.exterior.coords), closed=True, fill=False, ec="black", ls=":", lw=1.2))
        ax.plot([], [], ":", color="black", label=f"safety zone at the closest approach (tick {t}, {distance:.2f} apart)")
    for action, (marker, text) in MARKS.items():
        ax.plot([], [], marker, color="black", mfc="white", ls="", label=text)
    ax.plot([], [], "--", color="gray", label="global guide path")
    ax.plot([], [], "X", color="gray", mec="black", ls="", label="goal")
    ax.set_title(_title(case), fontsize=9)
    columns = max(1, min(4, int(fig.get_figwidth() // 2.8)))  # about 2.8 in a column: none cut off
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.01), ncol=columns, fontsize=7, frameon=False)
    return save_figure(fig, out)


def plot_trajectories(path: str | os.PathLike, out: str | os.PathLike, which: str | int | None = None,
                      progress: bool = False) -> list[Path]:
    """A PNG per case (or only ``which``) of a trajectories file, into folder ``out``."""
    cases, base = load_trajectories(path)
    chosen = [pick_case(cases, which)] if which is not None else cases
    return [plot_case(case, base, Path(out) / f"{case['name']}.png")
            for case in tqdm(chosen, desc="pictures", unit="case", disable=not progress, leave=False)]


def own_distance(case: dict, agent: dict) -> float:
    """An agent's safety distance in a trajectories case: its own (a mixed fleet), else the case's."""
    return float(agent.get("safety_distance", case["safety_distance"]))


def footprint_shapes(polygon, turns: bool, safety_distance: float,
                     segments: int = 16) -> tuple[list[np.ndarray], list[np.ndarray | None]]:
    """The footprint and its safety zone (the footprint grown by the safety distance, by shapely,
    ``segments`` per quarter circle of a rounded corner; a closed ring) at each of the 8
    headings, about the cell centre: a drawing places them by translation."""
    return _shapes(tuple(map(tuple, np.asarray(polygon, dtype=float).tolist())), bool(turns), float(safety_distance),
                   int(segments))


@functools.lru_cache(maxsize=64)
def _shapes(polygon: tuple, turns: bool, d: float, segments: int):
    base = np.array(polygon)
    bodies = [rotate(base, h) if turns else base for h in range(8)]
    zones = [np.array(shapely.Polygon(b).buffer(d, quad_segs=segments).exterior.coords) if d > 0 else None
             for b in bodies]
    return bodies, zones


@dataclass
class Snapshot:
    """One tick of a case as a picture needs it, whether read from a live world (``env.render``)
    or from a trajectory (animations)."""

    tick: int
    states: np.ndarray          # (N, 3) x, y, heading
    guides: list[np.ndarray]    # each agent's current guide path, cells (L, 2)
    trails: list[np.ndarray]    # each agent's cells so far, (t + 1, 2)
    labels: list[str]           # each agent's last action ("start" at tick 0) or its status


STATUSES = ("arrived", "collided", "capped", "tick limit")
LEGEND_ROWS, LEGEND_COLUMNS = 24, 4  # beyond 96 agents the legend panel counts them by status


class Stage:
    """A figure of one case redrawn tick by tick: the map; per agent its current guide path
    (dashed), the path flown so far (solid), its goal (X), its safety zone (dotted) and its
    footprint; the title; under the map a caption with the tick and the agents by status; on the
    right a legend with each agent's last action or status. Animations and ``env.render`` draw
    with it, so a frame looks the same from either."""

    def __init__(self, cells: np.ndarray, agents: Sequence[tuple[list, list]], goals: np.ndarray, title: str,
                 dpi: int = 80):
        height, width = cells.shape
        count = len(agents)
        self.listed = count <= LEGEND_ROWS * LEGEND_COLUMNS
        columns = -(-count // LEGEND_ROWS) if self.listed else 1
        scale = min(max(1 / 18, 4.5 / max(width, height)), 14 / max(width, height))  # inches per cell
        left, right, top, bottom, column = 0.5, 0.15, 0.55, 0.6, 1.5
        map_w, map_h = width * scale, height * scale
        fig_w, fig_h = left + map_w + right + column * columns, top + max(map_h, 2.5) + bottom
        self.figure = plt.figure(figsize=(fig_w, fig_h), dpi=dpi)
        ax = self.axes = self.figure.add_axes((left / fig_w, 1 - (top + map_h) / fig_h, map_w / fig_w, map_h / fig_h))
        _draw_map(ax, cells)
        ax.set_title(title, fontsize=8, loc="left")
        self.shapes = agents
        colours = agent_colours(count)
        self.guides = [ax.plot([], [], "--", color=c, lw=1.0, alpha=0.6, zorder=2)[0] for c in colours]
        self.trails = [ax.plot([], [], "-", color=c, lw=1.6, zorder=3)[0] for c in colours]
        marks = [ax.plot(gx + 0.5, gy + 0.5, "X", color=c, ms=7, mec="black", mew=0.6, zorder=4)[0]
                 for (gx, gy), c in zip(goals.tolist(), colours)]
        self.zones = [ax.add_patch(PolygonPatch(np.zeros((3, 2)), closed=True, fill=False, ec=c, ls=":", zorder=5))
                      for c in colours]
        self.bodies = [ax.add_patch(PolygonPatch(np.zeros((3, 2)), closed=True, fc=c, ec="black", alpha=0.8, lw=0.6,
                                                 zorder=6)) for c in colours]
        self.caption = self.figure.text(left / fig_w, 0.12 / fig_h, "", fontsize=8, family="monospace")
        panel = self.figure.add_axes(((left + map_w + right) / fig_w, bottom / fig_h, column * columns / fig_w,
                                      1 - (top + bottom) / fig_h))
        panel.set_axis_off()
        self.legend = []
        for i, c in enumerate(colours if self.listed else []):
            x, y = (i // LEGEND_ROWS) / columns, 1 - (i % LEGEND_ROWS + 0.5) / LEGEND_ROWS
            panel.text(x, y, "\u25a0", color=c, fontsize=8, va="center", transform=panel.transAxes)
            self.legend.append(panel.text(x + 0.12 / columns, y, "", fontsize=7, family="monospace", va="center",
                                          transform=panel.transAxes))
        self.summary = None if self.listed else panel.text(0, 1, "", fontsize=8, va="top", family="monospace")
        # What :meth:`rgb` redraws on a kept background, in the order a full draw would: the goal
        # marks too, which lie above the guide paths and under the footprints.
        moving = [*self.guides, *self.trails, *marks, *self.zones, *self.bodies, self.caption, *self.legend]
        self.moving = sorted(moving + ([self.summary] if self.summary is not None else []), key=lambda a: a.zorder)
        self.background = None

    def draw(self, snapshot: Snapshot) -> list:
        """Move every artist to ``snapshot``; the changed artists."""
        for i, ((x, y, h), (bodies, zones)) in enumerate(zip(snapshot.states.tolist(), self.shapes)):
            self.bodies[i].set_xy(bodies[h] + (x + 0.5, y + 0.5))
            if zones[h] is not None:
                self.zones[i].set_xy(zones[h] + (x + 0.5, y + 0.5))
            guide, trail = snapshot.guides[i] + 0.5, snapshot.trails[i] + 0.5
            self.guides[i].set_data(guide[:, 0], guide[:, 1])
            self.trails[i].set_data(trail[:, 0], trail[:, 1])
        counts = {status: snapshot.labels.count(status) for status in STATUSES}
        moving = len(snapshot.labels) - sum(counts.values())
        self.caption.set_text(f"tick {snapshot.tick}: {moving} on the way, "
                              + ", ".join(f"{n} {status}" for status, n in counts.items() if n or status == "arrived"))
        for i, (text, label) in enumerate(zip(self.legend, snapshot.labels)):
            text.set_text(f"{i:>3} {label}")
        if self.summary is not None:
            self.summary.set_text(f"{len(snapshot.labels)} agents\n{moving} on the way\n"
                                  + "\n".join(f"{n} {status}" for status, n in counts.items()))
        return [*self.bodies, *self.zones, *self.guides, *self.trails, self.caption, *self.legend]

    def rgb(self) -> np.ndarray:
        """The figure as an H x W x 3 uint8 array. The first call draws what never changes (the
        map, its ticks, the title) once and keeps it; each call then redraws only what
        :meth:`draw` moves on that background (blitting): a frame costs milliseconds, not a
        whole figure of text. (A window, ``env.render`` in human mode, draws in full instead.)"""
        canvas = self.figure.canvas
        if self.background is None:
            for artist in self.moving:
                artist.set_animated(True)  # left out of full draws: drawn on the background only
            canvas.draw()
            self.background = canvas.copy_from_bbox(self.figure.bbox)
        canvas.restore_region(self.background)
        for artist in self.moving:
            self.figure.draw_artist(artist)
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        """Release the figure."""
        plt.close(self.figure)


def case_stage(case: dict, base: Path, dpi: int = 80) -> Stage:
    """The :class:`Stage` of a trajectories case (controller, case and metrics in the title)."""
    shapes = [footprint_shapes(a["polygon"], a["turns"], own_distance(case, a)) for a in case["agents"]]
    goals = np.array([a["goal"] for a in case["agents"]], dtype=np.int64).reshape(-1, 2)
    return Stage(_terrain(case, base), shapes, goals, _title(case), dpi)


def case_snapshots(case: dict) -> tuple[int, Callable[[int], Snapshot]]:
    """The number of frames of a trajectories case and its :class:`Snapshot` at frame t: the
    guide path in force then (``guides``, redrawn after every Replan or new plan) ahead of the
    agent, the cells flown, and each agent's last action or, from the tick it stopped on, its
    status."""
    agents = case["agents"]
    frames = max(len(a["states"]) for a in agents)
    states = [np.array(a["states"], dtype=np.int64)[:, 1:] for a in agents]
    guides = [[(g["tick"], np.array(g["path"], dtype=np.int64).reshape(-1, 2)) for g in a.get("guides") or
               [{"tick": 0, "path": a["guide_path"]}]] for a in agents]

    def label(a: dict, t: int) -> str:
        if a.get("arrival_tick") is not None and t >= a["arrival_tick"]:
            return "arrived"
        stopped = a.get("stopped")
        since = a.get("stopped_tick")
        if stopped in ("collided", "capped") and t >= (frames - 1 if since is None else since):
            return stopped
        if stopped == "tick limit" and t == frames - 1:
            return stopped
        return a["actions"][t - 1] if 0 < t <= len(a["actions"]) else "start"

    def ahead(g: list, cell: np.ndarray, t: int) -> np.ndarray:
        """The guide path in force at frame t, from the agent's cell on (all of it when off it)."""
        path = next((path for since, path in reversed(g) if since <= t), g[0][1])
        on = np.flatnonzero((path == cell).all(axis=1))
        return path[on[-1]:] if len(on) else path

    def snapshot(t: int) -> Snapshot:
        now = np.array([s[min(t, len(s) - 1)] for s in states])
        return Snapshot(t, now, [ahead(g, xyh[:2], t) for g, xyh in zip(guides, now)],
                        [s[:min(t, len(s) - 1) + 1, :2] for s in states], [label(a, t) for a in agents])

    return frames, snapshot


def animate_case(case: dict, base: Path, out: str | os.PathLike, fps: int = 12, dpi: int = 80,
                 progress: bool = False) -> Path:
    """The case as an animation, one frame per tick (:class:`Stage`): GIF (Pillow) or MP4
    (ffmpeg); ``progress`` shows a bar of the frames drawn."""
    out = Path(out)
    if out.suffix.lower() not in (".gif", ".mp4"):
        raise ValueError(f"{out}: the animation must be a .gif or an .mp4")
    if out.suffix.lower() == ".mp4" and not animation.writers.is_available("ffmpeg"):
        raise ValueError(f"{out}: MP4 needs ffmpeg, which is not installed; write a .gif instead")
    stage = case_stage(case, base, dpi)
    frames, snapshot = case_snapshots(case)
    try:
        with tqdm(total=frames, desc="frames", unit="frame", disable=not progress, leave=False) as bar:
            if out.suffix.lower() == ".mp4":  # ffmpeg takes whole figures: drawn in full
                movie = animation.FuncAnimation(stage.figure, lambda t: stage.draw(snapshot(t)), frames=frames)
                movie.save(out, writer=animation.FFMpegWriter(fps=fps), progress_callback=lambda i, n: bar.update())
                return out
            images = []
            for t in range(frames):
                stage.draw(snapshot(t))
                images.append(Image.fromarray(stage.rgb()))
                bar.update()
    finally:
        stage.close()
    # One palette for every frame, from the first and the last (the map, every agent's colour,
    # the trails drawn in full): mapping a frame onto it takes a millisecond, where choosing a
    # palette per frame (what Pillow does unasked) takes fifty.
    palette = Image.fromarray(np.concatenate([np.asarray(images[0]), np.asarray(images[-1])])).quantize(256)
    frames_p = [image.quantize(palette=palette, dither=Image.Dither.NONE) for image in images]
    return atomic_write(out, lambda tmp: frames_p[0].save(tmp, format="GIF", save_all=True,
                                                          append_images=frames_p[1:], duration=int(1000 / fps),
                                                          loop=0))


def plot_map(grid, footprint, safety_distance: float, out: str | os.PathLike, dpi: int = 100) -> Path:
    """The map and, per heading, the cells where the footprint fits (8 panels)."""
    from .geometry import collision_model

    model = collision_model(grid, footprint, safety_distance)
    fig, axes = plt.subplots(2, 4, figsize=(16, 16 * grid.height / grid.width / 2 + 1), dpi=dpi)
    for h, ax in enumerate(axes.ravel()):
        image = MAP_COLOURS[terrain(grid)]
        image[~model.cspace[h]] = FITS_COLOUR
        ax.imshow(image, extent=(0, grid.width, grid.height, 0), interpolation="nearest")
        ax.set_title(f"heading {h} ({HEADING_NAMES[h]}): fits at {int((~model.cspace[h]).sum())} cells", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
        inset = rotate(footprint.polygon, h) if footprint.turns else footprint.polygon
        cx, cy = grid.width - 8, 8
        ax.add_patch(PolygonPatch(inset + (cx, cy), closed=True, fc="#1f77b4", ec="black"))
    fig.suptitle(f"{grid.name or grid.path}: where the {footprint.describe()} fits (green), safety distance "
                 f"{safety_distance:g}", fontsize=11)
    return save_figure(fig, out)


def read_log(run: str | os.PathLike) -> dict[str, np.ndarray]:
    """A training log's columns as float arrays; a row cut short (a run killed while it wrote)
    is left out, as training itself leaves it out when it resumes."""
    with open(Path(run) / "log.csv", newline="", encoding="utf-8") as handle:
        rows = [row for row in csv.DictReader(handle) if None not in row.values() and None not in row]
    if not rows:
        raise ValueError(f"{run}: the training log is empty")
    return {k: np.array([float(r[k]) if r[k] not in ("", "nan") else math.nan for r in rows]) for k in rows[0]}


def smoothed(values: np.ndarray, window: int = 15) -> np.ndarray:
    """A trailing moving average that skips missing values (rows with no finished episode)."""
    out = np.full(len(values), np.nan)
    for i in range(len(values)):
        part = values[max(0, i - window + 1):i + 1]
        part = part[~np.isnan(part)]
        out[i] = part.mean() if len(part) else np.nan
    return out


def plot_training(runs: Sequence[str | os.PathLike], out: str | os.PathLike, labels: Sequence[str] | None = None,
                  dpi: int = 100) -> Path:
    """Return, success rate and Total against environment ticks: per run the logged values,
    faint, and their moving average over 15 log rows."""
    fig, axes = plt.subplots(1, 3, figsize=(15, 4), dpi=dpi)
    for k, run in enumerate(runs):
        log = read_log(run)
        name = labels[k] if labels else Path(run).name
        colour = COLOURS[k % len(COLOURS)]
        for ax, key in zip(axes, ("return", "success", "total")):
            ax.plot(log["ticks"], log[key], color=colour, alpha=0.2, lw=0.8)
            ax.plot(log["ticks"], smoothed(log[key]), label=name, color=colour)
    for ax, title in zip(axes, ("mean episode return", "success rate", "Total (Added + Planning + Waiting)")):
        ax.set_title(title)
        ax.set_xlabel("environment ticks")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    return save_figure(fig, out)
