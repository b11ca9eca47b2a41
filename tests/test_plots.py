"""Pictures: each command writes a valid image of the expected size and frame count, and the
drawing says what the data say: footprints in the agent's colour where the agent was, one
polygon per shown state, lines through the states, curves equal to the log."""

import csv

import numpy as np
import pytest
import shapely
from matplotlib.colors import to_rgb
from PIL import Image

from mappohr import plots

from mappohr import Footprint, GridMap, save_map
from mappohr.cli import main
from mappohr.evaluate import evaluate
from mappohr.scenario import AgentSpec, Scenario


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("small")
    blocked = np.zeros((9, 20), bool)
    blocked[4, 3:17] = True
    grid = GridMap(blocked, name="small", path=None)
    path = save_map(grid, folder / "small.map")
    from mappohr import load_map
    grid = load_map(path)
    case = Scenario("pass", grid, (AgentSpec((1, 1), (18, 7)), AgentSpec((18, 1), (1, 7))), Footprint.preset("square-3"), 0.0, 8)
    result = evaluate("dstar", [case])
    result.write(folder)
    return folder, result


def test_plot_writes_a_png_per_case(small_run, tmp_path):
    folder, result = small_run
    assert main(["plot", str(folder / "trajectories.json"), "--out", str(tmp_path)]) == 0
    image = Image.open(tmp_path / "pass.png")
    assert image.format == "PNG" and image.size == (600, 400), "6 x 4 inches at 100 dpi for a small map"
    assert len(image.convert("RGB").getcolors(maxcolors=600 * 400)) > 20, "more than a blank canvas"
    assert main(["plot", str(folder / "trajectories.json"), "--out", str(tmp_path / "one"), "--case", "pass"]) == 0
    assert (tmp_path / "one" / "pass.png").exists()
    assert main(["plot", str(folder / "trajectories.json"), "--out", str(tmp_path), "--case", "7"]) == 2


def test_animate_writes_one_frame_per_tick(small_run, tmp_path):
    folder, result = small_run
    out = tmp_path / "pass.gif"
    assert main(["animate", str(folder / "trajectories.json"), "--case", "0", "--out", str(out)]) == 0
    gif = Image.open(out)
    assert gif.format == "GIF" and gif.n_frames == result.rows[0].ticks + 1
    # At 80 dpi: margins 0.5 + 0.15 in, the map 4.5 in wide, one legend column of 1.5 in; the
    # map's 2.0 in of height raised to 2.5, with 0.55 in above for the title and 0.6 below.
    assert gif.size == (532, 292)
    assert main(["animate", str(folder / "trajectories.json"), "--case", "0", "--out", str(tmp_path / "x.avi")]) == 2


def test_plot_map_draws_eight_headings(tmp_path):
    out = tmp_path / "map.png"
    assert main(["plot-map", "airport", "--footprint", "aircraft", "--out", str(out)]) == 0
    image = Image.open(out)
    assert image.format == "PNG" and image.size[0] == 1600


def test_plot_training_reads_logs(tmp_path):
    runs = []
    for k in range(2):
        run = tmp_path / f"run{k}"
        run.mkdir()
        with open(run / "log.csv", "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(["ticks", "return", "success", "total"])
            for t in range(5):
                writer.writerow([1000 * (t + 1), 10 * t + k, t / 4, 100 - 10 * t])
        runs.append(str(run))
    out = tmp_path / "curves.png"
    assert main(["plot-training", *runs, "--out", str(out)]) == 0
    assert Image.open(out).size == (1500, 400)
    assert main(["plot-training", str(tmp_path / "nothing"), "--out", str(out)]) == 2


# --- what the pictures show -----------------------------------------------------------------

SQUARE3 = [[-1.5, -1.5], [1.5, -1.5], [1.5, 1.5], [-1.5, 1.5]]


def _walk(start, steps, actions=None):
    """States [t, x, y, heading] of an agent stepping by ``steps`` (dx, dy) each tick (0, 0: Wait)."""
    x, y = start
    heading = 0
    states = [[0, x, y, heading]]
    for t, (dx, dy) in enumerate(steps, start=1):
        if (dx, dy) != (0, 0):
            heading = {(1, 0): 0, (-1, 0): 4, (0, 1): 6, (0, -1): 2}[(dx, dy)]
        x, y = x + dx, y + dy
        states.append([t, x, y, heading])
    names = actions or ["Move" if step != (0, 0) else "Wait" for step in steps]
    return states, names


@pytest.fixture
def known_case(tmp_path):
    """A hand-made trajectory on a 20 x 9 map with a wall in row 4: agent 0 drives east along
    row 6 from (2, 6) to (8, 6); agent 1 west along row 2 from (17, 2) to (11, 2), waiting once."""
    blocked = np.zeros((9, 20), bool)
    blocked[4, 3:17] = True
    map_path = save_map(GridMap(blocked, name="known"), tmp_path / "known.map")
    s0, a0 = _walk((2, 6), [(1, 0)] * 6)
    s1, a1 = _walk((17, 2), [(-1, 0)] * 3 + [(0, 0)] + [(-1, 0)] * 3)
    agents = []
    for i, (states, actions) in enumerate(((s0, a0), (s1, a1))):
        agents.append({"id": i, "polygon": SQUARE3, "turns": False, "start": states[0][1:3],
                       "goal": states[-1][1:3], "guide_path": [s[1:3] for s in states if True],
                       "states": states, "actions": actions, "reached_goal": True, "collided": False})
    agents[1]["guide_path"] = [[x, 2] for x in range(17, 10, -1)]
    case = {"name": "known", "map": str(map_path), "connectivity": 8, "safety_distance": 0.0,
            "success": True, "metrics": {"added": 0, "planning": 0, "waiting": 1, "total": 1, "ticks": 7},
            "agents": agents}
    return case, tmp_path


@pytest.fixture
def captured(monkeypatch):
    """The figures the plotting functions save, kept for inspection."""
    figures = []
    original = plots.save_figure

    def keep(fig, out):
        figures.append(fig)
        return original(fig, out)

    monkeypatch.setattr(plots, "save_figure", keep)
    return figures


def _pixel(image: np.ndarray, ax, x: float, y: float) -> np.ndarray:
    """The RGB (0..1) of the image pixel at data point (x, y)."""
    px, py = ax.transData.transform((x, y))
    return image[int(image.shape[0] - py), int(px)] / 255.0


def _near(image, ax, x, y, colour, tolerance=0.06) -> bool:
    """Whether some pixel within one of (x, y) has ``colour``."""
    px, py = ax.transData.transform((x, y))
    row, col = int(image.shape[0] - py), int(px)
    patch = image[row - 1:row + 2, col - 1:col + 2].reshape(-1, 3) / 255.0
    return bool((np.abs(patch - colour).max(axis=1) <= tolerance).any())


def _over_white(colour: str, alpha: float) -> np.ndarray:
    return alpha * np.array(to_rgb(colour)) + (1 - alpha)


def test_path_plot_draws_each_agent_where_it_was(known_case, captured, tmp_path):
    case, base = known_case
    out = plots.plot_case(case, base, tmp_path / "known.png")
    fig = captured[-1]
    ax = fig.axes[0]
    image = np.asarray(Image.open(out).convert("RGB")).astype(float)
    assert image.shape[:2] == (fig.canvas.get_width_height()[1], fig.canvas.get_width_height()[0])
    for agent, colour in zip(case["agents"], plots.COLOURS):
        (_, sx, sy, _), (_, gx, gy, _) = agent["states"][0], agent["states"][-1]
        # A cell of the footprint off the path line: the filled polygon at alpha 0.35 over white.
        for x, y in ((sx, sy), (gx, gy)):
            assert np.abs(_pixel(image, ax, x + 0.5, y + 1.5) - _over_white(colour, 0.35)).max() < 0.03, \
                f"agent {agent['id']}'s footprint at ({x}, {y}) is not in its colour"
        # The actual path runs through the states in the agent's colour, opaque.
        mid = agent["states"][len(agent["states"]) // 2]
        assert _near(image, ax, mid[1] + 0.5, mid[2] + 0.5, np.array(to_rgb(colour)))
    # The wall is drawn where the map has it, and free cells far from everyone stay white.
    assert np.abs(_pixel(image, ax, 10.5, 4.5) - plots.MAP_COLOURS[1]).max() < 0.03
    assert np.abs(_pixel(image, ax, 14.5, 7.5) - 1.0).max() < 0.03
    # Nothing of agent 0 at agent 1's start, and the other way round.
    assert np.abs(_pixel(image, ax, 17.5, 3.5) - _over_white(plots.COLOURS[0], 0.35)).max() > 0.2
    assert np.abs(_pixel(image, ax, 2.5, 7.5) - _over_white(plots.COLOURS[1], 0.35)).max() > 0.2


def test_path_plot_has_one_polygon_per_shown_state_and_lines_through_the_states(known_case, captured, tmp_path):
    case, base = known_case
    plots.plot_case(case, base, tmp_path / "known.png")
    ax = captured[-1].axes[0]
    filled = [p for p in ax.patches if p.get_fill()]
    assert not [p for p in ax.patches if not p.get_fill()], "d = 0: no safety zones"
    by_colour = {}
    for patch in filled:
        by_colour.setdefault(tuple(np.round(patch.get_facecolor()[:3], 3)), []).append(patch)
    colours = [tuple(np.round(to_rgb(c), 3)) for c in plots.COLOURS[:2]]
    assert set(by_colour) == set(colours), "one colour per agent"
    # Agent 0: start and goal. Agent 1: start, goal and the state after its Wait.
    assert [len(by_colour[c]) for c in colours] == [2, 3]
    starts = [p for p in filled if p.get_alpha() == 0.35]
    assert len(starts) == 2 * len(case["agents"]), "the start and the goal of every agent"
    for agent, colour in zip(case["agents"], colours):
        shown = {(s[1], s[2]) for t, s in enumerate(agent["states"])
                 if t in (0, len(agent["states"]) - 1) or (t and agent["actions"][t - 1] == "Wait")}
        drawn = set()
        for patch in by_colour[colour]:
            xy = patch.get_xy()[:4]
            centre = xy.mean(axis=0) - 0.5
            np.testing.assert_allclose(np.ptp(xy, axis=0), [3, 3])
            drawn.add((int(round(centre[0])), int(round(centre[1]))))
        assert drawn == shown
        line = next(l for l in ax.lines if l.get_label() == f"agent {agent['id']}")
        states = np.array(agent["states"], dtype=float)
        np.testing.assert_array_equal(line.get_xdata(), states[:, 1] + 0.5)
        np.testing.assert_array_equal(line.get_ydata(), states[:, 2] + 0.5)
        guide = np.array(agent["guide_path"], dtype=float) + 0.5
        dashed = [l for l in ax.lines if l.get_linestyle() == "--" and len(l.get_xdata()) == len(guide)
                  and np.array_equal(l.get_xdata(), guide[:, 0])]
        assert dashed and np.array_equal(dashed[0].get_ydata(), guide[:, 1]), "the guide path, dashed"
    waits = [l for l in ax.lines if l.get_marker() == "o" and len(l.get_xdata()) == 1]
    assert [(l.get_xdata()[0], l.get_ydata()[0]) for l in waits] == [(14.5, 2.5)], "the Wait is marked where it happened"


def test_path_plot_draws_the_safety_zones_at_the_closest_approach(known_case, captured, tmp_path):
    case, base = known_case
    case = {**case, "safety_distance": 0.5}
    plots.plot_case(case, base, tmp_path / "zones.png")
    ax = captured[-1].axes[0]
    zones = [p for p in ax.patches if not p.get_fill()]
    assert len(zones) == 2
    # Closest approach, computed here: the two squares are nearest when agent 1 is furthest west.
    distances = []
    for t in range(8):  # agent 0 stands at its goal after tick 6
        shapes = []
        for agent in case["agents"]:
            _, x, y, _ = agent["states"][min(t, len(agent["states"]) - 1)]
            shapes.append(shapely.box(x - 1, y - 1, x + 2, y + 2))
        distances.append(shapes[0].distance(shapes[1]))
    t = int(np.argmin(distances))
    assert t == 7 and distances[t] == 1.0
    for zone, agent in zip(zones, case["agents"]):
        _, x, y, _ = agent["states"][min(t, len(agent["states"]) - 1)]
        square = shapely.box(x - 1, y - 1, x + 2, y + 2)
        vertices = shapely.points(zone.get_xy())
        np.testing.assert_allclose(shapely.distance(square, vertices), 0.5, atol=1e-6)


def test_animation_frame_t_shows_every_agent_at_its_state_t(known_case, monkeypatch, tmp_path):
    case, base = known_case
    figures = []
    close = plots.plt.close
    monkeypatch.setattr(plots.plt, "close", lambda fig=None: (figures.append(fig), close(fig)))
    out = plots.animate_case(case, base, tmp_path / "known.gif")
    ax = figures[-1].axes[0]
    gif = Image.open(out)
    assert gif.n_frames == max(len(a["states"]) for a in case["agents"])
    for t in range(gif.n_frames):
        gif.seek(t)
        frame = np.asarray(gif.convert("RGB")).astype(float)
        for agent, colour in zip(case["agents"], plots.COLOURS):
            _, x, y, _ = agent["states"][min(t, len(agent["states"]) - 1)]
            body = _over_white(colour, 0.8)
            # The 3 x 3 square spans x - 1 .. x + 2: just inside both edges it is drawn, just
            # outside it is not (a frame showing the state before or after would fail one).
            for inside in (x - 0.7, x + 0.5, x + 1.7):
                assert np.abs(_pixel(frame, ax, inside, y + 1.5) - body).max() < 0.08, \
                    f"frame {t}: agent {agent['id']} is not drawn at ({x}, {y})"
            for outside in (x - 1.3, x + 2.3):
                assert np.abs(_pixel(frame, ax, outside, y + 1.5) - body).max() > 0.2, \
                    f"frame {t}: agent {agent['id']} reaches beyond its footprint at ({x}, {y})"
            _, x0, y0, _ = agent["states"][0]
            if abs(x - x0) >= 3:  # the start is left behind: nothing of the body there
                assert np.abs(_pixel(frame, ax, x0 + 0.5, y0 + 1.5) - body).max() > 0.2


def test_training_plot_draws_the_logged_values(tmp_path, captured):
    runs, logs = [], []
    for k in range(2):
        run = tmp_path / f"run{k}"
        run.mkdir()
        rows = [[1000 * (t + 1), 10 * t + k, t / 4, 100 - 10 * t] for t in range(5)]
        rows[2][1:] = ["", "", ""]  # an update in which no episode finished
        with open(run / "log.csv", "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(["ticks", "return", "success", "total"])
            writer.writerows(rows)
        runs.append(str(run))
        logs.append(np.array([[float(v) if v != "" else np.nan for v in r] for r in rows]))
    plots.plot_training(runs, tmp_path / "curves.png")
    axes = captured[-1].axes
    assert len(axes) == 3
    for column, ax in enumerate(axes, start=1):
        for k, log in enumerate(logs):
            raw, mean = ax.lines[2 * k], ax.lines[2 * k + 1]
            np.testing.assert_array_equal(raw.get_xdata(), log[:, 0])
            np.testing.assert_array_equal(raw.get_ydata(), log[:, column])
            values = log[:, column]
            expected = [np.nanmean(values[:i + 1]) for i in range(len(values))]  # window 15 > 5 rows
            np.testing.assert_allclose(mean.get_ydata(), expected)
            assert mean.get_label() == f"run{k}"
            assert raw.get_color() == mean.get_color() == plots.COLOURS[k]


def test_a_path_plot_draws_every_agent_in_its_own_colour_with_cell_ticks(tmp_path, monkeypatch):
    from mappohr import load_map
    from mappohr.cases import generate_cases
    from mappohr.evaluate import evaluate

    grid = load_map(save_map(GridMap(np.zeros((30, 45), bool)), tmp_path / "open.map"))
    cases = generate_cases(grid, 40, 1, None, seed=1, footprint=Footprint.preset("point"), safety_distance=0.0,
                           min_length=5)
    evaluate("follow", cases).write(tmp_path)
    drawn = {}
    monkeypatch.setattr(plots, "save_figure", lambda fig, out: drawn.setdefault("fig", fig) and out)
    plots.plot_trajectories(tmp_path / "trajectories.json", tmp_path / "plots")
    ax = drawn["fig"].axes[0]
    paths = [line for line in ax.lines if line.get_linestyle() == "-" and len(line.get_xdata()) > 1]
    assert len(paths) == 40, "nobody is dropped"
    assert len({line.get_color() for line in paths}) == 40, "nobody shares a colour"
    assert ax.get_title().startswith("follow on case-00")
    labels = [t.get_text() for t in ax.get_xticklabels()]
    assert labels[0] == "0" and all(float(p) == int(text) + 0.5 for p, text in zip(ax.get_xticks(), labels))
